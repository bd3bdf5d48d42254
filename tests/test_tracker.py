"""Tracker stages that need a person in the scene (a small synthetic sequence)."""

from types import SimpleNamespace

import numpy as np
import pytest

from voxmocap.config import default_config
from voxmocap.sequence import Sequence
from voxmocap.synth import make_sequence
from voxmocap.tracker import Tracker


@pytest.fixture(scope="module")
def walk(tmp_path_factory):
    path = tmp_path_factory.mktemp("walk") / "seq"
    make_sequence(path, motion="walk", frames=3, size=(320, 240))
    return Sequence(path)


def test_a_dropped_view_does_not_carve_the_person_away(walk):
    masks = walk.masks(1)
    blank = [m.copy() for m in masks]
    blank[2][:] = 0  # camera 2 delivered an empty frame
    kept = Tracker(walk.cameras, volume=walk.volume)
    off = Tracker(
        walk.cameras,
        default_config().replace(carve={"ignore_empty_views": False}),
        volume=walk.volume,
    )
    full = kept._carver.carve(masks)
    assert len(full) > 500
    with_drop, ignored = kept._drop_empty_views(blank)
    assert ignored == [2]
    recovered = kept._carver.carve(with_drop)
    # the other five views still bound the person: at least every voxel of the six-view hull
    assert len(recovered) >= len(full)
    assert len(recovered) < 2 * len(full)
    assert len(off._carver.carve(off._drop_empty_views(blank)[0])) == 0
    # an empty scene is not a dropped view
    nobody = [np.zeros_like(m) for m in masks]
    assert kept._drop_empty_views(nobody)[1] == []


def test_colour_frames_are_segmented(tmp_path):
    from voxmocap.segment import BackgroundModel
    from voxmocap.video import background_source, read_background

    path = make_sequence(tmp_path / "rgb", motion="walk", frames=2, size=(160, 120), rgb=True)
    seq = Sequence(path)
    backgrounds, empty = [], []
    for cam in seq.cameras:
        with background_source(path, cam.name) as src:
            frames = read_background(src, 50, (cam.width, cam.height))
        backgrounds.append(BackgroundModel.fit(frames))
        empty.append(frames[-1])
    with pytest.raises(ValueError, match="expected 6 models"):
        Tracker(seq.cameras, background=backgrounds[:2])
    tracker = Tracker(seq.cameras, volume=seq.volume, background=backgrounds)
    # the empty room: segmentation finds nobody, so nothing is carved and the frame is lost
    result = tracker.process(empty)
    assert "segment" in result.timings_ms and result.n_voxels == 0 and result.status == "lost"
    # the person: segmentation and carving agree with carving the true silhouettes
    import cv2

    images = [cv2.imread(str(path / "images" / c.name / "000001.png")) for c in seq.cameras]
    masks = [tracker._silhouettes(images, {})[i] for i in range(len(images))]
    true = seq.masks(1)
    for m, t in zip(masks, true, strict=True):
        inter = np.count_nonzero((m > 0) & (t > 0))
        union = np.count_nonzero((m > 0) | (t > 0))
        assert inter / union > 0.7  # small 160x120 views: the outline pixels weigh a lot


@pytest.fixture(scope="module")
def walk_long(tmp_path_factory):
    path = tmp_path_factory.mktemp("walk_long") / "seq"
    make_sequence(path, motion="walk", frames=26, size=(320, 240))
    return Sequence(path)


def test_acquires_tracks_and_reacquires_with_the_learned_body(walk_long):
    pytest.importorskip("voxmocap.acquisition")
    from voxmocap.outputs import read_joints

    seq = walk_long
    _, names, truth = read_joints(seq.path / "groundtruth" / "joints.csv")
    tracker = Tracker(seq.cameras, volume=seq.volume)
    statuses, errors = [], []
    gone = (20, 21)  # the person leaves the volume for two frames
    dims = None
    for k in seq.frames:
        masks = seq.masks(k)
        if k in gone:
            dims = tracker.model.dimensions if tracker.model is not None else None
            masks = [np.zeros_like(m) for m in masks]
        r = tracker.process(masks, frame=k)
        statuses.append(r.status)
        if r.joints is not None:
            errors.append(np.linalg.norm(r.joints - truth[k], axis=1).mean())
            assert r.state.shape == (23,) and r.joints.shape == (23, 3)
    assert statuses[0] == "acquiring"
    first = statuses.index("tracking")  # acquisition ends within acquisition.max_frames
    assert first <= tracker.config.acquisition.max_frames, statuses
    assert set(statuses[:first]) == {"acquiring"}
    assert [statuses[k] for k in gone] == ["lost", "lost"]
    # back in view: the body learned before is kept for the re-acquisition
    assert dims is not None and tracker.model.dimensions == dims
    assert np.median(errors) < 250.0  # poses on the person, not a drift away


def _true_sequence(tmp_path_factory, motion: str, frames: int = 16):
    """A small synthetic sequence and its true body dimensions (tracking error only)."""
    import json

    path = tmp_path_factory.mktemp(motion) / "seq"
    make_sequence(path, motion=motion, frames=frames, size=(320, 240))
    dims = json.loads((path / "groundtruth" / "body.json").read_text())["parts"]
    return Sequence(path), dims


@pytest.fixture(scope="module")
def walk_16(tmp_path_factory):
    return _true_sequence(tmp_path_factory, "walk")


def _track_errors(seq, dims, config):
    from voxmocap.outputs import read_joints

    _, _, truth = read_joints(seq.path / "groundtruth" / "joints.csv")
    tracker = Tracker(seq.cameras, config, volume=seq.volume, dimensions=dims)
    errors, states = [], []
    for k in seq.frames:
        r = tracker.process(seq.masks(k))
        assert r.status != "lost", (k, r.reason)
        assert set(r.timings_ms) <= set(Tracker.STAGES)  # every stage has a timings.csv column
        errors.append(np.linalg.norm(r.joints - truth[k], axis=1).mean())
        states.append(r.state)
    return np.array(errors), states, tracker


@pytest.fixture(scope="module")
def run_16(tmp_path_factory):
    return _true_sequence(tmp_path_factory, "run")


def test_the_limb_search_brings_back_the_limbs_of_a_runner(run_16, monkeypatch):
    seq, dims = run_16
    cfg = default_config().replace(tracking={"relabel": 1, "limb_search": False})
    without, _, _ = _track_errors(seq, dims, cfg)
    cfg = default_config().replace(tracking={"relabel": 1, "limb_search": True})
    searched, _, tracker = _track_errors(seq, dims, cfg)
    # relabel = 0 does not switch the search off silently: a frame where it replaced a limb
    # is labeled again from the new pose, the others only once
    calls, tracked = [], []
    label, track = Tracker._label, Tracker._track
    monkeypatch.setattr(Tracker, "_label", lambda s, *a: calls.append(1) or label(s, *a))
    monkeypatch.setattr(Tracker, "_track", lambda s, v, r: tracked.append(1) or track(s, v, r))
    cfg = default_config().replace(tracking={"relabel": 0, "limb_search": True})
    alone, _, _ = _track_errors(seq, dims, cfg)
    # measured: 16 label calls in 15 tracked frames; mean point error 20.1 mm (21.9 without
    # the search, 19.8 with relabel = 1)
    assert alone[1:].mean() < without[1:].mean(), (alone.mean(), without.mean())
    assert len(tracked) < len(calls) < 2 * len(tracked), (len(calls), len(tracked))
    # legs and arms swing ~1 rad between frames at 10 Hz: labeled from the prediction they
    # stay behind. Measured, true dimensions: mean point error 74 mm without the search, 24
    # with it, when the prediction was re-centred on the labeled torso only just after the
    # acquisition; re-centred whenever it is 150 mm off, 18.7 without and 16.4 with it.
    assert searched[1:].mean() < without[1:].mean(), (searched.mean(), without.mean())
    assert searched[1:].mean() < 20.0


def test_a_jumping_jacks_arms_are_followed_overhead(tmp_path_factory):
    # Arms from the sides to overhead in 0.6 s (up to 56 degrees a frame at 10 Hz), beside
    # the head at the top. Measured, true dimensions: hands 4-49 mm, 23 on average.
    seq, dims = _true_sequence(tmp_path_factory, "jumping_jack", frames=20)
    from voxmocap.outputs import read_joints

    _, _, truth = read_joints(seq.path / "groundtruth" / "joints.csv")
    tracker = Tracker(seq.cameras, volume=seq.volume, dimensions=dims)
    hands = []
    for k in seq.frames:
        r = tracker.process(seq.masks(k))
        assert r.status != "lost", (k, r.reason)
        hands.append(np.linalg.norm(r.joints[17:19] - truth[k][17:19], axis=1))
    hands = np.array(hands[1:])
    assert hands.mean() < 35.0 and hands.max() < 80.0, hands.round()


def test_the_prediction_carries_on_the_last_motion(walk_16):
    from voxmocap.body import axis_angle_to_rotation

    seq, dims = walk_16
    cfg = default_config().replace(filter={"velocity_angles": 0.5})
    _, states, tracker = _track_errors(seq, dims, cfg)
    x1, x2 = states[-2], states[-1]
    flt = tracker._filter
    flt.predict()
    tracker._extrapolate(flt)
    x3 = flt.state
    np.testing.assert_allclose(x3[:3], 2 * x2[:3] - x1[:3], atol=1e-9)
    R = [axis_angle_to_rotation(x[3:6], x[6]) for x in (x1, x2, x3)]
    np.testing.assert_allclose(R[2] @ R[1].T, R[1] @ R[0].T, atol=1e-9)
    lo, hi = tracker.model.lower, tracker.model.upper
    np.testing.assert_allclose(x3[7:], np.clip(x2[7:] + 0.5 * (x2[7:] - x1[7:]), lo, hi))
    # all fractions zero: the paper's identity transition
    still = default_config().replace(filter={"velocity_translation": 0.0, "velocity_rotation": 0.0})
    _, states, tracker = _track_errors(seq, dims, still)
    tracker._filter.predict()
    tracker._extrapolate(tracker._filter)
    np.testing.assert_allclose(tracker._filter.state, states[-1], atol=1e-9)
    # nobody in the volume: the lost frame forgets the motion and the arms' counts of bad
    # frames, so a re-acquired track does not start from the old velocity or place
    tracker._arm_bad_frames["arm_l"] = 1
    assert tracker._velocity is not None and tracker._previous is not None
    lost = tracker.process([np.zeros_like(m) for m in seq.masks(seq.frames[0])])
    assert lost.status == "lost"
    assert tracker._velocity is None and tracker._previous is None
    assert tracker._arm_bad_frames == {"arm_l": 0, "arm_r": 0}


def test_the_first_tracked_frame_of_a_runner_follows_the_labeled_torso(tmp_path):
    import json

    from voxmocap.outputs import read_joints

    path = make_sequence(tmp_path / "run", motion="run", frames=3, size=(320, 240))
    seq = Sequence(path)
    _, _, truth = read_joints(path / "groundtruth" / "joints.csv")
    dims = json.loads((path / "groundtruth" / "body.json").read_text())["parts"]
    errors = {}
    for distance in (0.0, 150.0):
        cfg = default_config().replace(tracking={"recenter_distance": distance})
        tracker = Tracker(seq.cameras, cfg, volume=seq.volume, dimensions=dims)
        tracker.process(seq.masks(0))  # acquired: no motion estimate yet
        r = tracker.process(seq.masks(1))  # the runner moved ~400 mm
        assert r.status == "tracking"
        errors[distance] = np.linalg.norm(r.joints[:2] - truth[1][:2], axis=1).mean()
    # torso and head: measured 90 mm off from the stale prediction, 25 mm re-centred
    assert errors[150.0] < 50.0 and errors[0.0] > 1.5 * errors[150.0], errors


def test_a_prediction_the_runner_outran_follows_the_labeled_torso(tmp_path):
    # With a motion estimate too: one that lags (here: none carried on) leaves the prediction
    # 200 mm behind a runner, the gate then threw out every point the labeling measured right
    # (studio run, frame 25: all but four, the fit 100-400 mm off; run MPJPE 54 -> 40 mm).
    import json

    from voxmocap.outputs import read_joints

    path = make_sequence(tmp_path / "run", motion="run", frames=4, size=(320, 240))
    seq = Sequence(path)
    _, _, truth = read_joints(path / "groundtruth" / "joints.csv")
    dims = json.loads((path / "groundtruth" / "body.json").read_text())["parts"]
    errors = {}
    for distance in (0.0, 150.0):
        tracker = Tracker(seq.cameras, volume=seq.volume, dimensions=dims)
        for k in range(3):
            tracker.process(seq.masks(k))
        assert tracker._velocity is not None
        tracker._velocity = (np.zeros(3), np.eye(3), np.zeros(16))  # a motion estimate of 0
        tracker.config = tracker.config.replace(tracking={"recenter_distance": distance})
        r = tracker.process(seq.masks(3))
        assert r.status == "tracking"
        errors[distance] = np.linalg.norm(r.joints - truth[3], axis=1).mean()
    assert errors[150.0] < 50.0 and errors[0.0] > 1.5 * errors[150.0], errors


def test_a_torso_labeled_upside_down_far_from_the_prediction_is_labeled_again(run_16):
    # A prediction far from the person with its head where the person's hips are (here 800
    # mm low) labels the legs as the head: the torso comes out upside down, and re-centring
    # on it is refused. Labeled again from the prediction moved to that torso the head is
    # found and the frame is fitted (measured, frame 3 of the run: joints 11 mm off; refused,
    # 800 mm). The colour run's seed 3 handed over 690 mm behind the runner: 40.2 -> 17.0 mm.
    from voxmocap.body import axis_angle_to_rotation
    from voxmocap.outputs import read_joints

    seq, dims = run_16
    _, _, truth = read_joints(seq.path / "groundtruth" / "joints.csv")
    states = np.loadtxt(seq.path / "groundtruth" / "state.csv", delimiter=",", skiprows=1)
    errors, ups = {}, {}
    for relabel in (False, True):
        cfg = default_config().replace(tracking={"recenter_relabel": relabel})
        tracker = Tracker(seq.cameras, cfg, volume=seq.volume, dimensions=dims)
        for k in range(3):
            tracker.process(seq.masks(k))
        low = states[3, 2:25].copy()
        low[2] -= 800.0
        tracker._filter.reset(low, tracker._filter.covariance)
        tracker._velocity = None  # predicted where it was put
        r = tracker.process(seq.masks(3))
        errors[relabel] = np.linalg.norm(r.joints - truth[3], axis=1).mean()
        ups[relabel] = axis_angle_to_rotation(r.state[3:6], r.state[6])[2, 2]
    assert errors[True] < 40.0 and ups[True] > 0.9, (errors, ups)
    assert errors[False] > 150.0, errors  # the refused re-centre: the lagging prediction


def test_a_torso_turned_again_after_labeling_again_is_not_recentred_on(walk_16, monkeypatch):
    # Labeled again and still turned against the prediction (a person upside down, or a
    # labeling that fails twice): the prediction stays, with the first labeling.
    from types import SimpleNamespace

    from voxmocap.body import make_state

    seq, dims = walk_16
    tracker = Tracker(seq.cameras, volume=seq.volume, dimensions=dims)
    tracker.process(seq.masks(0))
    predicted = tracker._filter.state.copy()
    flipped = np.diag([1.0, -1.0, -1.0])  # 180 degrees about x: upside down
    turned = make_state(predicted[:3] + [600.0, 0.0, 0.0], flipped, predicted[7:])
    first = SimpleNamespace(state=turned)
    calls = []
    monkeypatch.setattr(
        Tracker,
        "_label",
        lambda self, g, x, p: calls.append(x.copy()) or SimpleNamespace(state=turned),
    )
    prior = tracker._filter.covariance
    out, labels = tracker._recenter(tracker._filter, predicted, first, prior, None, None)
    assert labels is first and np.array_equal(out, predicted)
    np.testing.assert_array_equal(tracker._filter.state, predicted)
    # labeled again once, from the prediction moved to the turned torso's centre
    assert len(calls) == 1
    np.testing.assert_allclose(calls[0][:3], turned[:3])
    np.testing.assert_allclose(calls[0][3:], predicted[3:])


@pytest.mark.parametrize(
    "key, turn, measure",
    [
        # upside down (180 degrees about the torso's x): the torso axis' world z
        ("max_torso_tilt", np.diag([1.0, -1.0, -1.0]), lambda R, R_true: R[2, 2]),
        # facing backwards (180 degrees about z): the forward axes' agreement
        ("max_torso_turn", np.diag([-1.0, -1.0, 1.0]), lambda R, R_true: R[:, 0] @ R_true[:, 0]),
    ],
)
def test_a_torso_fitted_upside_down_or_backwards_is_localised_again(walk_16, key, turn, measure):
    # The walk's frame 6 predicted with the true torso turned: the fit follows it (measured:
    # upside down, joints 854 mm off; backwards, 329 mm), the check localises the frame again
    # with the learned body (9 mm both).
    from voxmocap.body import axis_angle_to_rotation, make_state
    from voxmocap.outputs import read_joints

    seq, dims = walk_16
    _, _, truth = read_joints(seq.path / "groundtruth" / "joints.csv")
    states = np.loadtxt(seq.path / "groundtruth" / "state.csv", delimiter=",", skiprows=1)
    x = states[6, 2:25]
    R_true = axis_angle_to_rotation(x[3:6], x[6])
    out = {}
    for limit in (0.0, 60.0 if key == "max_torso_tilt" else 90.0):
        cfg = default_config().replace(
            tracking={"max_torso_tilt": 0.0, "max_torso_turn": 0.0, key: limit}
        )
        tracker = Tracker(seq.cameras, cfg, volume=seq.volume, dimensions=dims)
        for k in range(6):
            tracker.process(seq.masks(k))
        tracker._filter.reset(make_state(x[:3], R_true @ turn, x[7:]), tracker._filter.covariance)
        tracker._velocity = None  # predicted where it was put
        r = tracker.process(seq.masks(6))
        assert r.status == "tracking"
        R = axis_angle_to_rotation(r.state[3:6], r.state[6])
        out[limit] = (np.linalg.norm(r.joints - truth[6], axis=1).mean(), measure(R, R_true))
    (off, (e_off, m_off)), (_, (e_on, m_on)) = out.items()
    assert off == 0.0 and m_off < -0.9 and e_off > 200.0, out  # the turned fit
    assert m_on > 0.9 and e_on < 40.0, out


def test_the_torso_check_names_its_limit(walk_16):
    from voxmocap.body import make_state

    seq, dims = walk_16
    cfg = default_config().replace(tracking={"max_torso_tilt": 60.0, "max_torso_turn": 90.0})
    tracker = Tracker(seq.cameras, cfg, volume=seq.volume, dimensions=dims)
    c = np.array([0.0, 0.0, 1000.0])
    rz = lambda a: np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])  # noqa: E731
    rx = lambda a: np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])  # noqa: E731
    tracker._previous = None
    assert tracker._torso_implausible(make_state(c, rx(np.deg2rad(59.0)))) == ""
    assert "max_torso_tilt" in tracker._torso_implausible(make_state(c, rx(np.deg2rad(61.0))))
    # no last tracked frame: no turn to judge
    assert tracker._torso_implausible(make_state(c, rz(np.pi))) == ""
    tracker._previous = make_state(c, rz(0.5))
    assert tracker._torso_implausible(make_state(c, rz(0.5 + np.deg2rad(89.0)))) == ""
    why = tracker._torso_implausible(make_state(c, rz(0.5 + np.deg2rad(91.0))))
    assert "turned 91 deg" in why and "max_torso_turn" in why
    # 0: off
    tracker.config = cfg.replace(tracking={"max_torso_tilt": 0.0, "max_torso_turn": 0.0})
    assert tracker._torso_implausible(make_state(c, rx(np.pi) @ rz(2.0))) == ""


def test_a_handover_behind_a_runner_predicts_the_legs_straight(run_16, monkeypatch):
    # tracking.handover_straight_legs: the run's frame 5 handed over 400 mm
    # behind with the legs of the studio run seed 0's last acquisition frame (swapped and
    # folded). Measured: joints 192 mm off as handed over, 13 with the legs straight (but
    # frames 3 and 7 of this run came out worse: 45 -> 60, 105 -> 151 mm).

    from voxmocap.limb_search import LIMB_ANGLES
    from voxmocap.outputs import read_joints

    seq, dims = run_16
    _, _, truth = read_joints(seq.path / "groundtruth" / "joints.csv")
    states = np.loadtxt(seq.path / "groundtruth" / "state.csv", delimiter=",", skiprows=1)
    legs = 7 + np.concatenate([LIMB_ANGLES[g][5] + LIMB_ANGLES[g][6] for g in ("leg_l", "leg_r")])
    label = Tracker._label
    calls = []
    monkeypatch.setattr(Tracker, "_label", lambda s, g, x, p: calls.append(x) or label(s, g, x, p))
    errors = {}
    for on, behind in ((False, 400.0), (True, 400.0), (True, 0.0)):
        cfg = default_config().replace(tracking={"handover_straight_legs": on})
        tracker = Tracker(seq.cameras, cfg, volume=seq.volume, dimensions=dims)
        for k in range(5):
            tracker.process(seq.masks(k))
        x = states[4, 2:25].copy()
        x[15:23] = [2.2, 1.07, 0.91, -0.52, -0.41, 0.29, 1.09, 0.02]
        step = states[5, 2:5] - states[4, 2:5]
        x[:3] = states[5, 2:5] - behind * step / np.linalg.norm(step)
        tracker._filter.reset(x, tracker._filter.covariance)
        tracker._velocity, tracker._handover = None, True  # as an acquisition hands over
        calls.clear()
        r = tracker.process(seq.masks(5))
        errors[on, behind] = np.linalg.norm(r.joints - truth[5], axis=1).mean()
        straight = [c for c in calls if np.all(c[legs] == 0.0)]
        assert len(straight) == (1 if on and behind else 0), (on, behind)
        assert not tracker._handover  # the first tracked frame only
    assert errors[True, 400.0] < 30.0 and errors[False, 400.0] > 100.0, errors


def test_a_part_one_camera_missed_is_kept_when_one_miss_is_allowed(walk):
    from voxmocap.carving import Carver
    from voxmocap.tracker import _max_misses

    masks = [m.copy() for m in walk.masks(1)]
    full = Carver(walk.cameras, 25.0, walk.volume).carve(masks)
    ys, xs = np.nonzero(masks[0])
    y0, h = ys.min(), ys.max() - ys.min()
    masks[0][y0 + h // 4 : y0 + h // 2, :] = 0  # camera 0 lost the chest (its box stays)
    strict = Carver(walk.cameras, 25.0, walk.volume).carve(masks)
    tolerant = Carver(walk.cameras, 25.0, walk.volume, max_misses=1).carve(masks)
    assert len(strict) < 0.9 * len(full)
    have = {tuple(v) for v in np.round(tolerant.centers / 12.5).astype(int)}
    want = {tuple(v) for v in np.round(full.centers / 12.5).astype(int)}
    assert want <= have  # every voxel of the intact hull is kept ...
    assert len(have) < 2.5 * len(want)  # ... within a hull fattened by one view's freedom
    with pytest.raises(ValueError, match="max_misses"):
        Carver(walk.cameras, 25.0, walk.volume, max_misses=6)
    # automatic: none, for colour frames (segmented by the tracker) and masks alike
    assert _max_misses(-1) == 0  # colour frames and silhouettes alike
    assert _max_misses(2) == 2


def test_the_relabeling_pass_is_skipped_only_where_the_fit_keeps_to_the_chains(walk_16):
    """``tracking.relabel_distance``: the second labeling pass is left out when the fitted
    pose's limbs stay within the distance of the labeling's re-aimed chains and the fit took
    every measured point; never with the distance 0 (the default before)."""
    from voxmocap.labeling import LIMBS, state_with_torso_pose

    seq, dims = walk_16
    cfg = default_config().replace(tracking={"relabel": 1, "relabel_distance": 100.0})
    _, states, tracker = _track_errors(seq, dims, cfg)
    x = states[-1]
    # A labeling whose chains are exactly the fitted pose's limbs (with the same torso).
    moved = state_with_torso_pose(x, x[:3] + [5.0, 0.0, 0.0], np.eye(3))
    P = tracker.model.points(moved)
    chains = np.array([(P[j], P[m], P[m], P[e]) for _, _, _, j, m, e in LIMBS]).reshape(8, 2, 3)
    valid = np.ones(23, bool)
    labeled = SimpleNamespace(
        chains=chains, torso_center=moved[:3], torso_rotation=np.eye(3), valid=valid
    )
    update = SimpleNamespace(used=np.ones(23, bool), residual=np.zeros((23, 3)))
    assert tracker._labels_hold(labeled, update, x)
    # one hand 101 mm from where its chain ended: label again
    far = chains.copy()
    far[3, 1] += [0.0, 101.0, 0.0]
    assert not tracker._labels_hold(SimpleNamespace(**{**vars(labeled), "chains": far}), update, x)
    near = chains.copy()
    near[3, 1] += [0.0, 99.0, 0.0]
    assert tracker._labels_hold(SimpleNamespace(**{**vars(labeled), "chains": near}), update, x)
    # a limb the fit does not explain (its points 60 mm off on average: the limb search's
    # limb_search_residual is 50)
    off = np.zeros((23, 3))
    off[[5, 9, 20, 22], 0] = 60.0  # thigh, calf, knee and foot of the right leg
    assert not tracker._labels_hold(labeled, SimpleNamespace(used=update.used, residual=off), x)
    off[[5, 9, 20, 22], 0] = 40.0
    assert tracker._labels_hold(labeled, SimpleNamespace(used=update.used, residual=off), x)
    # a measured point the gate threw out: the fit did not follow the labels
    gated = SimpleNamespace(used=np.r_[np.ones(22, bool), False], residual=update.residual)
    assert not tracker._labels_hold(labeled, gated, x)
    # ... unless it was not measured at all (here the torso: a missing foot or hand leaves
    # its limb unexplained)
    unmeasured = SimpleNamespace(**{**vars(labeled), "valid": np.r_[False, np.ones(22, bool)]})
    gated_torso = SimpleNamespace(used=np.r_[False, np.ones(22, bool)], residual=update.residual)
    assert tracker._labels_hold(unmeasured, gated_torso, x)
    assert not tracker._labels_hold(labeled, gated_torso, x)
    tracker.config = default_config().replace(tracking={"relabel": 1})  # distance 0: label again
    assert not tracker._labels_hold(labeled, update, x)


def test_skipped_relabeling_passes_keep_the_walk_tracked(walk_16, monkeypatch):
    seq, dims = walk_16
    calls, tracked = [], []
    label, track = Tracker._label, Tracker._track
    monkeypatch.setattr(Tracker, "_label", lambda s, *a: calls.append(1) or label(s, *a))
    monkeypatch.setattr(Tracker, "_track", lambda s, v, r: tracked.append(1) or track(s, v, r))
    every, _, _ = _track_errors(seq, dims, default_config().replace(tracking={"relabel": 1}))
    assert len(calls) == 2 * len(tracked)  # relabel_distance 0: two passes in every frame
    calls.clear()
    tracked.clear()
    cfg = default_config().replace(tracking={"relabel": 1, "relabel_distance": 100.0})
    gated, _, _ = _track_errors(seq, dims, cfg)
    # measured: 15 label calls in 15 tracked frames (true dimensions); mean point error 13.2 mm
    # with and without the second passes
    assert len(calls) < 1.5 * len(tracked), (len(calls), len(tracked))
    assert gated[1:].mean() < every[1:].mean() + 2.0, (gated.mean(), every.mean())


def _grid_voxels(centers, size=25.0):
    """A VoxelSet-like view of voxel centres on the grid of ``size`` mm (origin at zero)."""
    return SimpleNamespace(
        indices=np.round(centers / size).astype(np.int64), origin=np.zeros(3), voxel_size=size
    )


@pytest.fixture(scope="module")
def turn_frame():
    """Frame 3 of the true turn's body voxels (25 mm), its body model, true state and points."""
    import voxmocap.synth as synth
    from voxmocap import BodyModel

    sm = synth.SubjectModel("adult_male")
    motion = synth.make_motion("turn", sm, fps=10.0)
    centers, _ = synth.body_voxels(sm.primitives(motion, 3), sm.surface.part)
    return _grid_voxels(centers), BodyModel(sm.dimensions), motion.states[3], motion.points[3]


def test_an_arm_the_fit_explains_but_that_runs_through_the_torso_is_searched_for(walk, turn_frame):
    # The labeling confirms a wrong arm against the body (the torso voxels next to it are
    # labeled arm), so the fit explains its points; its score against the voxels does not.
    from voxmocap.limb_search import LIMB_ANGLES, VoxelEvidence, limb_score

    voxels, model, truth, points = turn_frame
    evidence = VoxelEvidence.of(voxels)
    _, _, _, _, hand, up, lo = LIMB_ANGLES["arm_r"]
    idx = 7 + np.array(up + lo)
    # the forearm folded into the torso: of a few humeral rotations, the lowest-scoring one
    wrong = []
    for rotation in np.linspace(model.lower[lo[0]], model.upper[lo[0]], 7):
        x = truth.copy()
        x[idx[2:]] = rotation, min(1.6, model.upper[lo[1]])
        wrong.append((limb_score(evidence, model, x, "arm_r"), x))
    score, wrong = min(wrong, key=lambda w: w[0])
    assert score < 20.0 and np.linalg.norm(model.points(wrong)[hand] - points[hand]) > 150.0
    explained = SimpleNamespace(used=np.ones(23, bool), residual=np.zeros((23, 3)))
    labeled = SimpleNamespace(valid=np.ones(23, bool))
    prior = np.eye(22)
    for threshold, moved in ((-1000.0, False), (40.0, True)):
        # (no penalty on the found arm's distance from the prediction: that is the next test)
        cfg = default_config().replace(
            tracking={"arm_search_score": threshold, "arm_jump_weight": 0.0}
        )
        tracker = Tracker(walk.cameras, cfg)
        tracker.model = model
        found, mean, cov = tracker._search_limbs(voxels, labeled, explained, wrong, wrong, prior)
        off = np.linalg.norm(model.points(found)[hand] - points[hand])
        if moved:
            assert off < 80.0, off  # measured: 17 mm
            assert cov[idx[0] - 1, idx[0] - 1] != 1.0  # the prediction's variance widened
        else:
            np.testing.assert_array_equal(found, wrong)
            np.testing.assert_array_equal(cov, prior)


def _folded_right_arm(turn_frame):
    """The turn frame with the true pose's right forearm folded up to its upper limit (the
    hand 500+ mm off), the right elbow's and hand's point indices, and a fit that explained
    every point: the arms' search tests' wrong fitted arm."""
    from voxmocap.limb_search import LIMB_ANGLES

    voxels, model, truth, points = turn_frame
    _, _, _, elbow, hand, _, lo = LIMB_ANGLES["arm_r"]
    wrong = truth.copy()
    wrong[7 + lo[1]] = model.upper[lo[1]]
    explained = SimpleNamespace(used=np.ones(23, bool), residual=np.zeros((23, 3)))
    return voxels, model, truth, points, wrong, elbow, hand, explained


def test_a_found_arm_far_from_its_predicted_and_measured_place_must_score_higher(walk, turn_frame):
    # tracking.arm_jump_*: the elbow and hand of an arm the search found are compared with
    # the prediction's and with the measured ones; far from both, the arm needs that much
    # more score to replace the fitted one (not in the first frame after an acquisition).
    voxels, model, truth, points, wrong, elbow, hand, explained = _folded_right_arm(turn_frame)
    assert np.linalg.norm(model.points(wrong)[hand] - points[hand]) > 400.0
    nowhere = np.full((23, 3), np.nan)
    measured_right = np.where(np.isin(np.arange(23), [elbow, hand])[:, None], points, np.nan)
    cases = (
        (0.0, nowhere, True),  # no penalty: the search's arm replaces the wrong one
        (0.5, nowhere, False),  # 300+ mm beyond the allowance: 150 voxels, more than it gains
        (0.5, measured_right, True),  # ... unless the labeling measured the hand there
    )
    for weight, measured, moved in cases:
        cfg = default_config().replace(
            tracking={"arm_search_score": 1000.0, "arm_jump_weight": weight}
        )
        tracker = Tracker(walk.cameras, cfg)
        tracker.model = model
        tracker._previous = wrong  # tracked there the frame before, standing still
        labeled = SimpleNamespace(valid=~np.isnan(measured[:, 0]), points=measured)
        found, _, _ = tracker._search_limbs(voxels, labeled, explained, wrong, wrong, np.eye(22))
        off = np.linalg.norm(model.points(found)[hand] - points[hand])
        if moved:
            assert off < 80.0, (weight, off)
        else:
            np.testing.assert_array_equal(found, wrong)
            tracker._previous = None  # no tracked frame before: nothing to keep to
            found, _, _ = tracker._search_limbs(
                voxels, labeled, explained, wrong, wrong, np.eye(22)
            )
            assert np.linalg.norm(model.points(found)[hand] - points[hand]) < 80.0


def test_a_found_arm_where_it_was_the_frame_before_the_last_pays_no_jump(walk, turn_frame):
    # tracking.arm_jump_earlier: the last frame's arm (the prediction) was the wrong one; the
    # frame before it had the arm where the search finds it now: no jump penalty from there.
    voxels, model, truth, points, wrong, elbow, hand, explained = _folded_right_arm(turn_frame)
    labeled = SimpleNamespace(valid=np.zeros(23, bool), points=np.full((23, 3), np.nan))
    # (frame before the last: the true arm; the last: the folded one; the torso still)
    velocity = (np.zeros(3), np.eye(3), wrong[7:] - truth[7:])
    for earlier, motion, moved in ((True, velocity, True), (False, velocity, False),
                                   (True, None, False)):  # fmt: skip
        cfg = default_config().replace(
            tracking={
                "arm_search_score": 1000.0,
                "arm_jump_weight": 0.5,
                "arm_jump_earlier": earlier,
            }  # fmt: skip
        )
        tracker = Tracker(walk.cameras, cfg)
        tracker.model = model
        tracker._previous, tracker._velocity = wrong, motion
        found, _, _ = tracker._search_limbs(voxels, labeled, explained, wrong, wrong, np.eye(22))
        if moved:
            assert np.linalg.norm(model.points(found)[hand] - points[hand]) < 80.0
        else:
            np.testing.assert_array_equal(found, wrong)


def test_a_lost_arms_free_search_is_taken_where_it_pays_no_jump(walk, turn_frame):
    # tracking.arm_lost_near: a lost arm's free search (no stay weight) finds the true arm,
    # scoring below arm_lost_accept; it replaces the wrong one when it lies where the arm
    # was measured (no jump penalty), not when it lies far from every place it was.
    voxels, model, truth, points, wrong, elbow, hand, explained = _folded_right_arm(turn_frame)
    nowhere = np.full((23, 3), np.nan)
    measured_right = np.where(np.isin(np.arange(23), [elbow, hand])[:, None], points, np.nan)
    for near, measured, moved in ((True, measured_right, True), (False, measured_right, False),
                                  (True, nowhere, False)):  # fmt: skip
        cfg = default_config().replace(
            tracking={
                "arm_search_score": 1000.0,
                "arm_search_stay_weight": 1000.0,  # the search near the wrong arm stays there
                "arm_lost_score": 1000.0,  # lost from the second frame
                "arm_lost_accept": 1000.0,  # the free search's arm never scores enough
                "arm_lost_near": near,
            }
        )
        tracker = Tracker(walk.cameras, cfg)
        tracker.model = model
        tracker._previous = wrong  # tracked there the frame before, standing still
        labeled = SimpleNamespace(valid=~np.isnan(measured[:, 0]), points=measured)
        for _ in range(2):
            found, _, _ = tracker._search_limbs(
                voxels, labeled, explained, wrong, wrong, np.eye(22)
            )
        if moved:
            assert np.linalg.norm(model.points(found)[hand] - points[hand]) < 80.0
        else:
            np.testing.assert_array_equal(found, wrong)


def test_an_arm_that_scored_badly_for_frames_in_a_row_is_searched_for_anywhere(
    walk, turn_frame, monkeypatch
):
    # tracking.arm_lost_*: the jump penalty and the stay weight keep the search near a wrong
    # arm the frames before confirmed; after arm_lost_frames bad scores in a row the arm is
    # searched for again ignoring where it was, and an arm found that scores at least
    # arm_lost_accept pays no jump penalty.
    from voxmocap.limb_search import LIMB_ANGLES, LimbSearchParams, VoxelEvidence, limb_score

    voxels, model, truth, points = turn_frame
    _, _, _, _, hand, _, lo = LIMB_ANGLES["arm_r"]
    wrong = truth.copy()
    wrong[7 + lo[1]] = model.upper[lo[1]]  # the forearm folded up: the hand 500+ mm off
    # scored as the tracker judges a lost arm (the hull margin around the torso of its
    # trigger), and as its search scores the found one
    t = default_config().tracking
    p = LimbSearchParams(torso_margin=t.arm_trigger_torso_margin)
    bad = limb_score(VoxelEvidence.of(voxels), model, wrong, "arm_r", p)
    p = LimbSearchParams(torso_margin=t.arm_search_torso_margin)
    good = limb_score(VoxelEvidence.of(voxels), model, truth, "arm_r", p)
    assert bad < good
    explained = SimpleNamespace(used=np.ones(23, bool), residual=np.zeros((23, 3)))
    labeled = SimpleNamespace(valid=np.zeros(23, bool), points=np.full((23, 3), np.nan))

    def run(frames, **keys):
        cfg = default_config().replace(
            tracking={"arm_search_score": 1000.0, "arm_jump_weight": 0.5, **keys}
        )
        tracker = Tracker(walk.cameras, cfg)
        tracker.model = model
        tracker._previous = wrong  # tracked there the frame before, standing still
        offs = []
        for _ in range(frames):
            found, _, _ = tracker._search_limbs(
                voxels, labeled, explained, wrong, wrong, np.eye(22)
            )
            offs.append(np.linalg.norm(model.points(found)[hand] - points[hand]))
        return np.array(offs), tracker

    lost = {"arm_lost_score": 0.5 * (bad + good), "arm_lost_frames": 2, "arm_lost_accept": 0.0}
    offs, _ = run(3, arm_lost_score=-1000.0)  # never lost: the wrong arm kept
    assert np.all(offs > 400.0), offs
    offs, tracker = run(3, **lost)
    assert offs[0] > 400.0 and np.all(offs[1:] < 80.0), offs  # lost from the second frame
    assert tracker._arm_bad_frames == {"arm_l": 0, "arm_r": 3}
    restored = Tracker(walk.cameras, tracker.config)
    restored.restore(tracker.snapshot())
    assert restored._arm_bad_frames == tracker._arm_bad_frames
    import voxmocap.limb_search as ls

    grids = []
    search = ls.search_limb
    with monkeypatch.context() as m:
        m.setattr(ls, "search_limb", lambda *a, **k: grids.append(a[4].grid) or search(*a, **k))
        run(2, **lost, arm_lost_grid=9, arm_jump_stay=0.0)  # no search near the prediction
    # both arms searched each frame; the lost right arm's second search on its own grid
    assert grids == [13, 13, 13, 13, 9]
    offs, _ = run(3, **{**lost, "arm_lost_accept": good + 1.0})  # found, but not good enough
    assert np.all(offs > 400.0), offs
    offs, _ = run(3, **{**lost, "arm_lost_score": bad - 1.0})  # the wrong arm is not bad enough
    assert np.all(offs > 400.0), offs


def test_the_arms_search_takes_the_torso_extension_from_the_configuration(
    walk, turn_frame, monkeypatch
):
    import voxmocap.limb_search as ls

    voxels, model, truth, _ = turn_frame
    seen = []
    score = ls.limb_score
    monkeypatch.setattr(ls, "limb_score", lambda *a: seen.append(a[4]) or score(*a))
    explained = SimpleNamespace(used=np.ones(23, bool), residual=np.zeros((23, 3)))
    labeled = SimpleNamespace(valid=np.zeros(23, bool), points=np.full((23, 3), np.nan))
    for value in (150.0, 0.0):
        cfg = default_config().replace(tracking={"arm_search_torso_extend": value})
        tracker = Tracker(walk.cameras, cfg)
        tracker.model = model
        seen.clear()
        tracker._search_limbs(voxels, labeled, explained, truth, truth, np.eye(22))
        assert [p.torso_extend for p in seen] == [value, value]  # both arms scored
    assert default_config().tracking.arm_search_torso_extend == 150.0
    for value in (2.0, 0.5):
        cfg = default_config().replace(
            tracking={"arm_search_torso_margin": value, "arm_trigger_torso_margin": value}
        )
        tracker = Tracker(walk.cameras, cfg)
        tracker.model = model
        seen.clear()
        tracker._search_limbs(voxels, labeled, explained, truth, truth, np.eye(22))
        assert [p.torso_margin for p in seen] == [value, value]


def test_the_arms_search_takes_torso_and_hand_empty_from_the_configuration(
    walk, turn_frame, monkeypatch
):
    # tracking.arm_search_torso_empty and arm_search_hand_empty reach the arms' search (and
    # its trigger scores), the legs' search keeps 0 and 1
    import voxmocap.limb_search as ls

    voxels, model, truth, _ = turn_frame
    seen = []
    score, search = ls.limb_score, ls.search_limb
    monkeypatch.setattr(ls, "limb_score", lambda *a: seen.append((a[3], a[4])) or score(*a))
    monkeypatch.setattr(
        ls, "search_limb", lambda *a, **k: seen.append((a[3], a[4])) or search(*a, **k)
    )
    explained = SimpleNamespace(used=np.ones(23, bool), residual=np.zeros((23, 3)))
    missing = SimpleNamespace(used=np.zeros(23, bool), residual=np.zeros((23, 3)))
    labeled = SimpleNamespace(valid=np.zeros(23, bool), points=np.full((23, 3), np.nan))
    assert default_config().tracking.arm_search_torso_empty == 0.5
    for value in (0.5, 0.0):
        cfg = default_config().replace(
            tracking={"arm_search_torso_empty": value, "arm_search_hand_empty": 0.25 + value}
        )
        tracker = Tracker(walk.cameras, cfg)
        tracker.model = model
        for update in (explained, missing):
            seen.clear()
            tracker._search_limbs(voxels, labeled, update, truth, truth, np.eye(22))
            assert {limb for limb, _ in seen} >= ({"arm_l", "arm_r"})
            for limb, p in seen:
                assert p.torso_empty == (value if limb.startswith("arm") else 0.0), limb
                assert p.hand_empty == (0.25 + value if limb.startswith("arm") else 1.0), limb


def test_the_thigh_check_of_the_lower_arms_follows_the_configuration(walk):
    on = Tracker(walk.cameras)
    off = Tracker(walk.cameras, default_config().replace(tracking={"thigh_radius_add": 0.0}))
    assert on._track_labeling.thigh_radius_add == on._labeling.thigh_radius_add == 20.0
    assert off._track_labeling.thigh_radius_add == off._labeling.thigh_radius_add == 0.0


def test_the_opening_radius_of_the_colour_clean_up_is_configurable(tmp_path):
    """segment.open_radius reaches the tracker's clean-up: without the opening the silhouettes
    keep more of the person (the thin ends of hands and feet) than with it (the default)."""
    import cv2

    from voxmocap.segment import BackgroundModel
    from voxmocap.video import background_source, read_background

    path = make_sequence(tmp_path / "rgb", motion="walk", frames=1, size=(320, 240), rgb=True)
    seq = Sequence(path)
    backgrounds = []
    for cam in seq.cameras:
        with background_source(path, cam.name) as src:
            backgrounds.append(BackgroundModel.fit(read_background(src, 50, cam.size)))
    images = [cv2.imread(str(path / "images" / c.name / "000000.png")) for c in seq.cameras]
    true = [t > 0 for t in seq.masks(0)]  # no noise: the exact silhouettes
    found = {}
    for radius in (0, 1):
        config = default_config().replace(segment={"open_radius": radius})
        tracker = Tracker(seq.cameras, config, volume=seq.volume, background=backgrounds)
        masks = [m.copy() for m in tracker._silhouettes(images, {})]
        found[radius] = sum(np.count_nonzero((m > 0) & t) for m, t in zip(masks, true, strict=True))
    assert default_config().segment.open_radius == 1
    assert found[0] > found[1]


def _track_dimensions(tracker, seq):
    """Track every frame of ``seq`` (none lost); the model's dimensions when first learned
    and at the end."""
    acquired = None
    for k in seq.frames:
        r = tracker.process(seq.masks(k))
        assert r.status != "lost", (k, r.reason)
        if acquired is None and tracker.dimensions_learned:
            acquired = tracker.model.dimensions
    return acquired, tracker.model.dimensions


def _squat(tmp_path, seed, frames):
    """A studio squat sequence and its true body parts (groundtruth/body.json)."""
    import json

    path = tmp_path / "seq"
    make_sequence(path, motion="squat", frames=frames, size=(320, 240), seed=seed)
    return Sequence(path), json.loads((path / "groundtruth" / "body.json").read_text())["parts"]


def test_the_legs_of_a_crouched_start_come_right_once_the_person_stands(tmp_path):
    # A squat that starts 84 % of the way down (seed 3) stands straight at frames 17-21:
    # acquired crouched, the legs were 180 mm short for the whole run; now the acquisition
    # sees the crouch and the standing frames' height refines the lengths in the tracking.
    # Measured legs 870 mm for 950 (without, crouch_margin = 0 and standing_gain = 0: 761).
    seq, d = _squat(tmp_path, seed=3, frames=24)
    leg = d["thigh_l"]["length"] + d["calf_l"]["length"]
    acquired, final = _track_dimensions(Tracker(seq.cameras, volume=seq.volume), seq)
    assert acquired is not None
    assert final != acquired  # refined after the acquisition
    got = final["thigh_l"]["length"] + final["calf_l"]["length"]
    assert got == pytest.approx(leg, abs=90.0)
    assert final["torso"]["length"] == pytest.approx(d["torso"]["length"], abs=60.0)
    assert final["calf_r"] == final["calf_l"] and final["thigh_r"] == final["thigh_l"]


def test_the_legs_of_a_crouched_start_lengthen_while_the_person_rises(tmp_path):
    # acquisition.rising_angle: a squat that starts deep (seed 4) is acquired by frame 8 with
    # legs 886 mm for 950, and rises until frame 13: without the key the legs stay short
    # until the person stands straight (the frames' knees and feet 110-150 mm off at full
    # size); with it, the first tracked frame's height raised by the fitted pose's lowering
    # (at most what the arms predict) lengthens them to 931. (10 frames: none standing.)
    seq, d = _squat(tmp_path, seed=4, frames=10)
    leg = d["thigh_l"]["length"] + d["calf_l"]["length"]
    got = {}
    for rising in (0.0, default_config().acquisition.rising_angle):
        config = default_config().replace(acquisition={"rising_angle": rising})
        acquired, final = _track_dimensions(Tracker(seq.cameras, config, volume=seq.volume), seq)
        assert acquired is not None
        got[rising] = final["thigh_l"]["length"] + final["calf_l"]["length"]
    off, on = got[0.0], got[default_config().acquisition.rising_angle]
    assert off < leg - 50.0  # the failure: short until standing
    assert on == pytest.approx(leg, abs=30.0)
    assert on > off + 30.0


def test_a_crouched_starts_widths_come_with_its_refined_lengths(tmp_path):
    # acquisition.crouch_sizes: the deep squat's first frame (seed 4) is labeled with an
    # average body of its crouched height, whose torso width and depth and radii the model
    # kept for good (torso 285 mm wide for 364: the hips placed inward). Refined with the
    # lengths, they are the average body's of the new height.
    seq, d = _squat(tmp_path, seed=4, frames=12)
    got = {}
    for sizes in (False, True):
        config = default_config().replace(acquisition={"crouch_sizes": sizes})
        acquired, final = _track_dimensions(Tracker(seq.cameras, config, volume=seq.volume), seq)
        assert final["torso"]["length"] > acquired["torso"]["length"] + 10.0  # refined
        got[sizes] = (acquired, final)
    (acq_off, off), (_, on) = got[False], got[True]
    width = d["torso"]["width"]
    assert off["torso"]["width"] == acq_off["torso"]["width"] < width - 60.0  # the failure
    assert on["torso"]["width"] == pytest.approx(width, abs=25.0)
    assert on["torso"]["depth"] == pytest.approx(d["torso"]["depth"], abs=25.0)
    assert on["thigh_l"]["radius"] > off["thigh_l"]["radius"] + 10.0
    assert on["head"] == off["head"]  # measured, kept


def test_whether_an_arm_is_searched_for_is_judged_with_the_trigger_margin(
    walk, turn_frame, monkeypatch
):
    # tracking.arm_trigger_torso_margin: the search leaves more of the torso's hull to the
    # torso (arm_search_torso_margin), which lowers every arm's score; whether an arm is
    # searched for at all (arm_search_score) keeps the margin that threshold was set with.
    import dataclasses

    import voxmocap.limb_search as ls

    voxels, model, truth, _ = turn_frame
    evidence = ls.VoxelEvidence.of(voxels)
    from voxmocap.tracker import _arm_search_params

    p = _arm_search_params(default_config().tracking)  # as the tracker searches
    wide = {
        m: ls.limb_score(evidence, model, truth, "arm_r", dataclasses.replace(p, torso_margin=m))
        for m in (1.0, 2.0)
    }
    assert wide[2.0] < wide[1.0] - 5.0, wide  # the wider margin scores the same arm lower
    searched = []
    search = ls.search_limb

    def recorded(*a, **k):
        searched.append((a[3], a[4].torso_margin))  # limb, the search's hull margin
        return search(*a, **k)

    monkeypatch.setattr(ls, "search_limb", recorded)
    explained = SimpleNamespace(used=np.ones(23, bool), residual=np.zeros((23, 3)))
    labeled = SimpleNamespace(valid=np.zeros(23, bool), points=np.full((23, 3), np.nan))
    threshold = 0.5 * (wide[1.0] + wide[2.0])
    for trigger, expected in ((1.0, False), (2.0, True)):
        cfg = default_config().replace(
            tracking={
                "arm_search_torso_margin": 2.0,
                "arm_trigger_torso_margin": trigger,
                "arm_search_score": threshold,
            }
        )
        tracker = Tracker(walk.cameras, cfg)
        tracker.model = model
        searched.clear()
        tracker._search_limbs(voxels, labeled, explained, truth, truth, np.eye(22))
        assert (("arm_r", 2.0) in searched) == expected, (trigger, searched)


@pytest.fixture(scope="module")
def jack_frame():
    """Frame 11 of the true jumping jack's body voxels (25 mm), arms coming down beside the
    head, and the same voxels without the right forearm's (a silhouette that missed it)."""
    import voxmocap.synth as synth
    from voxmocap import BodyModel

    sm = synth.SubjectModel("adult_male")
    motion = synth.make_motion("jumping_jack", sm, fps=10.0)
    centers, parts = synth.body_voxels(sm.primitives(motion, 11), sm.surface.part)

    lower_arm_r = 7  # Fig. 17
    full, lost = _grid_voxels(centers), _grid_voxels(centers[parts != lower_arm_r])
    return full, lost, BodyModel(sm.dimensions), motion.states[11], motion.points[11]


def test_a_forearm_the_carving_lost_is_not_folded_over_the_chest(walk, jack_frame):
    # tracking.arm_search_lower_support: with the right forearm missing from the voxels every
    # straight forearm lies in empty space, and the search (without the check) folds it across
    # the hull of the chest, where it pays nothing (measured: hand 853 mm off); a found arm
    # whose forearm explains too few voxels of its own does not replace the fitted one.
    from voxmocap.limb_search import LIMB_ANGLES, VoxelEvidence, lower_part_support

    full, lost, model, truth, points = jack_frame
    hand = LIMB_ANGLES["arm_r"][4]
    # measured: 1.0 with the forearm's voxels, 0.0 without
    assert lower_part_support(VoxelEvidence.of(full), model, truth, "arm_r") > 0.8
    assert lower_part_support(VoxelEvidence.of(lost), model, truth, "arm_r") < 0.05
    explained = SimpleNamespace(used=np.ones(23, bool), residual=np.zeros((23, 3)))
    labeled = SimpleNamespace(valid=np.ones(23, bool), points=points)
    # (tracking.arm_search_torso_empty off: at its default the folded forearm's samples by the
    # chest's hull count half as empty, and it is not folded without the check either)
    cases = ((0.0, lost, True, 0.0), (0.25, lost, False, 0.0), (0.25, full, False, 0.0),
             (0.0, lost, False, 0.5))  # fmt: skip
    for support, voxels, folded, torso_empty in cases:
        cfg = default_config().replace(
            tracking={
                "arm_search_score": 1000.0,  # every arm searched for
                "arm_jump_weight": 0.0,
                "arm_search_lower_support": support,
                "arm_search_torso_empty": torso_empty,
            }
        )
        tracker = Tracker(walk.cameras, cfg)
        tracker.model = model
        found, _, _ = tracker._search_limbs(voxels, labeled, explained, truth, truth, np.eye(22))
        off = np.linalg.norm(model.points(found)[hand] - points[hand])
        if folded:
            assert off > 300.0, off
        else:
            assert off < 40.0, (support, off)


def test_a_thin_forearm_replaces_a_fitted_one_with_less_support(walk, jack_frame):
    # tracking.arm_search_weak_support: the right forearm carved thin (a fifth of its voxels
    # left: 0.22 of its volume, below arm_search_lower_support) is found by the search; it
    # replaces a fitted forearm folded up into empty space (no voxels of its own) only with
    # the weak support on and at most the found one's, and the fitted forearm with at most half
    # of its support.
    from voxmocap.limb_search import LIMB_ANGLES, VoxelEvidence, lower_part_support
    from voxmocap.tracker import _arm_search_params

    full, lost, model, truth, points = jack_frame
    *_, hand, _, lo = LIMB_ANGLES["arm_r"]
    forearm = np.array(sorted(set(map(tuple, full.indices)) - set(map(tuple, lost.indices))))
    kept = forearm[np.random.default_rng(0).random(len(forearm)) < 0.2]
    voxels = SimpleNamespace(
        indices=np.vstack([lost.indices, kept]), origin=np.zeros(3), voxel_size=25.0
    )
    evidence = VoxelEvidence.of(voxels)
    support = lower_part_support(evidence, model, truth, "arm_r")
    assert 0.1 < support < 0.25, support  # measured: 0.22
    folded = truth.copy()
    folded[7 + lo[1]] = model.upper[lo[1]]  # the forearm folded up: the hand 500+ mm off
    assert lower_part_support(evidence, model, folded, "arm_r") < 0.05
    assert np.linalg.norm(model.points(folded)[hand] - points[hand]) > 400.0
    unexplained = SimpleNamespace(used=np.zeros(23, bool), residual=np.zeros((23, 3)))
    labeled = SimpleNamespace(valid=np.zeros(23, bool), points=np.full((23, 3), np.nan))
    for weak, taken in ((0.0, False), (0.1, True), (0.25, False)):
        cfg = default_config().replace(
            tracking={"arm_jump_weight": 0.0, "arm_search_weak_support": weak}
        )
        tracker = Tracker(walk.cameras, cfg)
        tracker.model = model
        found, _, _ = tracker._search_limbs(
            voxels, labeled, unexplained, folded, folded, np.eye(22)
        )
        if taken:
            assert np.linalg.norm(model.points(found)[hand] - points[hand]) < 80.0
        else:
            np.testing.assert_array_equal(found, folded)
    params = _arm_search_params(tracker.config.tracking)
    tracker.config = cfg.replace(tracking={"arm_search_weak_support": 0.1})
    assert tracker._forearm_supported(evidence, truth, folded, "arm_r", params)
    # a fitted forearm with as much support of its own keeps the check
    assert not tracker._forearm_supported(evidence, truth, truth, "arm_r", params)


def test_lower_part_support_checks_its_arguments(jack_frame):
    from voxmocap.limb_search import VoxelEvidence, lower_part_support

    full, _, model, truth, _ = jack_frame
    evidence = VoxelEvidence.of(full)
    with pytest.raises(ValueError, match="limb"):
        lower_part_support(evidence, model, truth, "arm_x")
    with pytest.raises(ValueError, match="state"):
        lower_part_support(evidence, model, truth[:20], "arm_r")
    # a limb's lower part is the leg's calf too: the true voxels hold it
    assert lower_part_support(evidence, model, truth, "leg_l") > 0.5


def test_arms_acquired_long_are_measured_again_from_the_tracked_pose(walk_16, monkeypatch):
    # The acquisition's arm measurements made 100 mm long (as the CMU walk's forearm labels
    # that took thigh voxels, at a torso predicted high): with acquisition.track_arm_frames
    # the first tracking frames measure the hanging arms again from the fitted shoulders
    # and replace the model's; without, the long arms stay.
    from voxmocap import acquisition

    seq, dims = walk_16
    true_arm = dims["upper_arm_l"]["length"] + dims["lower_arm_l"]["length"]
    limbs = acquisition._limbs

    def long_arms(*args, **kwargs):
        out = dict(limbs(*args, **kwargs))
        out["arm"] = tuple(v + 100.0 for v in out["arm"])
        return out

    monkeypatch.setattr(acquisition, "_limbs", long_arms)

    a = default_config().acquisition
    assert a.track_arm_frames == 20 and a.track_arm_raised == 2.09  # 120 degrees
    angles = []

    def arms(config):
        tracker = Tracker(seq.cameras, config, volume=seq.volume)
        acquired, final = _track_dimensions(tracker, seq)
        angles.append(tracker._acquired_arm_angle)
        assert final["upper_arm_l"] == final["upper_arm_r"]
        return [d["upper_arm_l"]["length"] + d["lower_arm_l"]["length"] for d in (acquired, final)]

    off_acquired, off_final = arms(default_config().replace(acquisition={"track_arm_frames": 0}))
    assert off_acquired - true_arm > 50.0 and off_final == off_acquired
    on = {"track_arm_frames": 20, "track_arm_raised": 0.0}
    on_acquired, on_final = arms(default_config().replace(acquisition=on))
    assert on_acquired == pytest.approx(off_acquired)
    assert on_final == pytest.approx(true_arm, abs=25.0), (on_acquired, on_final, true_arm)
    # acquisition.track_arm_raised: the walk's arms hang (within 15-50 degrees of the torso's
    # downward axis in the acquisition's frames): measured again only below that angle.
    assert np.deg2rad(15.0) < angles[0] < np.deg2rad(50.0)
    for raised, remeasured in ((angles[0] - 0.05, True), (angles[0] + 0.05, False)):
        a, final = arms(default_config().replace(acquisition={**on, "track_arm_raised": raised}))
        assert a == pytest.approx(off_acquired)
        assert (final == pytest.approx(on_final)) if remeasured else (final == a), raised


def test_arm_angle_from_the_torso_down_axis():
    # Tracker's acquisition gate (acquisition.track_arm_raised): the arms of a jumping jack
    # hang at frame 0 and are overhead at frame 5; the torso's own rotation does not count.
    import voxmocap.synth as synth
    from voxmocap import BodyModel
    from voxmocap.tracker import _arm_angle

    sm = synth.SubjectModel("adult_male")
    motion = synth.make_motion("jumping_jack", sm, fps=10.0)
    model = BodyModel(sm.dimensions)
    down, up = _arm_angle(model, motion.states[0]), _arm_angle(model, motion.states[5])
    assert down < np.deg2rad(30.0) and up > np.deg2rad(140.0), (down, up)
    # The whole body tipped 90 degrees about x (the torso's rotation is the identity at
    # frame 5): the same angle.
    x = motion.states[5].copy()
    assert x[6] == 0.0
    x[3:6], x[6] = (1.0, 0.0, 0.0), np.pi / 2
    assert _arm_angle(model, x) == pytest.approx(up, abs=1e-6)


@pytest.fixture(scope="module")
def salsa_frames(shared_data):
    """CMU salsa frames 18 (the crossed hands parted: 298 mm apart) and 22 (hands 68 mm
    apart): exact body voxels (25 mm), the model, a state fitted to the true points, the
    true points."""
    import voxmocap.synth as synth
    from voxmocap import BodyModel, PoseFilter
    from voxmocap.body import make_state

    sm = synth.SubjectModel("adult_male")
    clip = shared_data / "bvh" / "cmu_60_10_salsa_dance.bvh"
    mo = synth.retarget(synth.read_bvh(clip), sm.spec, fps=10.0, frames=23)
    model = BodyModel(sm.dimensions)
    out = {}
    for f in (18, 22):
        truth = sm.points(mo)[f]
        pf = PoseFilter(model)
        pf.reset(make_state(truth[0], np.eye(3), np.zeros(16)), {"orientation": 1.5})
        for _ in range(6):
            pf.update(truth)
            pf.reset(pf.state, {"translation": 100.0, "orientation": 0.5})
        centers, _ = synth.body_voxels(sm.primitives(mo, f), sm.surface.part)
        out[f] = (_grid_voxels(centers), pf.state, truth)
    return model, out


def test_an_arm_along_the_forearm_the_search_moved_is_untangled(walk, salsa_frames):
    # tracking.arm_swap_*: CMU salsa frame 18, the labeling measured each hand where the other
    # one is; the search moves the (folded) left arm right, and the right arm, fitted along the
    # left forearm, explains the same voxels. With the check, the right arm is searched for
    # with the left forearm keeping its voxels and goes where the left hand was measured.
    from voxmocap.limb_search import LIMB_ANGLES

    model, frames = salsa_frames
    voxels, x, truth = frames[18]
    hand_l, hand_r = LIMB_ANGLES["arm_l"][4], LIMB_ANGLES["arm_r"][4]
    assert np.linalg.norm(model.points(x)[[hand_l, hand_r]] - truth[[hand_l, hand_r]]) < 40.0
    up, lo, _, elbow, _, ua, la = LIMB_ANGLES["arm_r"]
    idx = 7 + np.array(ua + la)
    # the right arm reaching along the left forearm to the left hand
    along = truth.copy()
    along[[lo, hand_r]] = truth[[LIMB_ANGLES["arm_l"][1], hand_l]]
    tracker = Tracker(walk.cameras, default_config())
    tracker.model = model
    lab = SimpleNamespace(points=along, valid=np.ones(23, bool))
    wrong = x.copy()
    wrong[idx] = tracker._fit_limb_to(lab, x, [up, lo, elbow, hand_r], idx)[idx]
    lo_l = LIMB_ANGLES["arm_l"][6]
    wrong[7 + lo_l[1]] = model.upper[lo_l[1]]  # the left forearm folded: searched for
    P = np.asarray(model.points(wrong))
    assert np.linalg.norm(P[hand_r] - truth[hand_l]) < 80.0  # measured 58
    assert np.linalg.norm(P[hand_l] - truth[hand_l]) > 150.0  # measured 186
    used = np.ones(23, bool)
    used[[2, 6, 15, hand_l]] = False  # the left arm's points: the fit does not explain it
    update = SimpleNamespace(used=used, residual=np.zeros((23, 3)))
    swapped = truth.copy()
    swapped[hand_l] = truth[hand_r]  # the left hand measured where the right one is
    valid = np.zeros(23, bool)
    valid[hand_l] = True
    beside = swapped.copy()
    beside[hand_l] = truth[hand_r] + [0.0, 0.0, -150.0]  # measured 150 mm below the right hand
    for measured, keys, untangled in (
        (swapped, {"arm_swap_distance": 0.0}, False),
        (swapped, {}, True),
        (truth, {}, False),  # no sign of a swap: the left hand measured where it is
        (beside, {}, False),  # the right arm found is not where the left hand was measured
        (swapped, {"arm_swap_margin": 200.0}, False),  # not scoring that much better
        (swapped, {"arm_swap_support": 0.9}, False),  # its forearm not that full of voxels
    ):
        cfg = default_config().replace(
            tracking={
                "arm_search_score": -1000.0,  # arms searched for only when not explained
                "arm_jump_weight": 0.0,
                "arm_swap_distance": 100.0,
                **keys,
            }
        )
        tracker = Tracker(walk.cameras, cfg)
        tracker.model = model
        labeled = SimpleNamespace(valid=valid, points=measured)
        found, _, cov = tracker._search_limbs(voxels, labeled, update, wrong, wrong, np.eye(22))
        Q = np.asarray(model.points(found))
        assert np.linalg.norm(Q[hand_l] - truth[hand_l]) < 40.0  # the search's own work
        off = np.linalg.norm(Q[hand_r] - truth[hand_r])
        if untangled:
            assert off < 80.0, off
            assert cov[idx[0] - 1, idx[0] - 1] != 1.0  # the prediction's variance widened
        else:
            np.testing.assert_array_equal(found[idx], wrong[idx])


def test_an_arm_the_search_put_on_the_other_hand_is_searched_again(walk, salsa_frames):
    # tracking.arm_swap_moved: CMU salsa frame 18 (the crossed hands parted), the search left
    # the left arm right and moved the right one onto the left hand. The labeling measured no
    # right hand, so the other arm is not untangled; the right arm searched for again beside
    # the left one (forearms keeping their voxels) finds the right hand, within reach of its
    # predicted place.
    from voxmocap.limb_search import LIMB_ANGLES, VoxelEvidence
    from voxmocap.tracker import _ArmJump

    model, frames = salsa_frames
    voxels, x, truth = frames[18]
    hand_l, hand_r = LIMB_ANGLES["arm_l"][4], LIMB_ANGLES["arm_r"][4]
    up, lo, _, elbow, _, ua, la = LIMB_ANGLES["arm_r"]
    idx = 7 + np.array(ua + la)
    along = truth.copy()
    along[[lo, hand_r]] = truth[[LIMB_ANGLES["arm_l"][1], hand_l]]
    probe = Tracker(walk.cameras, default_config())
    probe.model = model
    wrong = x.copy()
    wrong[idx] = probe._fit_limb_to(
        SimpleNamespace(points=along, valid=np.ones(23, bool)), x, [up, lo, elbow, hand_r], idx
    )[idx]
    P = np.asarray(model.points(wrong))
    assert np.linalg.norm(P[hand_r] - P[hand_l]) < 100.0  # the hands put together
    assert np.linalg.norm(P[hand_r] - truth[hand_r]) > 200.0
    labeled = SimpleNamespace(valid=np.zeros(23, bool), points=np.full((23, 3), np.nan))
    evidence = VoxelEvidence.of(voxels)
    near = _ArmJump(truth + [0.0, 0.0, 150.0], np.full((23, 3), np.nan), np.full(23, 200.0), 0.5)
    far = _ArmJump(truth + [0.0, 0.0, 400.0], np.full((23, 3), np.nan), np.full(23, 200.0), 0.5)
    for keys, jump, searched in (
        ({"arm_swap_moved": False}, None, False),
        ({}, None, True),
        ({}, near, True),  # the right hand found 150 mm from its predicted place
        ({"arm_swap_reach": 100.0}, near, False),  # ... farther than that
        ({}, far, False),  # 400 mm from it
        ({"arm_swap_margin": 500.0}, None, False),  # not scoring that much better
        ({"arm_swap_support": 0.9}, None, False),  # its forearm not that full of voxels
    ):
        cfg = default_config().replace(tracking={"arm_swap_distance": 100.0, **keys})
        tracker = Tracker(walk.cameras, cfg)
        tracker.model = model
        mean, cov = wrong.copy(), np.eye(22)
        found = tracker._untangle_arms(evidence, labeled, wrong, mean, cov, jump, "arm_r")
        Q = np.asarray(model.points(found))
        np.testing.assert_array_equal(found[:7], wrong[:7])
        np.testing.assert_array_equal(Q[hand_l], P[hand_l])  # the left arm kept
        if searched:
            assert np.linalg.norm(Q[hand_r] - truth[hand_r]) < 80.0, keys
            assert cov[idx[0] - 1, idx[0] - 1] != 1.0  # the prediction's variance widened
        else:
            np.testing.assert_array_equal(found, wrong)


def test_an_arm_found_far_off_is_searched_for_again_near_its_prediction(walk, salsa_frames):
    # tracking.arm_jump_stay: an arm found far from its predicted place (paying a jump
    # penalty) is searched for again from the predicted angles with a stay weight, and that
    # arm taken when it scores more, each less its penalty.
    from voxmocap.limb_search import LIMB_ANGLES, VoxelEvidence, limb_score
    from voxmocap.tracker import _arm_search_params, _ArmJump

    model, frames = salsa_frames
    voxels, x, truth = frames[18]
    *_, hand, ua, la = LIMB_ANGLES["arm_l"]
    idx = 7 + np.array(ua + la)
    predicted = x.copy()
    predicted[idx] += 0.15  # the prediction a little off the true arm
    found = x.copy()
    found[idx] = np.clip(x[idx] + [1.2, -1.0, 0.8, 1.0], model.lower[idx - 7], model.upper[idx - 7])
    assert np.linalg.norm(model.points(found)[hand] - truth[hand]) > 200.0
    evidence = VoxelEvidence.of(voxels)
    jump = _ArmJump(np.asarray(model.points(predicted)), np.full((23, 3), np.nan),
                    np.full(23, 100.0), 0.5)  # fmt: skip
    # (the true arm scores 35 against these exact 25 mm voxels: below the default
    # tracking.arm_jump_stay_volume, set for the bench's carved ones; unguarded here)
    cfg = default_config().replace(tracking={"arm_jump_stay": 100.0, "arm_jump_stay_volume": -1e6})
    tracker = Tracker(walk.cameras, cfg)
    tracker.model = model
    params = _arm_search_params(cfg.tracking)
    score = limb_score(evidence, model, found, "arm_l", params)
    near = tracker._search_near_prediction(
        evidence, x, predicted, "arm_l", params, jump, found, score
    )
    assert near is not None
    assert np.linalg.norm(model.points(near[0])[hand] - truth[hand]) < 40.0
    np.testing.assert_array_equal(near[0][:7], x[:7])
    # a found arm that pays no penalty, or scores far more, stands
    free = _ArmJump(jump.predicted, jump.measured, np.full(23, 2000.0), 0.5)
    assert (
        tracker._search_near_prediction(evidence, x, predicted, "arm_l", params, free, found, score)
        is None
    )
    assert (
        tracker._search_near_prediction(
            evidence, x, predicted, "arm_l", params, jump, found, score + 2000.0
        )
        is None
    )


def _near_prediction(walk, model, volume, evidence, x, predicted, jump, found):
    """The left arm searched for again near its prediction (tracking.arm_jump_stay 100) with
    ``arm_jump_stay_volume`` = volume: the taken (state, score) or None."""
    from voxmocap.limb_search import limb_score
    from voxmocap.tracker import _arm_search_params

    cfg = default_config().replace(
        tracking={"arm_jump_stay": 100.0, "arm_jump_stay_volume": volume}
    )
    tracker = Tracker(walk.cameras, cfg)
    tracker.model = model
    params = _arm_search_params(cfg.tracking)
    score = limb_score(evidence, model, found, "arm_l", params)
    return tracker._search_near_prediction(
        evidence, x, predicted, "arm_l", params, jump, found, score
    )


def test_an_arm_near_a_wrong_prediction_is_not_taken(walk, salsa_frames):
    # tracking.arm_jump_stay_volume: the prediction can be the wrong place (jumping jack seed 2
    # frames 6-7: a right arm predicted 970 mm off); the true arm found far from it pays a
    # large jump penalty, and the arm searched for near the prediction, explaining few
    # voxels, is not taken for it.
    from voxmocap.limb_search import LIMB_ANGLES, VoxelEvidence
    from voxmocap.tracker import _ArmJump

    model, frames = salsa_frames
    voxels, x, truth = frames[18]
    *_, hand, ua, la = LIMB_ANGLES["arm_l"]
    idx = 7 + np.array(ua + la)
    predicted = x.copy()
    predicted[idx] = np.clip(x[idx] + [1.2, -1.0, 0.8, 1.0], model.lower[idx - 7],
                             model.upper[idx - 7])  # fmt: skip
    P = np.asarray(model.points(predicted))
    assert np.linalg.norm(P[hand] - truth[hand]) > 200.0
    evidence = VoxelEvidence.of(voxels)
    jump = _ArmJump(P, np.full((23, 3), np.nan), np.full(23, 100.0), 2.0)
    found = x.copy()  # the true arm, far from the prediction
    found_pays = jump.penalty(model.points(found), "arm_l")
    assert found_pays > 0.0
    results = {}
    for guard in (-1e6, 937.5):
        results[guard] = _near_prediction(walk, model, guard, evidence, x, predicted, jump, found)
    near = results[-1e6]
    assert near is not None  # without the guard, the arm near the wrong prediction is taken
    assert near[1] < 0.0
    assert np.linalg.norm(model.points(near[0])[hand] - truth[hand]) > 200.0
    assert results[937.5] is None


def test_the_arm_near_the_prediction_is_judged_alike_at_every_voxel_size(walk, shared_data):
    # tracking.arm_jump_stay_volume: the score counts voxels, (s / size)^3 times as many at
    # a grid of size mm as at one of s. The threshold is a volume: the true arm near its
    # prediction (CMU salsa frame 18, exact body voxels) scores 570 voxels of 12.5 mm
    # (1113 cm^3) and 1095 of 10 mm (1095 cm^3); it is taken at both sizes below that volume
    # and refused at both above it (a count set at 12.5 mm, 1300 cm^3 = 666 voxels, took it at
    # 10 mm). At 25 mm the exact voxels lose most of the thin forearm and hand: 25 voxels
    # (384 cm^3), below the default's 937.5 (60 voxels).
    import voxmocap.synth as synth
    from voxmocap import BodyModel, PoseFilter
    from voxmocap.body import make_state
    from voxmocap.limb_search import LIMB_ANGLES, VoxelEvidence
    from voxmocap.tracker import _ArmJump

    sm = synth.SubjectModel("adult_male")
    clip = shared_data / "bvh" / "cmu_60_10_salsa_dance.bvh"
    mo = synth.retarget(synth.read_bvh(clip), sm.spec, fps=10.0, frames=19)
    model = BodyModel(sm.dimensions)
    truth = sm.points(mo)[18]
    pf = PoseFilter(model)
    pf.reset(make_state(truth[0], np.eye(3), np.zeros(16)), {"orientation": 1.5})
    for _ in range(6):
        pf.update(truth)
        pf.reset(pf.state, {"translation": 100.0, "orientation": 0.5})
    x = pf.state
    *_, hand, ua, la = LIMB_ANGLES["arm_l"]
    idx = 7 + np.array(ua + la)
    predicted = x.copy()
    predicted[idx] += 0.15  # the prediction a little off the true arm
    found = x.copy()
    found[idx] = np.clip(x[idx] + [1.2, -1.0, 0.8, 1.0], model.lower[idx - 7], model.upper[idx - 7])
    jump = _ArmJump(np.asarray(model.points(predicted)), np.full((23, 3), np.nan),
                    np.full(23, 100.0), 0.5)  # fmt: skip
    taken = {}
    scores = {}
    for size in (12.5, 10.0):
        centers, _ = synth.body_voxels(sm.primitives(mo, 18), sm.surface.part, voxel_size=size)
        evidence = VoxelEvidence.of(_grid_voxels(centers, size))
        for volume in (900.0, 1300.0):
            near = _near_prediction(walk, model, volume, evidence, x, predicted, jump, found)
            taken[size, volume] = near is not None
            if near is not None:
                scores[size] = near[1] * size**3 / 1000.0  # cm^3
                assert np.linalg.norm(model.points(near[0])[hand] - truth[hand]) < 60.0
    assert taken == {(12.5, 900.0): True, (12.5, 1300.0): False,
                     (10.0, 900.0): True, (10.0, 1300.0): False}, scores  # fmt: skip


def test_hands_truly_close_are_not_untangled(walk, salsa_frames, monkeypatch):
    # CMU salsa frame 22: the hands 68 mm apart; the search moves the folded left arm back
    # next to the right hand, which stays where it is.
    from voxmocap.limb_search import LIMB_ANGLES

    model, frames = salsa_frames
    voxels, x, truth = frames[22]
    hand_l, hand_r = LIMB_ANGLES["arm_l"][4], LIMB_ANGLES["arm_r"][4]
    assert np.linalg.norm(truth[hand_l] - truth[hand_r]) < 100.0
    lo_l = LIMB_ANGLES["arm_l"][6]
    wrong = x.copy()
    wrong[7 + lo_l[1]] = model.upper[lo_l[1]]
    used = np.ones(23, bool)
    used[[2, 6, 15, hand_l]] = False
    update = SimpleNamespace(used=used, residual=np.zeros((23, 3)))
    cfg = default_config().replace(
        tracking={"arm_search_score": -1000.0, "arm_jump_weight": 0.0, "arm_swap_distance": 100.0}
    )
    tracker = Tracker(walk.cameras, cfg)
    tracker.model = model
    valid = np.zeros(23, bool)
    valid[[hand_l, hand_r]] = True
    measured = truth.copy()
    measured[hand_l] = truth[hand_r]  # the left hand measured on the right one, 68 mm away
    labeled = SimpleNamespace(valid=valid, points=measured)
    searches = []
    search = Tracker._untangle_arms

    def untangle(self, *args):
        searches.append(args[-1])
        return search(self, *args)

    monkeypatch.setattr(Tracker, "_untangle_arms", untangle)
    found, _, _ = tracker._search_limbs(voxels, labeled, update, wrong, wrong, np.eye(22))
    Q = np.asarray(model.points(found))
    assert searches == ["arm_l"]
    assert np.linalg.norm(Q[hand_l] - truth[hand_l]) < 40.0
    assert np.linalg.norm(Q[hand_r] - truth[hand_r]) < 40.0


def test_an_arm_the_search_found_is_kept_when_the_fit_after_it_explains_the_voxels_worse(
    walk, turn_frame
):
    # tracking.arm_keep_*: the labeling pass after a search can measure the found arm's hand
    # on another part, and the fit follows it; when the fit's arm lies far from the found
    # one and scores clearly lower, the found angles go back into the filter's state.
    from voxmocap.limb_search import LIMB_ANGLES

    voxels, model, truth, points = turn_frame
    *_, hand, up, lo = LIMB_ANGLES["arm_r"]
    idx = 7 + np.array(up + lo)
    wrong = truth.copy()
    wrong[7 + lo[1]] = model.upper[lo[1]]  # the forearm folded up: the hand 500+ mm off
    assert np.linalg.norm(model.points(wrong)[hand] - points[hand]) > 400.0
    other = truth.copy()
    other[7 + 2] += 0.05  # the left shoulder a little off: the fit's, not the search's
    for distance, searched_from, found, fitted, kept in (
        (50.0, wrong, truth, wrong, True),  # the fit left the right arm found: it comes back
        (0.0, wrong, truth, wrong, False),  # off
        (50.0, truth, wrong, truth, False),  # the fit's arm explains the voxels better
    ):
        cfg = default_config().replace(tracking={"arm_keep_distance": distance})
        tracker = Tracker(walk.cameras, cfg)
        tracker.model = model
        tracker._filter = tracker._new_filter(model)
        state = fitted.copy()
        state[7 + 2] = other[7 + 2]
        tracker._filter.reset(state, np.eye(22))
        tracker._keep_searched_arms(voxels, searched_from, found)
        x = tracker._filter.state
        assert x[7 + 2] == pytest.approx(other[7 + 2])  # the rest of the fit kept
        np.testing.assert_allclose(x[idx], (found if kept else fitted)[idx], atol=1e-9)
        np.testing.assert_allclose(tracker._filter.covariance, np.eye(22))


def test_a_search_does_not_part_hands_clasped_in_the_fit(walk, salsa_frames):
    # tracking.arm_clasp_distance: with the fitted hands together, an arm search that puts
    # one hand farther than that from the other is not taken (CMU salsa seed 2 frame 11: the
    # left hand searched to 457 mm off for 9 frames). Frame 18: the true hands 298 mm apart;
    # the left arm fitted to reach the right hand: the search finds the true left arm.
    from voxmocap.limb_search import LIMB_ANGLES

    model, frames = salsa_frames
    voxels, x, truth = frames[18]
    up, lo, _, elbow, hand_l, ua, la = LIMB_ANGLES["arm_l"]
    hand_r = LIMB_ANGLES["arm_r"][4]
    idx = 7 + np.array(ua + la)
    reach = truth.copy()
    reach[hand_l] = truth[hand_r]
    reach[lo] = 0.5 * (truth[elbow] + truth[hand_r])
    tracker = Tracker(walk.cameras, default_config())
    tracker.model = model
    lab = SimpleNamespace(points=reach, valid=np.ones(23, bool))
    wrong = x.copy()
    wrong[idx] = tracker._fit_limb_to(lab, x, [up, lo, elbow, hand_l], idx)[idx]
    P = np.asarray(model.points(wrong))
    assert np.linalg.norm(P[hand_l] - P[hand_r]) < 100.0  # measured 12
    used = np.ones(23, bool)
    used[[up, lo, elbow, hand_l]] = False  # the left arm's points: the fit does not explain it
    update = SimpleNamespace(used=used, residual=np.zeros((23, 3)))
    labeled = SimpleNamespace(valid=np.zeros(23, bool), points=truth.copy())
    for clasp, taken in ((0.0, True), (200.0, False), (400.0, True)):
        cfg = default_config().replace(
            tracking={
                "arm_search_score": -1000.0,  # arms searched for only when not explained
                "arm_jump_weight": 0.0,
                "arm_clasp_distance": clasp,
            }
        )
        tracker = Tracker(walk.cameras, cfg)
        tracker.model = model
        found, _, _ = tracker._search_limbs(voxels, labeled, update, wrong, wrong, np.eye(22))
        off = np.linalg.norm(np.asarray(model.points(found))[hand_l] - truth[hand_l])
        if taken:
            assert off < 60.0, (clasp, off)
        else:
            np.testing.assert_array_equal(found[idx], wrong[idx])


def test_clasped_hands_hold_the_lower_arms_in_the_labeling(walk, salsa_frames):
    # tracking.arm_clasp_distance: a prediction with the hands within it labels with the
    # lower arms held (LabelingParams.hold_lower_arms); frame 22 has them 68 mm apart,
    # frame 18 298 mm.
    model, frames = salsa_frames
    for clasp, frame, held in ((0.0, 22, False), (150.0, 22, True), (150.0, 18, False)):
        cfg = default_config().replace(tracking={"arm_clasp_distance": clasp})
        tracker = Tracker(walk.cameras, cfg)
        tracker.model = model
        assert tracker._frame_labeling(frames[frame][1]).hold_lower_arms is held
    # tracking.arm_clasp_toward: only the lower arm turned toward the other hand is held
    for toward in (False, True):
        cfg = default_config().replace(tracking={"arm_clasp_toward": toward})
        tracker = Tracker(walk.cameras, cfg)
        tracker.model = model
        assert tracker._frame_labeling(frames[22][1]).hold_toward is toward


def test_a_straight_arms_twist_is_held_in_the_prediction(tmp_path_factory):
    """filter.twist_hold: where the last pose's elbow is nearly straight (the jumping jack's
    12°) the prediction gives the upper-arm twist a tenth of its process noise, so the
    twist, which moves no point of a straight arm, wanders less from frame to frame."""
    seq, dims = _true_sequence(tmp_path_factory, "jumping_jack", frames=20)
    changes, qs = {}, {}
    for hold in (0.0, 25.0):
        cfg = default_config().replace(filter={"twist_hold": hold})
        tracker = Tracker(seq.cameras, cfg, volume=seq.volume, dimensions=dims)
        twists, q = [], []
        for k in seq.frames:
            r = tracker.process(seq.masks(k))
            assert r.status != "lost", (k, r.reason)
            if r.filter_record is not None and r.filter_record.prior_from >= 0:
                twists.append(r.state[[13, 14]])
                q.append(r.filter_record.process_std[[12, 13]])
        changes[hold] = np.abs(np.diff(np.array(twists), axis=0)).mean()
        qs[hold] = np.array(q)
    shoulder = default_config().filter.process_noise_shoulder
    np.testing.assert_allclose(qs[0.0], shoulder)
    held = np.isclose(qs[25.0], 0.1 * shoulder)
    assert held.sum() > 0.5 * held.size and np.all(held | np.isclose(qs[25.0], shoulder))
    assert changes[25.0] < 0.7 * changes[0.0], changes


@pytest.fixture(scope="module")
def hanging_arm_frame():
    """Frame 3 of the true walk's body voxels (25 mm), the right arm hanging, and the same
    voxels with four fifths of the right forearm's left (a thin forearm the carving lost in
    pieces); its body model, true state and points."""
    import voxmocap.synth as synth
    from voxmocap import BodyModel

    sm = synth.SubjectModel("adult_male")
    motion = synth.make_motion("walk", sm, fps=10.0)
    centers, parts = synth.body_voxels(sm.primitives(motion, 3), sm.surface.part)

    lower_arm_r = 7  # Fig. 17
    forearm = parts == lower_arm_r
    kept = ~forearm | (np.random.default_rng(0).random(len(parts)) < 0.2)
    model = BodyModel(sm.dimensions)
    full, thin = _grid_voxels(centers), _grid_voxels(centers[kept])
    return full, thin, model, motion.states[3], motion.points[3]


def test_a_thin_hanging_forearm_is_supported_in_the_looser_carve(walk, hanging_arm_frame):
    # tracking.arm_search_support_misses: the search finds the true hanging right forearm, of
    # which the frame's voxels hold a fifth (support below arm_search_lower_support), against
    # a fitted one folded up into empty space; its support counted in the looser carve (here
    # the whole forearm: a carve that one camera's missed silhouette did not cut) lets it
    # replace the fit, only when the arm hangs (arm_search_support_below) and lies near where
    # it was (arm_search_support_near).
    from voxmocap.limb_search import LIMB_ANGLES, VoxelEvidence, lower_part_support

    full, thin, model, truth, points = hanging_arm_frame
    *_, shoulder, _, hand, _, lo = LIMB_ANGLES["arm_r"]
    assert points[hand][2] < points[shoulder][2] - 500.0  # the arm hangs
    assert lower_part_support(VoxelEvidence.of(thin), model, truth, "arm_r") < 0.25
    assert lower_part_support(VoxelEvidence.of(full), model, truth, "arm_r") > 0.6
    folded = truth.copy()
    folded[7 + lo[1]] = model.upper[lo[1]]  # the hand 500+ mm off
    assert np.linalg.norm(model.points(folded)[hand] - points[hand]) > 400.0
    unexplained = SimpleNamespace(used=np.zeros(23, bool), residual=np.zeros((23, 3)))
    labeled = SimpleNamespace(valid=np.zeros(23, bool), points=np.full((23, 3), np.nan))

    class Loose:  # the looser carve of the frame's masks
        def carve(self, masks):
            assert masks == ["frame's masks"]
            return full

    def search(misses, below=0.0, jump_weight=0.0):
        cfg = default_config().replace(
            tracking={
                "arm_jump_weight": jump_weight,
                "arm_search_support_misses": misses,
                "arm_search_support_below": below,
            }
        )
        tracker = Tracker(walk.cameras, cfg)
        tracker.model = model
        if misses:
            tracker._loose_carver = Loose()
        tracker._frame_masks = ["frame's masks"]
        if jump_weight:
            tracker._previous = folded  # tracked folded the frame before, standing still
        found, _, _ = tracker._search_limbs(thin, labeled, unexplained, folded, folded, np.eye(22))
        return np.linalg.norm(model.points(found)[hand] - points[hand])

    assert search(0) > 400.0  # the frame's voxels alone: refused, the fit kept
    assert search(1) < 80.0
    assert search(1, below=800.0) > 400.0  # a hand "not hanging low enough"
    # found 500+ mm beyond the jump penalty's allowance: the frame's voxels decide
    assert search(1, jump_weight=0.01) > 400.0


def test_the_looser_carve_keeps_a_forearm_one_view_missed(walk):
    # tracking.arm_search_support_misses: the right forearm and hand erased from one camera's
    # silhouette are carved away from the frame's voxels but kept in the looser carve that
    # lets a sample off one more camera count (measured: support 0.00 and 1.05).
    import json

    import cv2

    from voxmocap import BodyModel
    from voxmocap.limb_search import LIMB_ANGLES, VoxelEvidence, lower_part_support

    dims = json.loads((walk.path / "groundtruth" / "body.json").read_text())["parts"]
    model = BodyModel(dims)
    state = np.genfromtxt(walk.path / "groundtruth" / "state.csv", delimiter=",", skip_header=1)
    truth = state[1, 2:]
    *_, elbow, hand, _, _ = LIMB_ANGLES["arm_r"]
    P = np.asarray(model.points(truth))
    masks = [m.copy() for m in walk.masks(1)]
    camera = walk.cameras[0]
    ends = np.round(np.asarray(camera.project(P[[elbow, hand]]))).astype(int)
    mid = P[[elbow, hand]].mean(axis=0)
    width = np.asarray(camera.project(np.array([mid, mid + [0.0, 0.0, 120.0]])))
    thickness = int(np.ceil(np.linalg.norm(width[1] - width[0])))
    cv2.line(masks[0], tuple(map(int, ends[0])), tuple(map(int, ends[1])), 0, thickness)
    supports = []
    for misses in (0, 1):
        cfg = default_config().replace(tracking={"arm_search_support_misses": misses})
        tracker = Tracker(walk.cameras, cfg, volume=walk.volume)
        evidence = VoxelEvidence.of(tracker.process(masks).voxels)
        if misses:
            evidence = tracker._loose_evidence(evidence)
        else:
            assert tracker._loose_carver is None
        supports.append(lower_part_support(evidence, model, truth, "arm_r"))
    assert supports[0] < 0.1 and supports[1] > 0.6, supports


def test_an_arm_whose_score_falls_from_good_to_bad_is_lost_at_once(walk, turn_frame):
    # tracking.arm_lost_drop: an arm that scored at least arm_search_score the frame before
    # and now scores below arm_lost_score by that much less is lost in this frame (searched
    # for anywhere), not only after arm_lost_frames bad frames (CMU walk frame 29).
    from voxmocap.limb_search import LIMB_ANGLES, LimbSearchParams, VoxelEvidence, limb_score

    voxels, model, truth, points = turn_frame
    _, _, _, _, hand, _, lo = LIMB_ANGLES["arm_r"]
    wrong = truth.copy()
    wrong[7 + lo[1]] = model.upper[lo[1]]  # the forearm folded up: the hand 500+ mm off
    p = LimbSearchParams(torso_margin=default_config().tracking.arm_trigger_torso_margin)
    evidence = VoxelEvidence.of(voxels)
    bad = limb_score(evidence, model, wrong, "arm_r", p)
    good = limb_score(evidence, model, truth, "arm_r", p)
    assert bad < good
    explained = SimpleNamespace(used=np.ones(23, bool), residual=np.zeros((23, 3)))
    labeled = SimpleNamespace(valid=np.zeros(23, bool), points=np.full((23, 3), np.nan))
    for drop, moved in ((0.0, False), (0.5 * (good - bad), True), (2.0 * (good - bad), False)):
        cfg = default_config().replace(
            tracking={
                "arm_search_score": good - 1.0,  # the true arm is not searched for
                "arm_jump_weight": 0.5,
                "arm_lost_score": 0.5 * (bad + good),
                "arm_lost_frames": 2,
                "arm_lost_accept": 0.0,
                "arm_lost_drop": drop,
            }
        )
        tracker = Tracker(walk.cameras, cfg)
        tracker.model = model
        tracker._search_limbs(voxels, labeled, explained, truth, truth, np.eye(22))
        assert tracker._arm_bad_frames["arm_r"] == 0
        tracker._previous = wrong  # the arm tracked wrong the frame before: it stays there
        found, _, _ = tracker._search_limbs(voxels, labeled, explained, wrong, wrong, np.eye(22))
        off = np.linalg.norm(model.points(found)[hand] - points[hand])
        if moved:
            assert off < 80.0, (drop, off)
        else:
            assert off > 400.0, (drop, off)
        restored = Tracker(walk.cameras, tracker.config)
        restored.restore(tracker.snapshot())
        assert restored._arm_last_score == tracker._arm_last_score


def test_the_head_competes_with_raised_arms_only_while_tracking(walk):
    # tracking.arm_head_margin reaches the tracking's labeling, not the acquisition's
    on = Tracker(walk.cameras, volume=walk.volume)
    off = Tracker(
        walk.cameras,
        default_config().replace(tracking={"arm_head_margin": -1.0}),
        volume=walk.volume,
    )
    assert on._track_labeling.arm_head_margin == 25.0
    assert off._track_labeling.arm_head_margin == -1.0
    assert on._labeling.arm_head_margin < 0.0  # the acquisition's labeling keeps it off


def test_the_acquirers_own_defaults_are_the_configured_ones(walk):
    # voxmocap.Acquirer() (the Python API's acquisition without a Tracker) runs with what the
    # default configuration gives the tracker: a key tuned in config.py and not in
    # AcquisitionParams would make the two differ (session 12: the crouched start's keys).
    # Its nested labeling is LabelingParams' own (the tracker passes its [tracking] labeling:
    # foot_under_ankle), not compared here.
    import dataclasses

    from voxmocap.acquisition import AcquisitionParams

    configured = Tracker(walk.cameras)._acquisition_params()
    own = AcquisitionParams()
    differ = [
        f.name
        for f in dataclasses.fields(own)
        if f.name != "labeling"
        and not np.array_equal(
            np.asarray(getattr(own, f.name), dtype=object),
            np.asarray(getattr(configured, f.name), dtype=object),
        )
    ]
    assert differ == []
