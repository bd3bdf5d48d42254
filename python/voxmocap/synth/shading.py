"""Colour frames of the synthetic studio, to test segmentation (Sec. 4).

The room is a textured box (tiled floor, painted walls with posters); a ceiling lamp (an area
light sampled at a few points) lights room and subject, so the subject casts soft shadows on
the floor and the walls: shadowed background keeps its chromaticity and loses brightness, the
case the segmentation's shadow class handles. The subject's clothes and skin are shaded
(ambient, diffuse and a specular highlight); frames get sensor noise and a slight illumination
flicker. Background-only frames show the empty room with the same noise.
"""

from __future__ import annotations

import numpy as np

from .. import _core
from .render import pixel_grid

ROOM_HALF = (4300.0, 4300.0)  # half extents of the room in x and y, mm
ROOM_HEIGHT = 3300.0
LIGHT = np.array([500.0, -350.0, 3150.0])  # ceiling lamp centre, mm
LIGHT_RADIUS = 300.0  # area light: soft shadow penumbrae
_LIGHT_SAMPLES = np.array([[0.0, 0.0], [1.0, 0.0], [-0.5, 0.87], [-0.5, -0.87]])
AMBIENT = 0.42
DIRECT = 0.75
SHADOW_DEPTH = 0.8  # fraction of the direct light a full shadow removes

_MATERIAL_SPECULAR = {"skin": (0.25, 24.0), "hair": (0.1, 10.0), "shirt": (0.04, 6.0),
                      "trousers": (0.05, 6.0), "shoes": (0.45, 40.0)}  # fmt: skip


def _hash_noise(p: np.ndarray, scale: float, seed: int) -> np.ndarray:
    """Smooth pseudo-random texture in [-1, 1] of world points (N, 3), mm."""
    q = p / scale
    a = np.sin(q[:, 0] * 1.7 + seed) * np.cos(q[:, 1] * 2.3 - 0.5 * seed)
    b = np.sin(q[:, 1] * 3.1 + q[:, 2] * 1.3 + 0.7 * seed) * np.sin(q[:, 0] * 2.9 - q[:, 2] * 0.9)
    c = np.sin((q[:, 0] + q[:, 1] + q[:, 2]) * 5.3 + 1.3 * seed)
    return 0.5 * a + 0.35 * b + 0.15 * c


def room_points(cam) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Where each pixel's ray meets the room.

    Returns
    -------
    points : (H*W, 3) mm world; surface : (H*W,) int (0 floor, 1-4 walls, 5 ceiling);
    normals : (H*W, 3) inward normals of those surfaces.
    """
    w, h = int(cam.width), int(cam.height)
    n = np.asarray(cam.pixels_to_normalized(pixel_grid(w, h)), float)
    n = np.where(np.isfinite(n), n, 0.0)
    R, t = np.asarray(cam.R, float), np.asarray(cam.t, float).ravel()
    d = np.column_stack([n, np.ones(len(n))]) @ R  # R^T (x, y, 1) per row
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    o = -R.T @ t
    planes = [  # (axis, value, inward normal sign)
        (2, 0.0, 1.0), (0, ROOM_HALF[0], -1.0), (0, -ROOM_HALF[0], 1.0),
        (1, ROOM_HALF[1], -1.0), (1, -ROOM_HALF[1], 1.0), (2, ROOM_HEIGHT, -1.0),
    ]  # fmt: skip
    best = np.full(len(d), np.inf)
    surface = np.zeros(len(d), int)
    with np.errstate(divide="ignore", invalid="ignore"):
        for k, (axis, value, _) in enumerate(planes):
            s = (value - o[axis]) / d[:, axis]
            ok = (s > 0) & (s < best)
            best[ok] = s[ok]
            surface[ok] = k
    points = o + best[:, None] * d
    normals = np.zeros_like(points)
    for k, (axis, _, sign) in enumerate(planes):
        normals[surface == k, axis] = sign
    return points, surface, normals


def room_albedo(points: np.ndarray, surface: np.ndarray, seed: int) -> np.ndarray:
    """(N, 3) float albedo in [0, 1] of room points: floor tiles, walls with posters."""
    alb = np.empty((len(points), 3))
    floor = surface == 0
    p = points[floor]
    tile = ((np.floor(p[:, 0] / 500.0) + np.floor(p[:, 1] / 500.0)) % 2)[:, None]
    base = np.where(tile > 0, [[0.62, 0.55, 0.45]], [[0.48, 0.43, 0.36]])
    grout = (np.abs(((p[:, :2] + 250.0) % 500.0) - 250.0) > 242.0).any(axis=1)[:, None]
    alb[floor] = np.where(grout, 0.3, base) * (1.0 + 0.12 * _hash_noise(p, 90.0, seed))[:, None]
    wall_colors = np.array(
        [[0.7, 0.7, 0.68], [0.55, 0.62, 0.7], [0.72, 0.66, 0.55], [0.6, 0.68, 0.58],
         [0.7, 0.7, 0.68], [0.8, 0.8, 0.8]]
    )  # fmt: skip
    rng = np.random.default_rng(seed)
    for k in range(1, 6):
        sel = surface == k
        p = points[sel]
        col = np.broadcast_to(wall_colors[k], (len(p), 3)).copy()
        if k < 5:  # posters and a skirting board
            u = p[:, 1] if k in (1, 2) else p[:, 0]
            for _ in range(3):
                cu, cz = rng.uniform(-3000, 3000), rng.uniform(1200, 2400)
                inside = (np.abs(u - cu) < 350) & (np.abs(p[:, 2] - cz) < 450)
                col[inside] = (
                    rng.uniform(0.15, 0.9, 3)
                    * (1.0 + 0.25 * _hash_noise(p[inside], 60.0, seed + k))[:, None]
                )
            col[p[:, 2] < 120.0] = [0.25, 0.22, 0.2]
        alb[sel] = col * (1.0 + 0.06 * _hash_noise(p, 150.0, seed + 10 * k))[:, None]
    return np.clip(alb, 0.0, 1.0)


def _light_samples() -> np.ndarray:
    return LIGHT + LIGHT_RADIUS * np.column_stack([_LIGHT_SAMPLES, np.zeros(len(_LIGHT_SAMPLES))])


def _direct(points: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """Lambertian irradiance from the lamp (no shadows), normalised to about 1 at the floor."""
    to_l = LIGHT - points
    dist = np.linalg.norm(to_l, axis=1)
    cos = np.maximum(0.0, np.einsum("ij,ij->i", normals, to_l) / dist)
    return cos * (LIGHT[2] / dist) ** 2


class ColorStudio:
    """Renders colour frames of one camera set; keeps the static room per camera."""

    def __init__(self, cameras, seed: int = 0):
        self.cameras = list(cameras)
        self.seed = int(seed)
        self._room = []
        for cam in self.cameras:
            pts, surf, nrm = room_points(cam)
            alb = room_albedo(pts, surf, self.seed)
            self._room.append((pts, alb, _direct(pts, nrm)))

    def background(self, cam_index: int, rng: np.random.Generator, gain: float = 1.0):
        """(H, W, 3) uint8 BGR frame of the empty room."""
        pts, alb, direct = self._room[cam_index]
        rad = alb * (AMBIENT + DIRECT * direct)[:, None]
        return self._expose(rad, cam_index, rng, gain)

    def frame(self, cam_index, primitives, materials, colors, hits, rng, gain=1.0):
        """(H, W, 3) uint8 BGR frame with the subject.

        Parameters
        ----------
        primitives : (P, PRIMITIVE_COLS) posed primitives (for the cast shadows)
        materials : P material names; colors : material -> RGB 0-255
        hits : (ids, depth, normals) of this camera from ``Renderer.hits``
        """
        cam = self.cameras[cam_index]
        pts, alb, direct = self._room[cam_index]
        ids, depth, normals = hits
        ids = ids.ravel()
        # Soft cast shadows on the room: visible fraction of the area light.
        blocked = np.zeros(len(pts))
        for lp in _light_samples():
            blocked += _core.occlusion(primitives, pts, lp)
        shadow = 1.0 - SHADOW_DEPTH * blocked / len(_LIGHT_SAMPLES)
        rad = alb * (AMBIENT + DIRECT * direct * shadow)[:, None]
        fg = ids >= 0
        if fg.any():
            n = normals.reshape(-1, 3)[fg].astype(float)
            d = depth.ravel()[fg].astype(float)
            o = np.asarray(cam.center, float).ravel()
            view = pts[fg] - o
            view /= np.linalg.norm(view, axis=1, keepdims=True)
            p = o + d[:, None] * view
            to_l = LIGHT - p
            dist = np.linalg.norm(to_l, axis=1)
            l_dir = to_l / dist[:, None]
            diff = np.maximum(0.0, np.einsum("ij,ij->i", n, l_dir))
            half = l_dir - view
            half /= np.linalg.norm(half, axis=1, keepdims=True)
            ndh = np.maximum(0.0, np.einsum("ij,ij->i", n, half))
            mats = np.array(materials)[ids[fg]]
            base = np.array([colors.get(m, (128, 128, 128)) for m in materials], float)[ids[fg]]
            base = base / 255.0 * (1.0 + 0.05 * _hash_noise(p, 40.0, self.seed))[:, None]
            ks = np.array([_MATERIAL_SPECULAR.get(m, (0.05, 8.0))[0] for m in mats])
            ex = np.array([_MATERIAL_SPECULAR.get(m, (0.05, 8.0))[1] for m in mats])
            fall = (LIGHT[2] / dist) ** 2
            rad[fg] = (
                base * (AMBIENT + DIRECT * diff * fall)[:, None] + (ks * ndh**ex * fall)[:, None]
            )
        return self._expose(rad, cam_index, rng, gain)

    def _expose(self, rad, cam_index, rng, gain):
        cam = self.cameras[cam_index]
        h, w = int(cam.height), int(cam.width)
        img = rad.reshape(h, w, 3) * (190.0 * gain)
        img += rng.normal(0.0, 2.5, img.shape)  # sensor noise
        rgb = np.clip(np.rint(img), 0, 255).astype(np.uint8)
        return np.ascontiguousarray(rgb[..., ::-1])  # BGR for cv2.imwrite
