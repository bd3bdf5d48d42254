"""The arms' measured points on carved studio frames labeled from the true state with the true
body: the lower arm's against the forearm's taper (LabelingParams.lower_arm_axis), the
shoulders against the border of a hanging arm with the torso (shoulder_from_arm)."""

import numpy as np
import pytest

import voxmocap
import voxmocap.synth as synth
from voxmocap import BodyModel
from voxmocap.labeling import LabelingParams, axis_centroid, label_voxels
from voxmocap.pose_filter import PoseFilter

ELBOWS = [7 + 8, 7 + 9]  # theta9, theta10 in the state
WIDE = {"translation": 50.0, "orientation": 0.3, "neck": 0.5, "shoulder": 0.5, "elbow": 0.5,
        "hip": 0.5, "knee": 0.5}  # fmt: skip


@pytest.fixture(scope="module")
def carved_run():
    sm = synth.SubjectModel("adult_male")
    mo = synth.make_motion("walk", sm, fps=10.0, frames=24, seed=1)
    cams = synth.default_rig(6)
    renderer = synth.Renderer(cams)
    carver = voxmocap.Carver(cams, 20.0, ((-2500, -2500, 0), (2500, 2500, 2300)))
    frames = [(f, carver.carve(renderer.masks(sm.primitives(mo, f)))) for f in range(4, 24, 3)]
    return sm, mo, frames


def test_lower_arm_point_on_its_axis(carved_run):
    # The forearm is thicker at the elbow and the hull joins it there: the centroid of its
    # voxels sits toward the elbow, and the fit from the truth bent the elbows too far.
    # Measured (adult_male walk, 7 frames): point error 34 -> 8 mm, elbow flexion fitted
    # from the truth +3.1 -> +1.5 degrees.
    sm, mo, frames = carved_run
    model = BodyModel(sm.dimensions)
    errs = {False: [], True: []}
    bend = {False: [], True: []}
    for f, vox in frames:
        for on in (False, True):
            lab = label_voxels(vox, model, mo.states[f], LabelingParams(lower_arm_axis=on))
            assert lab.valid[[6, 7, 15, 16, 17, 18]].all()
            errs[on].append(np.linalg.norm(lab.points[[6, 7]] - mo.points[f][[6, 7]], axis=1))
            pf = PoseFilter(model)
            pf.reset(mo.states[f], WIDE)
            u = pf.update(np.where(lab.valid[:, None], lab.points, np.nan), lab.valid)
            bend[on].append(np.degrees(u.state[ELBOWS] - mo.states[f][ELBOWS]))
    e_old, e_new = np.mean(errs[False]), np.mean(errs[True])
    b_old, b_new = np.mean(bend[False]), np.mean(bend[True])
    assert e_new < 0.5 * e_old, (e_old, e_new)
    assert b_old > 2.5 and abs(b_new) < 0.6 * b_old, (b_old, b_new)


def test_lower_arm_point_is_its_axis_centroid(carved_run):
    # The point is the axis centroid along elbow -> fingertips, not the voxels' centroid.
    sm, mo, frames = carved_run
    model = BodyModel(sm.dimensions)
    f, vox = frames[0]
    lab = label_voxels(vox, model, mo.states[f], LabelingParams(lower_arm_axis=True))
    centers = voxmocap.labeling.make_grid(vox).centers
    for lower, elbow, tip in ((6, 15, 17), (7, 16, 18)):
        pts = centers[lab.labels == lower]
        axis = lab.points[tip] - lab.points[elbow]
        np.testing.assert_allclose(lab.points[lower], axis_centroid(pts, axis, 20.0, 1))
        assert np.linalg.norm(lab.points[lower] - pts.mean(axis=0)) > 1.0


def test_shoulders_from_the_upper_arms(carved_run):
    # The border of a hanging arm with the torso runs down the upper arm: its centroid sat low
    # and inward. From the proximal end of the upper arm's voxels it is near the joint.
    # Measured (adult_male walk, 7 frames, both sides): z -59.6 -> +9.2 mm, distance 64.6 ->
    # 12.4 mm.
    sm, mo, frames = carved_run
    model = BodyModel(sm.dimensions)
    errs = {False: [], True: []}
    for f, vox in frames:
        for on in (False, True):
            lab = label_voxels(vox, model, mo.states[f], LabelingParams(shoulder_from_arm=on))
            assert lab.valid[[11, 12]].all()
            R0 = np.asarray(model.part_poses(mo.states[f])[0][:3, :3])
            errs[on].append((lab.points[[11, 12]] - mo.points[f][[11, 12]]) @ R0)
    old, new = np.array(errs[False]), np.array(errs[True])
    z_old, z_new = old[..., 2].mean(), new[..., 2].mean()
    d_old, d_new = np.linalg.norm(old, axis=2).mean(), np.linalg.norm(new, axis=2).mean()
    assert z_old < -30.0 and abs(z_new) < 15.0, (z_old, z_new)
    assert d_new < 0.5 * d_old, (d_old, d_new)


def test_tracker_labels_with_the_tracking_keys():
    # tracking.lower_arm_axis / shoulder_from_arm reach the tracking labeling only (the
    # acquisition's labeling keeps the voxel centroid and the border shoulders).
    from voxmocap.config import default_config
    from voxmocap.tracker import Tracker

    cams = synth.default_rig(6)
    on = Tracker(cams, default_config())
    assert on._track_labeling.lower_arm_axis and not on._track_labeling.shoulder_from_arm
    assert not on._labeling.lower_arm_axis
    cfg = default_config().replace(tracking={"lower_arm_axis": False, "shoulder_from_arm": True})
    off = Tracker(cams, cfg)
    assert not off._track_labeling.lower_arm_axis and off._track_labeling.shoulder_from_arm
