"""Sec. 6.2 voxel labeling on posed studio bodies (voxmocap.synth, exact body voxels)."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import voxmocap.synth as synth
from voxmocap import BodyModel
from voxmocap.body import make_state
from voxmocap.labeling import label_voxels


@pytest.fixture(scope="module")
def walk():
    sm = synth.SubjectModel("adult_male")
    motion = synth.make_motion("walk", sm, fps=10.0, frames=8, seed=1)
    frames = []
    for f in (3, 6):
        centers, part = synth.body_voxels(sm.primitives(motion, f), sm.surface.part)
        idx = np.round(centers / 25.0).astype(np.int32)
        frames.append((f, (idx, np.zeros(3), 25.0), part.astype(int)))
    return sm, BodyModel(sm.dimensions), motion, frames


def test_labels_follow_the_previous_frame(walk):
    sm, model, motion, frames = walk
    for f, voxels, part in frames:
        lab = label_voxels(voxels, model, motion.states[f - 1])
        assert lab.ok
        assert (lab.labels == part).mean() >= 0.9  # measured 0.916, 0.929
        # The head and the torso are found from their shapes.
        assert lab.valid[:2].all()
        assert np.linalg.norm(lab.points[1] - motion.points[f][1]) < 90.0
        assert np.linalg.norm(lab.points[0] - motion.points[f][0]) < 90.0
        assert lab.counts.sum() == (lab.labels >= 0).sum()


def test_labels_survive_a_large_displacement(walk):
    # Prediction 300 mm off and turned 25 degrees: the head and torso are found from the
    # data and the limbs follow the new torso (the step of Sec. 6.2 that makes this work).
    sm, model, motion, frames = walk
    f, voxels, part = frames[0]
    x = motion.states[f]
    R0 = Rotation.from_rotvec(x[3:6] * x[6]).as_matrix()
    turned = Rotation.from_euler("z", 25, degrees=True).as_matrix() @ R0
    pred = make_state(x[:3] + [300.0, -100.0, 0.0], turned, x[7:])
    lab = label_voxels(voxels, model, pred)
    assert lab.ok
    assert (lab.labels == part).mean() >= 0.75
    assert np.linalg.norm(lab.torso_center - motion.points[f][0]) < 120.0


def test_bad_data_gives_a_status_not_a_crash(walk):
    sm, model, motion, frames = walk
    empty = (np.zeros((0, 3), np.int32), np.zeros(3), 25.0)
    assert label_voxels(empty, model, motion.states[0]).status == "no_voxels"
    blob = np.stack(np.meshgrid(*[np.arange(3)] * 3, indexing="ij"), -1).reshape(-1, 3)
    lab = label_voxels((blob.astype(np.int32), np.zeros(3), 25.0), model, motion.states[0])
    assert lab.status in ("no_head", "no_torso", "ok")
    assert lab.labels.shape == (27,)
    with pytest.raises(ValueError, match="predicted_state"):
        label_voxels(frames[0][1], model, np.zeros(5))
    with pytest.raises(ValueError, match="indices"):
        label_voxels((np.zeros((3, 2), np.int32), np.zeros(3), 25.0), model, motion.states[0])


def test_labels_on_the_cmu_walk_and_salsa(shared_data):
    # Real human motion (CMU clips) retargeted onto a studio subject, at 10 Hz; the
    # prediction is the model fitted to the previous frame. The target is >= 90 %;
    # what we reach is recorded in bench/README.md (bench/label_bench.py).
    from voxmocap import PoseFilter

    sm = synth.SubjectModel("adult_male")
    model = BodyModel(sm.dimensions)
    for clip in ("cmu_131_01_walk_startstop.bvh", "cmu_60_10_salsa_dance.bvh"):
        mo = synth.retarget(synth.read_bvh(shared_data / "bvh" / clip), sm.spec, fps=10.0, frames=4)
        truth = sm.points(mo)
        pf = PoseFilter(model)
        pf.reset(make_state(truth[1][0], np.eye(3), np.zeros(16)), {"orientation": 1.5})
        for _ in range(3):
            pf.update(truth[1])
            pf.reset(pf.state, {"translation": 100.0, "orientation": 0.5})
        centers, part = synth.body_voxels(sm.primitives(mo, 2), sm.surface.part)
        lab = label_voxels((np.round(centers / 25.0).astype(np.int32), np.zeros(3), 25.0),
                           model, pf.state)  # fmt: skip
        assert lab.ok
        assert (lab.labels == part).mean() >= 0.84  # measured 0.864 (walk), 0.894 (salsa)


def test_axis_centroid_of_a_cone_is_the_middle_of_its_extent():
    from voxmocap.labeling import axis_centroid

    # A cone along z from r = 100 (z = 0) to r = 20 (z = 400) on a 20 mm grid: its voxel
    # centroid sits near the wide end, the centroid of its axis in the middle.
    g = np.arange(-120.0, 121.0, 20.0)
    x, y, z = np.meshgrid(g, g, np.arange(0.0, 401.0, 20.0), indexing="ij")
    p = np.stack([x, y, z], -1).reshape(-1, 3)
    p = p[np.hypot(p[:, 0], p[:, 1]) <= 100.0 - 0.2 * p[:, 2]]
    assert p[:, 2].mean() < 140.0
    c = axis_centroid(p, [0.0, 0.0, 2.0], 20.0, 1)
    np.testing.assert_allclose(c, [0.0, 0.0, 200.0], atol=1e-9)
    # Stray points in sparse slices do not move it; with none left it is the plain mean.
    c = axis_centroid(np.vstack([p, [[0.0, 0.0, 1000.0]]]), [0.0, 0.0, 1.0], 20.0, 3)
    np.testing.assert_allclose(c, [0.0, 0.0, 200.0], atol=1e-9)
    q = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 100.0]])
    np.testing.assert_allclose(axis_centroid(q, [0, 0, 1], 20.0, 3), [0.0, 0.0, 50.0])
    with pytest.raises(ValueError, match="points"):
        axis_centroid(np.zeros((0, 3)), [0, 0, 1], 20.0)
    with pytest.raises(ValueError, match="slice_width"):
        axis_centroid(p, [0, 0, 1], 0.0)
