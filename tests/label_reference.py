"""Straightforward numpy formulations of the labeling steps that run in C++
(``OccupancyGrid.label_by_chains``, ``OccupancyGrid.measure_points``), kept for the tests:
the C++ paths must give the same labels and the same points to rounding. They are the
implementations labeling.py had before the steps moved to C++ (voxmocap issue 5)."""

import numpy as np

from voxmocap.body import PART_NAMES
from voxmocap.labeling import HEAD, LIMBS, NECK, TORSO, UNLABELED

_CANDIDATE = 99


def _units(v):
    n = np.linalg.norm(v, axis=1, keepdims=True)
    return v / np.where(n > 1e-12, n, 1.0)


def _unit(v):
    v = np.asarray(v, dtype=float)
    n = np.linalg.norm(v)
    return v / n if n > 1e-12 else np.array([0.0, 0.0, -1.0])


def label_by_chains(grid, labels, starts, ends, widths, radii, rounded, lengths, part_labels,
                    iterations, max_turn, min_part_voxels, fixed_margin, max_distance):  # fmt: skip
    """labeling._label_limbs_by_surface's passes with OccupancyGrid.assign_nearest_surface;
    labels in place (HEAD kept), returns the re-aimed (starts, ends)."""
    starts, ends = np.array(starts, float), np.array(ends, float)
    n_limb = len(starts) - 1
    head = labels == HEAD
    labels[~head] = _CANDIDATE
    centers = grid.centers
    fixed = np.zeros(len(labels), bool)
    for it in range(iterations + 1):
        part, best, second = grid.assign_nearest_surface(
            labels, _CANDIDATE, starts, ends, widths, radii, rounded, max_distance
        )
        part[fixed] = n_limb
        if it == iterations:
            break
        if it == 0:
            fixed = part == n_limb
            fixed[fixed] = second[fixed] - best[fixed] > fixed_margin
            labels[fixed] = TORSO
        got = part >= 0
        owner, mine = part[got], centers[got]
        count = np.bincount(owner, minlength=n_limb + 1)
        mean = (
            np.stack([np.bincount(owner, mine[:, a], minlength=n_limb + 1) for a in range(3)], 1)
            / np.maximum(count, 1)[:, None]
        )
        cos_max = np.cos(max_turn)
        for j in (0, 1):
            q = np.arange(j, n_limb, 2)
            if j:
                shift = ends[q - 1] - starts[q]
                starts[q] += shift
                ends[q] += shift
            old = _units(ends[q] - starts[q])
            new = _units(mean[q] - starts[q])
            turn = (count[q] >= min_part_voxels) & (np.sum(old * new, axis=1) >= cos_max)
            ends[q[turn]] = starts[q[turn]] + lengths[q[turn], None] * new[turn]
    labels[~head] = UNLABELED
    got = part >= 0
    labels[got] = np.asarray(part_labels)[part[got]]
    return starts, ends


def measure_points(grid, labels, neck, joints=None, min_voxels=3, knee_min_sin=None):
    """labeling.measure_points in numpy (OccupancyGrid.touching for the borders)."""
    centers = grid.centers
    counts = np.bincount(labels[labels >= 0], minlength=10)[:10] if labels.size else np.zeros(10)
    pts = np.full((23, 3), np.nan)
    valid = np.zeros(23, bool)
    if labels.size:
        lab = labels >= 0
        sums = np.stack(
            [np.bincount(labels[lab], centers[lab, a], minlength=10)[:10] for a in range(3)], 1
        )
        ok = counts >= min_voxels
        pts[:10][ok] = sums[ok] / counts[ok, None]
        valid[:10] = ok
    if neck is not None and valid[HEAD]:
        pts[NECK], valid[NECK] = neck, True
    lengths, bend = {}, {}
    vs = grid.voxel_size
    for name, upper, lower, joint, middle, end in LIMBS:
        lengths[PART_NAMES[upper]] = lengths[PART_NAMES[lower]] = float("nan")
        bend[name] = float("nan")
        if joints is not None and valid[TORSO]:
            pts[joint], valid[joint] = joints[joint], True
        elif valid[TORSO] and valid[upper]:
            ids = np.concatenate([grid.touching(labels, upper, TORSO),
                                  grid.touching(labels, TORSO, upper)])  # fmt: skip
            if ids.size:
                pts[joint], valid[joint] = centers[ids].mean(axis=0), True
        if not (valid[upper] and valid[lower]):
            continue
        border = np.concatenate(
            [grid.touching(labels, upper, lower), grid.touching(labels, lower, upper)]
        )
        if border.size == 0:
            continue
        pts[middle], valid[middle] = centers[border].mean(axis=0), True
        lower_c = centers[labels == lower]
        if name.startswith("arm"):
            dist = np.linalg.norm(lower_c - pts[middle], axis=1)
            tip = lower_c[dist >= dist.max() - vs].mean(axis=0)
            tip = tip + 0.5 * vs * _unit(tip - pts[middle])
            _set_end(pts, valid, lengths, bend, name, upper, lower, joint, middle, end, tip)
            continue
        axis = _unit(pts[lower] - pts[middle])
        d = (lower_c - pts[middle]) @ axis
        shank = lower_c[d <= 0.5 * d.max()]
        if len(shank) >= min_voxels:
            axis = _unit(shank.mean(axis=0) - pts[middle])
            d = (lower_c - pts[middle]) @ axis
        tip = lower_c[d >= d.max() - vs].mean(axis=0)
        tip = pts[middle] + axis * (float(np.dot(tip - pts[middle], axis)) + 0.5 * vs)
        _set_end(pts, valid, lengths, bend, name, upper, lower, joint, middle, end, tip)
        if knee_min_sin is not None and valid[joint]:
            _knee_from_axes(pts, joint, middle, upper, lower_c, knee_min_sin)
    return pts, valid, counts, lengths, bend


def _knee_from_axes(pts, joint, middle, upper, lower_c, min_sin):
    u = _unit(pts[upper] - pts[joint])
    dist = np.linalg.norm(lower_c - pts[middle], axis=1)
    near = lower_c[dist <= 0.6 * dist.max()]
    if len(near) < 4:
        return
    c = near.mean(axis=0)
    w = np.linalg.svd(near - c, full_matrices=False)[2][0]
    if np.linalg.norm(np.cross(u, w)) < min_sin:
        return
    J = pts[joint]
    b, d, e = u @ w, u @ (J - c), w @ (J - c)
    den = 1.0 - b * b
    s_, t_ = (b * e - d) / den, (e - b * d) / den
    pts[middle] = 0.5 * (J + s_ * u + c + t_ * w)


def _set_end(pts, valid, lengths, bend, name, upper, lower, joint, middle, end, tip):
    direction = _unit(tip - pts[middle])
    pts[end], valid[end] = tip, True
    lengths[PART_NAMES[lower]] = float(np.linalg.norm(pts[end] - pts[middle]))
    if valid[joint]:
        upper_dir = pts[middle] - pts[joint]
        lengths[PART_NAMES[upper]] = float(np.linalg.norm(upper_dir))
        cosang = np.dot(_unit(upper_dir), direction)
        bend[name] = float(np.arccos(np.clip(cosang, -1.0, 1.0)))


def recenter_torso(grid, labels, t_head, up, width_axis, neck_offset, L, r_w, r_d, core, max_shift,
                   iterations, min_voxels):  # fmt: skip
    """label_voxels' torso placements (torso_from_centroid) in numpy; labels in place."""
    from voxmocap._core import Template

    t_new = t_head
    for it in range(iterations + 1):
        torso_ids = labels == TORSO
        if torso_ids.sum() < min_voxels:
            break
        tc = grid.centers[torso_ids]
        across = np.abs((tc - tc.mean(axis=0)) @ width_axis)
        kept = tc[across <= core]
        t_c = (kept if len(kept) >= min_voxels else tc).mean(axis=0)
        shift = float(np.clip((t_c - t_head) @ up, -max_shift, max_shift))
        t_new = t_c - ((t_c - t_head) @ up) * up + shift * up
        if it == iterations:
            break
        labels[torso_ids] = UNLABELED
        moved = Template(t_new + neck_offset, -up, width_axis, L, r_w, r_d)
        labels[grid.inside(labels, UNLABELED, moved)] = TORSO
    return t_new
