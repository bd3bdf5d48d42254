"""Exact silhouettes by ray casting (C++ ``_core.StudioRenderer``).

Every pixel's ray is undistorted once per camera with ``Camera.pixels_to_normalized``, so a
silhouette is exactly the set of pixels whose line of sight meets the subject, whatever the
lens distortion.
"""

from __future__ import annotations

import numpy as np

from .. import _core


def pixel_grid(width: int, height: int) -> np.ndarray:
    """(width*height, 2) float64 pixel coordinates (u, v), row-major (pixel (u, v) at v*w+u)."""
    v, u = np.mgrid[0:height, 0:width]
    return np.stack([u.ravel(), v.ravel()], axis=1).astype(np.float64)


class Renderer:
    """Silhouettes (and primitive ids, depth, normals) of posed primitives in a set of cameras.

    Parameters
    ----------
    cameras : list of Camera (``width``, ``height``, ``R``, ``t``, ``pixels_to_normalized``)
    """

    def __init__(self, cameras):
        self.cameras = list(cameras)
        self._core = _core.StudioRenderer()
        for cam in self.cameras:
            w, h = int(cam.width), int(cam.height)
            normalized = np.asarray(cam.pixels_to_normalized(pixel_grid(w, h)), dtype=np.float64)
            # Pixels outside the lens model's valid range cannot see anything.
            normalized = np.where(np.isfinite(normalized), normalized, 1e6)
            self._core.add_camera(
                w, h, np.asarray(cam.R, float), np.asarray(cam.t, float).ravel(),
                np.ascontiguousarray(normalized),
            )  # fmt: skip

    def masks(self, primitives: np.ndarray) -> list[np.ndarray]:
        """Silhouettes: list of (H, W) uint8, 255 where the subject is seen."""
        return self._core.render_masks(np.ascontiguousarray(primitives, dtype=np.float64))

    def hits(self, primitives: np.ndarray):
        """Nearest hits: lists of (H, W) int16 primitive ids (-1 background), (H, W) float32
        distances along the rays (mm) and (H, W, 3) float32 world normals."""
        return self._core.render_hits(np.ascontiguousarray(primitives, dtype=np.float64))
