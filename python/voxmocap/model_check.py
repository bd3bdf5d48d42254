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
the first tracked frames and judges it. Units: mm.
"""

from __future__ import annotations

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
    worst : the part with the largest fraction; message : a sentence for the user.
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
    """

    def __init__(self, frames: int = 10, max_outside: float = 0.2):
        if int(frames) < 1:
            raise ValueError(f"frames: expected >= 1, got {frames}")
        if not 0.0 < max_outside < 1.0:
            raise ValueError(f"max_outside: expected in (0, 1), got {max_outside}")
        self.frames = int(frames)
        self.max_outside = float(max_outside)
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
        med = np.median(np.asarray(self._values), axis=0)
        outside = {
            PART_NAMES[p]: round(float(v), 3) for (p, _, _), v in zip(_SEGMENTS, med, strict=True)
        }
        worst = max(outside, key=outside.get)
        ok = outside[worst] <= self.max_outside
        n = len(self._values)
        message = (
            f"body model consistent with the voxels over {n} frames"
            if ok
            else f"body model inconsistent with the voxels: {worst} {100 * outside[worst]:.0f} % "
            f"outside them (median over {n} frames, at most {100 * self.max_outside:.0f} %)"
        )
        return ModelCheckResult(ok, n, outside, worst, message)
