"""A sequence folder (DESIGN.md): cameras, optional settings and per-camera silhouettes.

```
SEQ/
  calibration.toml               cameras (required)
  sequence.toml                  optional: fps, frames = [first, last], volume (mm), notes
  silhouettes/<cam>/<frame>.png  8-bit masks, nonzero = person, frames numbered 000000...
  video/<cam>.<ext>              raw frames (or images/<cam>/<frame>.png), with
  background/<cam>.<ext>         the empty scene (or background/<cam>/*.png) for segmentation
  groundtruth/                   optional
```
Silhouettes win when present; otherwise ``masks(frame)`` segments the raw frames
(``voxmocap.segment``, Horprasert et al. 1999) with one background model per camera, fitted on
first use. Raw frames are read by ``voxmocap.video``.
"""

from __future__ import annotations

import re
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from .camera import load_calibration

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = ["Sequence"]

_FRAME = re.compile(r"^(\d+)\.png$", re.IGNORECASE)


class Sequence:
    """Read a sequence folder.

    Attributes
    ----------
    path : Path
    cameras : list of Camera
        From ``calibration.toml``.
    camera_names : list of str
    frames : list of int
        Frame numbers with a silhouette in every camera (sorted).
    n_frames : int
    fps : float or None
        From ``sequence.toml`` when given.
    volume : (2, 3) float64 mm or None
        Volume of interest from ``sequence.toml``: ``volume = {min = [x, y, z], max = [x, y,
        z]}`` or ``[[xmin, ymin, zmin], [xmax, ymax, zmax]]`` in mm.
    groundtruth_dir : Path or None
    input_kinds : list of str
        Which of ``video``, ``images``, ``silhouettes``, ``background`` the folder has.
    segmentation : dict
        Options for segmenting raw frames (``voxmocap.segment.OPTION_KEYS``, e.g. the
        ``[segment]`` table of the run configuration); set before the first ``masks`` call.
    on_error : "stop" or "skip"
        Policy of the raw-frame reader (``voxmocap.video``).

    Raises
    ------
    FileNotFoundError
        When the folder or its calibration.toml is missing.
    ValueError
        A malformed calibration or sequence.toml, or silhouette folders that disagree on
        the frames (naming the camera and the frame).
    """

    def __init__(
        self,
        path: str | Path,
        segmentation: Mapping[str, Any] | None = None,
        on_error: str = "stop",
    ):
        self.path = Path(path)
        self.segmentation = dict(segmentation or {})
        self.on_error = on_error
        self._reader = None
        self._segmenter = None
        if not self.path.is_dir():
            raise FileNotFoundError(f"sequence folder not found: {self.path}")
        calib = self.path / "calibration.toml"
        if not calib.is_file():
            raise FileNotFoundError(f"{self.path}: no calibration.toml")
        self.cameras = load_calibration(calib)
        self.camera_names = [c.name for c in self.cameras]
        self.settings: dict[str, Any] = {}
        self.fps: float | None = None
        self.volume: np.ndarray | None = None
        settings = self.path / "sequence.toml"
        if settings.is_file():
            self._read_settings(settings)
        gt = self.path / "groundtruth"
        self.groundtruth_dir: Path | None = gt if gt.is_dir() else None
        self.silhouettes_dir: Path | None = None
        self.frames: list[int] = []
        sil = self.path / "silhouettes"
        if sil.is_dir():
            self.silhouettes_dir = sil
            self.frames = self._silhouette_frames(sil)
        elif self.raw_kind is not None:
            self.frames = list(range(self.raw_reader().n_frames))
        first, last = self.settings.get("first_frame"), self.settings.get("last_frame")
        if first is not None or last is not None:
            lo = -1 if first is None else int(first)
            hi = 1 << 62 if last is None else int(last)
            self.frames = [f for f in self.frames if lo <= f <= hi]

    def _read_settings(self, path: Path) -> None:
        try:
            with path.open("rb") as fh:
                self.settings = tomllib.load(fh)
        except tomllib.TOMLDecodeError as exc:
            raise ValueError(f"{path}: not valid TOML: {exc}") from None
        fps = self.settings.get("fps")
        if fps is not None:
            if isinstance(fps, bool) or not isinstance(fps, (int, float)) or not fps > 0:
                raise ValueError(f"{path}: fps: expected a positive number, got {fps!r}")
            self.fps = float(fps)
        vol = self.settings.get("volume", self.settings.get("volume_mm"))
        if vol is not None:
            raw = [vol.get("min"), vol.get("max")] if isinstance(vol, dict) else vol
            try:
                v = np.asarray(raw, dtype=np.float64).reshape(2, 3)
            except (TypeError, ValueError):
                v = np.zeros((2, 3))
            if not np.all(np.isfinite(v)) or not np.all(v[0] < v[1]):
                raise ValueError(
                    f"{path}: volume: expected {{min = [x, y, z], max = [x, y, z]}} or "
                    f"[[xmin, ymin, zmin], [xmax, ymax, zmax]] in mm with min < max, got {vol!r}"
                )
            self.volume = v
        frames = self.settings.get("frames")
        if frames is not None:
            ok = isinstance(frames, list) and len(frames) == 2
            ok = ok and all(isinstance(f, int) and not isinstance(f, bool) for f in frames)
            if not ok or frames[0] > frames[1]:
                raise ValueError(f"{path}: frames: expected [first, last], got {frames!r}")
            self.settings.setdefault("first_frame", frames[0])
            self.settings.setdefault("last_frame", frames[1])

    def _silhouette_frames(self, sil: Path) -> list[int]:
        per_camera = {}
        for name in self.camera_names:
            folder = sil / name
            if not folder.is_dir():
                raise ValueError(f"{sil}: no silhouette folder for camera '{name}'")
            per_camera[name] = {
                int(m.group(1)) for p in folder.iterdir() if (m := _FRAME.match(p.name))
            }
        union = set().union(*per_camera.values())
        for name, frames in per_camera.items():
            missing = sorted(union - frames)
            if missing:
                raise ValueError(
                    f"{sil}: camera '{name}' has no silhouette for frame {missing[0]:06d}"
                    + (f" (and {len(missing) - 1} more)" if len(missing) > 1 else "")
                )
        return sorted(union)

    @property
    def n_frames(self) -> int:
        return len(self.frames)

    def __repr__(self) -> str:
        return f"Sequence({str(self.path)!r}, {len(self.cameras)} cameras, {self.n_frames} frames)"

    def masks(self, frame: int) -> list[np.ndarray]:
        """Silhouettes of one frame: a (H, W) uint8 mask per camera (nonzero = person).

        Raises
        ------
        ValueError
            When the sequence has no silhouettes, or a file is missing, unreadable or not of
            its camera's size (naming the camera and the frame).
        """
        if self.silhouettes_dir is None:
            if self.raw_kind is None:
                raise ValueError(f"{self.path}: no silhouettes/, video/ or images/ folder")
            return self.segmenter().masks(self.raw_frames(frame))
        out = []
        for cam in self.cameras:
            f = self.silhouettes_dir / cam.name / f"{int(frame):06d}.png"
            where = f"camera '{cam.name}', frame {int(frame):06d} ({f})"
            if not f.is_file():
                raise ValueError(f"{where}: silhouette missing")
            img = cv2.imread(str(f), cv2.IMREAD_UNCHANGED)
            if img is None:
                raise ValueError(f"{where}: cannot read the image")
            if img.ndim == 3:  # a colour mask: foreground where any channel is set
                img = (img[..., :3].max(axis=2) > 0).astype(np.uint8) * 255
            if img.dtype != np.uint8:
                img = (img > 0).astype(np.uint8) * 255
            if img.shape != (cam.height, cam.width):
                raise ValueError(
                    f"{where}: image is {img.shape[1]}x{img.shape[0]}, the camera is "
                    f"{cam.width}x{cam.height}"
                )
            out.append(img)
        return out

    # Raw frames, background and segmentation (issue 6).

    @property
    def input_kinds(self) -> list[str]:
        """Input folders present, in DESIGN.md order (video, images, silhouettes, background)."""
        kinds = ("video", "images", "silhouettes", "background")
        return [k for k in kinds if (self.path / k).is_dir()]

    @property
    def raw_kind(self) -> str | None:
        """``"video"`` or ``"images"`` (video wins), or None without raw frames."""
        for kind in ("video", "images"):
            if (self.path / kind).is_dir():
                return kind
        return None

    def raw_reader(self):
        """The synchronized raw-frame reader (``voxmocap.video.MultiCameraReader``), opened once.

        Frame sizes are checked against the calibration; ``on_error`` sets the policy.
        """
        if self._reader is None:
            from .video import InputError, MultiCameraReader, raw_sources

            if self.raw_kind is None:
                raise ValueError(f"{self.path}: no video/ or images/ folder")
            try:
                sources = raw_sources(self.path, self.camera_names, self.raw_kind)
            except InputError as exc:
                raise ValueError(str(exc)) from None
            sizes = [(c.width, c.height) for c in self.cameras]
            self._reader = MultiCameraReader(sources, sizes=sizes, policy=self.on_error)
        return self._reader

    def raw_frames(self, frame: int) -> list[np.ndarray]:
        """(H, W, 3) uint8 BGR frame of every camera; ``voxmocap.video.FrameReadError``
        (a ValueError naming the camera and the frame) when one cannot be read."""
        return self.raw_reader().read(int(frame))

    def background(self, camera: str, max_frames: int | None = None) -> list[np.ndarray]:
        """Empty-scene frames of one camera (``background/<cam>.<ext>`` or ``background/<cam>/``).

        ``max_frames`` defaults to ``segmentation["background_frames"]`` or 100.
        """
        from .video import InputError, background_source, read_background

        if camera not in self.camera_names:
            raise ValueError(f"camera: expected one of {self.camera_names}, got {camera!r}")
        cam = self.cameras[self.camera_names.index(camera)]
        n = (
            max_frames
            if max_frames is not None
            else self.segmentation.get("background_frames", 100)
        )
        try:
            with background_source(self.path, camera) as src:
                return read_background(src, max_frames=n, size=(cam.width, cam.height))
        except InputError as exc:
            raise ValueError(str(exc)) from None

    def segmenter(self):
        """The ``voxmocap.segment.Segmenter`` of this sequence, fitted on first use."""
        if self._segmenter is None:
            from .segment import Segmenter

            backgrounds = [self.background(name) for name in self.camera_names]
            self._segmenter = Segmenter.fit(backgrounds, self.segmentation)
        return self._segmenter

    def close(self) -> None:
        """Close the raw-frame reader (video files)."""
        if self._reader is not None:
            self._reader.close()
            self._reader = None
