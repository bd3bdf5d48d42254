"""A small analytic scene: solids, a ring of cameras and exact silhouettes.

Used by ``voxmocap demo`` (until the synthetic studio exists), by the carving tests and by the
carving benchmark. Every solid is convex (or a union of convex pieces), so a camera ray
through a pixel centre is inside it on one interval of its parameter: a pixel is foreground
when that interval reaches in front of the camera. Lengths in mm, world frame z up.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ._core import Camera

__all__ = [
    "Sphere",
    "Ellipsoid",
    "Box",
    "Cylinder",
    "Capsule",
    "look_at",
    "camera_ring",
    "render_silhouettes",
    "contains",
    "person",
]


def _quadratic_interval(a, b, c):
    """t interval where a t² + 2 b t + c <= 0 (a > 0); empty as (inf, -inf)."""
    disc = b * b - a * c
    ok = disc >= 0
    s = np.sqrt(np.where(ok, disc, 0.0))
    t0 = np.where(ok, (-b - s) / a, np.inf)
    t1 = np.where(ok, (-b + s) / a, -np.inf)
    return t0, t1


@dataclass(frozen=True)
class Ellipsoid:
    """Solid ellipsoid: centre (3,), semi-axes radii (3,), rotation R (3, 3) (columns = axes)."""

    center: Sequence[float]
    radii: Sequence[float]
    R: np.ndarray = field(default_factory=lambda: np.eye(3))

    def _local(self, p):
        return ((np.asarray(p) - self.center) @ np.asarray(self.R)) / self.radii

    def contains(self, p):
        return np.sum(self._local(p) ** 2, axis=-1) <= 1.0

    def bounding_sphere(self):
        return np.asarray(self.center, float), float(np.max(self.radii))

    def interval(self, o, d):
        o_l = ((o - self.center) @ np.asarray(self.R)) / self.radii
        d_l = (d @ np.asarray(self.R)) / self.radii
        return _quadratic_interval(
            np.sum(d_l * d_l, axis=-1), np.sum(o_l * d_l, axis=-1), np.sum(o_l * o_l, axis=-1) - 1
        )


def Sphere(center, radius) -> Ellipsoid:  # noqa: N802 - reads as a shape constructor
    """Solid sphere."""
    return Ellipsoid(tuple(center), (radius, radius, radius))


@dataclass(frozen=True)
class Box:
    """Solid box: centre (3,), half-sizes (3,), rotation R (3, 3) (columns = box axes)."""

    center: Sequence[float]
    half: Sequence[float]
    R: np.ndarray = field(default_factory=lambda: np.eye(3))

    def contains(self, p):
        q = (np.asarray(p) - self.center) @ np.asarray(self.R)
        return np.all(np.abs(q) <= self.half, axis=-1)

    def bounding_sphere(self):
        return np.asarray(self.center, float), float(np.linalg.norm(self.half))

    def interval(self, o, d):
        o_l = (o - self.center) @ np.asarray(self.R)
        d_l = d @ np.asarray(self.R)
        half = np.asarray(self.half, float)
        with np.errstate(divide="ignore", invalid="ignore"):
            ta = (-half - o_l) / d_l
            tb = (half - o_l) / d_l
        lo = np.where(d_l == 0, np.where(np.abs(o_l) <= half, -np.inf, np.inf), np.minimum(ta, tb))
        hi = np.where(d_l == 0, np.where(np.abs(o_l) <= half, np.inf, -np.inf), np.maximum(ta, tb))
        return lo.max(axis=-1), hi.min(axis=-1)


@dataclass(frozen=True)
class Cylinder:
    """Solid finite cylinder with flat caps, axis from p0 to p1, radius r."""

    p0: Sequence[float]
    p1: Sequence[float]
    radius: float

    def _axis(self):
        a = np.asarray(self.p1, float) - self.p0
        length = np.linalg.norm(a)
        return a / length, length

    def bounding_sphere(self):
        _, length = self._axis()
        c = 0.5 * (np.asarray(self.p0, float) + self.p1)
        return c, float(np.hypot(0.5 * length, self.radius))

    def contains(self, p):
        a, length = self._axis()
        q = np.asarray(p) - self.p0
        s = q @ a
        radial = np.sum(q * q, axis=-1) - s * s
        return (s >= 0) & (s <= length) & (radial <= self.radius**2)

    def interval(self, o, d):
        a, length = self._axis()
        q = o - self.p0
        qa, da = q @ a, d @ a
        qp = q - qa[..., None] * a
        dp = d - da[..., None] * a
        A = np.sum(dp * dp, axis=-1)
        Bq = np.sum(qp * dp, axis=-1)
        C = np.sum(qp * qp, axis=-1) - self.radius**2
        par = A < 1e-15  # ray parallel to the axis: inside for all t or none
        t0, t1 = _quadratic_interval(np.where(par, 1.0, A), Bq, C)
        t0 = np.where(par, np.where(C <= 0, -np.inf, np.inf), t0)
        t1 = np.where(par, np.where(C <= 0, np.inf, -np.inf), t1)
        with np.errstate(divide="ignore", invalid="ignore"):
            sa = -qa / da
            sb = (length - qa) / da
        inside_axial = (qa >= 0) & (qa <= length)
        lo = np.where(da == 0, np.where(inside_axial, -np.inf, np.inf), np.minimum(sa, sb))
        hi = np.where(da == 0, np.where(inside_axial, np.inf, -np.inf), np.maximum(sa, sb))
        return np.maximum(t0, lo), np.minimum(t1, hi)


@dataclass(frozen=True)
class Capsule:
    """A limb: a cylinder with hemispherical ends (the union of three convex pieces)."""

    p0: Sequence[float]
    p1: Sequence[float]
    radius: float

    def parts(self):
        return (
            Cylinder(self.p0, self.p1, self.radius),
            Sphere(self.p0, self.radius),
            Sphere(self.p1, self.radius),
        )

    def contains(self, p):
        return np.any([s.contains(p) for s in self.parts()], axis=0)


def _convex_parts(shapes):
    for s in shapes:
        if isinstance(s, Capsule):
            yield from s.parts()
        else:
            yield s


def contains(shapes, points: np.ndarray) -> np.ndarray:
    """(N,) bool: points (N, 3) mm inside the union of the shapes."""
    points = np.asarray(points, dtype=np.float64)
    inside = np.zeros(len(points), dtype=bool)
    for s in shapes:
        inside |= s.contains(points)
    return inside


def look_at(center, target, up=(0.0, 0.0, 1.0)) -> tuple[np.ndarray, np.ndarray]:
    """World→camera (R, t) of a camera at `center` (mm) looking at `target` (OpenCV axes)."""
    center, target = np.asarray(center, float), np.asarray(target, float)
    z = target - center
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.stack([x, y, z])
    return R, -R @ center


def camera_ring(
    n: int = 6,
    size: tuple[int, int] = (640, 480),
    radius: float = 3000.0,
    height: float = 2000.0,
    target: Sequence[float] = (0.0, 0.0, 1000.0),
    focal: float | None = None,
    dist: Sequence[float] = (-0.12, 0.03, 0.0005, -0.0005, 0.0),
    phase: float = 0.3,
) -> list[Camera]:
    """n OpenCV cameras on a circle around `target`, all looking at it (mm).

    The default focal length fits a 2.2 m tall person at `radius` into the image height.
    """
    w, h = size
    f = focal if focal is not None else 0.9 * h * radius / 2400.0
    K = np.array([[f, 0, (w - 1) / 2 + 1.5], [0, f, (h - 1) / 2 - 1.0], [0, 0, 1]])
    cams = []
    for i in range(n):
        a = phase + 2 * np.pi * i / n
        c = [target[0] + radius * np.cos(a), target[1] + radius * np.sin(a), height + 150 * (i % 2)]
        R, t = look_at(c, target)
        cams.append(Camera.opencv(f"cam{i}", size, K, np.asarray(dist, float), R, t))
    return cams


def _sphere_window(cam: Camera, center, radius):
    """Normalized-coordinate rectangle containing the image of a sphere, or None if unknown.

    x/z depends only on (x, z): the sphere projects onto that plane as a disk, whose tangent
    rays bound x/z exactly (and likewise y/z).
    """
    c = cam.R @ np.asarray(center, float) + cam.t
    out = []
    for axis in (0, 1):
        d = np.hypot(c[axis], c[2])
        if c[2] <= radius or d <= radius:
            return None
        alpha, beta = np.arctan2(c[axis], c[2]), np.arcsin(radius / d)
        if abs(alpha) + beta >= np.pi / 2 - 1e-6:
            return None
        out += [np.tan(alpha - beta), np.tan(alpha + beta)]
    return out


def render_silhouettes(shapes, cameras: Sequence[Camera]) -> list[np.ndarray]:
    """Exact silhouettes: pixel (u, v) is 255 when the ray through its centre meets a shape.

    Returns one (H, W) uint8 mask per camera.
    """
    parts = list(_convex_parts(shapes))
    masks = []
    for cam in cameras:
        v, u = np.mgrid[0 : cam.height, 0 : cam.width]
        uv = np.column_stack([u.ravel(), v.ravel()]).astype(np.float64)
        xn = cam.pixels_to_normalized(uv)
        ok = np.isfinite(xn).all(axis=1)
        xn = np.where(ok[:, None], xn, 0.0)
        R = cam.R
        d = xn[:, :1] * R[0] + xn[:, 1:] * R[1] + R[2]  # rows: R^T (x, y, 1)
        hit = np.zeros(len(d), dtype=bool)
        for s in parts:
            win = _sphere_window(cam, *s.bounding_sphere())
            if win is None:
                idx = np.flatnonzero(ok)
            else:
                x0, x1, y0, y1 = win
                idx = np.flatnonzero(
                    ok & (xn[:, 0] >= x0) & (xn[:, 0] <= x1) & (xn[:, 1] >= y0) & (xn[:, 1] <= y1)
                )
            if not len(idx):
                continue
            dd = d[idx]
            o = np.broadcast_to(cam.center, dd.shape)
            t0, t1 = s.interval(o, dd)
            hit[idx] |= (t1 >= t0) & (t1 > 0)
        masks.append((hit.reshape(cam.height, cam.width) * 255).astype(np.uint8))
    return masks


def _rot(axis: str, angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    i = "xyz".index(axis)
    R = np.eye(3)
    j, k = [a for a in range(3) if a != i]
    R[j, j], R[j, k], R[k, j], R[k, k] = c, -s, s, c
    return R


def person(
    height: float = 1750.0,
    phase: float = 0.0,
    position: Sequence[float] = (0.0, 0.0),
    heading: float = 0.0,
    arms_out: float = 0.6,
) -> list:
    """An articulated person of capsules and ellipsoids, mid-stride at gait `phase` (rad).

    Standing on the floor (z = 0) at `position` (x, y) mm, facing `heading` (rad from +x).
    `arms_out` raises the arms sideways (rad from hanging down).
    """
    s = height / 1750.0
    Rz = _rot("z", heading)
    base = np.array([position[0], position[1], 0.0])

    def w(p):  # body frame (x forward, y left, z up) → world
        return base + Rz @ (np.asarray(p, float) * s)

    swing = 0.45 * np.sin(phase)
    hip_z, knee_len, shin_len = 900.0, 430.0, 420.0
    shapes = [
        Ellipsoid(tuple(w([0, 0, 1200])), (110 * s, 170 * s, 300 * s), Rz),  # torso
        Sphere(w([0, 0, 1640]), 105 * s),  # head
        Capsule(w([0, 0, 1480]), w([0, 0, 1560]), 50 * s),  # neck
    ]
    for sign in (1.0, -1.0):  # left, right
        hip = np.array([0, sign * 95, hip_z])
        a = sign * swing
        knee = hip + shin_len * np.array([np.sin(a), 0, -np.cos(a)])
        bend = max(0.0, -sign * np.sin(phase)) * 0.6
        ankle = knee + knee_len * np.array([np.sin(a - bend), 0, -np.cos(a - bend)])
        shapes += [Capsule(w(hip), w(knee), 70 * s), Capsule(w(knee), w(ankle), 50 * s)]
        shoulder = np.array([0, sign * 200, 1430])
        arm_a = arms_out
        elbow = shoulder + 290 * np.array([-a * 0.5, sign * np.sin(arm_a), -np.cos(arm_a)])
        hand = elbow + 260 * np.array([0.25 - a * 0.3, sign * np.sin(arm_a), -np.cos(arm_a)])
        shapes += [Capsule(w(shoulder), w(elbow), 45 * s), Capsule(w(elbow), w(hand), 38 * s)]
    return shapes
