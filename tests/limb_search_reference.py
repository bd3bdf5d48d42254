"""The numpy preparation of the limb search that runs in C++ (``_core.near_grid``,
``_core.limb_pool``), kept for the tests: the C++ paths must give the same evidence, the same
voxels and so the same scores. They are what limb_search.py had before the steps moved to C++
(voxmocap issue 7, throughput)."""

import numpy as np

from voxmocap import _core
from voxmocap.limb_search import _PART_KEYS, LIMB_ANGLES


def dilate_3x3x3(occ: np.ndarray) -> np.ndarray:
    """Binary dilation by the 3×3×3 cube (outside counts as empty), one axis at a time."""
    out = occ.copy()
    for axis in range(3):
        src = out.copy()
        lead = [slice(None)] * 3
        lag = [slice(None)] * 3
        lead[axis], lag[axis] = slice(1, None), slice(None, -1)
        out[tuple(lead)] |= src[tuple(lag)]
        out[tuple(lag)] |= src[tuple(lead)]
    return out


def near_grid(indices) -> tuple[np.ndarray, np.ndarray]:
    """(near (uint8 3-D), lo (3,)): VoxelEvidence's dense dilated occupancy, as numpy built it."""
    idx = np.asarray(indices, dtype=np.int64).reshape(-1, 3)
    lo = idx.min(axis=0) - 1
    shape = idx.max(axis=0) - lo + 2
    occ = np.zeros(shape, bool)
    k = idx - lo
    occ[k[:, 0], k[:, 1], k[:, 2]] = True
    return dilate_3x3x3(occ).view(np.uint8), lo


def _box_mask(p, a, b, r):
    lo, hi = np.minimum(a, b) - (r + 1e-3), np.maximum(a, b) + (r + 1e-3)
    x, y, z = p[:, 0], p[:, 1], p[:, 2]
    return (x >= lo[0]) & (x <= hi[0]) & (y >= lo[1]) & (y <= hi[1]) & (z >= lo[2]) & (z <= hi[2])


def _segment_distance(p, a, b):
    ab = b - a
    t = np.clip((p - a) @ ab / max(float(ab @ ab), 1e-9), 0.0, 1.0)
    return np.linalg.norm(p - (a + t[:, None] * ab), axis=1)


def limb_pool(evidence, model, state, limb, params) -> np.ndarray:
    """(N, 3) mm: the voxels the limb may explain (limb_search._call's numpy preparation)."""
    upper, lower, joint, *_ = LIMB_ANGLES[limb]
    x = np.asarray(state, dtype=float).reshape(-1)
    dims = model.dimensions_view
    r_up = float(dims[_PART_KEYS[upper]]["radius"])
    reach = float(dims[_PART_KEYS[upper]]["length"]) + float(dims[_PART_KEYS[lower]]["length"])
    poses = np.asarray(model.part_poses(x))
    P = np.asarray(model.points(x))
    torso = dims["torso"]
    depth, width, length = (float(torso[k]) for k in ("depth", "width", "length"))
    c = evidence.centers
    c = c[_box_mask(c, P[joint], P[joint], reach + 2 * r_up)]
    c = c[np.linalg.norm(c - P[joint], axis=1) <= reach + 2 * r_up]
    local = (c - poses[0][:3, 3]) @ poses[0][:3, :3]
    grow = params.torso_margin * evidence.voxel_size
    a, b = 0.5 * depth + grow, 0.5 * width + grow
    taken = ((local[:, 0] / a) ** 2 + (local[:, 1] / b) ** 2 <= 1.0) & (
        np.abs(local[:, 2]) <= 0.5 * length
    )
    head_r = float(dims["head"]["radius"])
    taken |= np.linalg.norm(c - P[1], axis=1) <= max(head_r, 0.5 * float(dims["head"]["length"]))
    for name, (up, low, j, m, e, *_) in LIMB_ANGLES.items():
        if name == limb:
            continue
        for part, a, b in ((up, j, m), (low, m, e)):
            r = float(dims[_PART_KEYS[part]]["radius"])
            near = np.flatnonzero(~taken & _box_mask(c, P[a], P[b], r))
            taken[near] = _segment_distance(c[near], P[a], P[b]) <= r
    return np.ascontiguousarray(c[~taken])


def search_or_score(evidence, model, state, limb, params, search: bool):
    """limb_search._call without candidates, on the numpy evidence and pool: (state, score,
    start score) of ``voxmocap._core.search_limb``."""
    upper, lower, joint, middle, end, up_axes, lo_axes = LIMB_ANGLES[limb]
    x = np.asarray(state, dtype=float).reshape(-1)
    dims = model.dimensions_view
    r_up = float(dims[_PART_KEYS[upper]]["radius"])
    r_lo = float(dims[_PART_KEYS[lower]]["radius"])
    poses = np.asarray(model.part_poses(x))
    P = np.asarray(model.points(x))
    torso = dims["torso"]
    depth, width, length = (float(torso[k]) for k in ("depth", "width", "length"))
    others = []
    for name, (up, low, j, m, e, *_) in LIMB_ANGLES.items():
        if name == limb:
            continue
        for part, a, b in ((up, j, m), (low, m, e)):
            r = float(dims[_PART_KEYS[part]]["radius"])
            others.append(np.concatenate((P[a], P[b], [r])))
    near, lo = near_grid(np.round((evidence.centers - evidence.origin) / evidence.voxel_size))
    half = np.array([params.torso_shrink * 0.5 * depth, params.torso_shrink * 0.5 * width,
                     0.5 * length])  # fmt: skip
    found, score, start = _core.search_limb(
        model.core, x, (joint, middle, end), list(up_axes), list(lo_axes),
        np.array([r_up, r_lo]), near, lo.astype(np.int32), evidence.corner,
        evidence.voxel_size, limb_pool(evidence, model, x, limb, params),
        np.ascontiguousarray(poses[0]), half, P[1], float(dims["head"]["radius"]),
        np.array(others).reshape(-1, 7), params.empty_weight, params.torso_weight, params.grid,
        params.keep, params.stay_weight, search,
    )  # fmt: skip
    return np.asarray(found), float(score), float(start)
