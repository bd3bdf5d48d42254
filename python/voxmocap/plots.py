"""Plots of a run (matplotlib, Agg) and the overlay of the fitted model on a camera view.

- :func:`plot_joint_angles`: hip and knee angles against frame (Fig. 22 of the paper).
- :func:`plot_torso_trajectory`: the torso centroid seen from above (Fig. 21).
- :func:`plot_timings`: time per pipeline stage.
- :func:`draw_model`: the body model's parts (the projected outline of each part's ellipsoid)
  and skeleton drawn into an image with ``Camera.project``; :func:`render_voxels` the voxels,
  coloured by label, seen from the same camera; :class:`OverlayWriter` writes both side by side
  as an image sequence or a video.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "PART_COLORS",
    "OverlayWriter",
    "draw_model",
    "make_plots",
    "plot_joint_angles",
    "plot_timings",
    "plot_torso_trajectory",
    "render_voxels",
]

# BGR colours of the ten parts (Fig. 17 order): left side warm, right side cool.
PART_COLORS: tuple[tuple[int, int, int], ...] = (
    (200, 200, 200),  # torso
    (90, 220, 255),  # head
    (40, 120, 255),  # upper_arm_l
    (255, 160, 40),  # upper_arm_r
    (60, 60, 230),  # thigh_l
    (230, 90, 60),  # thigh_r
    (80, 180, 255),  # lower_arm_l
    (255, 210, 120),  # lower_arm_r
    (130, 110, 255),  # calf_l
    (255, 140, 130),  # calf_r
)
UNLABELED_COLOR = (90, 90, 90)

SKELETON_EDGES: tuple[tuple[str, str], ...] = (
    ("neck", "head"),
    ("neck", "torso"),
    ("shoulder_l", "shoulder_r"),
    ("shoulder_l", "elbow_l"),
    ("elbow_l", "fingertips_l"),
    ("shoulder_r", "elbow_r"),
    ("elbow_r", "fingertips_r"),
    ("torso", "hip_l"),
    ("torso", "hip_r"),
    ("hip_l", "knee_l"),
    ("knee_l", "foot_l"),
    ("hip_r", "knee_r"),
    ("knee_r", "foot_r"),
)


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path) -> Path:
    """Save a figure through a temporary file and a rename (outputs are written atomically)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=path.suffix, dir=path.parent)
    os.close(fd)
    try:
        fig.savefig(tmp, dpi=110)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    finally:
        _pyplot().close(fig)
    return path


def plot_joint_angles(
    frames: np.ndarray,
    angles_deg: np.ndarray,
    path: str | Path,
    angle_names: Sequence[str] | None = None,
    groundtruth: tuple[np.ndarray, np.ndarray] | None = None,
) -> Path:
    """Hip (θ11…θ14) and knee (θ15, θ16) angles against frame number, as Fig. 22.

    Parameters
    ----------
    frames : (N,) frame numbers
    angles_deg : (N, 16) θ1…θ16 in degrees (NaN where there is no pose)
    path : the PNG to write
    angle_names : 16 names for the legend (default theta1…)
    groundtruth : optional (frames (M,), angles_deg (M, 16)) drawn dashed
    """
    angles_deg = np.asarray(angles_deg, dtype=float)
    if angles_deg.ndim != 2 or angles_deg.shape[1] != 16:
        raise ValueError(f"angles_deg: expected shape (N, 16), got {angles_deg.shape}")
    names = list(angle_names) if angle_names else [f"theta{i + 1}" for i in range(16)]
    plt = _pyplot()
    fig, axes = plt.subplots(3, 2, figsize=(10, 8), sharex=True)
    # θ11/θ13 left hip, θ12/θ14 right hip, θ15/θ16 knees (Table 1).
    for row, pair in enumerate(((11, 12), (13, 14), (15, 16))):
        for col, index in enumerate(pair):
            ax = axes[row, col]
            ax.plot(frames, angles_deg[:, index - 1], lw=1.2, label="tracked")
            if groundtruth is not None:
                ax.plot(groundtruth[0], groundtruth[1][:, index - 1], "k--", lw=0.8, label="truth")
            ax.set_title(f"θ{index} {names[index - 1]}", fontsize=9)
            ax.set_ylabel("deg")
            ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("frame")
    fig.suptitle("Hip and knee angles (cf. Fig. 22)")
    fig.tight_layout()
    return _save(fig, Path(path))


def plot_torso_trajectory(
    torso_xyz: np.ndarray, path: str | Path, groundtruth: np.ndarray | None = None
) -> Path:
    """The torso centroid's path on the floor plane, seen from above (Fig. 21).

    Parameters
    ----------
    torso_xyz : (N, 3) mm, world frame (NaN rows skipped)
    groundtruth : optional (M, 3) true torso centroids, drawn dashed
    """
    torso_xyz = np.asarray(torso_xyz, dtype=float)
    if torso_xyz.ndim != 2 or torso_xyz.shape[1] != 3:
        raise ValueError(f"torso_xyz: expected shape (N, 3), got {torso_xyz.shape}")
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6, 6))
    ok = np.isfinite(torso_xyz).all(axis=1)
    xy = torso_xyz[ok]
    ax.plot(xy[:, 0], xy[:, 1], lw=1.5, label="tracked")
    if len(xy):
        ax.plot(*xy[0, :2], "go", label="start")
        ax.plot(*xy[-1, :2], "rs", label="end")
    if groundtruth is not None:
        g = np.asarray(groundtruth, dtype=float)
        ax.plot(g[:, 0], g[:, 1], "k--", lw=0.8, label="truth")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("Torso centroid from above (cf. Fig. 21)")
    fig.tight_layout()
    return _save(fig, Path(path))


def plot_timings(timings_ms: Mapping[str, Sequence[float]], path: str | Path) -> Path:
    """Time per stage: the mean per frame as bars, and each stage against frame.

    Parameters
    ----------
    timings_ms : {stage name: per-frame times in ms} (NaN or missing = stage did not run)
    """
    if not timings_ms:
        raise ValueError("timings_ms: no stages to plot")
    plt = _pyplot()
    fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(11, 4))
    # Stages that never ran (all NaN) are left out.
    names = [n for n in timings_ms if np.isfinite(np.asarray(timings_ms[n], float)).any()]
    if not names:
        raise ValueError("timings_ms: no stage has a finite time")
    means = [float(np.nanmean(np.asarray(timings_ms[n], float))) for n in names]
    ax0.barh(names, means)
    for i, m in enumerate(means):
        ax0.text(m, i, f" {m:.1f}", va="center", fontsize=8)
    ax0.set_xlabel("mean ms per frame")
    ax0.invert_yaxis()
    for n in names:
        ax1.plot(np.asarray(timings_ms[n], float), lw=1, label=n)
    ax1.set_xlabel("frame")
    ax1.set_ylabel("ms")
    ax1.legend(fontsize=7)
    ax1.grid(alpha=0.3)
    fig.suptitle("Time per stage")
    fig.tight_layout()
    return _save(fig, Path(path))


def make_plots(out: str | Path, seq: str | Path | None = None) -> list[Path]:
    """All plots of a run from its output files into ``out/plots/``.

    Uses ``joint_angles.csv``, ``joints.csv`` and, when present, ``timings.csv`` and the
    ground truth in ``seq/groundtruth``.
    """
    from .outputs import ANGLES_CSV, JOINTS_CSV, read_csv, read_joints

    out = Path(out)
    plots = out / "plots"
    written = []
    angles = read_csv(out / ANGLES_CSV)
    names = [c.removeprefix("theta").split("_", 1)[-1].removesuffix("_deg") for c in angles.columns]
    gt_angles = gt_torso = None
    gt = Path(seq) / "groundtruth" if seq is not None else None
    if gt is not None and (gt / "state.csv").is_file():
        table = read_csv(gt / "state.csv")
        gt_angles = (table.frame, np.degrees(table.values[:, -16:]))
    if gt is not None and (gt / "joints.csv").is_file():
        _, gt_names, gt_pts = read_joints(gt / "joints.csv")
        if "torso" in gt_names:
            gt_torso = gt_pts[:, gt_names.index("torso")]
    if np.isfinite(angles.values).any():  # at least one frame with a pose
        written.append(
            plot_joint_angles(
                angles.frame, angles.values, plots / "hip_knee_angles.png", names, gt_angles
            )
        )
        _, point_names, pts = read_joints(out / JOINTS_CSV)
        written.append(
            plot_torso_trajectory(
                pts[:, point_names.index("torso")], plots / "torso_trajectory.png", gt_torso
            )
        )
    if (out / "timings.csv").is_file():
        t = read_csv(out / "timings.csv")
        timings = {c.removesuffix("_ms"): t.values[:, i] for i, c in enumerate(t.columns)}
        written.append(plot_timings(timings, plots / "timings.png"))
    return written


# ---------------------------------------------------------------------------------------------
# Overlay


def _ellipsoid_axes(dimensions: Mapping[str, Mapping[str, float]], part: str) -> np.ndarray:
    """Semi-axes (3,) in the part's local frame, mm: local z along the long axis."""
    d = dimensions[part]
    if "width" in d:  # torso: x depth, y width, z length
        return 0.5 * np.array([d["depth"], d["width"], d["length"]], dtype=float)
    return np.array([d["radius"], d["radius"], 0.5 * d["length"]], dtype=float)


def _unit_sphere(n: int = 12) -> np.ndarray:
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 2 * n, endpoint=False), np.linspace(0, np.pi, n))
    return np.stack([np.sin(v) * np.cos(u), np.sin(v) * np.sin(u), np.cos(v)], -1).reshape(-1, 3)


_SPHERE = _unit_sphere()


def draw_model(
    image: np.ndarray,
    camera: Any,
    model: Any,
    state: np.ndarray,
    thickness: int = 2,
) -> np.ndarray:
    """Draw the body model in ``state`` over ``image`` as seen by ``camera``.

    Each part is drawn as the outline of its ellipsoid (semi-axes from the part's dimensions):
    the perspective image of an ellipsoid is an ellipse, fitted to the projected surface
    points. The skeleton joins the measurement points.

    Parameters
    ----------
    image : (H, W, 3) uint8 BGR (a grey (H, W) image is converted); a copy is returned
    camera : voxmocap.Camera
    model : voxmocap.BodyModel
    state : (23,) float64, Eq. (15)
    """
    import cv2

    from .body import PART_NAMES, POINT_NAMES

    image = np.asarray(image)
    if image.ndim == 2:
        image = cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
    if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
        raise ValueError(f"image: expected (H, W, 3) uint8, got {image.shape} {image.dtype}")
    canvas = image.copy()
    poses = np.asarray(model.part_poses(np.asarray(state, dtype=float)))
    h, w = canvas.shape[:2]
    for i, part in enumerate(PART_NAMES):
        local = _SPHERE * _ellipsoid_axes(model.dimensions, part)
        world = local @ poses[i, :3, :3].T + poses[i, :3, 3]
        uv = np.asarray(camera.project(np.ascontiguousarray(world)))
        uv = uv[np.isfinite(uv).all(axis=1)]
        if len(uv) < 5 or np.abs(uv).max() > 10 * (w + h):
            continue
        ellipse = cv2.fitEllipse(uv.astype(np.float32))
        cv2.ellipse(canvas, ellipse, PART_COLORS[i], thickness, cv2.LINE_AA)
    points = np.asarray(model.points(np.asarray(state, dtype=float)))
    uv = np.asarray(camera.project(np.ascontiguousarray(points)))
    index = {n: k for k, n in enumerate(POINT_NAMES)}
    for a, b in SKELETON_EDGES:
        pa, pb = uv[index[a]], uv[index[b]]
        if np.isfinite(pa).all() and np.isfinite(pb).all():
            cv2.line(canvas, _pt(pa), _pt(pb), (255, 255, 255), 1, cv2.LINE_AA)
    for p in uv:
        if np.isfinite(p).all():
            cv2.circle(canvas, _pt(p), 3, (0, 255, 255), -1, cv2.LINE_AA)
    return canvas


def _pt(p: np.ndarray) -> tuple[int, int]:
    return int(round(float(p[0]))), int(round(float(p[1])))


def render_voxels(
    camera: Any,
    centers: np.ndarray,
    voxel_size: float,
    labels: np.ndarray | None = None,
) -> np.ndarray:
    """The voxels seen by ``camera`` on a black image, far ones first, coloured by label.

    Parameters
    ----------
    centers : (M, 3) float64, mm, world
    voxel_size : mm (sets the drawn square's size from each voxel's depth)
    labels : (M,) int part index (Fig. 17), -1 unlabeled; None draws all grey

    Returns
    -------
    (H, W, 3) uint8 BGR image of the camera's size
    """
    import cv2

    centers = np.asarray(centers, dtype=float).reshape(-1, 3)
    canvas = np.zeros((camera.height, camera.width, 3), np.uint8)
    if len(centers) == 0:
        return canvas
    if labels is not None:
        labels = np.asarray(labels).reshape(-1)
        if labels.shape != (len(centers),):
            raise ValueError(f"labels: expected shape ({len(centers)},), got {labels.shape}")
    R = np.asarray(camera.R)
    depth = centers @ R[2] + np.asarray(camera.t)[2]
    uv = np.asarray(camera.project(np.ascontiguousarray(centers)))
    fx = float(np.asarray(camera.K)[0, 0]) if getattr(camera, "K", None) is not None else 800.0
    order = np.argsort(-depth)
    palette = np.array([*PART_COLORS, UNLABELED_COLOR], dtype=np.uint8)
    for k in order:
        if depth[k] <= 0 or not np.isfinite(uv[k]).all():
            continue
        half = max(1, int(0.5 * fx * voxel_size / depth[k]))
        lab = int(labels[k]) if labels is not None else -1
        color = palette[lab if 0 <= lab < len(PART_COLORS) else -1]
        # Shade by depth so the shape reads in 3D.
        shade = 0.55 + 0.45 * (depth.max() - depth[k]) / max(np.ptp(depth), 1e-9)
        c = tuple(int(v * shade) for v in color)
        x, y = _pt(uv[k])
        cv2.rectangle(canvas, (x - half, y - half), (x + half, y + half), c, -1)
    return canvas


class OverlayWriter:
    """Writes overlay frames: the camera image with the model, beside the voxels with the model.

    Parameters
    ----------
    path : folder for ``png`` (``<frame>.png`` files) or the video file for ``mp4``
    camera : the voxmocap.Camera to draw from
    fmt : "png" or "mp4"
    fps : video frame rate (mp4)
    """

    def __init__(self, path: str | Path, camera: Any, fmt: str = "png", fps: float = 10.0):
        if fmt not in ("png", "mp4"):
            raise ValueError(f"fmt: expected 'png' or 'mp4', got {fmt!r}")
        self.path = Path(path)
        self.camera = camera
        self.fmt = fmt
        self.fps = float(fps)
        self._video = None
        self._tmp: Path | None = None
        self.frames_written = 0
        if fmt == "png":
            self.path.mkdir(parents=True, exist_ok=True)
        else:
            self.path.parent.mkdir(parents=True, exist_ok=True)

    def compose(
        self,
        image: np.ndarray | None,
        model: Any,
        state: np.ndarray | None,
        voxels: Any = None,
        labels: np.ndarray | None = None,
        caption: str = "",
    ) -> np.ndarray:
        """One overlay frame, (H, 2W, 3) uint8: left the image, right the voxels."""
        import cv2

        cam = self.camera
        if image is None:
            image = np.zeros((cam.height, cam.width, 3), np.uint8)
        elif image.ndim == 2:
            image = cv2.cvtColor(np.asarray(image, np.uint8), cv2.COLOR_GRAY2BGR)
        if voxels is not None:
            right = render_voxels(cam, voxels.centers, voxels.voxel_size, labels)
        else:
            right = np.zeros_like(image)
        if state is not None and np.isfinite(state).all():
            image = draw_model(image, cam, model, state)
            right = draw_model(right, cam, model, state, thickness=1)
        frame = np.concatenate([image, right], axis=1)
        if caption:
            cv2.putText(
                frame,
                caption,
                (10, 24),
                cv2.FONT_HERSHEY_SIMPLEX,
                0.7,
                (255, 255, 255),
                2,
                cv2.LINE_AA,
            )
        return frame

    def add(self, frame_index: int, composed: np.ndarray) -> None:
        """Write one composed frame (see :meth:`compose`)."""
        import cv2

        if self.fmt == "png":
            from .outputs import atomic_write

            ok, buf = cv2.imencode(".png", composed)
            if not ok:
                raise RuntimeError("could not encode the overlay frame as PNG")
            atomic_write(self.path / f"{frame_index:06d}.png", buf.tobytes())
        else:
            if self._video is None:
                h, w = composed.shape[:2]
                fd, tmp = tempfile.mkstemp(
                    prefix=f".{self.path.stem}.", suffix=".mp4", dir=self.path.parent
                )
                os.close(fd)
                self._tmp = Path(tmp)
                fourcc = cv2.VideoWriter_fourcc(*"mp4v")
                self._video = cv2.VideoWriter(str(self._tmp), fourcc, self.fps, (w, h))
                if not self._video.isOpened():
                    raise RuntimeError(
                        "could not open an mp4 video writer (OpenCV without codecs?)"
                    )
            self._video.write(composed)
        self.frames_written += 1

    def close(self) -> None:
        if self._video is not None:
            self._video.release()
            self._video = None
            os.replace(self._tmp, self.path)

    def __enter__(self) -> OverlayWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
