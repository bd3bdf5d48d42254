"""Silhouette and calibration noise of a real studio, for testing the pipeline's robustness.

Levels: ``"mild"`` (what a good background subtraction leaves) and ``"strong"``. Per camera and
frame: erosion or dilation of the outline, holes inside the person, spurious blobs in the
background, occasionally a dropped frame (an empty mask); once per sequence, a small error in
the written calibration (the rendering used the true cameras).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class NoiseLevel:
    morph_prob: float  # probability that a mask is eroded or dilated
    morph_px: int  # largest erosion / dilation radius (px)
    holes: int  # largest number of holes per mask
    hole_px: tuple[int, int]  # hole radius range (px)
    blobs: int  # largest number of spurious blobs per mask
    blob_px: tuple[int, int]
    drop_prob: float  # probability that a camera drops a frame
    calib_rot_deg: float  # std of the calibration rotation error
    calib_trans_mm: float  # std of the calibration translation error


NOISE_LEVELS = {
    "mild": NoiseLevel(0.5, 1, 2, (2, 4), 2, (2, 5), 0.01, 0.1, 2.0),
    "strong": NoiseLevel(0.8, 3, 5, (3, 8), 6, (3, 12), 0.04, 0.35, 8.0),
}


def get_level(noise: str | None) -> NoiseLevel | None:
    if noise is None or noise == "none":
        return None
    if noise not in NOISE_LEVELS:
        raise ValueError(f"noise: expected one of {tuple(NOISE_LEVELS)} or None, got {noise!r}")
    return NOISE_LEVELS[noise]


def _disk(r: int) -> np.ndarray:
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))


def corrupt_mask(mask: np.ndarray, level: NoiseLevel, rng: np.random.Generator) -> np.ndarray:
    """A noisy copy of a (H, W) uint8 silhouette (``rng`` decides everything)."""
    out = mask.copy()
    h, w = out.shape
    if rng.random() < level.morph_prob:
        r = int(rng.integers(1, level.morph_px + 1))
        op = cv2.erode if rng.random() < 0.5 else cv2.dilate
        out = op(out, _disk(r))
    ys, xs = np.nonzero(mask)
    for _ in range(int(rng.integers(0, level.holes + 1))):
        if len(xs) == 0:
            break
        k = int(rng.integers(len(xs)))
        r = int(rng.integers(level.hole_px[0], level.hole_px[1] + 1))
        cv2.circle(out, (int(xs[k]), int(ys[k])), r, 0, -1)
    for _ in range(int(rng.integers(0, level.blobs + 1))):
        c = (int(rng.integers(w)), int(rng.integers(h)))
        axes = tuple(int(rng.integers(level.blob_px[0], level.blob_px[1] + 1)) for _ in range(2))
        cv2.ellipse(out, c, axes, float(rng.uniform(0, 180)), 0, 360, 255, -1)
    return out


def perturb_pose(R: np.ndarray, t: np.ndarray, level: NoiseLevel, rng: np.random.Generator):
    """A camera pose (world->camera R, t in mm) with a small random calibration error."""
    rvec = rng.normal(0.0, np.radians(level.calib_rot_deg), 3)
    dR, _ = cv2.Rodrigues(rvec)
    return dR @ R, dR @ t + rng.normal(0.0, level.calib_trans_mm, 3)
