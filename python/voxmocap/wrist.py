"""The wrists measured from the voxels (beyond the paper; ``[wrist]``).

The paper's lower arm is one rigid segment from the elbow to the fingertips (Table 2), so a
hand bent at the wrist is outside the model: the rule of :mod:`voxmocap.evaluate` (the wrist at
``WRIST_FRACTION`` of elbow -> fingertips) cannot follow it, and the bent hand's voxels pull
the fitted lower arm off the forearm. After a frame is tracked and labeled, each wrist is
measured from that lower arm's voxels with a two-segment chain hung from the tracked elbow:

- the forearm: the voxels labeled as that lower arm that lie within the forearm's reach of the
  elbow (farther than a quarter of it along the current axis, within ``forearm length +
  0.3 radius`` of the elbow, within ``1.5 radius + half a voxel`` of the axis); a line is
  fitted to them (their principal axis through their mean) and the wrist is the point of that
  line at the forearm's length from the elbow, the axis turned at most ``cone`` degrees from the
  model's lower arm; a few iterations, each selecting about the last axis. The forearm's length
  is ``forearm_fraction`` of the model's lower-arm length (the anthropometric 0.575 of the rule);
- the hand: the voxels beyond the wrist (farther than the forearm plus half a radius from the
  elbow); its direction from the wrist to their mean. The chain's bend is the angle between the
  forearm and the hand.

Which wrist is written (``source``): ``fit`` (2) where the bend is at least ``min_bend``
degrees and the chain has ``min_gain`` more of the lower arm's voxels within a radius (and half
a voxel) of it than the model's straight lower arm; ``straight`` (1) where the voxels show no
such bend (or no hand, or the chain explains them no better: a bend measured from stray voxels,
as the salsa's arms beside the body): the rule on the tracked model; ``thin`` (0) where the
forearm has fewer voxels than ``min_evidence`` of a full forearm's (the carve can keep as little
as a tenth of a thin hanging forearm): the rule too. The chain is measured in numpy: 0.5-0.8 ms
a frame (median) on the CMU walk, ``bench/wrist_time.py``.

Outputs (``voxmocap.runner``): ``OUT/wrists.csv`` in the columns of ``groundtruth/wrists.csv``
(``frame, time_s, wrist_l_x … wrist_r_z``, mm, world frame; NaN without a pose) and
``OUT/wrist_fit.csv`` (``frame, time_s, source_l, source_r, bend_l_deg, bend_r_deg``: the codes
above and the measured bend, NaN where the forearm was too thin). With ``smooth.enabled`` the
per-frame wrists go to ``wrists_filtered.csv`` and ``wrists.csv`` is written at the end from
the smoothed poses: each measured wrist kept in its lower arm's frame
(:func:`wrists_on_pose`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .evaluate import WRIST_FRACTION, WRIST_POINTS

__all__ = [
    "SOURCES",
    "WRIST_FIT_CSV",
    "WristFit",
    "WristParams",
    "fit_wrist",
    "fit_wrists",
    "frame_wrists",
    "wrist_fit_columns",
    "wrists_on_pose",
]

WRIST_FIT_CSV = "wrist_fit.csv"
# source codes in wrist_fit.csv
SOURCES = ("thin", "straight", "fit")
_SIDES = (("l", "lower_arm_l"), ("r", "lower_arm_r"))


@dataclass(frozen=True)
class WristParams:
    """The ``[wrist]`` keys (see config.py)."""

    forearm_fraction: float = WRIST_FRACTION
    min_evidence: float = 0.3
    min_bend: float = 15.0
    cone: float = 40.0
    iterations: int = 3
    min_gain: float = 0.1

    @classmethod
    def from_config(cls, config: Any) -> WristParams:
        w = config.wrist
        return cls(
            forearm_fraction=float(w.forearm_fraction),
            min_evidence=float(w.min_evidence),
            min_bend=float(w.min_bend),
            cone=float(w.cone),
            iterations=int(w.iterations),
            min_gain=float(w.min_gain),
        )


@dataclass
class WristFit:
    """One measured wrist: ``point`` (3,) mm, ``source`` (index into SOURCES), ``bend`` (deg,
    NaN when the forearm was too thin), ``n_forearm`` (voxels the forearm was fitted to)."""

    point: np.ndarray
    source: int
    bend: float
    n_forearm: int


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v)
    return v / n if n > 0 else v


def _clamp_to_cone(d: np.ndarray, d0: np.ndarray, cone_deg: float) -> np.ndarray:
    cos = float(np.clip(d @ d0, -1.0, 1.0))
    if np.degrees(np.arccos(cos)) <= cone_deg:
        return d
    axis = np.cross(d0, d)
    if np.linalg.norm(axis) < 1e-12:
        return d0
    axis = _unit(axis)
    c = np.radians(cone_deg)
    return d0 * np.cos(c) + np.cross(axis, d0) * np.sin(c)


def fit_wrist(
    elbow: np.ndarray,
    fingertips: np.ndarray,
    length: float,
    radius: float,
    points: np.ndarray,
    voxel_size: float,
    params: WristParams | None = None,
) -> WristFit:
    """Measure one wrist from its lower arm's voxels (module docstring).

    Parameters
    ----------
    elbow, fingertips : (3,) mm, the tracked model's points (the elbow stays fixed)
    length, radius : the model's lower arm (elbow to fingertips), mm
    points : (M, 3) mm, the voxel centres of that lower arm (its labels)
    voxel_size : mm
    params : the ``[wrist]`` keys (default: their defaults)
    """
    params = params or WristParams()
    elbow = np.asarray(elbow, dtype=float)
    d0 = _unit(np.asarray(fingertips, dtype=float) - elbow)
    lf = params.forearm_fraction * float(length)
    rule = elbow + lf * d0
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    if not np.isfinite(rule).all() or np.linalg.norm(d0) == 0:
        return WristFit(rule, 0, float("nan"), 0)
    q = pts - elbow
    r2 = np.einsum("ij,ij->i", q, q)
    # a full forearm's voxels in the selected stretch (0.25 .. 1 of its length)
    expected = np.pi * radius**2 * 0.75 * lf / voxel_size**3
    near = r2 < (lf + 0.3 * radius) ** 2  # within the forearm's reach of the elbow
    qn, r2n = q[near], r2[near]
    perp_max2 = (1.5 * radius + voxel_size / 2) ** 2
    d = d0
    n = 0
    for _ in range(max(1, params.iterations)):
        along = qn @ d
        sel = (along > 0.25 * lf) & (r2n - along**2 < perp_max2)
        n = int(np.count_nonzero(sel))
        if n < max(params.min_evidence * expected, 3):
            return WristFit(rule, 0, float("nan"), n)
        m = qn[sel]
        c = m.mean(axis=0)
        _, vecs = np.linalg.eigh((m - c).T @ (m - c))
        a = vecs[:, -1] * (1.0 if vecs[:, -1] @ d >= 0 else -1.0)
        foot = c - (c @ a) * a  # the line's point nearest the elbow
        h = float(np.linalg.norm(foot))
        nd = _unit(foot + np.sqrt(max(lf**2 - h**2, 0.0)) * a)
        d = _clamp_to_cone(nd, d0, params.cone)
    wrist = elbow + lf * d
    lh = float(length) - lf
    to_wrist = pts - wrist
    hand = (
        (r2 > (lf + 0.5 * radius) ** 2)
        & (to_wrist @ d > 0)
        & (np.einsum("ij,ij->i", to_wrist, to_wrist) < (lh + radius) ** 2)
    )
    if np.count_nonzero(hand) < 3:
        return WristFit(rule, 1, 0.0, n)
    d2 = _unit(to_wrist[hand].mean(axis=0))
    bend = float(np.degrees(np.arccos(np.clip(d @ d2, -1.0, 1.0))))
    if bend < params.min_bend:
        return WristFit(rule, 1, bend, n)
    if params.min_gain > 0:
        # the chain must explain more of the lower arm's voxels than the model's straight axis
        tips = wrist + lh * d2
        near2 = (radius + voxel_size / 2) ** 2
        chain = np.minimum(_seg_dist2(pts, elbow, wrist), _seg_dist2(pts, wrist, tips)) < near2
        straight = _seg_dist2(pts, elbow, elbow + float(length) * d0) < near2
        if np.count_nonzero(chain) < (1.0 + params.min_gain) * np.count_nonzero(straight):
            return WristFit(rule, 1, bend, n)
    return WristFit(wrist, 2, bend, n)


def _seg_dist2(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Squared distances of the points p (M, 3) to the segment a-b."""
    ab = b - a
    t = np.clip((p - a) @ ab / max(float(ab @ ab), 1e-12), 0.0, 1.0)
    e = p - (a + t[:, None] * ab)
    return np.einsum("ij,ij->i", e, e)


def fit_wrists(
    model: Any,
    joints: np.ndarray,
    centers: np.ndarray,
    labels: np.ndarray,
    voxel_size: float,
    params: WristParams | None = None,
) -> list[WristFit]:
    """Both wrists of a tracked frame (left, right: ``WRIST_POINTS``).

    Parameters
    ----------
    model : the tracked BodyModel (its lower arms' lengths and radii)
    joints : (23, 3) mm, the frame's measurement points (Table 2)
    centers : (M, 3) mm, the frame's voxel centres
    labels : (M,) part index per voxel (``Labels.labels``)
    voxel_size : mm
    """
    from .body import PART_NAMES, POINT_NAMES

    joints = np.asarray(joints, dtype=float)
    labels = np.asarray(labels)
    dims = model.dimensions_view
    out = []
    for side, part in _SIDES:
        e = joints[POINT_NAMES.index(f"elbow_{side}")]
        t = joints[POINT_NAMES.index(f"fingertips_{side}")]
        pts = centers[np.flatnonzero(labels == PART_NAMES.index(part))]
        out.append(
            fit_wrist(e, t, dims[part]["length"], dims[part]["radius"], pts, voxel_size, params)
        )
    return out


def frame_wrists(
    result: Any, model: Any, params: WristParams | None = None
) -> tuple[np.ndarray, list[float], list[float]]:
    """The wrists of one tracked frame, as ``wrists.csv`` and ``wrist_fit.csv`` hold them.

    Parameters
    ----------
    result : a :class:`voxmocap.tracker.FrameResult` (its joints, voxels and labels)
    model : the BodyModel the frame was tracked with (``Tracker.model``)
    params : the ``[wrist]`` keys (default: their defaults)

    Returns
    -------
    points : (2, 3) mm, left then right (``WRIST_POINTS``); NaN without a pose
    sources : the two ``SOURCES`` codes (NaN without a pose; 0 without labels: an acquisition
        frame, the rule on the model's straight lower arm)
    bends : the two measured bends, degrees (NaN where not measured)
    """
    from .body import POINT_NAMES
    from .evaluate import wrists_from_points

    params = params or WristParams()
    points = np.full((len(WRIST_POINTS), 3), np.nan)
    sources = [float("nan")] * len(WRIST_POINTS)
    bends = [float("nan")] * len(WRIST_POINTS)
    if result.joints is None:
        return points, sources, bends
    if model is not None and result.labels is not None and result.voxels is not None:
        fits = fit_wrists(
            model,
            result.joints,
            result.voxels.centers,
            result.labels.labels,
            result.voxels.voxel_size,
            params,
        )
        return (
            np.stack([f.point for f in fits]),
            [float(f.source) for f in fits],
            [f.bend for f in fits],
        )
    points = wrists_from_points(result.joints[None], POINT_NAMES, params.forearm_fraction)[0]
    return points, [0.0] * len(WRIST_POINTS), bends


def wrists_on_pose(
    model: Any, state_from: np.ndarray, state_to: np.ndarray, wrists: np.ndarray
) -> np.ndarray:
    """(2, 3) the wrists measured on the pose ``state_from`` carried to ``state_to``: each kept
    in its lower arm's local frame (the smoothed poses' wrists). NaN rows stay NaN."""
    from .body import PART_NAMES

    wrists = np.asarray(wrists, dtype=float).reshape(len(WRIST_POINTS), 3)
    poses = model.part_poses(state_from)
    out = np.full_like(wrists, np.nan)
    for k, (_, part) in enumerate(_SIDES):
        if not np.isfinite(wrists[k]).all():
            continue
        i = PART_NAMES.index(part)
        rot, t = poses[i][:3, :3], poses[i][:3, 3]
        local = rot.T @ (wrists[k] - t)
        out[k] = model.points_on_part(i, local[None], state_to)[0]
    return out


def wrist_fit_columns() -> list[str]:
    """wrist_fit.csv's columns after frame and time_s."""
    return [
        *(f"source_{s}" for s, _ in _SIDES),
        *(f"bend_{s}_deg" for s, _ in _SIDES),
    ]


def wrist_columns(names: Sequence[str] = WRIST_POINTS) -> list[str]:
    """wrists.csv's columns after frame and time_s (those of groundtruth/wrists.csv)."""
    return [f"{n}_{c}" for n in names for c in "xyz"]
