"""Is the acquired body model consistent with the voxels? (a check after Sec. 7's acquisition)

Sec. 7.2 refines the lengths from measurements that can all be wrong together: a first frame
with the arms above the head, or a start whose limbs are mislabeled, gives a model 100-250 mm
off that tracks without a single lost frame (jumping jack seed 5 before ``height_from_head``:
calves 114 mm long, feet 210 mm off; CMU jumps seed 3: arms 154 mm long, hands 266 mm off).
The tracker fits such a model as well as it can, so its fit error stays normal; what gives it
away is where the model lies against the voxels: a limb part too long for the person sticks
out of them (the fitted calves of jumping jack seed 5 were 33-35 % outside the voxels, its
feet 220 mm from the nearest voxel; a right model's limb parts 0-3 %).

``limb_outside`` measures one frame, ``ModelCheck`` takes the median of each limb part over
the first tracked frames and judges it. The acquired model has one length per left/right pair
(Sec. 7.2's network measures the mean of both sides), so a wrong length shows on both sides,
while a limb the tracking lost sticks out on its own: with ``other_side`` a part fails only
when its mirror part lies outside too (CMU jumps from its real start, seed 3: the right forearm
lost in frames 7-17, 31 % outside, the left 4 %, a model within 45 mm of the truth; tracked
with the true model, 42 and 4 %; the jumping jack's body 17 % too large: forearms 55 / 44 %,
calves 38 / 35 %; CMU jumps' arms 154 mm too long, tracked from the first frame, seeds 0-3:
28-38 % and 11-26 %). A wrong length can still show on one side only: the other side's arm,
folded or against the body, hides its excess in the voxels (fixed bodies tracked from the first
frame: CMU jumps, upper arms 80 mm long, the left forearm 26-100 % outside in every frame, the
right 0-28 %). With ``one_side`` a part fails on its own when it lies outside by more than that
in ``one_side_frames`` of the frames: a limb lost by the tracking comes and goes (the true
bodies' worst one-sided parts: over 30 % in at most 7 of 10 frames), a wrong length stays.
Units: mm.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .body import PART_NAMES
from .labeling import LIMBS

__all__ = ["ModelCheck", "ModelCheckResult", "limb_outside"]


# The eight limb parts with the points that bound them: (part, start point, end point).
_SEGMENTS = tuple(
    (part, a, b)
    for _, upper, lower, joint, middle, end in LIMBS
    for part, a, b in ((upper, joint, middle), (lower, middle, end))
)
# Each entry of _SEGMENTS' mirror part's entry (left arm <-> right arm, left leg <-> right leg),
# by name, so it follows LIMBS' order.
_SEGMENT_NAMES = [PART_NAMES[p] for p, _, _ in _SEGMENTS]
_MIRROR = tuple(_SEGMENT_NAMES.index(n[:-1] + {"l": "r", "r": "l"}[n[-1]]) for n in _SEGMENT_NAMES)


def limb_outside(centers: np.ndarray, voxel_size: float, points: np.ndarray) -> np.ndarray:
    """Fraction of each limb part's axis lying outside the voxels, for one frame.

    The axis of every limb part (joint to joint, ``points`` of the model's pose) is sampled
    every half voxel; a sample is outside when no voxel centre is within 1.5 voxels of it
    (the voxel's own half-diagonal is 0.87 voxels: the axis of a part inside the person is
    always within that of some voxel centre).

    Parameters
    ----------
    centers : (M, 3) voxel centres (mm)
    voxel_size : mm
    points : (23, 3) the model's points (``BodyModel.points``), mm

    Returns
    -------
    (8,) float : fraction outside per limb part, in the order of ``_SEGMENTS`` (Fig. 17:
        upper arm l, lower arm l, upper arm r, lower arm r, thigh l, calf l, thigh r, calf r);
        all ones when there are no voxels
    """
    from scipy.spatial import cKDTree

    centers = np.asarray(centers, float)
    points = np.asarray(points, float)
    if centers.ndim != 2 or centers.shape[1] != 3:
        raise ValueError(f"centers: expected (M, 3), got {centers.shape}")
    if points.shape != (23, 3):
        raise ValueError(f"points: expected (23, 3), got {points.shape}")
    if not voxel_size > 0:
        raise ValueError(f"voxel_size: expected > 0, got {voxel_size}")
    out = np.ones(len(_SEGMENTS))
    if len(centers) == 0 or not np.isfinite(points).all():
        return out
    parts = []
    for _, a, b in _SEGMENTS:
        pa, pb = points[a], points[b]
        n = max(int(np.linalg.norm(pb - pa) / (0.5 * voxel_size)), 2)
        parts.append(pa + (pb - pa) * np.linspace(0.0, 1.0, n)[:, None])
    # Every sample in one query. The unbalanced tree (sliding midpoint) builds in half the
    # time of the default's and finds the same neighbours: the search is exact either way.
    tree = cKDTree(centers, balanced_tree=False, compact_nodes=False)
    d, _ = tree.query(np.concatenate(parts), distance_upper_bound=1.5 * voxel_size)
    start = 0
    for k, part in enumerate(parts):
        out[k] = float(np.mean(~np.isfinite(d[start : start + len(part)])))
        start += len(part)
    return out


@dataclass
class ModelCheckResult:
    """The check's verdict.

    ok : the model is consistent with the voxels.
    frames : tracked frames it looked at.
    outside : part name -> median fraction of its axis outside the voxels over those frames.
    worst : the part with the largest fraction (of those that fail the check, when some do);
        message : a sentence for the user.
    """

    ok: bool
    frames: int
    outside: dict[str, float] = field(default_factory=dict)
    worst: str = ""
    message: str = ""

    def as_dict(self) -> dict:
        return {
            "ok": self.ok,
            "frames": self.frames,
            "outside": dict(self.outside),
            "worst": self.worst,
            "message": self.message,
        }


class ModelCheck:
    """Collects ``limb_outside`` over the first tracked frames and judges the model.

    Parameters
    ----------
    frames : how many tracked frames to look at (the median over them is judged: one frame
        with a limb mislabeled must not condemn the model).
    max_outside : a limb part whose median fraction outside the voxels exceeds this means the
        model is inconsistent with the person.
    other_side : a part over ``max_outside`` fails only when its mirror part's (the other
        side's) median exceeds this fraction too: one limb lost by the tracking does not
        condemn the model; 0: one side is enough.
    one_side, one_side_frames : ... or, on its own, when its fraction exceeds ``one_side`` in
        at least ``one_side_frames`` of the frames (a fraction of them): a lost limb comes and
        goes, a wrong length stays; ``one_side`` 0: off.
    """

    def __init__(
        self,
        frames: int = 10,
        max_outside: float = 0.2,
        other_side: float = 0.1,
        one_side: float = 0.3,
        one_side_frames: float = 0.9,
    ):
        if int(frames) < 1:
            raise ValueError(f"frames: expected >= 1, got {frames}")
        if not 0.0 < max_outside < 1.0:
            raise ValueError(f"max_outside: expected in (0, 1), got {max_outside}")
        if not 0.0 <= other_side < 1.0:
            raise ValueError(f"other_side: expected in [0, 1), got {other_side}")
        if not 0.0 <= one_side < 1.0:
            raise ValueError(f"one_side: expected in [0, 1), got {one_side}")
        if not 0.0 < one_side_frames <= 1.0:
            raise ValueError(f"one_side_frames: expected in (0, 1], got {one_side_frames}")
        self.frames = int(frames)
        self.max_outside = float(max_outside)
        self.other_side = float(other_side)
        self.one_side = float(one_side)
        self.one_side_frames = float(one_side_frames)
        self._values: list[np.ndarray] = []

    @property
    def done(self) -> bool:
        return len(self._values) >= self.frames

    def add(self, centers: np.ndarray, voxel_size: float, points: np.ndarray) -> None:
        """One tracked frame: the voxel centres (M, 3) and the fitted model's points (23, 3)."""
        if not self.done:
            self._values.append(limb_outside(centers, voxel_size, points))

    def values(self) -> list[list[float]]:
        """The frames' measurements so far (JSON-able, for ``Tracker.snapshot``)."""
        return [v.tolist() for v in self._values]

    def restore(self, values) -> None:
        """Continue from ``values()`` of an earlier check."""
        arr = [np.asarray(v, float) for v in values]
        if any(v.shape != (len(_SEGMENTS),) for v in arr):
            raise ValueError(f"values: expected rows of {len(_SEGMENTS)} fractions")
        self._values = arr[: self.frames]

    def result(self) -> ModelCheckResult:
        """The verdict over the frames added so far (ok when none were)."""
        if not self._values:
            return ModelCheckResult(True, 0, message="no tracked frame checked")
        values = np.asarray(self._values)
        med = np.median(values, axis=0)
        names = [PART_NAMES[p] for p, _, _ in _SEGMENTS]
        outside = {name: round(float(v), 3) for name, v in zip(names, med, strict=True)}
        mirror = med[list(_MIRROR)]
        n = len(self._values)
        fails = med > self.max_outside
        alone = np.zeros_like(fails)
        if self.other_side > 0:
            if self.one_side > 0:
                # a part outside in (nearly) every frame: not a limb lost for a while
                need = math.ceil(self.one_side_frames * n - 1e-9)
                alone = fails & ((values > self.one_side).sum(axis=0) >= need)
            fails &= (mirror > self.other_side) | alone
        ok = not fails.any()
        # the worst part: the one farthest outside (of those that fail the check, if any)
        k = int(np.argmax(np.where(fails, med, -1.0) if not ok else med))
        worst = names[k]
        if ok:
            message = f"body model consistent with the voxels over {n} frames"
        elif alone[k] and mirror[k] <= self.other_side:
            count = int((values[:, k] > self.one_side).sum())
            message = (
                f"body model inconsistent with the voxels: {worst} {100 * outside[worst]:.0f} % "
                f"outside them (median over {n} frames), over {100 * self.one_side:.0f} % in "
                f"{count} of the {n} frames (not a limb lost for a while)"
            )
        elif self.other_side > 0:
            other = names[_MIRROR[k]]
            message = (
                f"body model inconsistent with the voxels: {worst} {100 * outside[worst]:.0f} % "
                f"and {other} {100 * outside[other]:.0f} % outside them (medians over {n} "
                f"frames; at most {100 * self.max_outside:.0f} % where the other side's is over "
                f"{100 * self.other_side:.0f} %)"
            )
        else:
            message = (
                f"body model inconsistent with the voxels: {worst} {100 * outside[worst]:.0f} % "
                f"outside them (median over {n} frames, at most {100 * self.max_outside:.0f} %)"
            )
        return ModelCheckResult(ok, n, outside, worst, message)
