"""The offline smoother (voxmocap.smooth) on the real EKF and on real runs."""

import numpy as np
import pytest

from voxmocap import BodyModel, PoseFilter
from voxmocap.body import POINT_NAMES, axis_angle_to_rotation, make_state
from voxmocap.smooth import (
    FilterLog,
    FilterRecord,
    SmoothParams,
    read_filter_log,
    segments,
    smooth_states,
)


def _truth(model, n, start=0.0, offset=(0.0, 0.0, 1000.0), turn=0.05):
    """A walking-like trajectory: the torso moving 30 mm and turning ``turn`` rad a frame
    (past pi over a long chain), elbows and knees swinging, the left knee against its limit."""
    X = []
    for k in range(n):
        s = start + k
        ang = np.zeros(16)
        ang[[8, 9]] = 0.6 + 0.4 * np.sin(0.3 * s)
        ang[[14, 15]] = 0.5 + 0.4 * np.sin(0.3 * s + 1.0)
        ang = np.clip(ang, model.lower + 0.05, model.upper - 0.05)
        ang[14] = (
            model.upper[14] if abs(model.upper[14]) < abs(model.lower[14]) else model.lower[14]
        )
        R = axis_angle_to_rotation([0.0, 0.0, 1.0], turn * s)
        X.append(make_state(np.add(offset, [30.0 * s, 0.0, 0.0]), R, ang))
    return np.array(X)


def _filter_run(model, X, seed, prior_from_start=-1, first_frame=0, sigma=20.0):
    """The real iterated EKF over noisy points of X: one FilterRecord per frame."""
    rng = np.random.default_rng(seed)
    flt = PoseFilter(model)
    flt.keep_prior = True
    flt.reset(X[0])
    records = []
    for k in range(len(X)):
        if k:
            flt.predict()
        flt.update(model.points(X[k]) + rng.normal(0.0, sigma, (23, 3)))
        prior_state, prior_cov = flt.last_prior
        records.append(
            FilterRecord(
                frame=first_frame + k,
                prior_from=prior_from_start if k == 0 else first_frame + k - 1,
                good=True,
                prior_state=prior_state,
                prior_covariance=prior_cov,
                state=flt.state,
                covariance=flt.covariance,
                process_std=flt.process_std,
                dimensions=model.dimensions,
            )
        )
    return records


def _point_error(model, states, X):
    P = np.array([model.points(s) for s in states])
    T = np.array([model.points(x) for x in X])
    return float(np.mean(np.linalg.norm(P - T, axis=2)))


def _rotation_error(states, X):
    """Mean Frobenius distance of the torso rotations from the true ones."""
    return float(
        np.mean(
            [
                np.linalg.norm(
                    axis_angle_to_rotation(s[3:6], s[6]) - axis_angle_to_rotation(x[3:6], x[6])
                )
                for s, x in zip(states, X, strict=True)
            ]
        )
    )


def test_smoothing_brings_the_filtered_trajectory_nearer_the_truth():
    model = BodyModel()
    X = _truth(model, 80)  # turns 4 rad: the unwrapped rotation passes pi
    records = _filter_run(model, X, seed=1)
    filtered = np.array([r.state for r in records])
    e_filtered = _point_error(model, filtered, X)
    for params, ratio in (
        (SmoothParams(), 0.9),  # the defaults: random walk, its noise from the data
        (SmoothParams("constant_velocity", noise_from="filter", scale=1.0), 0.9),
        (SmoothParams("random_walk", noise_from="filter", scale=1.0), 0.97),
    ):
        states, smoothed = smooth_states(records, params)
        assert smoothed.all()
        assert _point_error(model, states, X) < ratio * e_filtered, params.model
        for s in states:
            assert model.within_limits(s)
        # the torso's rotation too (a wrong unwrapping would throw it off by 2 pi - 4 rad)
        assert _rotation_error(states, X) < 0.9 * _rotation_error(filtered, X)


def test_random_walk_with_the_filters_noise_is_the_filters_rts():
    """With the filter's own transition and noise the forward pass is the filter itself: the
    last frame keeps the filtered pose, the earlier ones move."""
    model = BodyModel()
    X = _truth(model, 25)
    records = _filter_run(model, X, seed=2)
    states, _ = smooth_states(records, SmoothParams("random_walk", "filter", scale=1.0))
    np.testing.assert_allclose(states[-1], records[-1].state, atol=1e-6)
    moved = [np.abs(s - r.state).max() for s, r in zip(states[:-1], records[:-1], strict=True)]
    assert min(moved) > 1e-3


def test_chains_are_smoothed_apart_at_restarts_bad_and_lost_frames():
    model = BodyModel()
    a = _filter_run(model, _truth(model, 12), seed=3)
    # a restart (a re-acquisition) 2 m away: its prior was not predicted from frame 11
    far = _truth(model, 12, start=12, offset=(2000.0, 500.0, 1000.0))
    b = _filter_run(model, far, seed=4, first_frame=12)
    records = a + b
    assert segments(records) == [list(range(12)), list(range(12, 24))]
    states, smoothed = smooth_states(records)
    assert smoothed.all()
    # chain A does not see chain B: the same states with another chain B
    other = _filter_run(model, far, seed=9, first_frame=12)  # other noise
    states2, _ = smooth_states(a + other)
    np.testing.assert_array_equal(states[:12], states2[:12])
    assert np.abs(states[12:] - states2[12:]).max() > 1e-3

    # a flagged frame and a lost one (no record) end the chains and keep their own pose
    flagged = list(records)
    r = flagged[5]
    flagged[5] = FilterRecord(**{**r.__dict__, "good": False})
    flagged[18] = None
    assert segments(flagged) == [
        [0, 1, 2, 3, 4],
        [6, 7, 8, 9, 10, 11],
        [12, 13, 14, 15, 16, 17],
        [19, 20, 21, 22, 23],
    ]
    states3, smoothed3 = smooth_states(flagged)
    np.testing.assert_array_equal(states3[5], r.state)
    assert not smoothed3[5] and not smoothed3[18] and np.isnan(states3[18]).all()
    # a chain of one frame is left as it is
    single = [records[0], None, records[2]]
    s1, d1 = smooth_states(single)
    assert not d1.any()
    np.testing.assert_array_equal(s1[2], records[2].state)


def test_limb_search_replaced_angles_count_as_evidence():
    """An angle whose prior the limb search replaced (variance not the predicted one, its
    covariance row zeroed) is kept as the frame's evidence: the evidence then still pulls the
    smoothed angle to the searched value when the points say nothing of that limb."""
    from voxmocap.smooth import frame_evidence

    model = BodyModel()
    records = _filter_run(model, _truth(model, 3), seed=5)
    r = records[2]
    Pp = r.prior_covariance.copy()
    e = 6 + 8  # left elbow's error-state index
    Pp[e, :] = Pp[:, e] = 0.0
    Pp[e, e] = 0.3**2
    replaced = FilterRecord(**{**r.__dict__, "prior_covariance": Pp})
    J, _ = frame_evidence(replaced, records[1])
    J0, _ = frame_evidence(r, records[1])
    # the replaced angle's prior is no longer taken out of the posterior's information: J
    # keeps the prior's information on it (this record's posterior is the unreplaced one's,
    # so that is the original prior's; in a run the posterior holds the replaced prior's)
    kept_info = np.linalg.inv(r.prior_covariance)[e, e]
    assert J[e, e] - J0[e, e] == pytest.approx(kept_info, rel=1e-6)
    assert np.all(np.linalg.eigvalsh(J) >= -1e-9)


def test_filter_log_round_trip_and_resume(tmp_path):
    model = BodyModel()
    records = _filter_run(model, _truth(model, 4), seed=6)
    path = tmp_path / "filter_states.bin"
    log = FilterLog(path)
    for k, r in enumerate([records[0], None, *records[1:]]):
        log.append(r, k)
    log.close()
    back = read_filter_log(path)
    assert back[1] is None and len(back) == 5
    for a, b in zip([records[0], *records[1:]], [back[0], *back[2:]], strict=True):
        for name in ("frame", "prior_from", "good", "orientation"):
            assert getattr(a, name) == getattr(b, name)
        for name in ("prior_state", "prior_covariance", "state", "covariance", "process_std"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
        assert a.dimensions == b.dimensions
    with open(path, "ab") as f:  # a torn record, as a kill mid-write leaves
        f.write(b"\0" * 100)
    assert len(read_filter_log(path)) == 5
    FilterLog(path, resume_frames=3).close()
    assert len(read_filter_log(path)) == 3
    with pytest.raises(ValueError, match="cannot resume"):
        FilterLog(path, resume_frames=4)
    with pytest.raises(ValueError, match="model"):
        SmoothParams("spline")
    with pytest.raises(ValueError, match="noise_from"):
        SmoothParams(noise_from="guess")


def _run_config(**smooth):
    from voxmocap.config import default_config

    return default_config().replace(output={"plots": False, "overlay": False}, smooth=smooth)


def test_run_with_smoothing_outputs_agree_and_resume(tmp_path):
    import bvh

    from test_outputs_bvh import WORLD_FROM_BVH, _bvh_fk
    from voxmocap.outputs import read_joints, read_poses
    from voxmocap.runner import run_sequence
    from voxmocap.smooth import record_model
    from voxmocap.synth import make_sequence

    seq = make_sequence(tmp_path / "walk", motion="walk", frames=10, size=(320, 240), noise="mild")
    off, on = tmp_path / "off", tmp_path / "on"
    cfg_off = _run_config(enabled=False)
    run_sequence(seq, off, cfg_off, progress=False)
    assert not (off / "poses_filtered.csv").exists() and not (off / "filter_states.bin").exists()
    run_sequence(seq, on, _run_config(), progress=False)
    # the filter is not touched: its tables are those of a run without the smoother
    for name in ("poses", "joint_angles", "joints"):
        assert (on / f"{name}_filtered.csv").read_text() == (off / f"{name}.csv").read_text()

    poses, filt = read_poses(on / "poses.csv"), read_poses(on / "poses_filtered.csv")
    _, _, joints = read_joints(on / "joints.csv")
    records = read_filter_log(on / "filter_states.bin")
    tracked = poses.status == "tracking"
    assert tracked.sum() >= 5 and list(poses.status) == list(filt.status)
    moved = np.abs(poses.values - filt.values).max(axis=1)
    assert np.all(moved[~tracked] == 0) and np.all(moved[tracked] > 1e-4)
    models = {}
    for k in np.flatnonzero(tracked):
        model = record_model(records[k], models)
        np.testing.assert_allclose(joints[k], model.points(poses.values[k]), atol=2e-3)
        assert model.within_limits(poses.values[k], tol=1e-8)
    # the BVH follows the smoothed poses (an independent parser's forward kinematics)
    mocap = bvh.Bvh((on / "motion.bvh").read_text())
    for k in np.flatnonzero(tracked):
        fk = _bvh_fk(mocap, int(k))
        for i, name in enumerate(POINT_NAMES):
            assert np.linalg.norm(WORLD_FROM_BVH @ fk[name] - joints[k, i]) < 1.0

    # an interrupted run resumes to the same smoothed outputs
    def stop_at_frame_6(result):
        if result.frame == 6:
            raise KeyboardInterrupt

    cut = tmp_path / "cut"
    with pytest.raises(KeyboardInterrupt):
        run_sequence(seq, cut, _run_config(), progress=False, on_frame=stop_at_frame_6)
    partial = read_poses(cut / "poses.csv")  # written at the interruption: valid, smoothed
    assert len(partial) == 7 and np.isfinite(partial.values[partial.status == "tracking"]).all()
    run_sequence(seq, cut, _run_config(), progress=False, resume=True)
    for name in ("poses_filtered.csv", "joints_filtered.csv"):
        assert (cut / name).read_text() == (on / name).read_text(), name
    # the smoothed ones to rounding: the tracker's restore round-trips the filter's rotation
    # through its axis-angle (1e-13 mm, which can flip a 9th decimal)
    np.testing.assert_allclose(read_poses(cut / "poses.csv").values, poses.values, atol=1e-7)
    np.testing.assert_allclose(read_joints(cut / "joints.csv")[2], joints, atol=1e-3)
    # switching the smoother off on resume is refused (another configuration)
    with pytest.raises(ValueError, match="smooth.enabled"):
        run_sequence(seq, cut, cfg_off, progress=False, resume=True)
    # a run without the smoother over one with it leaves no stale filtered tables
    run_sequence(seq, on, cfg_off, progress=False, overwrite=True)
    assert not (on / "poses_filtered.csv").exists() and not (on / "filter_states.bin").exists()
    assert (on / "poses.csv").read_text() == (off / "poses.csv").read_text()


def test_outlier_test_bridges_a_mislabeled_arm_and_leaves_clean_chains():
    """A frame whose left-arm points the labeling put 250 mm off (an arm overhead taken for
    the head's side): with ``outlier`` the chain bridges that limb; elsewhere nothing moves."""
    model = BodyModel()
    X = _truth(model, 30)
    arm = [POINT_NAMES.index(n) for n in ("lower_arm_l", "elbow_l", "fingertips_l")]
    off = np.zeros((30, 23, 3))
    off[15, arm] = [0.0, 0.0, 250.0]
    rng = np.random.default_rng(5)
    flt = PoseFilter(model)
    flt.keep_prior = True
    flt.reset(X[0])
    records = []
    for k in range(30):
        if k:
            flt.predict()
        flt.update(model.points(X[k]) + off[k] + rng.normal(0.0, 20.0, (23, 3)))
        prior_state, prior_cov = flt.last_prior
        records.append(
            FilterRecord(k, k - 1, True, prior_state, prior_cov, flt.state, flt.covariance,
                         flt.process_std, model.dimensions)
        )  # fmt: skip
    plain, _ = smooth_states(records)
    robust, _ = smooth_states(records, SmoothParams(outlier=3.0))

    def arm_error(states, k):
        return float(
            np.linalg.norm(model.points(states[k])[arm] - model.points(X[k])[arm], axis=1).mean()
        )

    assert arm_error(robust, 15) < 0.6 * arm_error(plain, 15)
    # the legs of that frame and the frames away from it keep their smoothed poses
    legs = [POINT_NAMES.index(n) for n in ("knee_l", "knee_r", "foot_l", "foot_r")]
    np.testing.assert_allclose(
        model.points(robust[15])[legs], model.points(plain[15])[legs], atol=15.0
    )
    assert _point_error(model, robust[:8], X[:8]) < 1.05 * _point_error(model, plain[:8], X[:8])
    # a clean chain: the weights are ~1, the smoothing nearly unchanged
    clean = _filter_run(model, X, seed=6)
    a, _ = smooth_states(clean)
    b, _ = smooth_states(clean, SmoothParams(outlier=3.0))
    assert _point_error(model, b, X) < 1.05 * _point_error(model, a, X)


def test_local_level_noise_takes_the_jitter_out_of_a_held_angle():
    """A held elbow seen with 3° of jitter and a swinging knee: the local-level estimate of
    the elbow's noise is a fraction of the plain one, the knee's stays as it was."""
    from voxmocap.smooth import _process_std

    model = BodyModel()
    rng = np.random.default_rng(7)
    X = _truth(model, 40)
    X[:, 7 + 8] = 0.6 + rng.normal(0.0, np.radians(3.0), 40)  # θ9 held, jittering
    records = _filter_run(model, X, seed=8)
    ybar = X[:, 1:].copy()  # the angles sit at 6: in the error state, as in a chain
    ybar[:, :6] = 0.0
    plain = _process_std(records, ybar, SmoothParams())
    local = _process_std(records, ybar, SmoothParams(noise_from="local_level"))
    assert local[6 + 8] < 0.3 * plain[6 + 8]
    assert local[6 + 14] == pytest.approx(plain[6 + 14], rel=0.05)  # θ15 swings: kept
    from voxmocap.config import default_config
    from voxmocap.smooth import params_from_config

    params = params_from_config(
        default_config().replace(smooth={"outlier": 3.0, "noise": "local_level"})
    )
    assert (params.outlier, params.noise_from) == (3.0, "local_level")
    with pytest.raises(ValueError, match="local_level"):
        SmoothParams("constant_velocity", noise_from="local_level")
    with pytest.raises(ValueError, match="outlier"):
        SmoothParams(outlier=-1.0)


def test_twist_hold_keeps_a_straight_arms_twist_and_leaves_a_bent_one():
    """θ7 of a near-straight left arm (elbow 12°) is hardly observable: the filtered twist
    wanders with the points' noise, and with ``twist_hold`` the smoothed one stays (the
    points as near the truth as without). The bent right arm (elbow 60°) and an arm raised
    forward (shoulder flexion 85°, the gimbal lock) keep their twists' noise."""
    from scipy.signal import savgol_filter

    from voxmocap.config import default_config
    from voxmocap.smooth import params_from_config

    model = BodyModel()
    X = _truth(model, 40)
    X[:, 7 + 8] = np.radians(12.0)  # θ9: left elbow nearly straight
    X[:, 7 + 9] = np.radians(60.0)  # θ10: right elbow bent
    X[:, 7 + 2] = X[:, 7 + 3] = np.radians(-70.0)  # arms down a little out
    X[:, 7 + 7] = 0.3 * np.sin(0.2 * np.arange(40))  # θ8: the bent arm's twist moves
    records = _filter_run(model, X, seed=11, sigma=25.0)
    plain, _ = smooth_states(records)
    held, _ = smooth_states(records, SmoothParams(twist_hold=30.0, twist_hold_flexion=45.0))

    def wander(states, i):  # the paper's precision measure of one angle, degrees
        a = np.degrees(states[:, 7 + i])
        return float(np.mean(np.abs(a - savgol_filter(a, 15, 3))))

    filtered = np.array([r.state for r in records])
    assert wander(filtered, 6) > 1.0
    assert wander(held, 6) < 0.3 * wander(plain, 6)
    assert _point_error(model, held, X) < 1.02 * _point_error(model, plain, X)
    # the bent arm's twist: moved only through its coupling with the other angles
    np.testing.assert_allclose(held[:, 7 + 7], plain[:, 7 + 7], atol=np.radians(1.5))
    e_held, e_plain = (float(np.abs(s[:, 7 + 7] - X[:, 7 + 7]).mean()) for s in (held, plain))
    assert e_held < 1.05 * e_plain
    # the same arm raised forward: its twist and abduction turn it about one axis, not held
    Y = X.copy()
    Y[:, 7 + 4] = np.radians(85.0)  # θ5
    records = _filter_run(model, Y, seed=11, sigma=25.0)
    plain, _ = smooth_states(records)
    held, _ = smooth_states(records, SmoothParams(twist_hold=30.0, twist_hold_flexion=45.0))
    np.testing.assert_allclose(held[:, 7 + 6], plain[:, 7 + 6], atol=1e-9)
    params = params_from_config(
        default_config().replace(smooth={"twist_hold": 40.0, "twist_hold_factor": 0.0})
    )
    assert (params.twist_hold, params.twist_hold_factor, params.twist_hold_flexion) == (
        40.0,
        0.0,
        45.0,
    )
    assert params_from_config(default_config()).twist_hold == 35.0  # the runs' default
    assert SmoothParams().twist_hold == 0.0  # the plain smoother
    with pytest.raises(ValueError, match="twist_hold"):
        SmoothParams(twist_hold=-1.0)
    with pytest.raises(ValueError, match="twist_hold_factor"):
        SmoothParams(twist_hold_factor=2.0)
