"""Limb search: each limb's joint angles placed where the voxels say, independent of the
prediction.

Sec. 6.2 labels the limb voxels from the predicted pose, so a limb that the prediction has in
the wrong place (a fast swing, a first fit that settled in a wrong minimum: an arm held out
read as an arm at the side with the humerus turned) is labeled from the wrong place, fitted
there, and predicted there again. This module scores a limb configuration directly against the
occupancy of the frame, with the torso, head and other limbs held where the estimate has them:

    score = voxels covered by the limb's two parts (not inside torso, head or other limbs)
            - empty_weight * (voxel volume of the limb's axis samples with no voxel near)
            - torso_weight * (voxel volume of its axis samples inside torso, head, other limbs)

and searches the limb's angles over a grid within the joint limits: the upper part's direction
first (shoulder or hip), then the lower part's angles (humeral rotation and elbow, or knee)
under the best few directions. The tracker uses it when a limb fits its own
measurements badly; the found angles re-seed the labeling and the filter for that limb.
Units: mm, radians; world frame z up.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import _core
from .body import PART_NAMES, BodyModel
from .labeling import LIMBS

__all__ = ["LIMB_ANGLES", "LimbSearchParams", "VoxelEvidence", "search_limb", "limb_score"]

# The angles (theta index, 0-based) that direct each limb's upper part, and its lower part's.
_LIMB_AXES = {
    "arm_l": ((2, 4), (6, 8)),
    "arm_r": ((3, 5), (7, 9)),
    "leg_l": ((10, 12), (14,)),
    "leg_r": ((11, 13), (15,)),
}
# limb -> (upper part, lower part, joint point, middle point, end point, upper angles, lower
# angles): the labeling's limb table (Table 2 / Fig. 17 order) with the angles added.
LIMB_ANGLES = {name: (*parts, *_LIMB_AXES[name]) for name, *parts in LIMBS}
_PART_KEYS = PART_NAMES  # Fig. 17 order


@dataclass(frozen=True)
class LimbSearchParams:
    """Weights and search grid of :func:`search_limb`.

    empty_weight, torso_weight : penalties per voxel volume of axis samples in empty space and
        inside the model's torso, head or another limb.
    grid : steps per angle over its range (between the joint limits).
    keep : upper-part directions kept for the lower part's search.
    stay_weight : score lost per radian of the limb's angles away from the searched-from
        state (of equally good configurations, e.g. a straight arm's humeral rotation, the
        nearest wins).
    torso_shrink : the torso ellipse of the penalty, as a fraction of the torso's half width
        and depth (the arms rest against its side).
    torso_margin : voxels within this many voxel edges outside the torso's ellipse are the
        torso's too (the hull's excess around it), not evidence for a limb.
    """

    empty_weight: float = 2.0
    torso_weight: float = 2.0
    grid: int = 13
    keep: int = 3
    stay_weight: float = 30.0
    torso_shrink: float = 0.8
    torso_margin: float = 1.0


class VoxelEvidence:
    """One frame's voxels as a dense occupancy array, for fast point queries.

    Parameters
    ----------
    indices : (M, 3) int voxel indices; origin : (3,) mm; voxel_size : mm
    """

    def __init__(self, indices, origin, voxel_size: float):
        idx = np.asarray(indices, dtype=np.int64).reshape(-1, 3)
        if len(idx) == 0:
            raise ValueError("voxels: no voxels to search against")
        self.voxel_size = float(voxel_size)
        # ``origin`` is the centre of voxel (0, 0, 0), as for VoxelSet and OccupancyGrid; the
        # C++ lookup takes the corner of that voxel.
        self.origin = np.asarray(origin, dtype=float).reshape(3)
        self.corner = self.origin - 0.5 * self.voxel_size
        self.lo = idx.min(axis=0) - 1
        shape = idx.max(axis=0) - self.lo + 2
        self.occ = np.zeros(shape, bool)
        k = idx - self.lo
        self.occ[k[:, 0], k[:, 1], k[:, 2]] = True
        # Thin parts (forearms, hands: 25-30 mm radius at 25 mm voxels) come out of the carving
        # in pieces under calibration error; an axis sample next to a voxel is not "empty".
        self.near = _dilate_3x3x3(self.occ).view(np.uint8)
        self.centers = self.origin + idx * self.voxel_size

    @classmethod
    def of(cls, voxels) -> VoxelEvidence:
        """From a VoxelSet-like object (``indices``, ``origin``, ``voxel_size``)."""
        return cls(voxels.indices, voxels.origin, voxels.voxel_size)


def _dilate_3x3x3(occ: np.ndarray) -> np.ndarray:
    """Binary dilation by the 3×3×3 cube (outside counts as empty), one axis at a time: the
    cube is separable, and three passes of shifted ORs cost a fraction of a generic
    dilation."""
    out = occ.copy()
    for axis in range(3):
        src = out.copy()
        lead = [slice(None)] * 3
        lag = [slice(None)] * 3
        lead[axis], lag[axis] = slice(1, None), slice(None, -1)
        out[tuple(lead)] |= src[tuple(lag)]
        out[tuple(lag)] |= src[tuple(lead)]
    return out


def _box_mask(p: np.ndarray, a: np.ndarray, b: np.ndarray, r: float) -> np.ndarray:
    """(N,) bool: the points inside the box of segment a-b widened by r (and 1 um for
    rounding), a superset of those within r of the segment."""
    lo, hi = np.minimum(a, b) - (r + 1e-3), np.maximum(a, b) + (r + 1e-3)
    x, y, z = p[:, 0], p[:, 1], p[:, 2]
    return (x >= lo[0]) & (x <= hi[0]) & (y >= lo[1]) & (y <= hi[1]) & (z >= lo[2]) & (z <= hi[2])


def _in_box(p: np.ndarray, a: np.ndarray, b: np.ndarray, r: float) -> np.ndarray:
    return p[_box_mask(p, a, b, r)]


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    t = np.clip((p - a) @ ab / max(float(ab @ ab), 1e-9), 0.0, 1.0)
    return np.linalg.norm(p - (a + t[:, None] * ab), axis=1)


def _call(evidence: VoxelEvidence, model: BodyModel, state, limb: str, p: LimbSearchParams,
          search: bool, candidates=()) -> tuple[np.ndarray, float, float]:  # fmt: skip
    """The voxels the limb may explain and what it may not run through, from ``state``; then
    the C++ search (or score) of ``voxmocap._core.search_limb``, and the scores of the
    ``candidates`` (states that differ from ``state`` in this limb's angles only: the same
    voxels and obstacles)."""
    if limb not in LIMB_ANGLES:
        raise ValueError(f"limb: expected one of {sorted(LIMB_ANGLES)}, got {limb!r}")
    upper, lower, joint, middle, end, up_axes, lo_axes = LIMB_ANGLES[limb]
    x = np.asarray(state, dtype=float).reshape(-1)
    if x.shape != (23,) or not np.all(np.isfinite(x)):
        raise ValueError(f"state: expected 23 finite values, got shape {x.shape}")
    dims = model.dimensions_view  # read only
    r_up = float(dims[_PART_KEYS[upper]]["radius"])
    r_lo = float(dims[_PART_KEYS[lower]]["radius"])
    reach = float(dims[_PART_KEYS[upper]]["length"]) + float(dims[_PART_KEYS[lower]]["length"])
    poses = np.asarray(model.part_poses(x))
    P = np.asarray(model.points(x))
    torso = dims["torso"]
    depth, width, length = (float(torso[k]) for k in ("depth", "width", "length"))
    # The voxels this limb may explain: within its reach of the joint, not inside the torso,
    # the head or another limb where the estimate has them.
    c = _in_box(evidence.centers, P[joint], P[joint], reach + 2 * r_up)  # fewer norms
    c = c[np.linalg.norm(c - P[joint], axis=1) <= reach + 2 * r_up]
    local = (c - poses[0][:3, 3]) @ poses[0][:3, :3]
    # The hull is fatter than the torso by about a voxel all round: that shell is the torso's,
    # not evidence for a limb hanging against it (studio run: a straight arm along the
    # torso covering its shell outscored the true bent arm, 185 voxels to 138).
    grow = p.torso_margin * evidence.voxel_size
    a, b = 0.5 * depth + grow, 0.5 * width + grow
    taken = ((local[:, 0] / a) ** 2 + (local[:, 1] / b) ** 2 <= 1.0) & (
        np.abs(local[:, 2]) <= 0.5 * length
    )
    # The voxels around the head (half its length: hair, hull excess) are not an arm's to
    # explain; as an obstacle only its radius counts (arms overhead pass close beside it).
    head_r = float(dims["head"]["radius"])
    taken |= np.linalg.norm(c - P[1], axis=1) <= max(head_r, 0.5 * float(dims["head"]["length"]))
    others = []
    for name, (up, low, j, m, e, *_) in LIMB_ANGLES.items():
        if name == limb:
            continue
        for part, a, b in ((up, j, m), (low, m, e)):
            r = float(dims[_PART_KEYS[part]]["radius"])
            others.append(np.concatenate((P[a], P[b], [r])))
            # Only the voxels not taken yet and in the part's box can be within r of its axis.
            near = np.flatnonzero(~taken & _box_mask(c, P[a], P[b], r))
            taken[near] = _segment_distance(c[near], P[a], P[b]) <= r
    half = np.array([p.torso_shrink * 0.5 * depth, p.torso_shrink * 0.5 * width, 0.5 * length])
    args = (
        (joint, middle, end), list(up_axes), list(lo_axes), np.array([r_up, r_lo]),
        evidence.near, evidence.lo.astype(np.int32), evidence.corner, evidence.voxel_size,
        np.ascontiguousarray(c[~taken]), np.ascontiguousarray(poses[0]), half, P[1], head_r,
        np.array(others).reshape(-1, 7), p.empty_weight, p.torso_weight, p.grid, p.keep,
        p.stay_weight,
    )  # fmt: skip
    found, score, start = _core.search_limb(model.core, x, *args, search)
    found, score = np.asarray(found), float(score)
    for cand in candidates:
        y = np.asarray(cand, dtype=float).reshape(-1)
        if y.shape != (23,) or not np.all(np.isfinite(y)):
            raise ValueError(f"candidates: expected states of 23 finite values, got {y.shape}")
        others_moved = np.ones(23, bool)
        others_moved[7 + np.array(up_axes + lo_axes)] = False
        if not np.array_equal(y[others_moved], x[others_moved]):
            raise ValueError(f"candidates: may differ from state in the angles of {limb} only")
        s_y = float(_core.search_limb(model.core, y, *args, False)[1])
        if s_y > score:
            found, score = y, s_y
    return found, score, float(start)


def limb_score(evidence: VoxelEvidence, model: BodyModel, state, limb: str,
               params: LimbSearchParams | None = None) -> float:  # fmt: skip
    """The score of the limb's configuration in ``state`` (higher is better)."""
    return _call(evidence, model, state, limb, params or LimbSearchParams(), search=False)[1]


def search_limb(
    evidence: VoxelEvidence,
    model: BodyModel,
    state,
    limb: str,
    params: LimbSearchParams | None = None,
    candidates=(),
) -> tuple[np.ndarray, float, float]:
    """The limb's angles that best explain the voxels, the rest of ``state`` kept.

    Parameters
    ----------
    evidence : the frame's VoxelEvidence
    model : BodyModel (its joint limits bound the search)
    state : (23,) Eq. (15)
    limb : "arm_l", "arm_r", "leg_l" or "leg_r"
    params : LimbSearchParams
    candidates : (23,) states that differ from ``state`` in this limb's angles only, scored
        besides the search's result (e.g. the limb fitted to its measured points); the best
        of all is returned. ValueError if a candidate differs elsewhere.

    Returns
    -------
    (state (23,) with the limb's angles replaced, or ``state`` itself when nothing scores
    higher; its score; the score of ``state``)
    """
    return _call(
        evidence,
        model,
        state,
        limb,
        params or LimbSearchParams(),
        search=True,
        candidates=candidates,
    )
