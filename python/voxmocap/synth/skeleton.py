"""Posing the synthetic subject: rigid segments moved by world rotations about their pivots.

A motion gives, per frame, the world position of the pelvis pivot and the world rotation of
every segment (relative to the reference configuration). Forward kinematics puts each pivot at
its parent's pivot plus the parent-rotated reference offset, so the subject's bone lengths are
kept whatever the motion; primitives and measurement points then move rigidly with their
segment: ``p_world = R_world_seg @ (p_ref - pivot_ref) + pivot_world``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .subjects import SEGMENT_PARENT, SEGMENTS, Skeleton, Surface

SEGMENT_INDEX = {name: i for i, name in enumerate(SEGMENTS)}
_PARENT_INDEX = np.array(
    [-1 if SEGMENT_PARENT[s] is None else SEGMENT_INDEX[SEGMENT_PARENT[s]] for s in SEGMENTS]
)


@dataclass
class Motion:
    """A motion of the synthetic skeleton sampled at the capture times.

    Attributes
    ----------
    times : (F,) float64, s
    root : (F, 3) float64, mm, world position of the pelvis pivot (mid-hip)
    rotations : (F, S, 3, 3) float64, world rotation of each of the S = len(SEGMENTS)
        segments relative to the reference configuration (R_world_segment)
    states : (F, 23) float64 or None, the tracker's state (Eq. 15) when the motion is
        expressible in the tracker's model
    pivots : (F, S, 3) float64 or None, mm; when given (motions defined in the tracker's
        state) they replace the forward kinematics of ``pivots_world``
    points : (F, 23, 3) float64 or None, mm; the measurement points when the motion
        defines them (``BodyModel.points`` of the states)
    name : str
    """

    times: np.ndarray
    root: np.ndarray
    rotations: np.ndarray
    states: np.ndarray | None = None
    pivots: np.ndarray | None = None
    points: np.ndarray | None = None
    name: str = ""

    @property
    def n_frames(self) -> int:
        return len(self.times)


def pivots_world(skeleton: Skeleton, root: np.ndarray, rotations: np.ndarray) -> np.ndarray:
    """Forward kinematics of the segment pivots.

    Parameters
    ----------
    skeleton : the subject's reference skeleton
    root : (F, 3) mm, pelvis pivot in the world
    rotations : (F, S, 3, 3) R_world_segment

    Returns
    -------
    (F, S, 3) float64, mm, world position of every segment pivot.
    """
    root = np.asarray(root, float)
    F = root.shape[0]
    out = np.empty((F, len(SEGMENTS), 3))
    ref = np.array([skeleton.pivots[s] for s in SEGMENTS])
    for i, parent in enumerate(_PARENT_INDEX):  # parents come first in SEGMENTS
        if parent < 0:
            out[:, i] = root
        else:
            offset = ref[i] - ref[parent]
            out[:, i] = out[:, parent] + rotations[:, parent] @ offset
    return out


def motion_pivots(skeleton: Skeleton, motion: Motion) -> np.ndarray:
    """(F, S, 3) world pivots of the motion (its own, or by forward kinematics)."""
    if motion.pivots is not None:
        return motion.pivots
    return pivots_world(skeleton, motion.root, motion.rotations)


def pose_surface(
    surface: Surface, skeleton: Skeleton, rotations: np.ndarray, pivots: np.ndarray
) -> np.ndarray:
    """World primitives of one frame.

    Parameters
    ----------
    rotations : (S, 3, 3) R_world_segment of the frame
    pivots : (S, 3) mm world pivots of the frame

    Returns
    -------
    (P, PRIMITIVE_COLS) float64 rows for the ray caster.
    """
    rows = surface.rows.copy()
    for k, seg in enumerate(surface.segment):
        i = SEGMENT_INDEX[seg]
        R, p, p_ref = rotations[i], pivots[i], skeleton.pivots[seg]
        rows[k, 1:4] = R @ (rows[k, 1:4] - p_ref) + p
        if rows[k, 0] == 0:  # ellipsoid: semi-axes stay, its axes turn
            rows[k, 9:18] = (R @ rows[k, 9:18].reshape(3, 3)).reshape(9)
        else:  # round cone: both end centres move
            rows[k, 4:7] = R @ (rows[k, 4:7] - p_ref) + p
    return rows


def pose_points(skeleton: Skeleton, rotations: np.ndarray, pivots: np.ndarray) -> np.ndarray:
    """(23, 3) world measurement points of one frame (Table 2 order), mm."""
    out = np.empty_like(skeleton.points)
    for j, seg in enumerate(skeleton.point_segment):
        i = SEGMENT_INDEX[seg]
        out[j] = rotations[i] @ (skeleton.points[j] - skeleton.pivots[seg]) + pivots[i]
    return out


def rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Smallest rotation taking direction ``a`` to direction ``b`` ((3,) each) as (3, 3)."""
    a = np.asarray(a, float) / np.linalg.norm(a)
    b = np.asarray(b, float) / np.linalg.norm(b)
    v = np.cross(a, b)
    c = float(np.dot(a, b))
    s = np.linalg.norm(v)
    if s < 1e-12:
        if c > 0:
            return np.eye(3)
        # Opposite: half a turn about any axis perpendicular to a.
        axis = np.cross(a, [1.0, 0.0, 0.0])
        if np.linalg.norm(axis) < 1e-6:
            axis = np.cross(a, [0.0, 1.0, 0.0])
        axis /= np.linalg.norm(axis)
        return 2.0 * np.outer(axis, axis) - np.eye(3)
    vx = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + vx + vx @ vx * ((1 - c) / s**2)


def lowest_z(rows: np.ndarray) -> float:
    """Lowest world z of a set of posed primitives (mm)."""
    cones = rows[:, 0] == 1
    z = np.inf
    if cones.any():
        c = rows[cones]
        z = min(z, float(np.min(np.minimum(c[:, 3] - c[:, 7], c[:, 6] - c[:, 8]))))
    if (~cones).any():
        e = rows[~cones]
        R = e[:, 9:18].reshape(-1, 3, 3)
        half = np.sqrt(np.sum((R[:, 2, :] * e[:, 4:7]) ** 2, axis=1))
        z = min(z, float(np.min(e[:, 3] - half)))
    return z
