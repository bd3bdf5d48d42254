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
from .labeling import LIMBS, _segment_distance

__all__ = [
    "LIMB_ANGLES",
    "LimbSearchParams",
    "VoxelEvidence",
    "limb_score",
    "lower_part_support",
    "search_limb",
]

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
    keep_start : also search the lower part's angles under the searched-from state's upper
        direction (a bent arm whose elbow the fit has right, its forearm wrong).
    forearms_cross : for an arm, the other forearm is no obstacle and keeps no voxels from it
        (arms crossed in front: the forearms share voxels where they cross).
    limb_margin : voxels within this many voxel edges outside another limb's radius are that
        limb's (its hull excess), not evidence for this one.
    torso_extend : mm below the torso's bottom (along its axis) that count as the torso, in
        the pool and the penalty: the hull fills the crotch between the thighs' tops, which
        no part of the model explains, and a forearm through it scored well.
    torso_empty : how much an axis sample of the lower part next to voxels only of the
        torso's hull (those the pool leaves to the torso: its ellipse grown by
        ``torso_margin``) counts as empty (0: not at all, 1: fully): a forearm laid along the
        chest's hull had no empty samples and outscored the true one, whose thin hand the
        carving had partly lost.
    hand_empty : how much an empty axis sample on the hand (the lower part's last 0.4, C++
        ``kHandFraction``: hand 0.108 and forearm 0.146 of the height) counts against one on
        the forearm (1: the same). The hand is thinner than the forearm's cylinder and bent
        at the wrist; the carving loses it first.
    """

    empty_weight: float = 2.0
    torso_weight: float = 2.0
    grid: int = 13
    keep: int = 3
    stay_weight: float = 30.0
    torso_shrink: float = 0.8
    torso_margin: float = 1.0
    keep_start: bool = False
    forearms_cross: bool = False
    limb_margin: float = 0.0
    torso_extend: float = 0.0
    torso_empty: float = 0.0
    hand_empty: float = 1.0


class VoxelEvidence:
    """One frame's voxels as a dense occupancy array, for fast point queries.

    Parameters
    ----------
    indices : (M, 3) int voxel indices; origin : (3,) mm; voxel_size : mm
    """

    def __init__(self, indices, origin, voxel_size: float):
        idx = np.ascontiguousarray(np.asarray(indices, dtype=np.int64).reshape(-1, 3))
        if len(idx) == 0:
            raise ValueError("voxels: no voxels to search against")
        self.voxel_size = float(voxel_size)
        # ``origin`` is the centre of voxel (0, 0, 0), as for VoxelSet and OccupancyGrid; the
        # C++ lookup takes the corner of that voxel.
        self.origin = np.asarray(origin, dtype=float).reshape(3)
        self.corner = self.origin - 0.5 * self.voxel_size
        # Thin parts (forearms, hands: 25-30 mm radius at 25 mm voxels) come out of the carving
        # in pieces under calibration error; an axis sample next to a voxel is not "empty":
        # the occupancy dilated by the 3x3x3 cube (in C++: numpy's took 1 ms a frame).
        self.near, lo = _core.near_grid(idx)
        self.lo = np.asarray(lo)
        self.indices = idx
        self.centers = self.origin + idx * self.voxel_size
        self._torso_only: tuple | None = None  # (key, grid) of the last near_torso_only

    def near_torso_only(self, torso_pose, a: float, b: float, half_length: float) -> np.ndarray:
        """:attr:`near` (same ``lo`` and shape) with 2 in the cells that are next to voxels
        inside the torso's elliptic cylinder only (``torso_pose`` (4, 4), half axes ``a``
        along its x and ``b`` along its y, ``half_length`` along its z; mm): where a limb's
        axis has only the torso's hull around it."""
        T = np.asarray(torso_pose, dtype=float)
        # the arms' scores and searches of a frame share the torso: one grid for them all
        key = (T.tobytes(), float(a), float(b), float(half_length))
        if self._torso_only is not None and self._torso_only[0] == key:
            return self._torso_only[1]
        out = self._near_torso_only(T, a, b, half_length)
        out.setflags(write=False)
        self._torso_only = (key, out)
        return out

    def _near_torso_only(self, T: np.ndarray, a: float, b: float, half_length: float):
        local = (self.centers - T[:3, 3]) @ T[:3, :3]
        inside = ((local[:, 0] / a) ** 2 + (local[:, 1] / b) ** 2 <= 1.0) & (
            np.abs(local[:, 2]) <= half_length
        )
        out = np.array(self.near, copy=True)
        if not inside.any():
            return out
        if inside.all():
            out[out != 0] = 2
            return out
        # the other voxels' cells, placed in this grid (their grid lies inside it)
        other, lo = _core.near_grid(self.indices[~inside])
        other = np.asarray(other)
        o = np.asarray(lo) - self.lo
        only = np.ones(out.shape, bool)
        box = tuple(slice(k, k + n) for k, n in zip(o, other.shape, strict=True))
        only[box] = other == 0
        out[(out != 0) & only] = 2
        return out

    @classmethod
    def of(cls, voxels) -> VoxelEvidence:
        """From a VoxelSet-like object (``indices``, ``origin``, ``voxel_size``)."""
        return cls(voxels.indices, voxels.origin, voxels.voxel_size)


def _inputs(evidence: VoxelEvidence, model: BodyModel, x: np.ndarray, limb: str,
            p: LimbSearchParams) -> tuple:  # fmt: skip
    """The arguments of ``voxmocap._core.search_limb`` after the model and the state: the
    voxels the limb may explain (``[_POOL]``) and what it may not run through, from ``x``."""
    upper, lower, joint, middle, end, up_axes, lo_axes = LIMB_ANGLES[limb]
    dims = model.dimensions_view  # read only
    r_up = float(dims[_PART_KEYS[upper]]["radius"])
    r_lo = float(dims[_PART_KEYS[lower]]["radius"])
    reach = float(dims[_PART_KEYS[upper]]["length"]) + float(dims[_PART_KEYS[lower]]["length"])
    poses = np.asarray(model.part_poses(x))
    P = np.asarray(model.points(x))
    torso = dims["torso"]
    depth, width, length = (float(torso[k]) for k in ("depth", "width", "length"))
    # The voxels this limb may explain: within its reach of the joint, not inside the torso,
    # the head or another limb where the estimate has them (voxmocap._core.limb_pool).
    # The hull is fatter than the torso by about a voxel all round: that shell is the torso's,
    # not evidence for a limb hanging against it (studio run: a straight arm along the
    # torso covering its shell outscored the true bent arm, 185 voxels to 138).
    grow = p.torso_margin * evidence.voxel_size
    # The voxels around the head (half its length: hair, hull excess) are not an arm's to
    # explain; as an obstacle only its radius counts (arms overhead pass close beside it).
    head_r = float(dims["head"]["radius"])
    others = []
    for name, (up, low, j, m, e, *_) in LIMB_ANGLES.items():
        if name != limb:
            for part, a, b in ((up, j, m), (low, m, e)):
                if p.forearms_cross and part in (6, 7) and limb.startswith("arm"):
                    continue
                others.append(
                    np.concatenate((P[a], P[b], [float(dims[_PART_KEYS[part]]["radius"])]))
                )
    others = np.array(others).reshape(-1, 7)
    taken = others
    if p.limb_margin > 0:
        taken = others.copy()
        taken[:, 6] += p.limb_margin * evidence.voxel_size
    # The torso lengthened downward by torso_extend: its centre moves down by half of it.
    torso_pose = np.array(poses[0])
    torso_pose[:3, 3] -= 0.5 * p.torso_extend * torso_pose[:3, 2]
    half_length = 0.5 * (length + p.torso_extend)
    pool = _core.limb_pool(
        evidence.centers, P[joint], reach + 2 * r_up, torso_pose,
        0.5 * depth + grow, 0.5 * width + grow, half_length,
        P[1], max(head_r, 0.5 * float(dims["head"]["length"])), taken,
    )  # fmt: skip
    half = np.array([p.torso_shrink * 0.5 * depth, p.torso_shrink * 0.5 * width, half_length])
    near = evidence.near
    if p.torso_empty > 0:
        near = evidence.near_torso_only(
            torso_pose, 0.5 * depth + grow, 0.5 * width + grow, half_length
        )
    args = (
        (joint, middle, end), list(up_axes), list(lo_axes), np.array([r_up, r_lo]),
        near, evidence.lo.astype(np.int32), evidence.corner, evidence.voxel_size,
        pool, torso_pose, half, P[1], head_r,
        others, p.empty_weight, p.torso_weight, p.grid, p.keep,
        p.stay_weight,
    )  # fmt: skip
    return args


_POOL = 8  # where _inputs has the voxels


def _call(evidence: VoxelEvidence, model: BodyModel, state, limb: str, p: LimbSearchParams,
          search: bool, candidates=()) -> tuple[np.ndarray, float, float]:  # fmt: skip
    """The C++ search (or score) of ``voxmocap._core.search_limb`` from ``state``, and the
    scores of the ``candidates`` (states that differ from ``state`` in this limb's angles
    only: the same voxels and obstacles)."""
    if limb not in LIMB_ANGLES:
        raise ValueError(f"limb: expected one of {sorted(LIMB_ANGLES)}, got {limb!r}")
    up_axes, lo_axes = LIMB_ANGLES[limb][5:]
    x = np.asarray(state, dtype=float).reshape(-1)
    if x.shape != (23,) or not np.all(np.isfinite(x)):
        raise ValueError(f"state: expected 23 finite values, got shape {x.shape}")
    args = _inputs(evidence, model, x, limb, p)
    found, score, start = _core.search_limb(
        model.core, x, *args, search, p.keep_start, p.torso_empty, p.hand_empty
    )
    found, score = np.asarray(found), float(score)
    for cand in candidates:
        y = np.asarray(cand, dtype=float).reshape(-1)
        if y.shape != (23,) or not np.all(np.isfinite(y)):
            raise ValueError(f"candidates: expected states of 23 finite values, got {y.shape}")
        others_moved = np.ones(23, bool)
        others_moved[7 + np.array(up_axes + lo_axes)] = False
        if not np.array_equal(y[others_moved], x[others_moved]):
            raise ValueError(f"candidates: may differ from state in the angles of {limb} only")
        s_y = float(
            _core.search_limb(model.core, y, *args, False, False, p.torso_empty, p.hand_empty)[1]
        )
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


def lower_part_support(evidence: VoxelEvidence, model: BodyModel, state, limb: str,
                       params: LimbSearchParams | None = None) -> float:  # fmt: skip
    """The voxels that only the limb's lower part of ``state`` explains, as a fraction of its
    volume in voxels: the voxels the score counts for the limb (not the torso's, the head's or
    another limb's) within reach of the lower part's axis and out of reach of the upper
    part's, over pi r^2 L / voxel_size^3 of the lower part (radius r, length L).

    A forearm the carving lost (a silhouette that missed it) leaves every configuration of
    it in empty space but one laid over voxels that something else explains: folded across
    the hull in front of the chest it pays no empty penalty and scores best with ~0.15 of
    its volume of voxels of its own (studio jumping jack, seed 3 frames 11 and 35), where
    the true forearm, carved, has 0.4-0.7.
    """
    p = params or LimbSearchParams()
    if limb not in LIMB_ANGLES:
        raise ValueError(f"limb: expected one of {sorted(LIMB_ANGLES)}, got {limb!r}")
    x = np.asarray(state, dtype=float).reshape(-1)
    if x.shape != (23,) or not np.all(np.isfinite(x)):
        raise ValueError(f"state: expected 23 finite values, got shape {x.shape}")
    upper, lower, joint, middle, end, *_ = LIMB_ANGLES[limb]
    pool = np.asarray(_inputs(evidence, model, x, limb, p)[_POOL]).reshape(-1, 3)
    dims = model.dimensions_view
    r_up = float(dims[_PART_KEYS[upper]]["radius"])
    r_lo = float(dims[_PART_KEYS[lower]]["radius"])
    P = np.asarray(model.points(x))
    vs = evidence.voxel_size
    volume = np.pi * r_lo**2 * float(np.linalg.norm(P[end] - P[middle])) / vs**3
    if len(pool) == 0 or volume <= 0.0:
        return 0.0
    # the reach of the score's count (Scorer in limb_search.cpp): radius plus half a voxel
    own = (_segment_distance(pool, P[middle], P[end]) <= r_lo + 0.5 * vs) & (
        _segment_distance(pool, P[joint], P[middle]) > r_up + 0.5 * vs
    )
    return float(np.count_nonzero(own)) / volume
