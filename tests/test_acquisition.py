"""Sec. 7 acquisition: first-frame localisation, the Acquirer loop and bad data."""

import numpy as np
import pytest

import voxmocap.synth as synth
from voxmocap.acquisition import Acquirer, localize
from voxmocap.carving import VoxelSet


def _body(subject="adult_male", motion="walk", frame=0, frames=4, shift=(0.0, 0.0, 0.0)):
    sm = synth.SubjectModel(subject)
    mo = synth.make_motion(motion, sm, fps=10.0, frames=frames, seed=1)
    centers, part = synth.body_voxels(sm.primitives(mo, frame), sm.surface.part)
    idx = np.round((centers + shift) / 25.0).astype(np.int32)
    return sm, mo, idx, part.astype(int)


@pytest.fixture(scope="module")
def walk0():
    return _body()


def test_first_frame_head_and_torso(walk0):
    sm, mo, idx, part = walk0
    est = localize((idx, np.zeros(3), 25.0))
    # The head is located within one head radius (Sec. 7.1) whatever the later steps say.
    head_r = sm.dimensions["head"]["radius"]
    assert np.linalg.norm(est.head_center - mo.points[0][1]) < head_r
    assert est.neck is not None
    if est.ok:
        assert est.dimensions["torso"]["width"] == pytest.approx(364.0, abs=75.0)
        assert np.isfinite(est.height) and 1400 < est.height < 2000


def test_bad_data_statuses_and_retry(walk0):
    sm, mo, idx, part = walk0
    acq = Acquirer()
    # No voxels.
    r = acq.process((np.zeros((0, 3), np.int32), np.zeros(3), 25.0))
    assert r.status == "not_acquired" and r.reason == "no_voxels" and not r.done
    # One blob only (a box): no head, or no limbs.
    box = np.stack(np.meshgrid(np.arange(8), np.arange(12), np.arange(20), indexing="ij"), -1)
    r = acq.process((box.reshape(-1, 3).astype(np.int32), np.zeros(3), 25.0))
    assert r.status == "not_acquired" and r.reason in ("no_head", "no_torso", "limbs_missing")
    # Two people.
    two = np.unique(np.vstack([idx, idx + [60, 0, 0]]), axis=0).astype(np.int32)
    r = acq.process((two, np.zeros(3), 25.0))
    assert r.status == "not_acquired" and r.reason == "several_people"
    # Partly outside the carving volume: the volume's side cuts the person.
    lo = idx.min(axis=0)
    cut = idx - lo
    cut = cut[cut[:, 0] >= 3]
    cut[:, 0] -= 3
    vs = VoxelSet.from_indices(cut.astype(np.int32), np.zeros(3), 25.0)
    r = acq.process(vs)
    assert r.status == "not_acquired" and r.reason == "partly_outside"
    # Garbage input is a status too.
    r = acq.process("not voxels")
    assert r.status == "not_acquired" and r.reason.startswith("bad_voxels")
    assert acq.filters == {}  # nothing was acquired from any of these: it retries


def test_arms_against_the_body_is_limbs_missing():
    # Jumping-jack frame 0 / walk: the studio's arms hang against the torso in some frames;
    # when fewer than four limbs separate, the status says so and nothing is acquired.
    sm, mo, idx, part = _body(motion="squat", frame=0)
    est = localize((idx, np.zeros(3), 25.0))
    assert est.status in ("ok", "limbs_missing", "limbs_ambiguous")
    if not est.ok:
        assert est.dimensions is None


@pytest.mark.slow
def test_acquirer_runs_to_the_end_on_a_walk():
    sm = synth.SubjectModel("adult_male")
    mo = synth.make_motion("walk", sm, fps=10.0, frames=16, seed=1)
    acq = Acquirer()
    for f in range(16):
        centers, _ = synth.body_voxels(sm.primitives(mo, f), sm.surface.part)
        r = acq.process((np.round(centers / 25.0).astype(np.int32), np.zeros(3), 25.0))
        if r.done:
            break
    assert r.done
    assert r.orientation == 1
    assert set(r.lengths) == {"torso", "thigh", "calf", "upper_arm", "lower_arm"}


def test_undecided_orientation_goes_to_the_better_fit_over_all_frames(tmp_path):
    # The studio's jumping jack (seed 1, mild noise): neither assignment fits clearly better
    # in any frame, so the decision is forced after acquisition.max_frames. The mirrored one
    # (its limbs 400-660 mm off the person) fitted worse in every frame but the last, by 6 mm
    # of 1380; the last frame's error alone took it, and the legs were tracked 560-990 mm off.
    from voxmocap.body import POINT_NAMES
    from voxmocap.outputs import read_joints
    from voxmocap.sequence import Sequence
    from voxmocap.tracker import Tracker

    path = synth.make_sequence(tmp_path / "seq", motion="jumping_jack", frames=16, noise="mild",
                               seed=1)  # fmt: skip
    seq = Sequence(path)
    _, names, truth = read_joints(path / "groundtruth" / "joints.csv")
    tracker = Tracker(seq.cameras, volume=seq.volume)
    legs = [POINT_NAMES.index(n) for n in ("knee_l", "knee_r", "foot_l", "foot_r")]
    for f in range(seq.n_frames):
        r = tracker.process(seq.masks(f), frame=f)
        if r.status == "tracking":
            break
    assert r.status == "tracking", "not acquired"
    true = truth[f][[names.index(POINT_NAMES[i]) for i in legs]]
    err = np.linalg.norm(r.joints[legs] - true, axis=1)
    assert err.max() < 150.0, err  # measured 20-56 mm


@pytest.mark.parametrize("crouch_start_hip", [60.0, 0.0])
def test_crouched_start_decides_from_the_upper_body(tmp_path, crouch_start_hip):
    # The studio squat, seed 4, starts in a deep squat (hips flexed ~90 deg). The standing
    # template (Sec. 7.1) labels its thighs as calves and puts the feet at the knees, so the
    # legs bend forward; only the mirrored body's limits follow them, and it was taken:
    # the whole run was tracked with left and right swapped (MPJPE 380 mm). With the key on,
    # the upper body's fits decide on the first frame (arms forward: the mirrored shoulders'
    # extension limit cannot reach them).
    from voxmocap.body import POINT_NAMES
    from voxmocap.config import default_config
    from voxmocap.outputs import read_joints
    from voxmocap.sequence import Sequence
    from voxmocap.tracker import Tracker

    path = synth.make_sequence(tmp_path / "seq", motion="squat", frames=2, noise="mild", seed=4)
    seq = Sequence(path)
    _, names, truth = read_joints(path / "groundtruth" / "joints.csv")
    config = default_config().replace(acquisition={"crouch_start_hip": crouch_start_hip})
    tracker = Tracker(seq.cameras, config, volume=seq.volume)
    arms = [n for n in POINT_NAMES if n.startswith(("shoulder_", "elbow_", "fingertips_"))]
    mirror = {n: n[:-1] + ("r" if n.endswith("l") else "l") for n in arms}
    for f in range(seq.n_frames):
        r = tracker.process(seq.masks(f), frame=f)
        assert r.status == "acquiring"
    est = r.joints[[POINT_NAMES.index(n) for n in arms]]
    err = np.linalg.norm(est - truth[f][[names.index(n) for n in arms]], axis=1)
    swapped = np.linalg.norm(est - truth[f][[names.index(mirror[n]) for n in arms]], axis=1)
    if crouch_start_hip > 0:
        assert tracker.acquisition_history[0]["orientation"] == 1
        assert err.mean() < 150.0 < swapped.mean(), (err, swapped)  # measured 74 / 312 mm
    else:  # the bug the key fixes: the mirrored body, decided on the second frame
        assert tracker.acquisition_history[-1]["orientation"] == -1
        assert swapped.mean() < err.mean(), (err, swapped)  # measured 109 / 320 mm


def _jumps(shared_data, tmp_path_factory, seed, skip_reference_pose=False):
    # The studio's CMU jumps, mild noise, 60 frames (the clip's placement in the volume
    # follows the frame count).
    bvh = shared_data / "bvh" / "cmu_01_01_forward_jumps.bvh"
    out = tmp_path_factory.mktemp("jumps") / "seq"
    return synth.make_sequence(out, motion=bvh, frames=60, noise="mild", seed=seed,
                               skip_reference_pose=skip_reference_pose)  # fmt: skip


@pytest.fixture(scope="module")
def jumps_seed3(shared_data, tmp_path_factory):
    # A T-pose first frame, then the arms down at once.
    return _jumps(shared_data, tmp_path_factory, 3)


@pytest.mark.parametrize("unlabeled", [20, 0, 1000])
def test_a_first_frame_forearm_not_reached_is_not_fitted(jumps_seed3, unlabeled):
    # Frame 0's carved T-pose: the average model started arms down reaches the left forearm,
    # not the right one, whose 58 voxels stay unlabeled while its labels are thigh voxels
    # beside the model's hanging forearm (its elbow and fingertips not measured). Fitted to
    # that lower-arm point the right arm bent into the thigh, the first refinement frame
    # labeled it there and measured the arm 129 mm long, and the body was acquired with arms
    # 110 mm long (the model check caught it). 1000: more unlabeled voxels than there are.
    import json

    from voxmocap.config import default_config
    from voxmocap.sequence import Sequence
    from voxmocap.tracker import Tracker

    seq = Sequence(jumps_seed3)
    body = json.loads((jumps_seed3 / "groundtruth" / "body.json").read_text())["parts"]
    true_arm = body["upper_arm_l"]["length"] + body["lower_arm_l"]["length"]
    # acquisition.arm_thigh_longer (the refinement frames' guard against arms run into the
    # thighs) also catches this frame-1 measurement: off, to see this rule alone.
    config = default_config().replace(
        acquisition={"first_forearm_unlabeled": unlabeled, "arm_thigh_longer": 0.0}
    )
    tracker = Tracker(seq.cameras, config, volume=seq.volume)
    r = tracker.process(seq.masks(0), frame=0)
    est = r.labels
    assert est.ok and not (est.valid[16] or est.valid[18])  # right elbow, fingertips
    assert est.valid[17] and est.valid[6]  # the left arm was reached
    on = unlabeled == 20
    assert est.valid[7] != on  # the right lower arm's point
    for f in range(1, seq.n_frames):
        if tracker.process(seq.masks(f), frame=f).status == "tracking":
            break
    d = tracker.model.dimensions
    arm = d["upper_arm_l"]["length"] + d["lower_arm_l"]["length"]
    if on:
        assert abs(arm - true_arm) < 40.0, (arm, true_arm)  # measured -15 mm
    else:
        assert arm - true_arm > 80.0, (arm, true_arm)  # measured +110 mm


def test_a_first_frame_forearm_by_the_thigh_keeps_its_point(shared_data, tmp_path_factory):
    # CMU jumps from its real start, seed 2, frame 1 (frame 0 is not localised): the right
    # forearm hangs by the thigh and is labeled right, but its elbow and fingertips are not
    # measured; only 3 voxels stay unlabeled. Its point is fitted (without it the arms were
    # acquired long and the model check fired: 25.4 -> 41.8 mm).
    from voxmocap.body import POINT_NAMES
    from voxmocap.outputs import read_joints
    from voxmocap.sequence import Sequence
    from voxmocap.tracker import Tracker

    path = _jumps(shared_data, tmp_path_factory, 2, skip_reference_pose=True)
    seq = Sequence(path)
    _, names, truth = read_joints(path / "groundtruth" / "joints.csv")
    tracker = Tracker(seq.cameras, volume=seq.volume)
    est = None
    for f in range(3):
        est = tracker.process(seq.masks(f), frame=f).labels
        if getattr(est, "dimensions", None) is not None:
            break
    assert est is not None and est.ok and f == 1
    assert not (est.valid[16] or est.valid[18]) and est.valid[7]
    true = truth[f][names.index(POINT_NAMES[7])]
    assert np.linalg.norm(est.points[7] - true) < 50.0  # measured 11 mm
