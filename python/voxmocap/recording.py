"""A Rerun recording of a run: ``OUT/recording.rrd`` (``output.rerun = true`` or ``--rerun``).

Open it with the Rerun viewer (``rerun OUT/recording.rrd``, installed with
``pip install voxmocap[viz]``). Entities, all in the world frame in millimetres (z up):

- ``world/cameras/<name>`` (static): each camera's pose (``x_cam = R x_world + t``, as
  ``Transform3D`` child-from-parent) and pinhole (K, image size, OpenCV axes).
- ``world/voxels``: the frame's voxels as boxes, class id = body-part label (Fig. 17
  numbering; class 10 = unlabeled or left out), named and coloured by the annotation context
  on ``world``.
- ``world/model/skeleton``: the fitted model as line strips between the named measurement
  points of Table 2 (each segment carries the class id of the part it runs along);
  ``world/model/points``: the 23 points, keypoint ids in Table 2 order.
- ``status``: one text-log line per frame (status, voxels, fit error, why a frame was lost);
  ``metrics/voxels`` and ``metrics/fit_error_mm``: scalars.

Timelines: ``frame`` (sequence frame number) and ``time`` (seconds, frame / fps).

Resume: each invocation of a run streams into ``OUT/.recording.rrd.part``; when it ends
(normally, after Ctrl-C or after an error) that segment becomes ``recording.rrd``, or, on
``--resume``, is merged after the frames already in ``recording.rrd`` (``rerun rrd merge``;
both segments carry the same recording id, so they are one recording). ``recording.rrd`` is
therefore always a complete file. A segment left behind by a run that was killed outright is
merged in (as far as it can be read) by the next ``--resume``. When a merge fails (e.g. the
earlier ``recording.rrd`` was damaged), that file is left as it is, the new frames are kept in
``recording.from-<first frame>.rrd`` and a warning says so; no other output is affected.
"""

from __future__ import annotations

import logging
import os
import subprocess
import sys
import uuid
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .body import PART_NAMES, POINT_NAMES

log = logging.getLogger("voxmocap")

__all__ = [
    "INSTALL_HINT",
    "RECORDING_RRD",
    "RecordingWriter",
    "RerunUnavailable",
    "discard_recording",
    "import_rerun",
    "new_recording_id",
]

RECORDING_RRD = "recording.rrd"
PART_SUFFIX = ".part"
INSTALL_HINT = "pip install 'voxmocap[viz]'"
APPLICATION_ID = "voxmocap"
# The oldest rerun-sdk with everything used here (RecordingStream.set_time, rr.Scalars);
# keep in step with the `viz` extra in pyproject.toml.
MIN_RERUN = (0, 23)

UNLABELED_CLASS = len(PART_NAMES)  # voxels the labeling left out (label -1)
MODEL_CLASS = len(PART_NAMES) + 1  # the measurement points of the fitted model

# Skeleton segments between named measurement points (the overlay's skeleton), each with the
# body part it runs along (Fig. 17 numbering) so it takes that part's name and colour.
SKELETON: tuple[tuple[str, str, str], ...] = (
    ("neck", "head", "head"),
    ("neck", "torso", "torso"),
    ("shoulder_l", "shoulder_r", "torso"),
    ("shoulder_l", "elbow_l", "upper_arm_l"),
    ("elbow_l", "fingertips_l", "lower_arm_l"),
    ("shoulder_r", "elbow_r", "upper_arm_r"),
    ("elbow_r", "fingertips_r", "lower_arm_r"),
    ("torso", "hip_l", "torso"),
    ("torso", "hip_r", "torso"),
    ("hip_l", "knee_l", "thigh_l"),
    ("knee_l", "foot_l", "calf_l"),
    ("hip_r", "knee_r", "thigh_r"),
    ("knee_r", "foot_r", "calf_r"),
)
_SKELETON_POINTS = np.array(
    [[POINT_NAMES.index(a), POINT_NAMES.index(b)] for a, b, _ in SKELETON], dtype=np.intp
)
_SKELETON_CLASS = np.array([PART_NAMES.index(p) for _, _, p in SKELETON], dtype=np.uint16)


class RerunUnavailable(ImportError):
    """rerun-sdk is missing (or too old) and a Rerun recording was asked for."""


def import_rerun() -> Any:
    """The ``rerun`` module, or :class:`RerunUnavailable` naming the extra to install."""
    try:
        import rerun as rr
    except ImportError as exc:
        raise RerunUnavailable(
            f"the Rerun recording (output.rerun / --rerun) needs rerun-sdk, which is not "
            f"installed ({exc}); install it with: {INSTALL_HINT}"
        ) from None
    version = getattr(rr, "__version__", "0")
    try:
        major_minor = tuple(int(p) for p in version.split(".")[:2])
    except ValueError:
        major_minor = MIN_RERUN  # a development build: trust it
    if major_minor < MIN_RERUN:
        need = ".".join(map(str, MIN_RERUN))
        raise RerunUnavailable(
            f"the Rerun recording needs rerun-sdk >= {need}, found {version}; "
            f"upgrade with: {INSTALL_HINT.replace('pip install', 'pip install -U')}"
        )
    return rr


def new_recording_id() -> str:
    """A fresh recording id (kept in the run's checkpoint so a resumed run continues it)."""
    return str(uuid.uuid4())


def discard_recording(out: str | Path) -> None:
    """Remove ``recording.rrd`` and an unfinished segment from ``out`` (a fresh run there)."""
    out = Path(out)
    for stale in (out / RECORDING_RRD, out / f".{RECORDING_RRD}{PART_SUFFIX}"):
        stale.unlink(missing_ok=True)


def _rgb(bgr: Sequence[int]) -> tuple[int, int, int]:
    return int(bgr[2]), int(bgr[1]), int(bgr[0])


def _annotation_context(rr: Any) -> Any:
    """Class ids 0-9: the body parts (Fig. 17); 10: unlabeled; 11: the model's points."""
    from .plots import PART_COLORS, UNLABELED_COLOR

    classes = [(i, name, _rgb(PART_COLORS[i])) for i, name in enumerate(PART_NAMES)]
    classes.append((UNLABELED_CLASS, "unlabeled", _rgb(UNLABELED_COLOR)))
    descriptions = [rr.AnnotationInfo(id=i, label=name, color=c) for i, name, c in classes]
    descriptions.append(
        rr.ClassDescription(
            info=rr.AnnotationInfo(id=MODEL_CLASS, label="model", color=(255, 255, 255)),
            keypoint_annotations=[
                rr.AnnotationInfo(id=k, label=name) for k, name in enumerate(POINT_NAMES)
            ],
        )
    )
    return rr.AnnotationContext(descriptions)


class RecordingWriter:
    """Writes ``OUT/recording.rrd`` frame by frame (see the module docstring).

    Parameters
    ----------
    out : the run's output folder (created)
    cameras : the sequence's cameras (logged once, static)
    recording_id : the Rerun recording id (default: a new one); a resumed run passes the id of
        the run it continues
    resume : merge this invocation's frames after those already in ``recording.rrd``
        (otherwise an earlier ``recording.rrd`` in ``out`` is replaced)
    name : recording name shown in the viewer (e.g. the sequence folder's name)

    Raises
    ------
    RerunUnavailable
        rerun-sdk is not installed (or too old).

    Examples
    --------
    With the streaming Tracker (a context manager closes the file)::

        with RecordingWriter("out", cameras) as recording:
            for frame, masks in enumerate(frames):
                recording.add(frame, frame / fps, tracker.process(masks))
    """

    def __init__(
        self,
        out: str | Path,
        cameras: Sequence[Any],
        recording_id: str | None = None,
        resume: bool = False,
        name: str | None = None,
    ):
        self.rr = rr = import_rerun()
        self.out = Path(out)
        self.out.mkdir(parents=True, exist_ok=True)
        self.path = self.out / RECORDING_RRD
        self.part = self.out / f".{RECORDING_RRD}{PART_SUFFIX}"
        self.resume = resume
        self.frames = 0
        self.first_frame: int | None = None
        if resume:
            if self.part.exists():  # left by a run killed outright: keep what it holds
                self._merge_into_recording(self.part, lenient=True)
        else:
            discard_recording(self.out)
        self.recording_id = recording_id or new_recording_id()
        self.stream = rr.RecordingStream(APPLICATION_ID, recording_id=self.recording_id)
        self.stream.save(str(self.part))
        if name:
            self.stream.send_recording_name(name)
        self.stream.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        self.stream.log("world", _annotation_context(rr), static=True)
        for cam in cameras:
            self._log_camera(cam)

    def _log_camera(self, cam: Any) -> None:
        rr = self.rr
        path = f"world/cameras/{rr.escape_entity_path_part(cam.name)}"  # any name: "cam 1"
        # x_cam = R x_world + t maps the parent (world) into the child (camera) frame.
        self.stream.log(
            path,
            rr.Transform3D(
                translation=np.asarray(cam.t, dtype=np.float64).reshape(3),
                mat3x3=np.asarray(cam.R, dtype=np.float64),
                relation=rr.TransformRelation.ChildFromParent,
            ),
            static=True,
        )
        self.stream.log(
            path,
            rr.Pinhole(
                image_from_camera=np.asarray(cam.K, dtype=np.float64),
                resolution=[cam.width, cam.height],
                camera_xyz=rr.ViewCoordinates.RDF,  # OpenCV: x right, y down, z forward
                image_plane_distance=300.0,  # mm: frustum drawn 30 cm deep
            ),
            static=True,
        )

    def add(self, frame: int, time_s: float, result: Any) -> None:
        """Log one frame: voxels and labels, the fitted model, the status.

        Parameters
        ----------
        frame : frame number (the ``frame`` timeline)
        time_s : seconds (the ``time`` timeline)
        result : the tracker's ``FrameResult`` for this frame
        """
        rr, stream = self.rr, self.stream
        stream.set_time("frame", sequence=int(frame))
        stream.set_time("time", duration=float(time_s))
        voxels = result.voxels
        if voxels is not None and len(voxels.centers):
            centers = np.asarray(voxels.centers, dtype=np.float32)
            class_ids = np.full(len(centers), UNLABELED_CLASS, dtype=np.uint16)
            labels = None if result.labels is None else np.asarray(result.labels.labels)
            if labels is not None and labels.shape == (len(centers),):
                known = (labels >= 0) & (labels < len(PART_NAMES))  # -1 unlabeled, -3 ignored
                class_ids[known] = labels[known]
            half = 0.5 * float(voxels.voxel_size)
            stream.log(
                "world/voxels",
                rr.Boxes3D(
                    centers=centers,
                    half_sizes=[[half, half, half]],
                    class_ids=class_ids,
                    fill_mode="solid",
                ),
            )
        else:
            stream.log("world/voxels", rr.Clear(recursive=False))
        joints = result.joints
        if joints is not None and np.isfinite(joints).all():
            joints = np.asarray(joints, dtype=np.float32)
            stream.log(
                "world/model/skeleton",
                rr.LineStrips3D(joints[_SKELETON_POINTS], radii=8.0, class_ids=_SKELETON_CLASS),
            )
            stream.log(
                "world/model/points",
                rr.Points3D(
                    joints,
                    radii=15.0,
                    class_ids=MODEL_CLASS,
                    keypoint_ids=np.arange(len(POINT_NAMES), dtype=np.uint16),
                ),
            )
        else:
            stream.log("world/model", rr.Clear(recursive=True))
        text = f"frame {frame}: {result.status}, {result.n_voxels} voxels"
        if np.isfinite(result.fit_error):
            text += f", fit error {result.fit_error:.1f} mm"
            stream.log("metrics/fit_error_mm", rr.Scalars(float(result.fit_error)))
        if result.reason:
            text += f" ({result.reason})"
        stream.log("metrics/voxels", rr.Scalars(float(result.n_voxels)))
        level = "WARN" if result.status == "lost" or result.reason else "INFO"
        stream.log("status", rr.TextLog(text, level=level))
        if self.first_frame is None:
            self.first_frame = int(frame)
        self.frames += 1

    def __enter__(self) -> RecordingWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> Path | None:
        """Finish the file: ``recording.rrd`` holds this invocation's frames (after those of
        the run it resumed). Never raises: a failure is logged and the other outputs are not
        touched. Returns the path written, or None."""
        stream, self.stream = getattr(self, "stream", None), None
        if stream is None:
            return None
        try:
            stream.flush()
            stream.disconnect()  # drops the file sink, which writes the file's footer
            del stream
            if self.resume and self.path.exists():
                if not self._merge_into_recording(self.part, lenient=False):
                    return None
            else:
                os.replace(self.part, self.path)
            return self.path
        except Exception as exc:  # the recording must not cost the run its other outputs
            log.warning("%s not written: %s", self.path, exc)
            return None

    def _merge_into_recording(self, segment: Path, lenient: bool) -> bool:
        """``recording.rrd`` := ``recording.rrd`` + ``segment`` (or ``segment`` alone when
        there is no recording yet), atomically; ``segment`` is removed on success."""
        if not self.path.exists():
            if lenient:  # a killed run's segment may end in a torn message: re-encode it
                inputs = [segment]
            else:
                os.replace(segment, self.path)
                return True
        else:
            inputs = [self.path, segment]
        tmp = self.out / f".{RECORDING_RRD}.merge.tmp"
        # The rerun CLI comes with rerun-sdk; `rrd merge` also validates both inputs.
        cmd = [sys.executable, "-m", "rerun", "rrd", "merge", "-o", str(tmp)]
        if lenient:
            cmd.append("--continue-on-error")
        done = subprocess.run(
            [*cmd, *map(str, inputs)], capture_output=True, text=True, check=False
        )
        if done.returncode != 0 or not tmp.is_file():
            tmp.unlink(missing_ok=True)
            start = "salvaged" if self.first_frame is None else f"from-{self.first_frame:06d}"
            kept = segment.with_name(f"recording.{start}.rrd")
            os.replace(segment, kept)
            tail = (done.stderr or done.stdout).strip().splitlines()[-1:] or ["no output"]
            log.warning(
                "could not merge %s into %s (%s); its frames are kept in %s",
                segment.name,
                self.path,
                tail[0],
                kept,
            )
            return False
        os.replace(tmp, self.path)
        segment.unlink(missing_ok=True)
        return True
