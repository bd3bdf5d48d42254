"""A body model acquired wrong must not be a silent wrong answer (voxmocap.model_check): a model
too large for the voxels is caught, the right one is not; the raised-arms start of the jumping
jack measures the person's height, not the hands'."""

from __future__ import annotations

import numpy as np
import pytest

from voxmocap.body import BodyModel, default_dimensions, make_state
from voxmocap.model_check import ModelCheck, limb_outside

VS = 25.0


def _pose():
    angles = np.zeros(16)
    angles[2:4] = -np.pi / 2 + 0.3  # arms a little away from the sides
    angles[6:8] = 0.4  # elbows bent
    angles[10:12] = 0.2  # legs apart
    angles[14:16] = 0.5  # knees bent
    return make_state([0.0, 0.0, 1000.0], np.eye(3), angles)


def _voxels_of(model, state):
    """Voxel centres (25 mm grid) inside the model's limb and torso cylinders: a person whose
    true body is ``model``."""
    pts = np.asarray(model.points(state))
    lo, hi = pts.min(0) - 150.0, pts.max(0) + 150.0
    axes = [np.arange(a, b, VS) for a, b in zip(lo, hi, strict=True)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    keep = np.zeros(len(grid), bool)
    segs = [(11, 15, 45), (15, 17, 35), (12, 16, 45), (16, 18, 35)]
    segs += [(13, 19, 70), (19, 21, 50), (14, 20, 70), (20, 22, 50), (10, 0, 150)]
    for a, b, r in segs:
        pa, pb = pts[a], pts[b]
        ab = pb - pa
        t = np.clip((grid - pa) @ ab / (ab @ ab), 0.0, 1.0)
        keep |= np.linalg.norm(grid - (pa + t[:, None] * ab), axis=1) <= r
    return grid[keep]


def test_a_model_too_large_is_outside_the_voxels_and_the_right_one_inside():
    true = BodyModel(default_dimensions(1700.0))
    state = _pose()
    centers = _voxels_of(true, state)
    right = limb_outside(centers, VS, true.points(state))
    assert right.max() < 0.05, right
    # Jumping jack seed 5's body was acquired 17 % too large: the legs reach through the floor.
    large = BodyModel(default_dimensions(1.17 * 1700.0))
    wrong = limb_outside(centers, VS, large.points(state))
    assert wrong[[5, 7]].min() > 0.2, wrong  # the calves
    assert wrong[[0, 2, 4, 6]].max() < 0.05, wrong  # upper arms and thighs: still inside
    # No voxels at all: every part is outside.
    assert (limb_outside(np.zeros((0, 3)), VS, true.points(state)) == 1.0).all()
    with pytest.raises(ValueError, match="points"):
        limb_outside(centers, VS, np.zeros((22, 3)))


def test_the_check_judges_the_median_not_one_bad_frame():
    true = BodyModel(default_dimensions(1700.0))
    state = _pose()
    centers = _voxels_of(true, state)
    check = ModelCheck(frames=5, max_outside=0.2)
    for k in range(5):
        # One frame with the person's voxels gone: one bad frame does not condemn the model.
        check.add(centers if k != 2 else centers[:10], VS, true.points(state))
    assert check.done
    verdict = check.result()
    assert verdict.ok and verdict.frames == 5, verdict
    dims = default_dimensions(1700.0)
    for s in "lr":
        dims[f"upper_arm_{s}"]["length"] += 150.0  # CMU jumps seed 3's arms: 154 mm long
    long_arms = BodyModel(dims)
    check = ModelCheck(frames=3)
    restored = ModelCheck(frames=3)
    for _ in range(3):
        check.add(centers, VS, long_arms.points(state))
    restored.restore(check.values()[:2])
    restored.add(centers, VS, long_arms.points(state))
    for c in (check, restored):
        verdict = c.result()
        assert not verdict.ok
        assert verdict.worst.startswith(("upper_arm", "lower_arm")), verdict
        assert "inconsistent" in verdict.message
    with pytest.raises(ValueError, match="frames"):
        ModelCheck(frames=0)
    with pytest.raises(ValueError, match="max_outside"):
        ModelCheck(max_outside=1.5)
    with pytest.raises(ValueError, match="other_side"):
        ModelCheck(other_side=-0.1)


def test_one_limb_lost_by_the_tracking_does_not_condemn_the_model():
    # CMU jumps from its real start, seed 3: the right forearm lost in frames 7-17 (31 %
    # outside the voxels in the median, the left 4 %) failed a model within 45 mm of the
    # person's. The model has one length per left/right pair: a wrong one shows on both sides.
    true = BodyModel(default_dimensions(1700.0))
    state = _pose()
    centers = _voxels_of(true, state)
    lost = state.copy()
    lost[7 + 9] += 1.2  # the right elbow's flexion: the forearm fitted off its voxels
    checks = {side: ModelCheck(frames=5, other_side=side) for side in (0.1, 0.0)}
    for k in range(5):
        for check in checks.values():
            check.add(centers, VS, true.points(lost if k != 1 else state))
    for side, check in checks.items():
        verdict = check.result()
        assert verdict.worst == "lower_arm_r" and verdict.outside["lower_arm_r"] > 0.5, verdict
        assert verdict.outside["lower_arm_l"] == 0.0, verdict
        assert verdict.ok == (side > 0), (side, verdict)  # 0: one side is enough (session 10)
    # Both forearms sticking out (the arms 150 mm too long) fail it, and so does a body 17 %
    # too large (its calves through the floor, the forearms 11 % out).
    dims = default_dimensions(1700.0)
    for s in "lr":
        dims[f"upper_arm_{s}"]["length"] += 150.0
    for model, worst in (
        (BodyModel(dims), "lower_arm"),
        (BodyModel(default_dimensions(1.17 * 1700.0)), "calf"),
    ):
        check = ModelCheck(frames=3)
        for _ in range(3):
            check.add(centers, VS, model.points(state))
        verdict = check.result()
        assert not verdict.ok and verdict.worst.startswith(worst), verdict
        assert "and" in verdict.message and "other side" in verdict.message, verdict.message
    # One side's forearm 22 % out with the other's 4 %: a limb, not the model (the lost
    # forearm's other side in the tracked runs: 0-5 %).
    check = ModelCheck(frames=1)
    check.restore([[0.0, 0.04, 0.0, 0.22, 0.0, 0.0, 0.0, 0.0]])
    assert check.result().ok
    check.restore([[0.0, 0.11, 0.0, 0.22, 0.0, 0.0, 0.0, 0.0]])
    assert not check.result().ok and check.result().worst == "lower_arm_r"


def test_a_length_hidden_on_one_side_fails_when_it_sticks_out_in_every_frame():
    # acquisition.check_one_side: a wrong length can show on one side only, the other side's
    # arm hiding its excess in the voxels (here the left forearm folded onto the upper arm,
    # the forearms 200 mm too long: the right one 23-26 % outside, the left 0 %). Outside in
    # every frame, it fails on its own; a forearm lost by the tracking for a while does not.
    true = BodyModel(default_dimensions(1700.0))
    dims = default_dimensions(1700.0)
    for s in "lr":
        dims[f"lower_arm_{s}"]["length"] += 200.0
    long_forearms = BodyModel(dims)
    frames = []
    for k in range(5):
        state = _pose()
        state[7 + np.array([2, 4, 6, 8])] = [-0.57, -0.52, 1.54, 2.41]  # the left arm folded
        state[7 + 9] = 0.2 * k  # the right elbow bending frame by frame
        frames.append((_voxels_of(true, state), state))
    verdicts = {}
    for one_side in (0.2, 0.0):
        for name, model in (("long", long_forearms), ("true", true)):
            check = ModelCheck(frames=5, one_side=one_side, one_side_frames=1.0)
            for k, (centers, state) in enumerate(frames):
                lost = state.copy()
                if name == "true" and k != 2:
                    lost[7 + 9] += 1.2  # the right forearm fitted off its voxels
                check.add(centers, VS, model.points(lost))
            verdicts[name, one_side] = check.result()
    v = verdicts["long", 0.2]
    assert v.outside["lower_arm_r"] > 0.2 and v.outside["lower_arm_l"] < 0.05, v
    assert not v.ok and v.worst == "lower_arm_r", v
    assert "in 5 of the 5 frames" in v.message, v.message
    assert verdicts["long", 0.0].ok  # session 11's check: the other side is inside
    v = verdicts["true", 0.2]
    assert v.outside["lower_arm_r"] > 0.5 and v.ok, v  # lost in 4 of the 5 frames
    # The measured fractions (fixed bodies tracked from the first frame, first 10 frames, in
    # Fig. 17 order): CMU jumps with upper arms 80 mm long, the left forearm over 30 % in 9
    # of them, the right 0-28 %: caught by the defaults (over 30 % in 0.9 of the frames) ...
    jumps = [
        [0.06, 0.31, 0.84, 1.0, 0.0, 0.0, 0.0, 0.0],
        [0.09, 0.47, 0.59, 1.0, 0.0, 0.0, 0.0, 0.0],
        [0.09, 0.37, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [0.09, 0.31, 0.0, 0.0, 0.0, 0.0, 0.06, 0.0],
        [0.12, 0.51, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [0.16, 0.47, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [0.12, 0.46, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [0.09, 0.75, 0.03, 0.28, 0.0, 0.0, 0.0, 0.0],
        [0.09, 1.0, 0.03, 0.17, 0.0, 0.0, 0.0, 0.0],
        [0.06, 0.26, 0.06, 0.25, 0.0, 0.0, 0.0, 0.0],
    ]
    # ... and not the true bodies' one-sided parts: jumping jack seed 5's right upper arm
    # (over 30 % in 6 frames) and CMU jumps seed 3's right forearm lost from its real start (7)
    jj5 = [0.19, 0.27, 0.31, 0.46, 0.42, 0.31, 0.12, 0.04, 0.54, 0.50]
    lost = [0.63, 0.60, 0.58, 0.47, 0.29, 0.19, 0.36, 0.67, 0.54, 0.22]
    truths = [[[0.0, 0.0, u, 0.0, 0.0, 0.0, 0.0, 0.0] for u in jj5]]
    truths += [[[0.0, 0.0, 0.0, u, 0.0, 0.0, 0.0, 0.0] for u in lost]]
    for values, ok in ((jumps, False), *((t, True) for t in truths)):
        for one_side in (0.3, 0.0):
            check = ModelCheck(one_side=one_side)
            check.restore(values)
            assert check.result().ok == (ok or one_side == 0.0), (values, one_side)
    with pytest.raises(ValueError, match="one_side"):
        ModelCheck(one_side=1.0)
    with pytest.raises(ValueError, match="one_side_frames"):
        ModelCheck(one_side_frames=0.0)


def test_the_tracker_checks_with_the_configured_other_side(jumping_jack5):
    from voxmocap.config import default_config
    from voxmocap.tracker import Tracker

    a = default_config().acquisition
    assert (a.check_other_side, a.check_one_side, a.check_one_side_frames) == (0.1, 0.3, 0.9)
    for side in (0.1, 0.0):
        config = default_config().replace(
            acquisition={"check_other_side": side, "check_one_side": side / 2,
                         "check_one_side_frames": 0.5 + side}
        )  # fmt: skip
        tracker = Tracker(jumping_jack5.cameras, config, volume=jumping_jack5.volume)
        tracker._start_check()  # what an acquisition's end does
        assert tracker._check.other_side == side
        assert tracker._check.one_side == side / 2
        assert tracker._check.one_side_frames == 0.5 + side


@pytest.fixture(scope="module")
def jumping_jack5(tmp_path_factory):
    """The studio's jumping jack, seed 5: it starts with the hands 590 mm above the head."""
    from voxmocap.sequence import Sequence
    from voxmocap.synth import make_sequence

    path = tmp_path_factory.mktemp("jj5") / "seq"
    make_sequence(path, motion="jumping_jack", frames=16, noise="mild", seed=5)
    return Sequence(path)


def test_raised_arms_do_not_make_the_person_taller(jumping_jack5):
    from voxmocap.acquisition import AcquisitionParams, localize
    from voxmocap.tracker import Tracker

    seq = jumping_jack5
    tracker = Tracker(seq.cameras, volume=seq.volume)
    voxels = tracker._carver.carve(seq.masks(0))
    found = localize(voxels, AcquisitionParams())
    assert found.ok, found.status
    assert abs(found.height - 1816.0) < 120.0, found.height  # the subject is 1816 mm tall
    # Measured to the hands (what went wrong before); frame 1: frame 0 then failed (limbs
    # missing). A camera lost the person in frame 1: the tracker carves without it.
    masks, _ = tracker._drop_empty_views(seq.masks(1))
    hands = localize(tracker._carver.carve(masks), AcquisitionParams(height_from_head=False))
    assert hands.ok and hands.height > 2100.0, (hands.status, hands.height)


def _track(seq, **acquisition):
    from voxmocap.config import default_config
    from voxmocap.tracker import Tracker

    config = default_config().replace(acquisition={"check_frames": 5, **acquisition})
    tracker = Tracker(seq.cameras, config, volume=seq.volume)
    results = [tracker.process(seq.masks(f), frame=f) for f in range(seq.n_frames)]
    return tracker, results


def test_a_model_acquired_too_large_is_caught_and_the_right_one_is_not(jumping_jack5):
    seq = jumping_jack5
    # The right model (the height from the head) passes.
    tracker, _ = _track(seq)
    assert tracker.model_check is not None and tracker.model_check["ok"], tracker.model_check
    # The body measured to the hands (17 % too large) is rejected, and reported...
    tracker, results = _track(seq, height_from_head=False, check_action="report")
    check = tracker.model_check
    assert check is not None and not check["ok"], check
    # the worst part: a calf (114 mm too long), or an arm where the too-large model's arm does
    # not fit (tracking.arm_search_*: lower_arm_r 33 % outside; with the search's found arms
    # kept to forearms with voxels of their own, arm_search_lower_support: upper_arm_r 43 %)
    assert check["worst"].startswith(("calf", "lower_arm", "upper_arm")), check
    assert check["action"] == "reported", check
    assert [r.reason for r in results if r.frame == check["frame"]] == [check["message"]]
    assert tracker.model is not None and tracker.status == "tracking"  # the model is kept
    # ... or (the default) acquired again from the next frame, with the first acquisition's
    # height measurements.
    tracker, results = _track(seq, height_from_head=False)
    assert tracker.model_check["action"] == "reacquired"
    after = [r.status for r in results if r.frame > tracker.model_check["frame"]]
    assert after and after[0] == "acquiring", after
    assert [h["status"] for h in tracker.acquisition_history].count("rejected") == 1
    # The kept Height node measurements are the person's (torso + thigh + calf: 1516 mm),
    # not the 1800 mm the model measured to the hands was given.
    kept = tracker._kept_heights
    assert kept and all(1400.0 < h < 1600.0 for h in kept), kept
    assert tracker._acquirer is None or tracker._acquirer.heights == kept


def test_arms_raised_at_the_start_do_not_hold_up_the_orientation(jumping_jack5):
    """Sec. 7.3 with no usable bend evidence (raised arms: their elbows do not count,
    ``elbow_evidence_angle``): the two fits' knees (``knee_evidence``) or else the refinement
    frames' summed fit errors (``orientation_frames``) decide the orientation in a few
    frames, not ``max_frames``; and rightly: the person is tracked facing the right way."""
    from voxmocap.outputs import read_joints

    seq = jumping_jack5
    _, _, truth = read_joints(seq.path / "groundtruth" / "joints.csv")

    def first_tracked(**acquisition):
        _, results = _track(seq, **acquisition)
        first = next((r.frame for r in results if r.status == "tracking"), None)
        assert first is not None, [r.status for r in results]
        later = [r for r in results if r.frame >= first + 2 and r.joints is not None]
        error = np.mean([np.linalg.norm(r.joints - truth[r.frame], axis=1).mean() for r in later])
        return first, error

    first, error = first_tracked()
    assert first == 3 and error < 60.0, (first, error)  # by the knees, 20-33 mm
    first, error = first_tracked(knee_evidence=0.0)
    assert first == 4 and error < 60.0, (first, error)  # by the summed fit errors
    # Waiting for max_frames the lead turned to the mirrored body, whose labels then fit it
    # better: acquired at the last frame, facing backwards.
    first, error = first_tracked(knee_evidence=0.0, orientation_frames=0, max_frames=12)
    assert first == 12 and error > 200.0, (first, error)


def test_the_run_summary_tells_the_user():
    from voxmocap.runner import _model_warnings

    check = {"ok": False, "message": "body model inconsistent with the voxels: calf_l 35 % "
             "outside them", "action": "reported"}  # fmt: skip
    history = [
        {"frame": 4, "status": "acquired", "reason": ""},
        {"frame": 14, "status": "rejected", "reason": check["message"], "model_check": check},
        {"frame": 29, "status": "acquired", "reason": ""},
        {"frame": 39, "status": "checked", "model_check": {"ok": True, "message": "consistent"}},
    ]
    (warning,) = _model_warnings(history)
    assert warning.startswith("frame 14: body model inconsistent") and "may be wrong" in warning
    history[1]["model_check"] = dict(check, action="reacquired")
    assert "acquired again" in _model_warnings(history)[0]
    assert _model_warnings(history[:1] + history[2:]) == []


def test_limb_outside_is_the_brute_force_fraction():
    # The one-query, unbalanced k-d tree against every voxel centre's distance, on a person
    # whose limbs are partly off the voxels (a model 15 % too long, a random pose offset).
    from voxmocap.model_check import _SEGMENTS

    model = BodyModel(default_dimensions())
    big = BodyModel(default_dimensions(1.15 * 1750.0))
    centers = _voxels_of(model, _pose())
    rng = np.random.default_rng(3)
    for trial in range(4):
        pts = np.asarray(big.points(_pose())) + rng.normal(scale=30.0 * trial, size=(23, 3))
        want = []
        for _, a, b in _SEGMENTS:
            n = max(int(np.linalg.norm(pts[b] - pts[a]) / (0.5 * VS)), 2)
            s = pts[a] + (pts[b] - pts[a]) * np.linspace(0.0, 1.0, n)[:, None]
            d = np.sqrt(((s[:, None, :] - centers[None]) ** 2).sum(-1)).min(1)
            want.append(np.mean(d >= 1.5 * VS))
        got = limb_outside(centers, VS, pts)
        np.testing.assert_array_equal(got, want)
        assert 0.0 < got.max() and got.min() < 1.0  # the test sees both sides
