"""The arms' lengths refined from the tracked frames (tracking.arm_length_frames): an acquired
arm too long bends the fitted elbows to reach the measured hands."""

from types import SimpleNamespace

import numpy as np
import pytest

import voxmocap.synth as synth
from voxmocap import BodyModel
from voxmocap.config import default_config
from voxmocap.tracker import Tracker


def _tracker(frames, dims, fixed=False):
    cfg = default_config()
    assert cfg.tracking.arm_length_frames == 0  # off by default
    cfg.tracking.arm_length_frames = frames
    t = Tracker(synth.default_rig(6), cfg, dimensions=dims if fixed else None)
    t.model = BodyModel(dims)
    t._filter = t._new_filter(t.model)
    return t


def test_arms_scaled_to_the_measured_length():
    sm = synth.SubjectModel("adult_male")
    mo = synth.make_motion("jumping_jack", sm, fps=10.0, frames=4)
    true = sm.dimensions
    long = {k: dict(v) for k, v in true.items()}
    for side in "lr":
        long[f"upper_arm_{side}"]["length"] += 30.0
        long[f"lower_arm_{side}"]["length"] += 40.0
    t = _tracker(2, long)
    add = t.config.tracking.arm_length_add
    update = SimpleNamespace(used=np.ones(23, bool), residual=np.zeros((23, 3)))
    truth = BodyModel(true)
    u0, l0 = long["upper_arm_l"]["length"], long["lower_arm_l"]["length"]
    for f in range(2):
        t._filter.reset(mo.states[f])
        labeled = SimpleNamespace(points=truth.points(mo.states[f]), valid=np.ones(23, bool))
        t._refine_arms(labeled, update, t.model.points(mo.states[f]))
        if f == 0:  # two arms of one frame: not yet
            assert t.model.dimensions["upper_arm_l"]["length"] == u0
    # Shoulder (same torso) -> true elbow -> true fingertips is the true arm's length.
    target = true["upper_arm_l"]["length"] + true["lower_arm_l"]["length"] + add
    d = t.model.dimensions
    for side in "lr":
        u, lo = d[f"upper_arm_{side}"]["length"], d[f"lower_arm_{side}"]["length"]
        assert u + lo == pytest.approx(target)
        assert u / lo == pytest.approx(u0 / l0)  # the acquired ratio kept
    assert d["thigh_l"] == long["thigh_l"] and d["torso"] == long["torso"]
    np.testing.assert_allclose(t._filter.state, mo.states[1])  # the pose carried over
    assert t._arm_paths is None  # once per body
    assert t.snapshot()["arm_paths"] is None


def test_arms_not_refined_when_unexplained_or_fixed():
    sm = synth.SubjectModel("adult_male")
    mo = synth.make_motion("jumping_jack", sm, fps=10.0, frames=2)
    dims = sm.dimensions
    labeled = SimpleNamespace(points=BodyModel(dims).points(mo.states[0]), valid=np.ones(23, bool))
    far = SimpleNamespace(used=np.ones(23, bool), residual=np.full((23, 3), 100.0))
    t = _tracker(1, dims)
    t._filter.reset(mo.states[0])
    t._refine_arms(labeled, far, t.model.points(mo.states[0]))  # the fit does not explain
    assert t._arm_paths == []
    ok = SimpleNamespace(used=np.ones(23, bool), residual=np.zeros((23, 3)))
    fixed = _tracker(1, dims, fixed=True)  # dimensions given by the user stay
    fixed._refine_arms(labeled, ok, fixed.model.points(mo.states[0]))
    assert fixed._arm_paths == [] and fixed.model.dimensions == dims
