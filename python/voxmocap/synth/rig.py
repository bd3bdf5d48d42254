"""The synthetic studio's camera rig: N cameras on the walls looking at the volume's centre.

As in Sec. 8: six 640x480 cameras around the room, here mounted at about 2.5 m and aimed at the
centre of the capture volume, each with its own (mild, realistic) lens distortion.
"""

from __future__ import annotations

import numpy as np

# Capture volume of the default studio (mm, world frame): where a subject may move and be
# seen by the cameras; written to sequence.toml.
VOLUME = ((-2200.0, -2200.0, 0.0), (2200.0, 2200.0, 2300.0))


def look_at(center: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World->camera (R, t) of a camera at ``center`` (mm) looking at ``target`` with the
    image's y axis pointing down (OpenCV convention) and no roll."""
    center, target = np.asarray(center, float), np.asarray(target, float)
    z = target - center
    z /= np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])
    if np.linalg.norm(x) < 1e-9:
        raise ValueError("look_at: the camera looks straight up or down")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.stack([x, y, z])
    return R, -R @ center


def rig_parameters(
    n: int = 6,
    size: tuple[int, int] = (640, 480),
    radius: float = 3600.0,
    height: float = 2500.0,
    target: tuple[float, float, float] = (0.0, 0.0, 950.0),
    hfov_deg: float = 66.0,
    distortion: bool = True,
) -> list[dict]:
    """Parameters of the default rig, one dict per camera (name, size, K, dist, R, t in mm).

    Cameras sit on a horizontal ring (the room's walls) of ``radius`` mm at ``height`` mm,
    evenly spread in azimuth starting on the +x axis, all aimed at ``target``.
    """
    if int(n) < 2:
        raise ValueError(f"cameras: need at least 2 cameras, got {n}")
    w, h = (int(v) for v in size)
    if w < 16 or h < 16:
        raise ValueError(f"size: expected (width, height) of at least 16 px, got {size}")
    f = 0.5 * w / np.tan(0.5 * np.radians(hfov_deg))
    out = []
    for i in range(int(n)):
        az = 2.0 * np.pi * i / n
        # Walls are not a perfect circle: alternate the distance a little.
        r = radius * (1.0 + 0.06 * np.cos(2.0 * az + 0.3 * i))
        c = np.array([r * np.cos(az), r * np.sin(az), height + 60.0 * np.sin(1.7 * i)])
        R, t = look_at(c, target)
        K = np.array(
            [[f * (1 + 0.01 * np.sin(i)), 0.0, 0.5 * (w - 1) + 4.0 * np.cos(i)],
             [0.0, f * (1 + 0.01 * np.sin(i)), 0.5 * (h - 1) - 3.0 * np.sin(2 * i)],
             [0.0, 0.0, 1.0]]
        )  # fmt: skip
        if distortion:
            dist = np.array(
                [-0.18 + 0.02 * np.cos(i), 0.05 + 0.01 * np.sin(i), 4e-4 * np.sin(3 * i),
                 -3e-4 * np.cos(i), 0.0]
            )  # fmt: skip
        else:
            dist = np.zeros(5)
        out.append({"name": f"cam{i}", "size": (w, h), "K": K, "dist": dist, "R": R, "t": t})
    return out


def default_rig(n: int = 6, size: tuple[int, int] = (640, 480), **kwargs) -> list:
    """The studio's cameras as ``voxmocap.Camera`` objects (OpenCV model, mm).

    Parameters
    ----------
    n : number of cameras (>= 2)
    size : (width, height) in pixels
    **kwargs : radius, height, target, hfov_deg, distortion (see :func:`rig_parameters`)

    Returns
    -------
    list of Camera
    """
    from .. import Camera

    return [
        Camera.opencv(p["name"], p["size"], p["K"], p["dist"], p["R"], p["t"])
        for p in rig_parameters(n, size, **kwargs)
    ]
