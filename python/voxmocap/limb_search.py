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

from .body import BodyModel

__all__ = ["LIMB_ANGLES", "LimbSearchParams", "VoxelEvidence", "search_limb", "limb_score"]

# limb -> (upper part, lower part, joint point, middle point, end point, upper angles, lower
# angles); parts and points in Table 2 / Fig. 17 order, angles as theta index (0-based).
LIMB_ANGLES = {
    "arm_l": (2, 6, 11, 15, 17, (2, 4), (6, 8)),
    "arm_r": (3, 7, 12, 16, 18, (3, 5), (7, 9)),
    "leg_l": (4, 8, 13, 19, 21, (10, 12), (14,)),
    "leg_r": (5, 9, 14, 20, 22, (11, 13), (15,)),
}
_PART_KEYS = (
    "torso",
    "head",
    "upper_arm_l",
    "upper_arm_r",
    "thigh_l",
    "thigh_r",
    "lower_arm_l",
    "lower_arm_r",
    "calf_l",
    "calf_r",
)


@dataclass(frozen=True)
class LimbSearchParams:
    """Weights and search grid of :func:`search_limb`.

    empty_weight, torso_weight : penalties per voxel volume of axis samples in empty space and
        inside the model's torso, head or another limb.
    grid : steps per angle over its range (between the joint limits).
    keep : upper-part directions kept for the lower part's search.
    torso_shrink : the torso ellipse of the penalty, as a fraction of the torso's half width
        and depth (the arms rest against its side).
    """

    empty_weight: float = 2.0
    torso_weight: float = 2.0
    grid: int = 13
    keep: int = 3
    torso_shrink: float = 0.8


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
        self.origin = np.asarray(origin, dtype=float).reshape(3)
        self.lo = idx.min(axis=0) - 1
        shape = idx.max(axis=0) - self.lo + 2
        self.occ = np.zeros(shape, bool)
        k = idx - self.lo
        self.occ[k[:, 0], k[:, 1], k[:, 2]] = True
        # Thin parts (forearms, hands: 25-30 mm radius at 25 mm voxels) come out of the carving
        # in pieces under calibration error; an axis sample next to a voxel is not "empty".
        from scipy.ndimage import binary_dilation

        self.near = binary_dilation(self.occ, np.ones((3, 3, 3), bool))
        self.centers = self.origin + (idx + 0.5) * self.voxel_size

    @classmethod
    def of(cls, voxels) -> VoxelEvidence:
        """From a VoxelSet-like object (``indices``, ``origin``, ``voxel_size``)."""
        return cls(voxels.indices, voxels.origin, voxels.voxel_size)

    def occupied(self, points: np.ndarray, near: bool = False) -> np.ndarray:
        """(N,) bool: the cell holding each point (N, 3) mm is a voxel (``near``: or one of
        its 26 neighbours is)."""
        k = np.floor((points - self.origin) / self.voxel_size).astype(np.int64) - self.lo
        ok = np.all((k >= 0) & (k < self.occ.shape), axis=1)
        out = np.zeros(len(points), bool)
        grid = self.near if near else self.occ
        out[ok] = grid[k[ok, 0], k[ok, 1], k[ok, 2]]
        return out


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    t = np.clip((p - a) @ ab / max(float(ab @ ab), 1e-9), 0.0, 1.0)
    return np.linalg.norm(p - (a + t[:, None] * ab), axis=1)


class _Scorer:
    """The score of one limb's configurations, everything else of the state fixed."""

    def __init__(self, ev: VoxelEvidence, model: BodyModel, state, limb: str, p: LimbSearchParams):
        self.ev, self.model, self.p = ev, model, p
        self.upper, self.lower, self.joint, self.middle, self.end, *_ = LIMB_ANGLES[limb]
        dims = model.dimensions
        self.r_up = float(dims[_PART_KEYS[self.upper]]["radius"])
        self.r_lo = float(dims[_PART_KEYS[self.lower]]["radius"])
        self.len_up = float(dims[_PART_KEYS[self.upper]]["length"])
        self.len_lo = float(dims[_PART_KEYS[self.lower]]["length"])
        vs = ev.voxel_size
        x = np.asarray(state, dtype=float)
        poses = np.asarray(model.part_poses(x))
        P = np.asarray(model.points(x))
        torso = dims["torso"]
        self.T = poses[0]
        self.half = np.array(
            [
                p.torso_shrink * 0.5 * float(torso["depth"]),
                p.torso_shrink * 0.5 * float(torso["width"]),
                0.5 * float(torso["length"]),
            ]
        )
        # The voxels this limb may explain: within its reach of the joint, not torso or head.
        reach = self.len_up + self.len_lo + 2 * self.r_up
        c = ev.centers
        near = np.linalg.norm(c - P[self.joint], axis=1) <= reach
        c = c[near]
        local = (c - poses[0][:3, 3]) @ poses[0][:3, :3]
        in_torso = (
            (local[:, 0] / (0.5 * float(torso["depth"]))) ** 2
            + (local[:, 1] / (0.5 * float(torso["width"]))) ** 2
            <= 1.0
        ) & (np.abs(local[:, 2]) <= 0.5 * float(torso["length"]))
        head_r = max(float(dims["head"]["radius"]), 0.5 * float(dims["head"]["length"]))
        in_head = np.linalg.norm(c - P[1], axis=1) <= head_r
        # The other limbs, where the estimate has them: their voxels are not this limb's to
        # explain, and this limb's axis may not run through them (an arm along the thigh).
        self.others = []
        taken = in_torso | in_head
        for name, (up, low, j, m, e, *_) in LIMB_ANGLES.items():
            if name == limb:
                continue
            for part, a, b in ((up, j, m), (low, m, e)):
                r = float(dims[_PART_KEYS[part]]["radius"])
                self.others.append((P[a], P[b], r))
                taken |= _segment_distance(c, P[a], P[b]) <= r
        self.head = (P[1], head_r)
        self.pool = c[~taken]
        self.step = 0.5 * vs
        self.vox_per_sample_up = np.pi * self.r_up**2 * self.step / vs**3
        self.vox_per_sample_lo = np.pi * self.r_lo**2 * self.step / vs**3

    def _segment_terms(self, a, b, r, start: float):
        """(covered voxel mask, empty samples, samples in torso) of one part's axis a→b."""
        length = float(np.linalg.norm(b - a))
        n = max(int(length / self.step), 1)
        s = np.linspace(start / max(length, 1e-9), 1.0, n)
        pts = a + s[:, None] * (b - a)
        empty = int(np.count_nonzero(~self.ev.occupied(pts, near=True)))
        local = (pts - self.T[:3, 3]) @ self.T[:3, :3]
        inside = self.forbidden(pts, local)
        covered = _segment_distance(self.pool, a, b) <= r + 0.5 * self.ev.voxel_size
        return covered, empty, int(np.count_nonzero(inside))

    def forbidden(self, pts: np.ndarray, local: np.ndarray) -> np.ndarray:
        """(N,) bool: sample points inside the model's torso, head or another limb (their
        cores: the shrunk torso, 0.8 of the head's and the limbs' radii)."""
        out = ((local[:, 0] / self.half[0]) ** 2 + (local[:, 1] / self.half[1]) ** 2 <= 1.0) & (
            np.abs(local[:, 2]) <= self.half[2]
        )
        out |= np.linalg.norm(pts - self.head[0], axis=1) <= 0.8 * self.head[1]
        for a, b, r in self.others:
            out |= _segment_distance(pts, a, b) <= 0.8 * r
        return out

    def score(self, state) -> float:
        P = np.asarray(self.model.points(state))
        j, m, e = P[self.joint], P[self.middle], P[self.end]
        c_up, e_up, t_up = self._segment_terms(j, m, self.r_up, self.r_up)
        c_lo, e_lo, t_lo = self._segment_terms(m, e, self.r_lo, 0.0)
        p = self.p
        return (
            float(np.count_nonzero(c_up | c_lo))
            - p.empty_weight * (e_up * self.vox_per_sample_up + e_lo * self.vox_per_sample_lo)
            - p.torso_weight * (t_up * self.vox_per_sample_up + t_lo * self.vox_per_sample_lo)
        )


def limb_score(evidence: VoxelEvidence, model: BodyModel, state, limb: str,
               params: LimbSearchParams | None = None) -> float:  # fmt: skip
    """The score of the limb's configuration in ``state`` (higher is better)."""
    return _Scorer(evidence, model, state, limb, params or LimbSearchParams()).score(state)


def _batch_terms(sc: _Scorer, A: np.ndarray, B: np.ndarray, r: float, start: float, pool):
    """Vectorised _segment_terms for N segments A[i]→B[i]: (covered (N, M) bool, empty (N,),
    inside torso (N,))."""
    n_s = max(int(np.max(np.linalg.norm(B - A, axis=1)) / sc.step), 1)
    L = np.linalg.norm(B - A, axis=1)
    s0 = np.minimum(start / np.maximum(L, 1e-9), 1.0)
    t = s0[:, None] + (1.0 - s0[:, None]) * np.linspace(0.0, 1.0, n_s)[None, :]
    pts = A[:, None, :] + t[..., None] * (B - A)[:, None, :]
    flat = pts.reshape(-1, 3)
    empty = (~sc.ev.occupied(flat, near=True)).reshape(len(A), n_s).sum(axis=1)
    local = (flat - sc.T[:3, 3]) @ sc.T[:3, :3]
    inside = sc.forbidden(flat, local).reshape(len(A), n_s).sum(axis=1)
    # samples per unit length differ between candidates only through L: weigh per length
    per = (L / sc.step) / n_s
    AB = B - A
    denom = np.maximum(np.einsum("ij,ij->i", AB, AB), 1e-9)
    rel = pool[None, :, :] - A[:, None, :]
    tt = np.clip(np.einsum("nmk,nk->nm", rel, AB) / denom[:, None], 0.0, 1.0)
    d = np.linalg.norm(rel - tt[..., None] * AB[:, None, :], axis=2)
    covered = d <= r + 0.5 * sc.ev.voxel_size
    return covered, empty * per, inside * per


def search_limb(
    evidence: VoxelEvidence,
    model: BodyModel,
    state,
    limb: str,
    params: LimbSearchParams | None = None,
) -> tuple[np.ndarray, float, float]:
    """The limb's angles that best explain the voxels, the rest of ``state`` kept.

    Parameters
    ----------
    evidence : the frame's VoxelEvidence
    model : BodyModel (its joint limits bound the search)
    state : (23,) Eq. (15)
    limb : "arm_l", "arm_r", "leg_l" or "leg_r"

    Returns
    -------
    (state (23,) with the limb's angles replaced, its score, the score of ``state``)
    """
    if limb not in LIMB_ANGLES:
        raise ValueError(f"limb: expected one of {sorted(LIMB_ANGLES)}, got {limb!r}")
    p = params or LimbSearchParams()
    x0 = np.asarray(state, dtype=float).copy()
    sc = _Scorer(evidence, model, x0, limb, p)
    *_, up_angles, lo_angles = LIMB_ANGLES[limb]
    up_idx, lo_idx = 7 + np.array(up_angles), 7 + np.array(lo_angles)
    lo, hi = model.lower, model.upper
    start = sc.score(x0)

    def grid(angles) -> np.ndarray:
        axes = np.meshgrid(*[np.linspace(lo[k], hi[k], p.grid) for k in angles], indexing="ij")
        return np.stack([g.ravel() for g in axes], axis=1)

    # 1. The upper part's direction (its two angles); the lower part does not move it.
    ups = grid(up_angles)
    X = np.repeat(x0[None, :], len(ups), axis=0)
    X[:, up_idx] = ups
    P = np.stack([model.points(x) for x in X])
    c, e, t = _batch_terms(sc, P[:, sc.joint], P[:, sc.middle], sc.r_up, sc.r_up, sc.pool)
    w = sc.vox_per_sample_up
    s_up = c.sum(axis=1) - p.empty_weight * e * w - p.torso_weight * t * w
    best = np.argsort(-s_up)[: p.keep]
    # 2. The lower part (humeral rotation and elbow, or knee) under the best upper parts.
    lows = grid(lo_angles)
    X = np.repeat(X[best], len(lows), axis=0)
    X[:, lo_idx] = np.tile(lows, (len(best), 1))
    P = np.stack([model.points(x) for x in X])
    c_lo, e_lo, t_lo = _batch_terms(sc, P[:, sc.middle], P[:, sc.end], sc.r_lo, 0.0, sc.pool)
    c_up = np.repeat(c[best], len(lows), axis=0)
    w_lo = sc.vox_per_sample_lo
    s_all = (
        (c_up | c_lo).sum(axis=1)
        - p.empty_weight * (np.repeat(e[best], len(lows)) * w + e_lo * w_lo)
        - p.torso_weight * (np.repeat(t[best], len(lows)) * w + t_lo * w_lo)
    )
    k = int(np.argmax(s_all))
    x = X[k]
    s = sc.score(x)
    if s <= start:
        return x0, start, start
    return x, s, start
