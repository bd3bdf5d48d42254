"""Twist-based articulated body model (Mikić et al. 2003, Sec. 5).

The skeleton (parts, joints, the sixteen rotation axes, limits, measurement points) is a table
of data in the C++ core (``cpp/src/body_model.cpp``, ``mikic_skeleton``); this module exposes it
with the names other parts of voxmocap use.

Frames and conventions
----------------------
Torso frame: origin at the torso centroid, x forward, y to the person's left, z up. In the
reference configuration (all angles zero) the arms point straight out to the sides (left arm
along +y, right along -y) and the legs hang straight down. Positive angles are anatomical
flexion directions (hip flexion swings the thigh forward, knee flexion bends the calf back,
elbow flexion bends the forearm forward). ``orientation=-1`` is the Sec. 7.3 alternative in
which the model's y axis points to the person's right; the ranges of angles about y- and
z-directed axes (knees, elbows, hip flexion, ...) flip sign.

State, Eq. (15): ``[t0 (3, mm), omega0 (3), theta0 (rad), theta1 .. theta16 (rad)]`` with the
torso rotation ``R0 = exp(theta0 * hat(omega0))`` (Eq. 9).
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping

import numpy as np

from . import _core

PART_NAMES: tuple[str, ...] = tuple(_core.BODY_PART_NAMES)
"""Body parts in Fig. 17 order (0 torso, 1 head, 2/3 upper arm L/R, ...)."""
POINT_NAMES: tuple[str, ...] = tuple(_core.BODY_POINT_NAMES)
"""The 23 measurement points p0..p22 of Table 2."""
ANGLE_NAMES: tuple[str, ...] = tuple(_core.BODY_ANGLE_NAMES)
"""Anatomical names of theta1..theta16 (Table 1 numbering)."""
JOINT_NAMES: tuple[str, ...] = tuple(_core.BODY_JOINT_NAMES)
"""Joints (axis locations) of the skeleton."""
ANGLE_GROUPS: tuple[str, ...] = tuple(_core.BODY_ANGLE_GROUPS)
"""Process-noise group of each of theta1..theta16 (neck, shoulder, elbow, hip, knee)."""
AXIS_OMEGA: np.ndarray = np.asarray(_core.BODY_AXIS_OMEGA)
"""(16, 3) unit axis of each theta in the reference configuration, torso frame."""
AXIS_LIMITS_DEG: np.ndarray = np.asarray(_core.BODY_AXIS_LIMITS_DEG)
"""(16, 2) [lower, upper] limits in degrees for orientation +1."""

STATE_SIZE = 7 + len(ANGLE_NAMES)
STATE_NAMES: tuple[str, ...] = (
    "t0_x",
    "t0_y",
    "t0_z",
    "omega0_x",
    "omega0_y",
    "omega0_z",
    "theta0",
) + ANGLE_NAMES
KNEE_FLEXION: tuple[int, ...] = tuple(STATE_NAMES.index(f"knee_flexion_{s}") for s in "lr")
"""State indices of the left and right knee flexion (theta15, theta16)."""
HIP_FLEXION: tuple[int, ...] = tuple(STATE_NAMES.index(f"hip_flexion_{s}") for s in "lr")
"""State indices of the left and right hip flexion."""

_TORSO_KEYS = ("length", "width", "depth")
_LIMB_KEYS = ("length", "radius")


def default_dimensions(height_mm: float = 1750.0) -> dict[str, dict[str, float]]:
    """Sensible adult body-part dimensions for a standing height.

    Parameters
    ----------
    height_mm : float
        Standing height in mm.

    Returns
    -------
    dict
        ``{"torso": {"length", "width", "depth"}, "<part>": {"length", "radius"}, ...}``, full
        sizes in mm (the torso's z, y, x extents; a limb's length and radius).
    """
    height_mm = float(height_mm)
    if not np.isfinite(height_mm) or height_mm <= 0:
        raise ValueError(f"height_mm: expected a positive finite height in mm, got {height_mm}")
    torso, lengths, radii = _core.body_default_dimensions(height_mm)
    dims = {"torso": {"length": torso[2], "width": torso[1], "depth": torso[0]}}
    for k, name in enumerate(PART_NAMES[1:], start=1):
        dims[name] = {"length": lengths[k], "radius": radii[k]}
    return {p: {k: float(v) for k, v in d.items()} for p, d in dims.items()}


def _dims_to_arrays(dimensions: Mapping) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    if not isinstance(dimensions, Mapping):
        kind = type(dimensions).__name__
        raise ValueError(f"dimensions: expected a dict part -> sizes, got {kind}")
    missing = [p for p in PART_NAMES if p not in dimensions]
    unknown = [p for p in dimensions if p not in PART_NAMES]
    if missing or unknown:
        raise ValueError(f"dimensions: missing parts {missing}, unknown parts {unknown}")

    def size(part: str, key: str) -> float:
        entry = dimensions[part]
        if not isinstance(entry, Mapping) or key not in entry:
            raise ValueError(f"dimensions[{part!r}]: expected a dict with key {key!r}")
        try:
            v = float(entry[key])
        except (TypeError, ValueError):
            raise ValueError(f"dimensions[{part!r}][{key!r}]: expected a number") from None
        if not np.isfinite(v) or v <= 0:
            raise ValueError(
                f"dimensions[{part!r}][{key!r}]: expected a positive size (mm), got {v}"
            )
        return v

    torso = np.array([size("torso", "depth"), size("torso", "width"), size("torso", "length")])
    lengths = np.empty(len(PART_NAMES))
    radii = np.empty(len(PART_NAMES))
    lengths[0] = torso[2]
    radii[0] = 0.25 * (torso[0] + torso[1])
    for k, part in enumerate(PART_NAMES[1:], start=1):
        lengths[k] = size(part, "length")
        radii[k] = size(part, "radius")
    return torso, lengths, radii


def _as_array(a, shape: tuple[int | None, ...], name: str) -> np.ndarray:
    if (
        type(a) is np.ndarray
        and a.shape == shape
        and a.dtype == np.float64
        and a.flags.c_contiguous
    ):
        # A state or rotation as the tracker passes them (~30 a frame): the same array the
        # general path returns, without its conversions.
        if not np.isfinite(a).all():
            raise ValueError(f"{name}: contains NaN or infinite values")
        return a
    arr = np.asarray(a, dtype=np.float64)
    if arr.ndim != len(shape) or any(
        s is not None and s != n for s, n in zip(shape, arr.shape, strict=True)
    ):
        want = ", ".join("N" if s is None else str(s) for s in shape)
        want = f"({want},)" if len(shape) == 1 else f"({want})"
        raise ValueError(f"{name}: expected shape {want}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: contains NaN or infinite values")
    return np.ascontiguousarray(arr)


def _as_state(state) -> np.ndarray:
    return _as_array(state, (STATE_SIZE,), "state")


def _orthonormal(m: list) -> bool:
    """Whether the rows of the 3×3 ``m`` (nested lists) are orthonormal with det > 0 well
    inside the tolerances of every check downstream: scipy's ``from_matrix`` skips its SVD
    when ``np.isclose(R @ R.T, I, atol=1e-12)`` (its default rtol 1e-5 on the diagonal);
    half those bounds leave room for any summation order of the Gramian's three products."""
    for a in range(3):
        for b in range(a, 3):
            g = m[a][0] * m[b][0] + m[a][1] * m[b][1] + m[a][2] * m[b][2]
            if not (abs(g - 1.0) <= 0.5e-5 if a == b else abs(g) <= 0.5e-12):
                return False
    det = (
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
        - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
        + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    )
    return det > 0.5


def _rotvec_from_matrix(R: np.ndarray) -> np.ndarray:
    """``Rotation.from_matrix(R).as_rotvec()`` for an orthonormal R (3, 3), bitwise: the
    same operations in the same order as scipy's Cython code (quaternion from the largest of
    the trace and the diagonal, normalised, canonical sign, 2 atan2), in Python floats, at a
    twentieth of its ~100 µs per call (the tracker converts a few rotations a frame). Any
    other R goes to scipy itself (which orthogonalises it by SVD first)."""
    R = np.asarray(R, dtype=float)
    m = R.tolist()
    if R.shape != (3, 3) or not _orthonormal(m):
        from scipy.spatial.transform import Rotation

        return Rotation.from_matrix(R).as_rotvec()
    d = (m[0][0], m[1][1], m[2][2], m[0][0] + m[1][1] + m[2][2])
    choice = 0
    for c in (1, 2, 3):
        if d[c] > d[choice]:
            choice = c
    q = [0.0, 0.0, 0.0, 0.0]
    if choice != 3:
        i = choice
        j = (i + 1) % 3
        k = (j + 1) % 3
        q[i] = 1 - d[3] + 2 * m[i][i]
        q[j] = m[j][i] + m[i][j]
        q[k] = m[k][i] + m[i][k]
        q[3] = m[k][j] - m[j][k]
    else:
        q = [m[2][1] - m[1][2], m[0][2] - m[2][0], m[1][0] - m[0][1], 1 + d[3]]
    norm = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    q = [q[0] / norm, q[1] / norm, q[2] / norm, q[3] / norm]
    if (
        q[3] < 0
        or (q[3] == 0 and q[0] < 0)
        or (q[3] == 0 and q[0] == 0 and q[1] < 0)
        or (q[3] == 0 and q[0] == 0 and q[1] == 0 and q[2] < 0)
    ):
        q = [-q[0], -q[1], -q[2], -q[3]]
    angle = 2 * math.atan2(math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2]), q[3])
    if angle <= 1e-3:  # scipy's Taylor series
        a2 = angle * angle
        scale = 2 + a2 / 12 + 7 * a2 * a2 / 2880
    else:
        scale = angle / math.sin(angle / 2)
    return np.array([scale * q[0], scale * q[1], scale * q[2]])


def _matrix_from_rotvec(phi: np.ndarray) -> np.ndarray:
    """``Rotation.from_rotvec(phi).as_matrix()`` for phi (3,), bitwise (scipy's
    Cython operations in the same order, Python floats; see :func:`_rotvec_from_matrix`)."""
    phi = np.asarray(phi, dtype=float)
    if phi.shape != (3,):
        from scipy.spatial.transform import Rotation

        return Rotation.from_rotvec(phi).as_matrix()
    v0, v1, v2 = phi.tolist()
    angle = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
    if not math.isfinite(angle):
        from scipy.spatial.transform import Rotation

        return Rotation.from_rotvec(phi).as_matrix()
    if angle <= 1e-3:  # scipy's Taylor series
        a2 = angle * angle
        scale = 0.5 - a2 / 48 + a2 * a2 / 3840
    else:
        scale = math.sin(angle / 2) / angle
    x, y, z, w = scale * v0, scale * v1, scale * v2, math.cos(angle / 2)
    x2, y2, z2, w2 = x * x, y * y, z * z, w * w
    xy, zw, xz, yw, yz, xw = x * y, z * w, x * z, y * w, y * z, x * w
    return np.array(
        [
            [x2 - y2 - z2 + w2, 2 * (xy - zw), 2 * (xz + yw)],
            [2 * (xy + zw), -x2 + y2 - z2 + w2, 2 * (yz - xw)],
            [2 * (xz - yw), 2 * (yz + xw), -x2 - y2 + z2 + w2],
        ]
    )


def rotation_to_axis_angle(R) -> tuple[np.ndarray, float]:
    """Unit axis omega0 (3,) and angle theta0 in [0, pi] of a rotation matrix (3, 3)."""
    R = _as_array(R, (3, 3), "R0")
    # An R that passes _orthonormal passes these checks too (far inside their tolerances).
    if not _orthonormal(R.tolist()) and (
        not np.allclose(R @ R.T, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0
    ):
        raise ValueError("R0: expected a rotation matrix (orthonormal, det +1)")
    phi = _rotvec_from_matrix(R)
    theta = float(np.linalg.norm(phi))
    axis = phi / theta if theta > 1e-12 else np.array([0.0, 0.0, 1.0])
    return axis, theta


def axis_angle_to_rotation(omega, theta: float) -> np.ndarray:
    """Eq. (9): rotation matrix exp(theta * hat(omega)) (omega need not be unit)."""
    phi = float(theta) * _as_array(omega, (3,), "omega0")
    return _matrix_from_rotvec(phi)


def make_state(t0, rotation=None, angles=None) -> np.ndarray:
    """Build a state vector, Eq. (15).

    Parameters
    ----------
    t0 : (3,) float, mm
        Torso centroid, world frame.
    rotation : (3, 3) rotation matrix R0, or a pair (omega0 (3,), theta0), or None (identity)
    angles : (16,) float, rad, or None (all zero, the reference configuration)

    Returns
    -------
    state : (23,) float64
        ``[t0, omega0, theta0, theta1..theta16]``; omega0 is a unit vector.
    """
    t0 = _as_array(t0, (3,), "t0")
    if rotation is None:
        omega, theta = np.array([0.0, 0.0, 1.0]), 0.0
    elif isinstance(rotation, tuple | list) and len(rotation) == 2:
        omega = _as_array(rotation[0], (3,), "omega0")
        theta = float(rotation[1])
        if not np.isfinite(theta):
            raise ValueError("theta0: expected a finite angle")
        norm = np.linalg.norm(omega)
        if norm == 0:
            raise ValueError("omega0: expected a non-zero axis")
        omega, theta = omega / norm, theta * norm
    else:
        omega, theta = rotation_to_axis_angle(rotation)
    n = len(ANGLE_NAMES)
    angles = np.zeros(n) if angles is None else _as_array(angles, (n,), "angles")
    return np.concatenate([t0, omega, [theta], angles])


class BodyModel:
    """The articulated body model of Sec. 5 with fixed dimensions.

    Parameters
    ----------
    dimensions : dict, optional
        Part -> sizes in mm (see :func:`default_dimensions`); default: a 1750 mm adult.
    orientation : {+1, -1}
        +1: the model's y axis points to the person's left; -1: to the right (Sec. 7.3; the
        ranges of the angles about y- and z-directed axes, e.g. the knees, flip).
    """

    def __init__(self, dimensions: Mapping | None = None, orientation: int = 1):
        if orientation not in (1, -1):
            raise ValueError(f"orientation: expected +1 or -1, got {orientation!r}")
        dims = default_dimensions() if dimensions is None else dimensions
        torso, lengths, radii = _dims_to_arrays(dims)
        self._dimensions = {p: {k: float(v) for k, v in dims[p].items()} for p in PART_NAMES}
        self._core = _core.BodyModelCore(torso, lengths, radii, int(orientation))

    @classmethod
    def _from_core(cls, core, dimensions) -> BodyModel:
        self = cls.__new__(cls)
        self._core = core
        self._dimensions = copy.deepcopy(dimensions)
        return self

    # -- description ---------------------------------------------------------------------------
    @property
    def core(self):
        """The underlying ``_core.BodyModelCore`` (for the filter and benchmarks)."""
        return self._core

    @property
    def dimensions(self) -> dict[str, dict[str, float]]:
        """Part dimensions in mm (a copy)."""
        return copy.deepcopy(self._dimensions)

    @property
    def dimensions_view(self) -> dict[str, dict[str, float]]:
        """The part dimensions without the deep copy of ``dimensions``, for the per-frame
        stages that only read them (labeling, limb search: three copies a frame). Read only."""
        return self._dimensions

    @property
    def orientation(self) -> int:
        return self._core.orientation

    @property
    def lower(self) -> np.ndarray:
        """(16,) lower joint limits in rad for this orientation."""
        return self._core.lower

    @property
    def upper(self) -> np.ndarray:
        """(16,) upper joint limits in rad for this orientation."""
        return self._core.upper

    def with_orientation(self, orientation: int) -> BodyModel:
        """The same body with the other (or the same) Sec. 7.3 limit assignment."""
        if orientation not in (1, -1):
            raise ValueError(f"orientation: expected +1 or -1, got {orientation!r}")
        return BodyModel._from_core(self._core.with_orientation(int(orientation)), self._dimensions)

    def flip_state(self, state) -> np.ndarray:
        """The same body configuration expressed with the other orientation (Sec. 7.3).

        The torso frame turns by 180° about its z axis (R0' = R0 Rz(pi)) and every angle maps to
        ``s_a * theta_{a*}`` (a* its left/right mirror axis). The model points are the same set
        with left and right labels exchanged. Apply it to states of ``self``; the result belongs
        to ``self.with_orientation(-self.orientation)``.
        """
        x = _as_state(state)
        mirror, sign = self._core.mirror_axes()
        R0 = axis_angle_to_rotation(x[3:6], x[6]) @ np.diag([-1.0, -1.0, 1.0])
        angles = np.asarray(sign, dtype=float) * x[7:][np.asarray(mirror)]
        return make_state(x[:3], R0, angles)

    def joint_positions(self) -> dict[str, np.ndarray]:
        """Joint positions (mm) in the torso frame, reference configuration."""
        return dict(zip(JOINT_NAMES, self._core.joint_positions(), strict=True))

    def reference_points(self) -> np.ndarray:
        """(23, 3) measurement points in the torso frame, reference configuration (mm)."""
        return self._core.point_reference()

    def clamp(self, state) -> np.ndarray:
        """State with theta1..theta16 clamped to the joint limits."""
        x = _as_state(state).copy()
        x[7:] = np.clip(x[7:], self.lower, self.upper)
        return x

    def within_limits(self, state, tol: float = 0.0) -> bool:
        x = _as_state(state)
        return bool(np.all(x[7:] >= self.lower - tol) and np.all(x[7:] <= self.upper + tol))

    # -- kinematics ----------------------------------------------------------------------------
    def points(self, state) -> np.ndarray:
        """Eq. (13): the 23 measurement points.

        Parameters
        ----------
        state : (23,) float64

        Returns
        -------
        points : (23, 3) float64, mm, world frame (Table 2 order, :data:`POINT_NAMES`)
        """
        return self._core.points(_as_state(state))

    def jacobian(self, state) -> np.ndarray:
        """Eq. (17)-(21): d points / d state, (69, 23); row 3 i + c is coordinate c of point i."""
        return self._core.jacobian(_as_state(state))

    def part_poses(self, state) -> np.ndarray:
        """(10, 4, 4) world transform of each part's local frame (origin at its centroid,
        local z along its long axis away from the parent joint; torso: the torso frame)."""
        return self._core.part_poses(_as_state(state))

    def points_on_part(self, part_index, local_points, state) -> np.ndarray:
        """World positions (N, 3) mm of points given (N, 3) mm in a part's local frame.

        ``part_index`` is an index into :data:`PART_NAMES` or a part name.
        """
        if isinstance(part_index, str):
            if part_index not in PART_NAMES:
                raise ValueError(f"part_index: unknown part {part_index!r}, expected {PART_NAMES}")
            part_index = PART_NAMES.index(part_index)
        if not isinstance(part_index, int | np.integer) or not 0 <= part_index < len(PART_NAMES):
            raise ValueError(f"part_index: expected 0..{len(PART_NAMES) - 1}, got {part_index!r}")
        local = _as_array(local_points, (None, 3), "local_points")
        return self._core.points_on_part(int(part_index), local, _as_state(state))

    def __repr__(self) -> str:
        h = sum(self._dimensions[p]["length"] for p in ("torso", "head", "thigh_l", "calf_l"))
        return f"BodyModel(height≈{h:.0f} mm, orientation={self.orientation:+d})"


def random_angles(model: BodyModel, rng: np.random.Generator, margin: float = 0.0) -> np.ndarray:
    """(16,) uniformly random joint angles within the model's limits shrunk by `margin` rad."""
    lo, hi = model.lower + margin, model.upper - margin
    return rng.uniform(lo, hi)


__all__ = [
    "ANGLE_GROUPS",
    "ANGLE_NAMES",
    "AXIS_LIMITS_DEG",
    "AXIS_OMEGA",
    "JOINT_NAMES",
    "HIP_FLEXION",
    "KNEE_FLEXION",
    "PART_NAMES",
    "POINT_NAMES",
    "STATE_NAMES",
    "STATE_SIZE",
    "BodyModel",
    "axis_angle_to_rotation",
    "default_dimensions",
    "make_state",
    "random_angles",
    "rotation_to_axis_angle",
]
