"""One iterated-EKF update (5 iterations) three ways, in one run, with ratios.

1. voxmocap.PoseFilter: C++ core, analytic Jacobians (Eq. 17-21), SO(3) error state.
2. The same C++ filter with central-difference Jacobians (44 kinematics calls per Jacobian).
3. filterpy's ExtendedKalmanFilter driving the same iterated update from Python: our C++
   kinematics (BodyModel.points / .jacobian) as h(x) and H(x), the 23 paper parameters as
   the state, Bell-Cathey relinearisation h(x_i) + H_i (x_prior - x_i) passed as Hx so that
   filterpy's update (69x69 inverse, Joseph form) produces each iterate, angles clamped.

Every variant starts each trial from the same perturbed state with the same measurements;
the report gives the median time per update and the median fit error (Sec. 7.3) reached.

    PYTHONPATH=python python bench/ekf_compare.py [--trials 200]
"""

from __future__ import annotations

import argparse
import os
import time

# One core for everyone: numpy's BLAS (filterpy's 69x69 inverse) as well as ours.
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402
from filterpy.kalman import ExtendedKalmanFilter  # noqa: E402
from scipy.spatial.transform import Rotation  # noqa: E402

import voxmocap  # noqa: E402
from voxmocap.body import BodyModel, make_state  # noqa: E402

DEG = np.pi / 180
ITERATIONS = 5
SIGMA = 10.0


def scenes(model: BodyModel, n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        a = rng.uniform(model.lower + 15 * DEG, model.upper - 15 * DEG)
        R = Rotation.random(random_state=rng)
        x = make_state(rng.uniform(-1000, 1000, 3), R.as_matrix(), a)
        R0 = Rotation.from_rotvec(rng.normal(scale=0.1, size=3)) * R
        a0 = np.clip(a + rng.uniform(-10 * DEG, 10 * DEG, 16), model.lower, model.upper)
        start = make_state(x[:3] + rng.normal(scale=40.0, size=3), R0.as_matrix(), a0)
        z = model.points(x) + rng.normal(scale=SIGMA, size=(23, 3))
        yield x, start, z


def fit_error(model, state, z):
    return float(np.linalg.norm(model.points(state) - z, axis=1).sum())


def run_ours(model, trials, jacobian):
    f = voxmocap.PoseFilter(
        model,
        measurement_sigma=SIGMA,
        max_iterations=ITERATIONS,
        tolerance=(0.0, 0.0),  # exactly ITERATIONS iterations, like the others
        gate=None,
        jacobian=jacobian,
    )
    times, fits = [], []
    for _, start, z in trials:
        f.reset(start)
        t = time.perf_counter()
        r = f.update(z)
        times.append(time.perf_counter() - t)
        fits.append(r.fit_error)
    return np.array(times), np.array(fits)


def run_ours_core(model, trials):
    """The bare binding call (no Python wrapper around it)."""
    f = voxmocap.PoseFilter(
        model, measurement_sigma=SIGMA, max_iterations=ITERATIONS, tolerance=(0.0, 0.0), gate=None
    )
    core, valid, no_sigma = f._core, np.ones(23, bool), np.empty(0)
    times = []
    for _, start, z in trials:
        f.reset(start)
        zc = np.ascontiguousarray(z)
        t = time.perf_counter()
        core.update(zc, valid, no_sigma)
        times.append(time.perf_counter() - t)
    return np.array(times)


def run_filterpy(model, trials):
    ekf = ExtendedKalmanFilter(dim_x=23, dim_z=69)
    ekf.R = np.eye(69) * SIGMA**2
    P0 = np.diag(np.r_[[150.0**2] * 3, [0.5**2] * 4, [0.5**2] * 16])
    lo, hi = model.lower, model.upper
    times, fits = [], []
    for _, start, z in trials:
        zc = z.reshape(69, 1)
        x_p = start.reshape(23, 1).copy()
        t = time.perf_counter()
        xi = x_p.copy()
        for _ in range(ITERATIONS):
            H = model.jacobian(xi[:, 0])
            h = model.points(xi[:, 0]).reshape(69, 1)
            ekf.x, ekf.P = x_p.copy(), P0.copy()
            ekf.update(
                zc, HJacobian=lambda _x, H=H: H, Hx=lambda x, h=h, H=H, xi=xi: h + H @ (x - xi)
            )
            xi = ekf.x.copy()
            xi[7:, 0] = np.clip(xi[7:, 0], lo, hi)
        times.append(time.perf_counter() - t)
        fits.append(fit_error(model, xi[:, 0], z))
    return np.array(times), np.array(fits)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--trials", type=int, default=200)
    args = ap.parse_args()
    voxmocap.set_num_threads(1)
    model = BodyModel()
    trials = list(scenes(model, args.trials))
    warm = trials[: min(10, len(trials))]  # first calls pay for imports and caches
    run_ours(model, warm, "analytic"), run_ours_core(model, warm), run_filterpy(model, warm)

    ours_t, ours_fit = run_ours(model, trials, "analytic")
    core_t = run_ours_core(model, trials)
    fd_t, fd_fit = run_ours(model, trials, "finite_difference")
    fp_t, fp_fit = run_filterpy(model, trials)

    us = lambda t: 1e6 * np.median(t)  # noqa: E731
    base = us(ours_t)
    print(f"iterated EKF update, {ITERATIONS} iterations, {args.trials} trials, 1 thread")
    print(f"{'variant':58s} {'us/update':>10s} {'ratio':>7s} {'fit err mm':>11s}")
    rows = [
        ("voxmocap.PoseFilter (C++, analytic Jacobian)", ours_t, ours_fit),
        ("  same, bare _core call (no Python wrapper)", core_t, ours_fit),
        ("voxmocap C++ filter, central-difference Jacobian", fd_t, fd_fit),
        ("filterpy ExtendedKalmanFilter + our kinematics (Python)", fp_t, fp_fit),
    ]
    for name, t, fit in rows:
        print(f"{name:58s} {us(t):10.1f} {us(t) / base:7.2f} {np.median(fit):11.1f}")


if __name__ == "__main__":
    main()
