"""Labeling and acquisition on carved studio frames (6 cameras, 10 Hz walk): the visual hull
is fatter than the body (hull excess at the crotch and around arms against the torso)."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import voxmocap
import voxmocap.synth as synth
from voxmocap import BodyModel
from voxmocap.acquisition import Acquirer
from voxmocap.labeling import LabelingParams, label_voxels


@pytest.fixture(scope="module")
def carved_walk():
    sm = synth.SubjectModel("adult_female")
    mo = synth.make_motion("walk", sm, fps=10.0, frames=7, seed=3)
    cams = synth.default_rig(6)
    renderer = synth.Renderer(cams)
    carver = voxmocap.Carver(cams, 25.0, ((-2500, -2500, 0), (2500, 2500, 2300)))
    frames = []
    for f in range(mo.n_frames):
        prims = sm.primitives(mo, f)
        vox = carver.carve(renderer.masks(prims))
        frames.append((vox, synth.label_points(prims, sm.surface.part, vox.centers)))
    return sm, mo, frames


def test_carved_labels_from_the_previous_pose(carved_walk):
    sm, mo, frames = carved_walk
    model = BodyModel(sm.dimensions)
    for f in (2, 5):
        vox, part = frames[f]
        lab = label_voxels(vox, model, mo.states[f - 1])
        assert lab.ok
        acc = (lab.labels == part).mean()
        assert acc >= 0.82, acc  # measured 0.866, 0.842
        # Torso placed from its core voxels, hips and knees from it (not the chin-biased neck).
        err = np.linalg.norm(lab.points - mo.points[f], axis=1)
        assert err[0] < 40.0 and err[13:15].max() < 40.0 and err[19:21].max() < 60.0, err


def test_carved_arms_at_the_sides(carved_walk):
    # Walking, the arms hang and swing beside the torso, fused with it in the visual hull.
    # The Mahalanobis labeling gave 2-37 % of the forearms to the torso in frames 1, 5, 6
    # (fingertips 95-281 mm off); the nearest-surface labeling with the chains re-aimed keeps
    # them (measured: forearms 100 %, upper arms 64-74 %, elbows <= 38 mm, fingertips
    # <= 26 mm in every frame).
    sm, mo, frames = carved_walk
    model = BodyModel(sm.dimensions)
    for f in range(1, len(frames)):
        vox, part = frames[f]
        lab = label_voxels(vox, model, mo.states[f - 1])
        recall = [((lab.labels == p) & (part == p)).sum() / (part == p).sum() for p in (2, 3, 6, 7)]
        assert min(recall[:2]) >= 0.55 and min(recall[2:]) >= 0.9, (f, recall)
        arm_points = [15, 16, 17, 18]  # elbows, fingertips
        assert lab.valid[arm_points].all(), f
        err = np.linalg.norm(lab.points[arm_points] - mo.points[f][arm_points], axis=1)
        assert err[:2].max() < 50.0 and err[2:].max() < 40.0, (f, err)


def test_acquirer_on_a_carved_walk(carved_walk):
    sm, mo, frames = carved_walk
    acq = Acquirer()
    for f in range(len(frames)):
        r = acq.process(frames[f][0])
        assert r.status != "not_acquired", r.reason
        if r.done:
            break
    # measured: acquired on the 7th frame (5th with the Mahalanobis limb labeling; the
    # nearest-surface labeling measures the forearms longer, the lengths settle later)
    assert r.done and r.frames <= 7
    assert r.state is not None and r.orientation is not None
    R = Rotation.from_rotvec(r.state[3:6] * r.state[6]).as_matrix()
    Rt = Rotation.from_rotvec(mo.states[f][3:6] * mo.states[f][6]).as_matrix()
    assert R[:, 0] @ Rt[:, 0] > 0.8  # facing the right way: orientation decided correctly
    err = np.linalg.norm(r.model.points(r.state) - mo.points[f], axis=1).mean()
    assert err < 80.0, err  # measured 56 mm per point


def test_first_frame_head_with_arms_up():
    # Jumping jack, arms above the head, legs apart (carved): the knees' crusts scored like a
    # head; the upright-torso term of the candidate choice keeps the real one.
    from voxmocap.acquisition import localize

    sm = synth.SubjectModel("small_female")
    mo = synth.make_motion("jumping_jack", sm, fps=10.0, seed=4)
    cams = synth.default_rig(6)
    renderer = synth.Renderer(cams)
    carver = voxmocap.Carver(cams, 25.0, ((-2500, -2500, 0), (2500, 2500, 2300)))
    for f in (38, 49, 51):
        est = localize(carver.carve(renderer.masks(sm.primitives(mo, f))))
        assert est.head_center is not None
        err = np.linalg.norm(est.head_center - mo.points[f][1])
        assert err < sm.dimensions["head"]["radius"], (f, err)


def test_carved_torso_head_and_neck_points_not_high(carved_walk):
    # The labeled torso, head and neck points against the truth, labeled from the TRUE state:
    # the voxel centroids sat high (chest and shoulders wider than the waist; the head sphere
    # cuts the neck below the head, the neck was placed from the torso's centroid): torso
    # +14.0, head +35.9, neck +25.1 mm (z, torso frame, mean of the 7 frames). From the axes
    # (LabelingParams.axis_centroids): +2.8, +9.5, +2.7 mm.
    sm, mo, frames = carved_walk
    model = BodyModel(sm.dimensions)
    bias = []
    for f, (vox, _) in enumerate(frames):
        lab = label_voxels(vox, model, mo.states[f])
        assert lab.valid[[0, 1, 10]].all()
        R0 = np.asarray(model.part_poses(mo.states[f])[0][:3, :3])
        bias.append(((lab.points[[0, 1, 10]] - mo.points[f][[0, 1, 10]]) @ R0)[:, 2])
    z = np.mean(bias, axis=0)
    assert np.all(np.abs(z) < [8.0, 15.0, 8.0]), z


def test_feet_of_calves_kicked_back_from_the_shank_axis():
    # Running (10 Hz, seed 0), a calf kicked back 80-100 degrees has its foot at right angles
    # to it, hanging down: the calf voxels' far end along the axis from the knee through the
    # calf's nearer half put the foot 45-85 mm off (20 mm voxels). Along the shank axis (two
    # slices of the calf) the foot is found where the axis leaves the voxels.
    sm = synth.SubjectModel("adult_male")
    mo = synth.make_motion("run", sm, fps=10.0, frames=55, seed=0)
    cams = synth.default_rig(6)
    renderer = synth.Renderer(cams)
    carver = voxmocap.Carver(cams, 20.0, ((-2500, -2500, 0), (2500, 2500, 2300)))
    model = BodyModel(sm.dimensions)
    old = LabelingParams(foot_from_shank=False)
    errors, errors_old = [], []
    for f in (40, 47, 48, 54):  # the right knee bent 79-100 degrees
        assert np.degrees(mo.states[f][7 + 15]) > 75.0
        vox = carver.carve(renderer.masks(sm.primitives(mo, f)))
        for params, out in ((LabelingParams(), errors), (old, errors_old)):
            lab = label_voxels(vox, model, mo.states[f], params)
            assert lab.valid[22]
            out.append(np.linalg.norm(lab.points[22] - mo.points[f][22]))
    # measured: 5-30 mm (foot_from_shank) against 45-84 mm
    assert max(errors) < 45.0, errors
    assert np.mean(errors_old) > 2.0 * np.mean(errors), (errors, errors_old)


def test_thighs_against_their_taper_and_the_hull(carved_walk):
    # The thighs' voxels (tapered, joined by the hull at the crotch) had their centroid
    # 18-35 mm off the model's thigh point (loose trousers); the hip-knee midpoint 2-21 mm.
    sm, mo, frames = carved_walk
    model = BodyModel(sm.dimensions)
    old = LabelingParams(thigh_from_joints=False)
    for f, (vox, _) in enumerate(frames):
        new_err = np.linalg.norm(
            label_voxels(vox, model, mo.states[f]).points - mo.points[f], axis=1
        )
        old_err = np.linalg.norm(
            label_voxels(vox, model, mo.states[f], old).points - mo.points[f], axis=1
        )
        assert new_err[[4, 5]].max() < 30.0 and new_err[[4, 5]].mean() < old_err[[4, 5]].mean()


def test_a_forearm_beside_the_thigh_does_not_take_the_thighs_hull(carved_walk):
    # The arms' surfaces are widened for the torso (hands held against it); against the
    # thighs that gave a hanging forearm the thigh's hull excess. Measured over frames 1-6:
    # 29 true thigh voxels labeled lower arm without the thigh check, 2 with it; no forearm
    # voxel goes to a thigh, the fingertips are measured the same.
    sm, mo, frames = carved_walk
    model = BodyModel(sm.dimensions)
    stolen, lost, tips = {}, {}, {}
    for add in (0.0, 20.0):
        stolen[add], lost[add], tips[add] = 0, 0, []
        for f in range(1, len(frames)):
            vox, part = frames[f]
            params = LabelingParams(thigh_radius_add=add)
            lab = label_voxels(vox, model, mo.states[f - 1], params)
            arm, leg = np.isin(lab.labels, (6, 7)), np.isin(lab.labels, (4, 5))
            stolen[add] += int(np.sum(np.isin(part, (4, 5)) & arm))
            lost[add] += int(np.sum(np.isin(part, (6, 7)) & leg))
            tips[add].append(np.linalg.norm(lab.points[17:19] - mo.points[f][17:19], axis=1))
    assert stolen[0.0] >= 20 and stolen[20.0] <= stolen[0.0] // 5, stolen
    assert lost[20.0] == lost[0.0] == 0, lost
    assert np.max(tips[20.0]) < 30.0 and np.mean(tips[20.0]) <= np.mean(tips[0.0]) + 1.0, tips
