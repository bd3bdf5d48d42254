"""Iterated extended Kalman filter for the body pose (Mikić et al. 2003, Sec. 6.1).

The filter keeps the torso rotation on SO(3) and estimates a 22-dimensional error state
``[t0 (3, mm), delta phi (3, rad, world-frame rotation vector), theta1..theta16 (rad)]``
(see ``cpp/include/voxmocap/ekf.hpp`` for why); its inputs and outputs are the paper's 23
parameters. Every update runs Gauss-Newton iterations of the iterated EKF with the Jacobian
recomputed at each iterate, clamps the joint angles to the model's limits in every iteration,
gates outlying points by their Mahalanobis distance and reports NIS and the Sec. 7.3 fit error.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from . import _core
from .body import ANGLE_GROUPS, ANGLE_NAMES, POINT_NAMES, STATE_SIZE, BodyModel, _as_state

ERROR_STATE_NAMES: tuple[str, ...] = (
    "t0_x",
    "t0_y",
    "t0_z",
    "dphi_x",
    "dphi_y",
    "dphi_z",
) + ANGLE_NAMES
ERROR_STATE_SIZE = len(ERROR_STATE_NAMES)

#: Process noise per ``predict()``: standard deviations by parameter group (mm or rad).
DEFAULT_PROCESS_NOISE: dict[str, float] = {
    "translation": 40.0,
    "orientation": 0.1,
    "neck": 0.1,
    "shoulder": 0.2,
    "elbow": 0.25,
    "hip": 0.2,
    "knee": 0.3,
}

#: Initial standard deviations used by ``reset(state)`` without P.
DEFAULT_INITIAL_STD: dict[str, float] = {
    "translation": 150.0,
    "orientation": 0.5,
    "neck": 0.5,
    "shoulder": 0.5,
    "elbow": 0.5,
    "hip": 0.5,
    "knee": 0.5,
}

#: chi-square(3) 99.9 % quantile: the default per-point gate.
DEFAULT_GATE = 16.266


def group_std(values: Mapping[str, float] | None, defaults: Mapping[str, float]) -> np.ndarray:
    """(22,) error-state standard deviations from a dict of group -> std.

    Groups: ``translation`` (mm), ``orientation`` (rad) and the angle groups of
    :data:`voxmocap.body.ANGLE_GROUPS` (rad); missing groups take ``defaults``.
    """
    merged = dict(defaults)
    if values is not None:
        if not isinstance(values, Mapping):
            raise ValueError(f"expected a dict group -> std, got {type(values).__name__}")
        unknown = set(values) - set(defaults)
        if unknown:
            raise ValueError(f"unknown noise groups {sorted(unknown)}; expected {sorted(defaults)}")
        merged.update(values)
    for g, v in merged.items():
        if not np.isfinite(v) or v < 0:
            raise ValueError(f"noise group {g!r}: expected a finite non-negative std, got {v}")
    std = np.empty(ERROR_STATE_SIZE)
    std[:3] = merged["translation"]
    std[3:6] = merged["orientation"]
    std[6:] = [merged[g] for g in ANGLE_GROUPS]
    return std


def flip_covariance(model: BodyModel, P) -> np.ndarray:
    """Error-state covariance (22, 22) re-expressed for the other orientation (Sec. 7.3).

    Companion of :meth:`BodyModel.flip_state`: translation and the world-frame rotation error
    are unchanged (R0' = R0 Rz(pi) takes the same left perturbation), each angle becomes
    ``s_a * theta_{a*}``, so P' = T P T^T with T = diag(I6, signed permutation).
    """
    P = np.asarray(P, dtype=np.float64)
    if P.shape != (ERROR_STATE_SIZE, ERROR_STATE_SIZE):
        raise ValueError(f"P: expected shape (22, 22), got {P.shape}")
    mirror, sign = model.core.mirror_axes()
    T = np.zeros((ERROR_STATE_SIZE, ERROR_STATE_SIZE))
    T[:6, :6] = np.eye(6)
    T[6 + np.arange(len(mirror)), 6 + np.asarray(mirror)] = sign
    return T @ P @ T.T


def _point_sigma(sigma, name: str) -> np.ndarray:
    s = np.asarray(sigma, dtype=np.float64)
    if s.ndim == 0:
        s = np.full(len(POINT_NAMES), float(s))
    if s.shape != (len(POINT_NAMES),):
        raise ValueError(f"{name}: expected a scalar or shape (23,), got {s.shape}")
    if not np.all(np.isfinite(s)) or np.any(s <= 0):
        raise ValueError(f"{name}: expected finite positive standard deviations in mm")
    return np.ascontiguousarray(s)


@dataclass(frozen=True)
class FilterUpdate:
    """Outcome of :meth:`PoseFilter.update`.

    Attributes
    ----------
    state : (23,) posterior state, Eq. (15)
    innovation : (23, 3) mm, z - h(prior); NaN rows for invalid points
    residual : (23, 3) mm, z - h(posterior); NaN rows for invalid points
    mahalanobis : (23,) squared Mahalanobis distance of each point at the prior (NaN: invalid)
    used : (23,) bool, valid and inside the gate
    nis : float, normalised innovation squared over the used points (chi2 with nis_dof dof)
    nis_dof : int, 3 x used points
    iterations : int, Gauss-Newton iterations taken
    converged : bool
    fit_error : float, mm, Sec. 7.3 sum of distances between valid measurements and the model
    cost : float, final MAP cost
    """

    state: np.ndarray
    innovation: np.ndarray
    residual: np.ndarray
    mahalanobis: np.ndarray
    used: np.ndarray
    nis: float
    nis_dof: int
    iterations: int
    converged: bool
    fit_error: float
    cost: float


class PoseFilter:
    """Iterated EKF fitting a :class:`~voxmocap.body.BodyModel` to measured points.

    Parameters
    ----------
    model : BodyModel
    process_noise : dict, optional
        Group -> std per ``predict()`` (see :data:`DEFAULT_PROCESS_NOISE`).
    measurement_sigma : float or (23,) float
        Default per-point measurement std in mm.
    max_iterations : int
        Iterations per update (Jacobian recomputed at each).
    tolerance : (float, float)
        Convergence: (max angle step in rad, max translation step in mm).
    gate : float or None
        Squared Mahalanobis distance above which a point is ignored (None: no gating).
    damping : bool
        If a Gauss-Newton (IEKF) step would raise the MAP cost, damp it Levenberg-Marquardt
        style until it does not; False: plain IEKF steps.
    jacobian : {"analytic", "finite_difference"}
        Eq. (17)-(21), or central differences (a slower baseline and cross-check).
    """

    def __init__(
        self,
        model: BodyModel,
        process_noise: Mapping[str, float] | None = None,
        measurement_sigma=20.0,
        max_iterations: int = 10,
        tolerance: tuple[float, float] = (1e-5, 1e-2),
        gate: float | None = DEFAULT_GATE,
        damping: bool = True,
        jacobian: str = "analytic",
    ):
        if not isinstance(model, BodyModel):
            raise ValueError(f"model: expected a BodyModel, got {type(model).__name__}")
        self._model = model
        cfg = _core.FilterConfig(model.core)
        cfg.process_std = group_std(process_noise, DEFAULT_PROCESS_NOISE)
        cfg.measurement_std = _point_sigma(measurement_sigma, "measurement_sigma")
        if int(max_iterations) != max_iterations or max_iterations < 0:
            raise ValueError(f"max_iterations: expected a non-negative int, got {max_iterations!r}")
        cfg.max_iterations = int(max_iterations)
        tol_angle, tol_mm = (float(t) for t in tolerance)
        cfg.tolerance_angle, cfg.tolerance_translation = tol_angle, tol_mm
        if gate is not None and not (np.isfinite(gate) and gate > 0):
            raise ValueError(f"gate: expected a positive threshold or None, got {gate!r}")
        cfg.gate_chi2 = 0.0 if gate is None else float(gate)
        cfg.max_damping_steps = 8 if damping else 0
        if jacobian not in ("analytic", "finite_difference"):
            raise ValueError(
                f"jacobian: expected 'analytic' or 'finite_difference', got {jacobian!r}"
            )
        cfg.finite_difference_jacobian = jacobian == "finite_difference"
        self._core = _core.PoseFilterCore(model.core, cfg)
        # With keep_prior, update() keeps the (state, covariance) it started from in last_prior
        # (the tracker's records for the offline smoother, voxmocap.smooth).
        self.keep_prior = False
        self.last_prior: tuple[np.ndarray, np.ndarray] | None = None

    @property
    def model(self) -> BodyModel:
        return self._model

    @property
    def orientation(self) -> int:
        """Sec. 7.3 limit assignment; setting it switches the limits and clamps the state."""
        return self._core.orientation

    @orientation.setter
    def orientation(self, value: int) -> None:
        if value not in (1, -1):
            raise ValueError(f"orientation: expected +1 or -1, got {value!r}")
        self._core.orientation = int(value)
        self._model = self._model.with_orientation(int(value))

    def flip_orientation(self) -> None:
        """Switch to the other Sec. 7.3 orientation keeping the same body estimate: the state
        via :meth:`BodyModel.flip_state`, the covariance via :func:`flip_covariance`."""
        x, P = self.state, self.covariance
        model = self._model
        self.orientation = -model.orientation
        self._core.reset(model.flip_state(x), np.ascontiguousarray(flip_covariance(model, P)))

    @property
    def state(self) -> np.ndarray:
        """(23,) current state (omega0 unit, theta0 in [0, pi])."""
        return self._core.state

    @property
    def rotation(self) -> np.ndarray:
        """(3, 3) current torso rotation R0."""
        return self._core.rotation

    @property
    def covariance(self) -> np.ndarray:
        """(22, 22) error-state covariance, order :data:`ERROR_STATE_NAMES`."""
        return self._core.covariance

    @property
    def process_std(self) -> np.ndarray:
        """(22,) standard deviations added per :meth:`predict` (mm, rad)."""
        return np.array(self._core.config.process_std)

    @process_std.setter
    def process_std(self, std) -> None:
        std = np.asarray(std, dtype=np.float64)
        if std.shape != (ERROR_STATE_SIZE,):
            raise ValueError(f"process_std: expected shape (22,), got {std.shape}")
        if not np.all(np.isfinite(std)) or np.any(std < 0):
            raise ValueError("process_std: expected finite non-negative standard deviations")
        cfg = self._core.config
        cfg.process_std = std
        self._core.config = cfg

    def reset(self, state, P=None) -> None:
        """Set the mean (clamped to the limits) and the error-state covariance.

        Parameters
        ----------
        state : (23,) Eq. (15)
        P : None, (22,) standard deviations, a dict group -> std, or a (22, 22) SPD matrix
        """
        x = _as_state(state)
        if P is None or isinstance(P, Mapping):
            cov = np.diag(group_std(P, DEFAULT_INITIAL_STD) ** 2)
        else:
            cov = np.asarray(P, dtype=np.float64)
            if cov.shape == (ERROR_STATE_SIZE,):
                if not np.all(np.isfinite(cov)) or np.any(cov <= 0):
                    raise ValueError("P: expected positive finite standard deviations")
                cov = np.diag(cov**2)
            elif cov.shape != (ERROR_STATE_SIZE, ERROR_STATE_SIZE):
                raise ValueError(f"P: expected shape (22,) or (22, 22), got {cov.shape}")
        self._core.reset(x, np.ascontiguousarray(cov))

    def predict(self) -> None:
        """Identity state transition: the mean stays, P grows by the process noise."""
        self._core.predict()

    def update(self, z, valid=None, sigma=None) -> FilterUpdate:
        """Fit the model to measured points.

        Parameters
        ----------
        z : (23, 3) float, mm, world frame, Table 2 order; rows of invalid points may be NaN
        valid : (23,) bool, optional (default: all finite rows)
        sigma : float or (23,) float, mm, optional per-point std (default: the filter's)

        Returns
        -------
        FilterUpdate
        """
        z = np.asarray(z, dtype=np.float64)
        if z.shape != (len(POINT_NAMES), 3):
            raise ValueError(f"z: expected shape (23, 3), got {z.shape}")
        if valid is None:
            valid = np.all(np.isfinite(z), axis=1)
        else:
            valid = np.asarray(valid)
            if valid.shape != (len(POINT_NAMES),):
                raise ValueError(f"valid: expected shape (23,), got {valid.shape}")
            if valid.dtype != np.bool_:
                raise ValueError(f"valid: expected a bool array, got dtype {valid.dtype}")
            if not np.all(np.isfinite(z[valid])):
                raise ValueError("z: points marked valid contain NaN or infinite values")
        s = np.empty(0) if sigma is None else _point_sigma(sigma, "sigma")
        if self.keep_prior:
            self.last_prior = (self._core.state, self._core.covariance)
        r = self._core.update(np.ascontiguousarray(z), np.ascontiguousarray(valid), s)
        return FilterUpdate(
            state=np.array(r.state),
            innovation=np.array(r.innovation),
            residual=np.array(r.residual),
            mahalanobis=np.array(r.mahalanobis),
            used=np.array(r.used),
            nis=float(r.nis),
            nis_dof=int(r.nis_dof),
            iterations=int(r.iterations),
            converged=bool(r.converged),
            fit_error=float(r.fit_error),
            cost=float(r.cost),
        )


__all__ = [
    "DEFAULT_GATE",
    "DEFAULT_INITIAL_STD",
    "DEFAULT_PROCESS_NOISE",
    "ERROR_STATE_NAMES",
    "ERROR_STATE_SIZE",
    "FilterUpdate",
    "flip_covariance",
    "PoseFilter",
    "STATE_SIZE",
    "group_std",
]
