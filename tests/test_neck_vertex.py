"""The neck below the top of the head when the arms are raised (LabelingParams.
vertex_neck_length, tracking.neck_from_vertex): the visual hull fills between raised arms and
the head, the head's border with the rest rises to the shoulders and the torso takes the hull
above them."""

import numpy as np
import pytest

import voxmocap
import voxmocap.synth as synth
from voxmocap import BodyModel
from voxmocap.config import default_config
from voxmocap.labeling import LabelingParams, label_voxels

TORSO, HEAD, NECK = 0, 1, 10


@pytest.fixture(scope="module")
def raised_arms():
    """Carved studio frames of a jumping jack with both elbows above the shoulders."""
    sm = synth.SubjectModel("adult_male")
    mo = synth.make_motion("jumping_jack", sm, fps=10.0, frames=12)
    cams = synth.default_rig(6)
    renderer = synth.Renderer(cams)
    carver = voxmocap.Carver(cams, 20.0, ((-2500, -2500, 0), (2500, 2500, 2300)))
    up = [
        f
        for f in range(mo.n_frames)
        if (mo.points[f][[15, 16], 2] > mo.points[f][[11, 12], 2]).all()
    ]
    return sm, mo, [(f, carver.carve(renderer.masks(sm.primitives(mo, f)))) for f in up]


def test_raised_arms_torso_from_the_vertex(raised_arms):
    sm, mo, frames = raised_arms
    assert len(frames) >= 2
    model = BodyModel(sm.dimensions)
    length = float(sm.dimensions["head"]["length"])
    dz = {False: [], True: []}
    for f, vox in frames:
        for on in (False, True):
            params = LabelingParams(vertex_neck_length=length if on else 0.0)
            lab = label_voxels(vox, model, mo.states[f], params)
            assert lab.valid[[TORSO, HEAD, NECK]].all()
            dz[on].append((lab.points - mo.points[f])[[TORSO, NECK], 2])
    old, new = np.abs(dz[False]).mean(), np.abs(dz[True]).mean()
    # Measured (adult_male, exact silhouettes, 20 mm voxels): mean |dz| 39.8 -> 13.9 mm.
    assert old > 30.0 and new < 0.5 * old, (old, new)


def test_tracker_neck_from_vertex_only_with_an_arm_raised(raised_arms):
    from voxmocap.tracker import Tracker

    sm, mo, _ = raised_arms
    cfg = default_config()
    assert cfg.tracking.neck_from_vertex is True  # the default
    t = Tracker(synth.default_rig(6), cfg, dimensions=sm.dimensions)
    raised = int(np.argmax(mo.points[:, 15, 2] - mo.points[:, 11, 2]))  # overhead
    down = next(f for f in range(mo.n_frames) if mo.points[f][15, 2] < mo.points[f][11, 2] - 200)
    assert t._arm_raised(mo.states[raised]) and not t._arm_raised(mo.states[down])
    # Nothing learned yet: the border neck (the raised arm's head top margin, on by default).
    assert t._frame_labeling(mo.states[raised]).vertex_neck_length == 0.0
    assert t._frame_labeling(mo.states[raised]).head_top_margin == pytest.approx(0.1)
    t._head_top = [3 * 290.0, 3]
    assert t._frame_labeling(mo.states[raised]).vertex_neck_length == pytest.approx(290.0)
    assert t._frame_labeling(mo.states[down]) is t._track_labeling
    snap = t.snapshot()
    t2 = Tracker(synth.default_rig(6), cfg, dimensions=sm.dimensions)
    t2.restore(snap)
    assert t2._head_top == [870.0, 3]
    cfg.tracking.neck_from_vertex = False
    t3 = Tracker(synth.default_rig(6), cfg, dimensions=sm.dimensions)
    t3._head_top = [3 * 290.0, 3]
    assert t3._frame_labeling(mo.states[raised]).vertex_neck_length == 0.0


def test_tracker_learns_the_head_top_with_the_arms_down(raised_arms):
    from types import SimpleNamespace

    from voxmocap.tracker import Tracker

    sm, mo, _ = raised_arms
    cfg = default_config()
    cfg.tracking.neck_from_vertex = True
    t = Tracker(synth.default_rig(6), cfg, dimensions=sm.dimensions)
    t._filter = t._new_filter(t.model)
    points = np.zeros((23, 3))
    points[NECK], points[HEAD] = (0.0, 0.0, 1500.0), (0.0, 0.0, 1640.0)
    labeled = SimpleNamespace(points=points, valid=np.ones(23, bool))
    down = next(f for f in range(mo.n_frames) if mo.points[f][15, 2] < mo.points[f][11, 2] - 200)
    raised = int(np.argmax(mo.points[:, 15, 2] - mo.points[:, 11, 2]))  # overhead
    t._filter.reset(mo.states[down])
    t._learn_head_top(labeled, t._track_labeling)
    assert t._head_top == [pytest.approx(280.0), 1]  # twice head - neck
    t._filter.reset(mo.states[raised])  # the border neck is wrong with an arm raised
    t._learn_head_top(labeled, t._track_labeling)
    assert t._head_top[1] == 1
    t._filter.reset(mo.states[down])
    labeled.valid[HEAD] = False
    t._learn_head_top(labeled, t._track_labeling)
    assert t._head_top[1] == 1
