"""Iterated EKF (Sec. 6.1): convergence, consistency, missing points, outliers, limits."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from scipy.stats import chi2

import voxmocap
from voxmocap.body import ANGLE_NAMES, POINT_NAMES, BodyModel, make_state
from voxmocap.pose_filter import ERROR_STATE_SIZE, PoseFilter

DEG = np.pi / 180
ELBOWS = [ANGLE_NAMES.index(n) for n in ("elbow_flexion_l", "elbow_flexion_r")]
SHOULDER_FLEX = [ANGLE_NAMES.index(n) for n in ("shoulder_flexion_l", "shoulder_flexion_r")]


@pytest.fixture(scope="module")
def model():
    return BodyModel()


def observable_pose(model, rng, margin=0.0):
    """Random pose within the limits, away from the two sets where the 23 points do not
    determine the angles: a straight elbow (the humeral rotation moves no measured point) and
    the shoulder's gimbal lock (theta5/6 = ±90°, arm straight forward or back: the first and
    third shoulder axes coincide)."""
    a = rng.uniform(model.lower + margin, model.upper - margin)
    a[ELBOWS] = rng.uniform(15 * DEG, 150 * DEG - margin, 2)
    a[SHOULDER_FLEX] = rng.uniform(-60 * DEG + margin, 60 * DEG, 2)
    R = Rotation.random(random_state=rng).as_matrix()
    return make_state(rng.uniform(-1500, 1500, 3) + [0, 0, 1000], R, a)


def perturbed(model, x, rng, max_angle=30 * DEG, max_shift=150.0):
    d = rng.normal(size=3)
    d *= rng.uniform(0, max_shift) / np.linalg.norm(d)
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    R = Rotation.from_rotvec(axis * rng.uniform(0, max_angle)) * Rotation.from_rotvec(x[6] * x[3:6])
    a = np.clip(x[7:] + rng.uniform(-max_angle, max_angle, 16), model.lower, model.upper)
    return make_state(x[:3] + d, R.as_matrix(), a)


def errors(x_est, x_true):
    """(max joint-angle error deg, torso rotation error deg, torso position error mm)."""
    R = Rotation.from_rotvec(x_est[6] * x_est[3:6])
    Rt = Rotation.from_rotvec(x_true[6] * x_true[3:6])
    rot = np.linalg.norm((R * Rt.inv()).as_rotvec()) / DEG
    return np.abs(x_est[7:] - x_true[7:]).max() / DEG, rot, np.linalg.norm(x_est[:3] - x_true[:3])


@pytest.mark.parametrize("damping", [True, False])
def test_converges_from_far_start_with_exact_measurements(model, damping):
    # Exact measurements: the filter is told so (sigma = 1 mm); P0 is the default initial
    # uncertainty (150 mm, 0.5 rad), which covers the 30°/150 mm perturbations. Measured over
    # 2000 such poses: the damped filter converges within 10 iterations in 1999 (the other one
    # in 18; its iterates pass the shoulder's gimbal lock), the plain IEKF in 1998 (one stays
    # in a local minimum). So: at least 99 of 100 here, and all of them given 30 iterations.
    rng = np.random.default_rng(10)
    n, within_10, iterations = 100, 0, []
    for _ in range(n):
        x = observable_pose(model, rng)
        start = perturbed(model, x, rng)
        f = PoseFilter(model, measurement_sigma=1.0, max_iterations=10, damping=damping)
        f.reset(start)
        r = f.update(model.points(x))
        assert r.iterations <= 10 and model.within_limits(r.state)
        ang, rot, pos = errors(r.state, x)
        if ang < 0.5 and rot < 0.5 and pos < 1.0:
            within_10 += 1
            assert r.converged and r.fit_error < 1.0
        elif damping:
            f = PoseFilter(model, measurement_sigma=1.0, max_iterations=30)
            f.reset(start)
            ang, rot, pos = errors(f.update(model.points(x)).state, x)
            assert ang < 0.5 and rot < 0.5 and pos < 1.0
        iterations.append(r.iterations)
    assert within_10 >= 99
    assert np.median(iterations) <= 6


def test_points_fit_over_the_full_range(model):
    # Anywhere in the limits (singular arm configurations included) the fitted POINTS still
    # match; angles there are not unique. Measured: 196/200 within 2 mm in total; rare local
    # minima from starts near the singular sets.
    rng = np.random.default_rng(11)
    good = 0
    n = 100
    for _ in range(n):
        a = rng.uniform(model.lower, model.upper)
        x = make_state([0, 0, 1000], Rotation.random(random_state=rng).as_matrix(), a)
        f = PoseFilter(model, measurement_sigma=1.0, max_iterations=10)
        f.reset(perturbed(model, x, rng))
        r = f.update(model.points(x))
        assert model.within_limits(r.state)
        good += r.fit_error < 2.0
    assert good >= 0.95 * n


def test_nis_and_nees_are_consistent_with_20mm_noise(model):
    # Prior drawn from N(x, P), measurements with sigma = 20 mm: the NIS at the prior is
    # chi2(69) and the posterior error is chi2(22) under the posterior covariance.
    rng = np.random.default_rng(12)
    std = np.r_[[20.0] * 3, [0.05] * 3, [0.05] * 16]
    P = np.diag(std**2)
    n = 300
    nis, nees = [], []
    for _ in range(n):
        x = observable_pose(model, rng, margin=15 * DEG)
        e = rng.normal(size=ERROR_STATE_SIZE) * std
        R0 = Rotation.from_rotvec(e[3:6]) * Rotation.from_rotvec(x[6] * x[3:6])
        prior = make_state(x[:3] + e[:3], R0.as_matrix(), x[7:] + e[6:])
        z = model.points(x) + rng.normal(scale=20.0, size=(23, 3))
        f = PoseFilter(model, measurement_sigma=20.0, gate=None)
        f.reset(prior, P)
        r = f.update(z)
        assert r.nis_dof == 69
        nis.append(r.nis)
        post = Rotation.from_rotvec(r.state[6] * r.state[3:6])
        err = np.r_[
            r.state[:3] - x[:3],
            (post * Rotation.from_rotvec(x[6] * x[3:6]).inv()).as_rotvec(),
            r.state[7:] - x[7:],
        ]
        nees.append(err @ np.linalg.solve(f.covariance, err))
    for values, dof in ((nis, 69), (nees, 22)):
        total = np.sum(values)
        lo, hi = chi2.ppf([0.0005, 0.9995], dof * n)
        assert lo < total < hi, (dof, total / n)
        # and per trial, about 95 % inside the two-sided 95 % interval
        a, b = chi2.ppf([0.025, 0.975], dof)
        inside = np.mean((np.array(values) > a) & (np.array(values) < b))
        assert 0.9 < inside <= 1.0, (dof, inside)


def test_missing_points_drop_out(model):
    rng = np.random.default_rng(13)
    x = observable_pose(model, rng, margin=10 * DEG)
    z = model.points(x)
    arm = [POINT_NAMES.index(n) for n in ("upper_arm_l", "lower_arm_l", "elbow_l", "fingertips_l")]
    valid = np.ones(23, bool)
    valid[arm] = False
    z[arm] = np.nan
    start = perturbed(model, x, rng, max_angle=10 * DEG, max_shift=50.0)
    f = PoseFilter(model, measurement_sigma=1.0)
    f.reset(start)
    P0 = f.covariance
    r = f.update(z, valid)
    assert not r.used[arm].any() and r.used[~valid].sum() == 0 and r.nis_dof == 3 * 19
    assert np.isnan(r.innovation[arm]).all() and np.isnan(r.residual[arm]).all()
    left_arm = [ANGLE_NAMES.index(n) for n in ANGLE_NAMES if n.endswith("_l") and "hip" not in n]
    left_arm = [i for i in left_arm if "knee" not in ANGLE_NAMES[i]]
    others = [i for i in range(16) if i not in left_arm]
    # The rest of the body converges; the unmeasured arm keeps its prior angles and variance.
    assert np.abs(r.state[7:][others] - x[7:][others]).max() < 0.5 * DEG
    np.testing.assert_allclose(r.state[7:][left_arm], start[7:][left_arm], atol=1e-6)
    k = 6 + np.array(left_arm)
    np.testing.assert_allclose(np.diag(f.covariance)[k], np.diag(P0)[k], rtol=1e-6)
    # NaN rows are fine when valid=None (inferred from finiteness)
    f.reset(start)
    assert f.update(z).nis_dof == 3 * 19


def test_gross_outlier_is_gated(model):
    rng = np.random.default_rng(14)
    x = observable_pose(model, rng, margin=10 * DEG)
    start = perturbed(model, x, rng, max_angle=3 * DEG, max_shift=20.0)
    tracking_P = np.r_[[20.0] * 3, [0.05] * 19]  # a filter that has been tracking
    foot = POINT_NAMES.index("foot_r")
    z = model.points(x) + rng.normal(scale=5.0, size=(23, 3))
    z[foot] += [300.0, -250.0, 200.0]
    gated = PoseFilter(model, measurement_sigma=5.0)
    gated.reset(start, tracking_P)
    r = gated.update(z)
    assert not r.used[foot] and r.used.sum() == 22
    assert r.mahalanobis[foot] > 100
    assert np.isfinite(r.residual[foot]).all()  # fit error still counts every valid point
    ang_gated = errors(r.state, x)[0]
    naive = PoseFilter(model, measurement_sigma=5.0, gate=None)
    naive.reset(start, tracking_P)
    r2 = naive.update(z)
    assert r2.used.all()
    assert ang_gated < 3.0 and errors(r2.state, x)[0] > 3 * ang_gated


def test_limits_hold_in_every_iteration(model):
    # Measurements of a hyperextended knee and an over-bent elbow (beyond the limits).
    knee, elbow = ANGLE_NAMES.index("knee_flexion_l"), ANGLE_NAMES.index("elbow_flexion_r")
    rng = np.random.default_rng(15)
    x = observable_pose(model, rng, margin=10 * DEG)
    x[7 + knee] = -25 * DEG
    x[7 + elbow] = 170 * DEG
    z = model.points(x)
    start = model.clamp(perturbed(model, x, rng, max_angle=10 * DEG, max_shift=30.0))
    for iterations in range(1, 11):
        f = PoseFilter(model, measurement_sigma=1.0, max_iterations=iterations)
        f.reset(start)
        r = f.update(z)
        assert model.within_limits(r.state), iterations
    assert r.state[7 + knee] == 0.0 and r.state[7 + elbow] == pytest.approx(150 * DEG)


def test_orientation_decides_the_fit(model):
    # Sec. 7.3: a body seen with the torso y axis to its right only fits under orientation -1
    # (its knees bend "forward" in that frame).
    rng = np.random.default_rng(16)
    x = observable_pose(model, rng, margin=10 * DEG)
    for k in ("knee_flexion_l", "knee_flexion_r"):
        x[7 + ANGLE_NAMES.index(k)] = 70 * DEG
    y = model.flip_state(x)  # same body, torso frame turned 180° about z
    # The measured points carry the labels of that frame: its "left" limbs are the person's
    # right ones (Sec. 7.3: labeling does not know left from right).
    swap = [POINT_NAMES.index(n[:-1] + {"l": "r", "r": "l"}[n[-1]]) if n[-2:] in ("_l", "_r")
            else i for i, n in enumerate(POINT_NAMES)]  # fmt: skip
    z = model.points(x)[swap]
    fits = {}
    for orientation in (1, -1):
        f = PoseFilter(model, measurement_sigma=5.0)
        f.orientation = orientation
        assert f.model.orientation == orientation
        f.reset(y)
        fits[orientation] = f.update(z, sigma=5.0).fit_error
        assert f.model.within_limits(f.state)
    assert fits[-1] < 1.0 and fits[1] > 100.0


def test_flip_orientation_keeps_the_estimate(model):
    # Same body, same uncertainty: predicted point covariances H P H^T move to the mirrored
    # labels.
    rng = np.random.default_rng(19)
    x = observable_pose(model, rng, margin=10 * DEG)
    A = rng.normal(size=(22, 22))
    P = A @ A.T / 22 + np.eye(22) * 1e-3
    P[:3, :] *= 30.0
    P[:, :3] *= 30.0
    f = PoseFilter(model)
    f.reset(x, P)
    points, Pc = model.points(f.state), f.covariance
    Hc = model.core.jacobian_error_state(f.state)
    f.flip_orientation()
    assert f.orientation == -1 and f.model.orientation == -1
    swap = [POINT_NAMES.index(n[:-1] + {"l": "r", "r": "l"}[n[-1]]) if n[-2:] in ("_l", "_r")
            else i for i, n in enumerate(POINT_NAMES)]  # fmt: skip
    np.testing.assert_allclose(f.model.points(f.state), points[swap], atol=1e-8)
    Hf = f.model.core.jacobian_error_state(f.state)
    cov = Hc @ Pc @ Hc.T
    cov_f = Hf @ f.covariance @ Hf.T
    for j, k in enumerate(swap):
        np.testing.assert_allclose(
            cov_f[3 * j : 3 * j + 3, 3 * j : 3 * j + 3],
            cov[3 * k : 3 * k + 3, 3 * k : 3 * k + 3],
            rtol=1e-8,
            atol=1e-6,
        )
    f.flip_orientation()
    np.testing.assert_allclose(f.covariance, Pc, atol=1e-9)


def test_tracking_a_motion_keeps_covariance_spd(model):
    rng = np.random.default_rng(17)
    x = observable_pose(model, rng, margin=20 * DEG)
    f = PoseFilter(model, measurement_sigma=15.0)
    f.reset(x, np.r_[[30.0] * 3, [0.1] * 19])
    velocity = rng.uniform(-2, 2, 16) * DEG
    worst = 0.0
    for _ in range(60):
        x[7:] = np.clip(x[7:] + velocity, model.lower + 15 * DEG, model.upper - 15 * DEG)
        x[:3] += [15.0, 5.0, 0.0]
        f.predict()
        r = f.update(model.points(x) + rng.normal(scale=15.0, size=(23, 3)))
        P = f.covariance
        np.testing.assert_array_equal(P, P.T)
        assert np.linalg.eigvalsh(P).min() > 0
        assert r.fit_error == pytest.approx(np.linalg.norm(r.residual, axis=1).sum())
        worst = max(worst, np.linalg.norm(r.state[:3] - x[:3]))
    assert worst < 30.0
    np.testing.assert_allclose(np.linalg.norm(f.state[3:6]), 1.0)


def test_bad_input_raises_value_error(model):
    f = PoseFilter(model)
    x = make_state([0, 0, 1000])
    f.reset(x)
    z = model.points(x)
    with pytest.raises(ValueError, match="z"):
        f.update(z[:22])
    with pytest.raises(ValueError, match="valid"):
        f.update(z, np.ones(22, bool))
    with pytest.raises(ValueError, match="valid"):
        f.update(z, np.ones(23))
    bad = z.copy()
    bad[3, 1] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        f.update(bad, np.ones(23, bool))
    with pytest.raises(ValueError, match="sigma"):
        f.update(z, sigma=-1.0)
    with pytest.raises(ValueError, match="sigma"):
        f.update(z, sigma=np.ones(5))
    with pytest.raises(ValueError, match="P"):
        f.reset(x, np.ones((22, 22)))
    with pytest.raises(ValueError, match="P"):
        f.reset(x, np.eye(23))
    with pytest.raises(ValueError, match="state"):
        f.reset(np.full(23, np.nan))
    with pytest.raises(ValueError, match="noise"):
        PoseFilter(model, process_noise={"tail": 1.0})
    with pytest.raises(ValueError, match="measurement_sigma"):
        PoseFilter(model, measurement_sigma=0.0)
    with pytest.raises(ValueError, match="model"):
        PoseFilter("body")
    with pytest.raises(ValueError, match="orientation"):
        f.orientation = 2
    # the C++ layer checks as well
    with pytest.raises(ValueError, match="z"):
        f._core.update(z[:5], np.ones(23, bool), np.empty(0))


def test_predict_adds_process_noise_by_group(model):
    f = PoseFilter(model, process_noise={"knee": 0.4, "translation": 10.0})
    f.reset(make_state([0, 0, 1000]), np.full(22, 1.0))
    f.predict()
    d = np.diag(f.covariance)
    assert d[0] == pytest.approx(1 + 100)
    assert d[6 + ANGLE_NAMES.index("knee_flexion_r")] == pytest.approx(1 + 0.16)
    assert d[6 + ANGLE_NAMES.index("neck_flexion")] == pytest.approx(1 + 0.01)
    assert voxmocap.PoseFilter is PoseFilter


def test_finite_difference_jacobian_gives_the_same_update(model):
    rng = np.random.default_rng(18)
    x = observable_pose(model, rng)
    start = perturbed(model, x, rng, max_angle=15 * DEG, max_shift=80.0)
    z = model.points(x) + rng.normal(scale=10.0, size=(23, 3))
    results = []
    for jac in ("analytic", "finite_difference"):
        f = PoseFilter(model, measurement_sigma=10.0, jacobian=jac)
        f.reset(start)
        results.append((f.update(z), f.covariance))
    (a, Pa), (b, Pb) = results
    assert a.iterations == b.iterations
    np.testing.assert_allclose(a.state, b.state, atol=1e-6)
    np.testing.assert_allclose(Pa, Pb, rtol=1e-5, atol=1e-12)
    with pytest.raises(ValueError, match="jacobian"):
        PoseFilter(model, jacobian="numeric")


def test_update_does_not_allocate():
    # The C++ benchmark executable counts heap allocations by interposing malloc (see
    # bench/bench_body.cpp, "body/alloc"); only available in a developer build.
    import re
    import subprocess
    from pathlib import Path

    exe = Path(__file__).resolve().parents[1] / "build" / "dev" / "voxmocap_bench"
    if not exe.exists():
        pytest.skip("build/dev/voxmocap_bench not built (tools/dev-build.sh)")
    out = subprocess.run(
        [str(exe), "body/alloc"], capture_output=True, text=True, check=True
    ).stdout
    if "not counted" in out:
        pytest.skip("allocation counting unavailable in this build")
    assert int(re.search(r"self-check: (\d+)", out).group(1)) >= 1
    counts = [int(c) for c in re.findall(r"iterations: (\d+) \(last", out)]
    assert len(counts) == 3 and counts == [0, 0, 0], out


def test_process_noise_can_be_set_per_prediction():
    """PoseFilter.process_std's setter (the tracker's filter.twist_hold): the next predict()
    adds the new noise; a wrong shape or a negative std is refused."""
    model = BodyModel()
    flt = PoseFilter(model)
    flt.reset(make_state([0.0, 0.0, 1000.0], None, np.zeros(16)))
    q = flt.process_std
    q[12] *= 0.1
    flt.process_std = q
    P0 = flt.covariance
    flt.predict()
    np.testing.assert_allclose(np.diag(flt.covariance - P0), q**2)
    with pytest.raises(ValueError, match="process_std"):
        flt.process_std = q[:5]
    with pytest.raises(ValueError, match="process_std"):
        flt.process_std = -q
