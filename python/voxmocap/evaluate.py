"""Evaluation of a run: the paper's precision measure and, for synthetic data, true errors.

Precision (Sec. 8.2): without ground truth, a Savitzky-Golay fit of order M = 3 over a window
of 2n + 1 = 15 frames is taken as the reference curve for each joint angle, and the precision
is the mean absolute deviation of the tracked angle from it. The paper reports 3-4°, below 3°
without the upper-arm twists θ7 and θ8 (undefined when the elbow is straight).

With ``SEQ/groundtruth``: the error of every measurement point (MPJPE per joint, mm), the
joint-angle error when ``groundtruth/state.csv`` exists (else the elbow and knee flexion
measured between the segments the true joints define), the body-part size error against
``groundtruth/body.json`` and the frames lost.

Wrists: the paper's model has no wrist (its lower arm runs from the elbow to the fingertips,
Table 2), but the acceptance of issue 7 names wrists. With ``groundtruth/wrists.csv`` (the true
wrist joints; the synthetic studio writes it) the tracked wrist is the point of the lower arm's
axis at ``WRIST_FRACTION`` of the elbow-fingertips distance, a published anthropometric ratio
(not fitted to any truth), and its error is the ``wrists`` group. The same rule applied to the
true elbows and fingertips gives the rule's own floor: not zero where the hand bends at the
wrist (the CMU clips), which the one-segment lower arm cannot follow. A run that measured its
wrists from the voxels (``[wrist]``, :mod:`voxmocap.wrist`) has ``OUT/wrists.csv``: then those
are the tracked wrists (``report["wrists"]["source"]`` is ``"run"``, else ``"rule"``), and on
a clip without ``state.csv`` the elbow flexion from the joints is the angle between the upper
arm (shoulder, elbow) and the forearm (elbow, wrist: the run's wrist, the true one for the
truth) instead of the lower arm's centroid.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from scipy.signal import savgol_filter

from .outputs import ANGLES_CSV, BODY_JSON, JOINTS_CSV, POSES_CSV, read_csv, read_joints

__all__ = [
    "ACCEPTANCE",
    "ACCEPTANCE_GROUPS",
    "WRIST_FRACTION",
    "WRIST_POINTS",
    "WRISTS_CSV",
    "angle_errors",
    "body_size_errors",
    "evaluate_run",
    "flexion_from_points",
    "format_report",
    "joint_errors",
    "precision",
    "wrist_errors",
    "wrists_from_points",
]

# The point groups and angles of the acceptance criteria (issue 7), by Table 2 / Table 1 names.
POINT_GROUPS = {
    "elbows": ("elbow_l", "elbow_r"),
    "knees": ("knee_l", "knee_r"),
    "hands": ("fingertips_l", "fingertips_r"),
    "wrists": ("wrist_l", "wrist_r"),  # from groundtruth/wrists.csv, see wrist_errors
    "feet": ("foot_l", "foot_r"),
}
FLEXION_ANGLES = {"elbows": (9, 10), "knees": (15, 16)}  # θ9/θ10 elbows, θ15/θ16 knees
# The same hinges from Table 2 points: (joint above, hinge, centroid of the segment below). The
# centroid lies on the lower segment's axis in the model and in the synthetic skeleton, so the
# angle between the two segments is the flexion even where the hand or the foot is bent.
FLEXION_POINTS = {
    "elbows": (("shoulder_l", "elbow_l", "lower_arm_l"), ("shoulder_r", "elbow_r", "lower_arm_r")),
    "knees": (("hip_l", "knee_l", "calf_l"), ("hip_r", "knee_r", "calf_r")),
}
ACCEPTANCE = {"limb_mm": 40.0, "flexion_deg": 5.0, "precision_deg": 4.0}
# The groups the acceptance names ("elbows, knees, wrists and feet <= 40 mm"). Without
# true wrists (no groundtruth/wrists.csv) the hands (fingertips) stand in for the wrists, as
# before the wrists were measured; with them the hands are reported but not a criterion.
ACCEPTANCE_GROUPS = ("elbows", "knees", "wrists", "feet")
_STAND_IN = {"wrists": "hands"}

# The true wrists of a sequence: groundtruth/wrists.csv, the columns of joints.csv for
# WRIST_POINTS (frame, time_s, wrist_l_x, ..., wrist_r_z; mm, world frame).
WRISTS_CSV = "wrists.csv"
WRIST_POINTS = ("wrist_l", "wrist_r")
# The tracked wrist: the lower arm's axis point at this fraction of the elbow-fingertips
# distance. Segment lengths as fractions of stature H from Drillis & Contini (1966), as given
# in Winter, "Biomechanics and Motor Control of Human Movement" (4th ed. 2009, Fig. 4.1):
# forearm (elbow-wrist) 0.146 H, hand (wrist-fingertip) 0.108 H, so 0.146 / 0.254 = 0.575.
# A published ratio, not fitted to the synthetic truth (whose adult male has 270 / 450 = 0.600
# on the tracker's lower arm, which ends 12 mm inside the fingertips).
WRIST_FRACTION = 0.146 / (0.146 + 0.108)
_WRIST_FROM = {"wrist_l": ("elbow_l", "fingertips_l"), "wrist_r": ("elbow_r", "fingertips_r")}


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """[start, stop) index ranges where ``mask`` is True."""
    padded = np.concatenate([[False], mask, [False]])
    edges = np.flatnonzero(np.diff(padded.astype(np.int8)))
    return list(zip(edges[::2].tolist(), edges[1::2].tolist(), strict=True))


def precision(
    angles: np.ndarray,
    valid: np.ndarray | None = None,
    n: int = 7,
    order: int = 3,
    names: Sequence[str] | None = None,
) -> dict[str, Any]:
    """Mean absolute deviation of each angle from its Savitzky-Golay fit (Sec. 8.2).

    Parameters
    ----------
    angles : (N, K) float, radians or degrees (the result is in the same unit)
        One column per angle (θ1…θ16 for a run), one row per frame, consecutive frames.
    valid : (N,) bool, optional
        Frames to use (tracked frames). The fit runs on each unbroken stretch of valid frames
        at least ``2n + 1`` long; shorter stretches are left out.
    n, order : the half-window n and the polynomial order M (the paper: n = 7, M = 3)
    names : K column names for the result (default ``theta1``…)

    Returns
    -------
    dict with ``per_angle`` {name: mean |θ - θ_SG|}, ``mean`` over all angles, ``mean_without``
    {"theta7,theta8": …} (the paper's figure without the upper-arm twists when K = 16),
    ``frames`` used, ``window`` = 2n + 1, ``order``.
    """
    angles = np.asarray(angles, dtype=float)
    if angles.ndim != 2:
        raise ValueError(f"angles: expected shape (N, K), got {angles.shape}")
    window = 2 * n + 1
    if order >= window:
        raise ValueError(f"order: must be smaller than the window 2n+1 = {window}, got {order}")
    mask = np.isfinite(angles).all(axis=1)
    if valid is not None:
        valid = np.asarray(valid, dtype=bool)
        if valid.shape != (len(angles),):
            raise ValueError(f"valid: expected shape ({len(angles)},), got {valid.shape}")
        mask &= valid
    names = list(names) if names is not None else [f"theta{i + 1}" for i in range(angles.shape[1])]
    if len(names) != angles.shape[1]:
        raise ValueError(f"names: expected {angles.shape[1]} names, got {len(names)}")
    deviations = []
    for start, stop in _runs(mask):
        if stop - start < window:
            continue
        segment = angles[start:stop]
        reference = savgol_filter(segment, window, order, axis=0, mode="interp")
        deviations.append(np.abs(segment - reference))
    if not deviations:
        return {
            "per_angle": {name: math.nan for name in names},
            "mean": math.nan,
            "mean_without": {},
            "frames": 0,
            "window": window,
            "order": order,
        }
    dev = np.concatenate(deviations)
    per_angle = dev.mean(axis=0)
    result: dict[str, Any] = {
        "per_angle": dict(zip(names, per_angle.tolist(), strict=True)),
        "mean": float(per_angle.mean()),
        "mean_without": {},
        "frames": int(len(dev)),
        "window": window,
        "order": order,
    }
    if angles.shape[1] == 16:
        keep = [i for i in range(16) if i not in (6, 7)]  # θ7, θ8: upper-arm twist
        result["mean_without"]["theta7,theta8"] = float(per_angle[keep].mean())
    return result


def _match_frames(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Indices into a and b of the frame numbers they share."""
    _, ia, ib = np.intersect1d(a, b, return_indices=True)
    return ia, ib


def joint_errors(
    est: np.ndarray,
    gt: np.ndarray,
    names: Sequence[str],
) -> dict[str, Any]:
    """Euclidean error of each point, averaged over the frames where both are finite.

    Parameters
    ----------
    est, gt : (N, P, 3) float, mm (frames already matched)
    names : P point names

    Returns
    -------
    dict with ``per_joint`` {name: mean mm}, ``max_per_joint``, ``mpjpe`` (mean over joints
    and frames), ``groups`` {elbows/knees/hands/feet: mean mm}, ``frames``.
    """
    est = np.asarray(est, dtype=float)
    gt = np.asarray(gt, dtype=float)
    if est.shape != gt.shape or est.ndim != 3 or est.shape[2] != 3:
        raise ValueError(f"est, gt: expected equal shapes (N, P, 3), got {est.shape}, {gt.shape}")
    if len(names) != est.shape[1]:
        raise ValueError(f"names: expected {est.shape[1]} names, got {len(names)}")
    dist = np.linalg.norm(est - gt, axis=2)  # (N, P)
    ok = np.isfinite(dist).all(axis=1)
    dist = dist[ok]
    if len(dist) == 0:
        nan = dict.fromkeys(names, math.nan)
        return {
            "per_joint": nan,
            "max_per_joint": dict(nan),
            "mpjpe": math.nan,
            "groups": {},
            "frames": 0,
        }
    per = dist.mean(axis=0)
    index = {n: i for i, n in enumerate(names)}
    groups = {
        g: float(np.mean([per[index[p]] for p in pts]))
        for g, pts in POINT_GROUPS.items()
        if all(p in index for p in pts)
    }
    return {
        "per_joint": dict(zip(names, per.tolist(), strict=True)),
        "max_per_joint": dict(zip(names, dist.max(axis=0).tolist(), strict=True)),
        "mpjpe": float(dist.mean()),
        "groups": groups,
        "frames": int(len(dist)),
    }


def wrists_from_points(
    points: np.ndarray, names: Sequence[str], fraction: float = WRIST_FRACTION
) -> np.ndarray:
    """The wrists on the lower arms' axes: elbow + ``fraction`` (fingertips - elbow).

    Parameters
    ----------
    points : (N, P, 3) float, mm, with the elbow and fingertips points among ``names``
    names : P point names (Table 2)
    fraction : where the wrist lies from the elbow (0) to the fingertips (1)

    Returns
    -------
    (N, 2, 3) float, mm: left then right (``WRIST_POINTS``)
    """
    points = np.asarray(points, dtype=float)
    if points.ndim != 3 or points.shape[2] != 3:
        raise ValueError(f"points: expected shape (N, P, 3), got {points.shape}")
    index = {n: i for i, n in enumerate(names)}
    missing = [p for pts in _WRIST_FROM.values() for p in pts if p not in index]
    if missing:
        raise ValueError(f"names: the wrists need {', '.join(missing)}")
    out = []
    for wrist in WRIST_POINTS:
        elbow, tips = (points[:, index[p]] for p in _WRIST_FROM[wrist])
        out.append(elbow + fraction * (tips - elbow))
    return np.stack(out, axis=1)


def wrist_errors(
    est: np.ndarray,
    gt: np.ndarray,
    gt_wrists: np.ndarray,
    names: Sequence[str],
    fraction: float = WRIST_FRACTION,
    est_wrists: np.ndarray | None = None,
) -> dict[str, Any]:
    """Error of the tracked wrists (:func:`wrists_from_points`, or the run's own
    ``est_wrists``) against the true wrists.

    Parameters
    ----------
    est, gt : (N, P, 3) float, mm, the tracked and true Table 2 points (frames matched)
    gt_wrists : (N, 2, 3) float, mm, the true wrists (``WRIST_POINTS`` order)
    names : P point names
    fraction : see :func:`wrists_from_points`
    est_wrists : (N, 2, 3) float, mm, optional: the run's measured wrists (``OUT/wrists.csv``)
        instead of the rule on ``est``

    Returns
    -------
    :func:`joint_errors` of the two wrists (``groups`` {"wrists": mm}), plus ``floor`` (the same
    rule on the true elbows and fingertips against the true wrists, mean mm, over the same
    frames: what a tracker with every Table 2 point exact would score), ``floor_per_joint``,
    ``fraction`` and ``source`` ("run" or "rule").
    """
    if est_wrists is None:
        est_w = wrists_from_points(est, names, fraction)
    else:
        est_w = np.asarray(est_wrists, dtype=float)
    gt_w = np.asarray(gt_wrists, dtype=float)
    if gt_w.shape != est_w.shape:
        raise ValueError(f"gt_wrists: expected shape {est_w.shape}, got {gt_w.shape}")
    result = joint_errors(est_w, gt_w, WRIST_POINTS)
    # The floor on the frames the tracked wrists are measured on (both finite).
    keep = np.isfinite(est_w - gt_w).all(axis=(1, 2))
    floor = joint_errors(wrists_from_points(gt[keep], names, fraction), gt_w[keep], WRIST_POINTS)
    result["floor"] = floor["mpjpe"]
    result["floor_per_joint"] = floor["per_joint"]
    result["fraction"] = float(fraction)
    result["source"] = "rule" if est_wrists is None else "run"
    return result


def _wrap(angle: np.ndarray) -> np.ndarray:
    return (angle + np.pi) % (2 * np.pi) - np.pi


def angle_errors(est: np.ndarray, gt: np.ndarray, names: Sequence[str] | None = None) -> dict:
    """Mean absolute difference of θ1…θ16 (radians in, degrees out), wrapped to [-180°, 180°].

    Parameters
    ----------
    est, gt : (N, 16) float, radians (frames already matched)
    """
    est = np.asarray(est, dtype=float)
    gt = np.asarray(gt, dtype=float)
    if est.shape != gt.shape or est.ndim != 2:
        raise ValueError(f"est, gt: expected equal shapes (N, K), got {est.shape}, {gt.shape}")
    names = list(names) if names is not None else [f"theta{i + 1}" for i in range(est.shape[1])]
    err = np.degrees(np.abs(_wrap(est - gt)))
    err = err[np.isfinite(err).all(axis=1)]
    if len(err) == 0:
        return {
            "per_angle": dict.fromkeys(names, math.nan),
            "mean": math.nan,
            "flexion": {},
            "frames": 0,
        }
    per = err.mean(axis=0)
    flexion = {}
    if est.shape[1] == 16:
        flexion = {g: float(per[[i - 1 for i in idx]].mean()) for g, idx in FLEXION_ANGLES.items()}
    return {
        "per_angle": dict(zip(names, per.tolist(), strict=True)),
        "mean": float(per.mean()),
        "flexion": flexion,
        "frames": int(len(err)),
    }


def flexion_from_points(
    points: np.ndarray, names: Sequence[str], wrists: np.ndarray | None = None
) -> dict[str, np.ndarray]:
    """Elbow and knee flexion from joint positions: the angle between a hinge's two segments.

    Parameters
    ----------
    points : (N, P, 3) float, mm
    names : P point names (Table 2); groups whose points are missing are left out
    wrists : (N, 2, 3) float, mm, optional (``WRIST_POINTS`` order): the elbows' lower segment
        runs to the wrist (the forearm's axis) instead of the lower arm's centroid

    Returns
    -------
    dict {"elbows" | "knees": (N, 2) float degrees, left then right; 0 = straight}
    """
    points = np.asarray(points, dtype=float)
    if points.ndim != 3 or points.shape[2] != 3:
        raise ValueError(f"points: expected shape (N, P, 3), got {points.shape}")
    if len(names) != points.shape[1]:
        raise ValueError(f"names: expected {points.shape[1]} names, got {len(names)}")
    index = {n: i for i, n in enumerate(names)}
    out = {}
    for group, hinges in FLEXION_POINTS.items():
        if not all(p in index for hinge in hinges for p in hinge):
            continue
        cols = []
        for k, (above, hinge, below) in enumerate(hinges):
            upper = points[:, index[hinge]] - points[:, index[above]]
            end = points[:, index[below]]
            if wrists is not None and group == "elbows":
                end = np.asarray(wrists, dtype=float)[:, k]
            lower = end - points[:, index[hinge]]
            cos = np.sum(upper * lower, axis=1) / (
                np.linalg.norm(upper, axis=1) * np.linalg.norm(lower, axis=1)
            )
            cols.append(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))
        out[group] = np.stack(cols, axis=1)
    return out


def body_size_errors(est_parts: dict, gt_parts: dict) -> dict[str, Any]:
    """Absolute error of every body-part dimension present in both (mm).

    ``est_parts`` and ``gt_parts`` are dimension dicts (part -> {"length", "radius"} or, for
    the torso, {"length", "width", "depth"}).
    """
    per: dict[str, dict[str, float]] = {}
    errors = []
    for part, dims in gt_parts.items():
        if part not in est_parts:
            continue
        for key, true in dims.items():
            if key in est_parts[part]:
                e = abs(float(est_parts[part][key]) - float(true))
                per.setdefault(part, {})[key] = e
                errors.append(e)
    lengths = [d["length"] for d in per.values() if "length" in d]
    return {
        "per_part": per,
        "mean": float(np.mean(errors)) if errors else math.nan,
        "mean_length": float(np.mean(lengths)) if lengths else math.nan,
    }


def _state_angles(table) -> np.ndarray:
    """θ1…θ16 (radians) from a state table: columns theta1..theta16 if named so, else the
    last 16 of the 23 Eq. (15) parameters."""
    cols = table.columns
    named = [f"theta{i}" for i in range(1, 17)]
    if all(c in cols for c in named):
        return table.values[:, [cols.index(c) for c in named]]
    if len(cols) != 23:
        raise ValueError(f"state table: expected 23 parameters, got {len(cols)} columns")
    return table.values[:, 7:]


def evaluate_run(out: str | Path, seq: str | Path | None = None) -> dict[str, Any]:
    """Evaluate the run in ``out`` (against ``seq/groundtruth`` when it exists).

    Returns a JSON-able dict: ``frames`` (counts per status, lost after acquisition),
    ``precision`` (see :func:`precision`, degrees), and when there is ground truth
    ``joints`` (:func:`joint_errors` on tracked frames), ``joints_all`` (every frame with a
    pose), ``wrists`` (:func:`wrist_errors` on tracked frames, when ``groundtruth/wrists.csv``
    exists; its mean is also ``joints["groups"]["wrists"]``), ``angles``
    (:func:`angle_errors`), ``precision_truth`` (the precision measure of the true angles on
    the same frames: what a perfect tracker scores), ``jitter`` (the measure applied to the
    angle error, tracked − true: the tracker's own frame-to-frame noise), ``body``
    (:func:`body_size_errors`) and ``acceptance`` (each criterion with its value, threshold
    and whether it passes; the groups of ``ACCEPTANCE_GROUPS``, the hands standing in for the
    wrists without true wrists).
    """
    out = Path(out)
    for name in (POSES_CSV, ANGLES_CSV, JOINTS_CSV):
        if not (out / name).is_file():
            raise FileNotFoundError(f"{out / name} not found: is {out} the output of a run?")
    poses = read_csv(out / POSES_CSV)
    status = poses.status if poses.status is not None else np.full(len(poses), "tracking")
    tracked = status == "tracking"
    first_tracked = int(np.argmax(tracked)) if tracked.any() else len(status)
    report: dict[str, Any] = {
        "out": str(out),
        "frames": {
            "total": int(len(poses)),
            **{s: int(np.sum(status == s)) for s in ("acquiring", "tracking", "lost")},
            "lost_after_acquisition": int(np.sum(status[first_tracked:] == "lost")),
        },
    }
    angles_table = read_csv(out / ANGLES_CSV)
    names = [c.removesuffix("_deg") for c in angles_table.columns]
    if not np.array_equal(angles_table.frame, poses.frame):
        raise ValueError(f"{out}: {ANGLES_CSV} and {POSES_CSV} have different frames")
    report["precision"] = precision(angles_table.values, tracked, names=names)

    gt_dir = Path(seq) / "groundtruth" if seq is not None else None
    if gt_dir is None or not gt_dir.is_dir():
        return report
    report["groundtruth"] = str(gt_dir)
    acceptance: dict[str, Any] = {}
    if (gt_dir / "joints.csv").is_file():
        est_table, est_names, est_pts = read_joints(out / JOINTS_CSV)
        gt_table, gt_names, gt_pts = read_joints(gt_dir / "joints.csv")
        common = [n for n in est_names if n in gt_names]
        ie, ig = _match_frames(est_table.frame, gt_table.frame)
        est_sel = est_pts[ie][:, [est_names.index(n) for n in common]]
        gt_sel = gt_pts[ig][:, [gt_names.index(n) for n in common]]
        est_status = status[np.searchsorted(poses.frame, est_table.frame[ie])]
        report["joints"] = joint_errors(
            est_sel[est_status == "tracking"], gt_sel[est_status == "tracking"], common
        )
        report["joints_all"] = joint_errors(est_sel, gt_sel, common)
        # the run's own wrists (voxmocap.wrist), on the frames of joints.csv matched above
        run_wrists = None
        if (out / WRISTS_CSV).is_file():
            run_wrists, _ = _read_wrists(out / WRISTS_CSV, est_table.frame[ie])
        gt_wrists = None
        if (gt_dir / WRISTS_CSV).is_file() and all(
            p in common for pts in _WRIST_FROM.values() for p in pts
        ):
            gt_wrists, iw = _read_wrists(gt_dir / WRISTS_CSV, est_table.frame[ie])
            on = est_status[iw] == "tracking"
            report["wrists"] = wrist_errors(
                est_sel[iw][on],
                gt_sel[iw][on],
                gt_wrists[iw][on],
                common,
                est_wrists=None if run_wrists is None else run_wrists[iw][on],
            )
            groups = {**report["joints"]["groups"], **report["wrists"]["groups"]}
            report["joints"]["groups"] = {g: groups[g] for g in POINT_GROUPS if g in groups}
        report["frames"]["groundtruth"] = int(len(gt_table))
        report["frames"]["without_pose"] = int(
            len(gt_table) - np.sum(np.isfinite(est_sel).all(axis=(1, 2)))
        )
        groups = report["joints"]["groups"]
        for group in ACCEPTANCE_GROUPS:
            key = group if group in groups else _STAND_IN.get(group)
            if key in groups:
                acceptance[f"{key}_mm"] = (groups[key], ACCEPTANCE["limb_mm"])
        if not (gt_dir / "state.csv").is_file():
            # No true angles (a BVH clip): the flexion criterion on the segments' angles.
            on = est_status == "tracking"
            # with the run's wrists and the true ones: the forearms' axes (elbow -> wrist)
            forearms = run_wrists is not None and gt_wrists is not None
            est_flex = flexion_from_points(est_sel, common, run_wrists if forearms else None)
            gt_flex = flexion_from_points(gt_sel, common, gt_wrists if forearms else None)
            report["flexion_elbow_axis"] = "forearm" if forearms else "lower_arm"
            flexion = {}
            for group in est_flex:
                err = np.abs(est_flex[group] - gt_flex[group])[on]
                err = err[np.isfinite(err).all(axis=1)]
                flexion[group] = float(err.mean()) if len(err) else math.nan
            report["flexion_from_joints"] = flexion
            # The precision measure on those four angles, tracked and true: whether the true
            # motion is smooth enough over 2n + 1 frames for the 4° criterion to be reachable.
            report["precision_flexion"] = {
                who: precision(np.concatenate(list(flex.values()), axis=1), on)["mean"]
                for who, flex in (("tracked", est_flex), ("truth", gt_flex))
            }
            for group, value in flexion.items():
                if math.isfinite(value):
                    acceptance[f"{group}_flexion_deg"] = (value, ACCEPTANCE["flexion_deg"])
    if (gt_dir / "state.csv").is_file():
        gt_state = read_csv(gt_dir / "state.csv")
        ie, ig = _match_frames(poses.frame, gt_state.frame)
        sel = tracked[ie]
        est_angles = poses.values[ie][:, 7:]
        gt_angles = _state_angles(gt_state)[ig]
        report["angles"] = angle_errors(est_angles[sel], gt_angles[sel], names)
        # The precision measure assumes the true motion is smooth over 2n + 1 frames; at 10 Hz
        # a run is not (its true angles score 12.8° on the studio run). The truth's own score
        # and the score of the error (the tracker's jitter) say how much of it is tracking.
        report["precision_truth"] = precision(np.degrees(gt_angles), sel, names=names)
        report["jitter"] = precision(np.degrees(_wrap(est_angles - gt_angles)), sel, names=names)
        for group, value in report["angles"]["flexion"].items():
            acceptance[f"{group}_flexion_deg"] = (value, ACCEPTANCE["flexion_deg"])
    if (gt_dir / "body.json").is_file() and (out / BODY_JSON).is_file():
        gt_body = json.loads((gt_dir / "body.json").read_text())
        est_body = json.loads((out / BODY_JSON).read_text())
        report["body"] = body_size_errors(est_body.get("parts", {}), gt_body.get("parts", {}))
    if math.isfinite(report["precision"]["mean"]):
        acceptance["precision_deg"] = (report["precision"]["mean"], ACCEPTANCE["precision_deg"])
    acceptance_out = {
        k: {"value": v, "max": m, "pass": bool(v <= m)} for k, (v, m) in acceptance.items()
    }
    acceptance_out["lost_after_acquisition"] = {
        "value": report["frames"]["lost_after_acquisition"],
        "max": 0,
        "pass": report["frames"]["lost_after_acquisition"] == 0,
    }
    report["acceptance"] = acceptance_out
    return report


def _read_wrists(path: Path, frames: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A wrists.csv (the truth's or a run's) on ``frames``: (len(frames), 2, 3) mm in
    ``WRIST_POINTS`` order, NaN on frames the file does not have, and the indices of the
    frames it has."""
    table, names, pts = read_joints(path)
    if sorted(names) != sorted(WRIST_POINTS):
        raise ValueError(
            f"{path}: expected the points {', '.join(WRIST_POINTS)}, got {', '.join(names)}"
        )
    pts = pts[:, [names.index(n) for n in WRIST_POINTS]]
    out = np.full((len(frames), 2, 3), np.nan)
    i, j = _match_frames(np.asarray(frames), table.frame)
    out[i] = pts[j]
    return out, i


def _f(value: float, unit: str = "") -> str:
    return "   n/a" if value is None or not math.isfinite(value) else f"{value:6.1f}{unit}"


def format_report(report: dict[str, Any]) -> str:
    """A human-readable summary of :func:`evaluate_run`'s result."""
    fr = report["frames"]
    lines = [
        f"frames: {fr['total']} ({fr['acquiring']} acquiring, {fr['tracking']} tracking, "
        f"{fr['lost']} lost; {fr['lost_after_acquisition']} lost after acquisition)"
    ]
    p = report["precision"]
    without = p["mean_without"].get("theta7,theta8", math.nan)
    lines.append(
        f"precision (Savitzky-Golay M={p['order']}, window {p['window']}, {p['frames']} frames): "
        f"{_f(p['mean']).strip()} deg mean, {_f(without).strip()} deg without theta7/theta8"
    )
    if "joints" in report:
        j = report["joints"]
        lines.append(
            f"joint position error (tracked frames, {j['frames']}): "
            f"MPJPE {_f(j['mpjpe']).strip()} mm"
        )
        for name, value in j["per_joint"].items():
            lines.append(f"  {name:<14} {_f(value)} mm   (max {_f(j['max_per_joint'][name])})")
        txt = ", ".join(f"{g} {_f(v).strip()}" for g, v in j["groups"].items())
        lines.append(f"  groups: {txt} mm")
    if "wrists" in report:
        w = report["wrists"]
        how = (
            "measured from the voxels by the run, OUT/wrists.csv"
            if w.get("source") == "run"
            else f"the lower arm's axis at {w['fraction']:.3f} of elbow -> fingertips, "
            "anthropometric"
        )
        lines.append(
            f"wrists ({how}; {w['frames']} frames): {_f(w['mpjpe']).strip()} mm; the rule on "
            f"the true elbows and fingertips (its floor) {_f(w['floor']).strip()} mm"
        )
        for name, value in w["per_joint"].items():
            lines.append(
                f"  {name:<14} {_f(value)} mm   (max {_f(w['max_per_joint'][name])}; "
                f"floor {_f(w['floor_per_joint'][name]).strip()})"
            )
    if "precision_truth" in report:
        lines.append(
            f"  the true angles score {_f(report['precision_truth']['mean']).strip()} deg on the "
            f"same frames; the error's own deviation (jitter): "
            f"{_f(report['jitter']['mean']).strip()} deg"
        )
    if report.get("flexion_from_joints"):
        txt = ", ".join(f"{g} {_f(v).strip()}" for g, v in report["flexion_from_joints"].items())
        axis = (
            "elbows: the forearm to the wrist"
            if report.get("flexion_elbow_axis") == "forearm"
            else "elbows: the lower arm's centroid"
        )
        lines.append(f"flexion error from the joints (no true angles; {axis}): {txt} deg")
        pf = report["precision_flexion"]
        lines.append(
            f"  precision of the four flexion angles: tracked {_f(pf['tracked']).strip()} deg, "
            f"the true motion's own {_f(pf['truth']).strip()} deg"
        )
    if "angles" in report:
        a = report["angles"]
        lines.append(f"joint angle error: {_f(a['mean']).strip()} deg mean")
        for name, value in a["per_angle"].items():
            lines.append(f"  {name:<28} {_f(value)} deg")
    if "body" in report:
        b = report["body"]
        lines.append(
            f"body part size error: {_f(b['mean']).strip()} mm mean, "
            f"lengths {_f(b['mean_length']).strip()} mm"
        )
        for part, dims in b["per_part"].items():
            txt = ", ".join(f"{k} {v:.0f}" for k, v in dims.items())
            lines.append(f"  {part:<12} {txt} mm")
    if "acceptance" in report:
        lines.append("acceptance:")
        for name, a in report["acceptance"].items():
            mark = "PASS" if a["pass"] else "FAIL"
            value = a["value"]
            txt = f"{value:.1f}" if isinstance(value, float) else str(value)
            lines.append(f"  {mark}  {name:<24} {txt:>8}  (max {a['max']})")
    return "\n".join(lines)
