"""Reading raw camera frames: one video file or one image folder per camera.

A sequence folder (DESIGN.md) keeps raw frames as ``video/<cam>.<ext>`` (anything OpenCV's
``VideoCapture`` opens: .avi, .mp4, .mkv, .mov ...) or as ``images/<cam>/<frame>.png`` (six
digits from 0; .jpg, .bmp, .tif also accepted), and the empty scene as ``background/<cam>.<ext>``
or ``background/<cam>/*.png``. Cameras are synchronized by frame index: frame ``i`` of every
camera is the same instant.

Problems and what happens (every message names the camera and, where there is one, the frame):

* a camera without a video file or image folder: :class:`InputError` when the reader is
  opened (nothing can be reconstructed without it);
* streams of different lengths: the sequence is as long as the shortest stream; the reader
  lists the difference in :attr:`MultiCameraReader.problems`;
* a frame that cannot be read (a truncated or corrupt video, a missing or unreadable image,
  a size that disagrees with the calibration): :class:`FrameReadError`. With
  ``policy="stop"`` (the default) it propagates; with ``policy="skip"`` iteration skips that
  frame for all cameras (carving needs every view), logs a warning and records it in
  :attr:`MultiCameraReader.skipped`, which commands write to their outputs.
"""

from __future__ import annotations

import dataclasses
import logging
import re
from collections.abc import Iterator, Sequence
from pathlib import Path

import cv2
import numpy as np

log = logging.getLogger(__name__)

VIDEO_EXTENSIONS = (".avi", ".mp4", ".mkv", ".mov", ".m4v", ".mpg", ".mpeg", ".webm", ".wmv")
IMAGE_EXTENSIONS = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")
POLICIES = ("stop", "skip")

_FRAME_NAME = re.compile(r"^(\d+)$")


class InputError(ValueError):
    """A sequence's input cannot be used at all (e.g. a camera without any frames)."""


class FrameReadError(ValueError):
    """One frame of one camera cannot be used.

    Attributes
    ----------
    camera : str
    frame : int
    reason : str
    """

    def __init__(self, camera: str, frame: int, reason: str) -> None:
        self.camera = camera
        self.frame = frame
        self.reason = reason
        super().__init__(f"camera {camera}, frame {frame:06d}: {reason}")


@dataclasses.dataclass(frozen=True)
class SkippedFrame:
    """A frame left out under ``policy="skip"``."""

    frame: int
    camera: str
    reason: str


class FrameSource:
    """Frames of one camera, by index (:class:`VideoSource`, :class:`ImageFolderSource`)."""

    kind = ""

    def __init__(self, camera: str, path: Path) -> None:
        self.camera = camera
        self.path = Path(path)

    def __len__(self) -> int:
        raise NotImplementedError

    def read(self, frame: int) -> np.ndarray:
        """Frame ``frame`` as (H, W, 3) uint8 BGR; raises :class:`FrameReadError`."""
        raise NotImplementedError

    @property
    def size(self) -> tuple[int, int] | None:
        """(width, height) in pixels as the container reports it (None if unknown)."""
        return None

    def close(self) -> None:
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _check_index(self, frame: int) -> None:
        if not 0 <= frame < len(self):
            raise FrameReadError(
                self.camera, frame, f"out of range: {self.path} has {len(self)} frames"
            )


class VideoSource(FrameSource):
    """One camera's video file, read with OpenCV.

    The length is the frame count the container reports. A truncated or partly corrupt file
    reports more frames than it holds: reading such a frame raises :class:`FrameReadError`,
    and the next read seeks past it. :meth:`count_readable` decodes the whole file to count
    the frames that really read (``voxmocap info`` uses it).
    """

    kind = "video"

    def __init__(self, camera: str, path: str | Path) -> None:
        super().__init__(camera, Path(path))
        if not self.path.is_file():
            raise InputError(f"camera {camera}: video file {self.path} does not exist")
        self._cap = cv2.VideoCapture(str(self.path))
        if not self._cap.isOpened():
            raise InputError(f"camera {camera}: OpenCV cannot open the video {self.path}")
        n = int(round(self._cap.get(cv2.CAP_PROP_FRAME_COUNT)))
        self._n = n if n > 0 else self._count(grab_only=True)
        self._size = (
            int(self._cap.get(cv2.CAP_PROP_FRAME_WIDTH)),
            int(self._cap.get(cv2.CAP_PROP_FRAME_HEIGHT)),
        )
        self._pos = 0

    def __len__(self) -> int:
        return self._n

    @property
    def size(self) -> tuple[int, int]:
        return self._size

    @property
    def fps(self) -> float:
        return float(self._cap.get(cv2.CAP_PROP_FPS))

    def read(self, frame: int) -> np.ndarray:
        self._check_index(frame)
        if frame != self._pos:
            self._cap.set(cv2.CAP_PROP_POS_FRAMES, frame)
        ok, img = self._cap.read()
        if not ok or img is None:
            self._pos = -1  # position unknown after a failed read: seek next time
            raise FrameReadError(
                self.camera,
                frame,
                f"cannot decode frame {frame} of {self.path}, which reports {self._n} frames "
                "(the file is truncated or corrupt)",
            )
        self._pos = frame + 1
        return _as_bgr(img)

    def count_readable(self) -> int:
        """Number of frames that decode, reading the file from the start (slow for long files)."""
        return self._count(grab_only=False)

    def _count(self, grab_only: bool) -> int:
        cap = cv2.VideoCapture(str(self.path))
        n = 0
        try:
            while cap.grab() if grab_only else cap.read()[0]:
                n += 1
        finally:
            cap.release()
        return n

    def close(self) -> None:
        self._cap.release()


class ImageFolderSource(FrameSource):
    """One camera's frames as images ``<frame>.<ext>`` (``000000.png``, ``000001.png``, ...).

    The length is the highest frame number + 1; a number in between without a file is a
    missing frame (:attr:`missing`), and reading it raises :class:`FrameReadError`.
    """

    kind = "images"

    def __init__(self, camera: str, path: str | Path) -> None:
        super().__init__(camera, Path(path))
        if not self.path.is_dir():
            raise InputError(f"camera {camera}: image folder {self.path} does not exist")
        self.files: dict[int, Path] = {}
        for p in sorted(self.path.iterdir()):
            m = _FRAME_NAME.match(p.stem)
            if m and p.suffix.lower() in IMAGE_EXTENSIONS and p.is_file():
                self.files.setdefault(int(m.group(1)), p)
        if not self.files:
            raise InputError(f"camera {camera}: no numbered images (000000.png ...) in {self.path}")
        self._n = max(self.files) + 1
        self._size: tuple[int, int] | None = None

    def __len__(self) -> int:
        return self._n

    @property
    def missing(self) -> list[int]:
        """Frame numbers below the last one that have no file."""
        return [i for i in range(self._n) if i not in self.files]

    @property
    def size(self) -> tuple[int, int] | None:
        if self._size is None:
            img = cv2.imread(str(self.files[min(self.files)]), cv2.IMREAD_UNCHANGED)
            if img is not None:
                self._size = (img.shape[1], img.shape[0])
        return self._size

    def read(self, frame: int) -> np.ndarray:
        self._check_index(frame)
        path = self.files.get(frame)
        if path is None:
            raise FrameReadError(self.camera, frame, f"no image for this frame in {self.path}")
        img = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if img is None:
            raise FrameReadError(self.camera, frame, f"cannot read the image {path} (corrupt?)")
        return _as_bgr(img)


def _as_bgr(img: np.ndarray) -> np.ndarray:
    if img.ndim == 2:
        img = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
    elif img.shape[2] == 4:
        img = cv2.cvtColor(img, cv2.COLOR_BGRA2BGR)
    if img.dtype != np.uint8:
        img = cv2.convertScaleAbs(img, alpha=255.0 / max(float(np.iinfo(img.dtype).max), 1.0))
    return np.ascontiguousarray(img)


def find_video(folder: Path, camera: str) -> Path | None:
    """``folder/<camera>.<ext>`` for a video extension, or None."""
    folder = Path(folder)
    for ext in VIDEO_EXTENSIONS:
        for candidate in (folder / f"{camera}{ext}", folder / f"{camera}{ext.upper()}"):
            if candidate.is_file():
                return candidate
    return None


def open_source(camera: str, path: str | Path) -> FrameSource:
    """A video file or an image folder as a :class:`FrameSource`."""
    path = Path(path)
    if path.is_dir():
        return ImageFolderSource(camera, path)
    return VideoSource(camera, path)


def raw_sources(
    seq_path: str | Path, cameras: Sequence[str], kind: str | None = None
) -> list[FrameSource]:
    """Open the raw frames of every camera of a sequence folder.

    Parameters
    ----------
    seq_path : path of the sequence folder
    cameras : camera names, in calibration order
    kind : "video", "images" or None (video when ``video/`` exists, else images)

    Raises
    ------
    InputError
        When a camera has no video file / image folder (naming the camera and what exists).
    """
    seq_path = Path(seq_path)
    if kind is None:
        kind = "video" if (seq_path / "video").is_dir() else "images"
    if kind not in ("video", "images"):
        raise ValueError(f"kind: expected 'video', 'images' or None, got {kind!r}")
    folder = seq_path / kind
    if not folder.is_dir():
        raise InputError(f"{seq_path}: no {kind}/ folder with raw frames")
    sources: list[FrameSource] = []
    try:
        for cam in cameras:
            if kind == "video":
                path = find_video(folder, cam)
                if path is None:
                    present = sorted(p.name for p in folder.iterdir())
                    raise InputError(
                        f"camera {cam}: no video {kind}/{cam}.<ext> in {seq_path} "
                        f"(found: {', '.join(present) or 'nothing'})"
                    )
                sources.append(VideoSource(cam, path))
            else:
                if not (folder / cam).is_dir():
                    present = sorted(p.name for p in folder.iterdir() if p.is_dir())
                    raise InputError(
                        f"camera {cam}: no image folder {kind}/{cam}/ in {seq_path} "
                        f"(found: {', '.join(present) or 'nothing'})"
                    )
                sources.append(ImageFolderSource(cam, folder / cam))
    except Exception:
        for s in sources:
            s.close()
        raise
    return sources


def background_source(seq_path: str | Path, camera: str) -> FrameSource:
    """The empty-scene frames of one camera: ``background/<cam>.<ext>`` or ``background/<cam>/``."""
    folder = Path(seq_path) / "background"
    if (folder / camera).is_dir():
        return ImageFolderSource(camera, folder / camera)
    path = find_video(folder, camera)
    if path is None:
        raise InputError(
            f"camera {camera}: no background video background/{camera}.<ext> or image folder "
            f"background/{camera}/ in {seq_path}"
        )
    return VideoSource(camera, path)


def read_background(
    source: FrameSource, max_frames: int | None = 100, size: tuple[int, int] | None = None
) -> list[np.ndarray]:
    """Frames of the empty scene for fitting a background model.

    Takes up to ``max_frames`` frames spread evenly over the source; unreadable frames are
    skipped with a warning (a background needs many frames, not every one).

    Parameters
    ----------
    source : FrameSource
    max_frames : int or None (all)
    size : (width, height) the frames must have (from the calibration), or None

    Raises
    ------
    InputError
        When fewer than 2 frames could be read, or a frame has the wrong size.
    """
    n = len(source)
    if max_frames is not None and n > max_frames:
        indices = np.unique(np.linspace(0, n - 1, max_frames).round().astype(int)).tolist()
    else:
        indices = list(range(n))
    frames = []
    for i in indices:
        try:
            img = source.read(i)
        except FrameReadError as exc:
            log.warning("background: %s (left out)", exc)
            continue
        if size is not None and (img.shape[1], img.shape[0]) != tuple(size):
            raise InputError(
                f"camera {source.camera}: background frame {i:06d} is "
                f"{img.shape[1]}x{img.shape[0]} but the calibration says {size[0]}x{size[1]} "
                f"({source.path})"
            )
        frames.append(img)
    if len(frames) < 2:
        raise InputError(
            f"camera {source.camera}: need at least 2 readable background frames in {source.path}, "
            f"got {len(frames)}"
        )
    return frames


class MultiCameraReader:
    """Synchronized frames of several cameras, by frame index.

    Parameters
    ----------
    sources : list of FrameSource, one per camera (calibration order)
    sizes : list of (width, height) or None
        Expected frame size per camera (from the calibration); a frame of another size
        raises :class:`FrameReadError`.
    policy : "stop" or "skip"
        What iteration does with an unreadable frame (see the module docstring).

    Attributes
    ----------
    n_frames : int
        Length of the shortest stream.
    problems : list of str
        Differences found when opening (streams of different lengths, missing images).
    skipped : list of SkippedFrame
        Frames left out by iteration under ``policy="skip"``.
    """

    def __init__(
        self,
        sources: Sequence[FrameSource],
        sizes: Sequence[tuple[int, int]] | None = None,
        policy: str = "stop",
    ) -> None:
        if policy not in POLICIES:
            raise ValueError(f"policy: expected one of {POLICIES}, got {policy!r}")
        if not sources:
            raise ValueError("sources: need at least one camera")
        if sizes is not None and len(sizes) != len(sources):
            raise ValueError(
                f"sizes: expected {len(sources)} entries (one per camera), got {len(sizes)}"
            )
        self.sources = list(sources)
        self.sizes = None if sizes is None else [tuple(int(v) for v in s) for s in sizes]
        self.policy = policy
        self.skipped: list[SkippedFrame] = []
        lengths = {s.camera: len(s) for s in self.sources}
        self.n_frames = min(lengths.values())
        self.problems: list[str] = []
        if len(set(lengths.values())) > 1:
            desc = ", ".join(f"{c}: {n}" for c, n in lengths.items())
            self.problems.append(
                f"streams have different lengths ({desc}); using the first {self.n_frames} frames"
            )
        for s in self.sources:
            missing = [i for i in getattr(s, "missing", []) if i < self.n_frames]
            if missing:
                self.problems.append(
                    f"camera {s.camera}: {len(missing)} missing image(s), first frame "
                    f"{missing[0]:06d} ({s.path})"
                )
        for p in self.problems:
            log.warning("%s", p)

    @property
    def camera_names(self) -> list[str]:
        return [s.camera for s in self.sources]

    def __len__(self) -> int:
        return self.n_frames

    def read(self, frame: int) -> list[np.ndarray]:
        """(H, W, 3) uint8 frames of every camera at ``frame``; raises :class:`FrameReadError`."""
        if not 0 <= frame < self.n_frames:
            raise FrameReadError(
                self.sources[0].camera if len(self.sources) == 1 else "all",
                frame,
                f"out of range: the sequence has {self.n_frames} frames",
            )
        images = []
        for k, s in enumerate(self.sources):
            img = s.read(frame)
            if self.sizes is not None and (img.shape[1], img.shape[0]) != self.sizes[k]:
                w, h = self.sizes[k]
                raise FrameReadError(
                    s.camera,
                    frame,
                    f"frame is {img.shape[1]}x{img.shape[0]} but the calibration says {w}x{h} "
                    f"({s.path})",
                )
            images.append(img)
        return images

    def __iter__(self) -> Iterator[tuple[int, list[np.ndarray]]]:
        """Yield ``(frame, images)``; under ``policy="skip"`` unreadable frames are left out."""
        return self.iter_frames()

    def iter_frames(
        self, frames: Sequence[int] | None = None
    ) -> Iterator[tuple[int, list[np.ndarray]]]:
        for i in range(self.n_frames) if frames is None else frames:
            try:
                images = self.read(i)
            except FrameReadError as exc:
                if self.policy == "stop":
                    raise
                log.warning("%s (frame skipped)", exc)
                self.skipped.append(SkippedFrame(i, exc.camera, exc.reason))
                continue
            yield i, images

    def close(self) -> None:
        for s in self.sources:
            s.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def write_skipped(path: str | Path, skipped: Sequence[SkippedFrame]) -> None:
    """Write skipped frames as CSV (frame, camera, reason)."""
    import csv

    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["frame", "camera", "reason"])
        for s in skipped:
            w.writerow([s.frame, s.camera, s.reason])
