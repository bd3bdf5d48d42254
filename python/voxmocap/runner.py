"""A whole run on a sequence folder: the Tracker over every frame, the outputs written as it goes.

``run_sequence`` is what ``voxmocap run`` and ``voxmocap demo`` call. Per frame it appends a row
to ``poses.csv``, ``joint_angles.csv``, ``joints.csv`` and ``timings.csv`` and then writes the
checkpoint ``run_state.json`` (the Tracker's state and the next frame), so that an interrupted
run can be continued with ``resume=True``. With ``output.rerun`` it also logs every frame to
``recording.rrd`` (``voxmocap.recording``). At the end (also after an interruption or an error)
it writes ``body_model.json`` and ``motion.bvh`` from what has been tracked, then the plots and
the overlay.

With ``smooth.enabled`` the per-frame rows go to ``poses_filtered.csv``,
``joint_angles_filtered.csv`` and ``joints_filtered.csv`` (the streaming filter's poses) and each
frame's filter record to ``filter_states.bin`` (voxmocap.smooth); at the end (also after an
interruption) the smoothed poses are written whole to ``poses.csv``, ``joint_angles.csv`` and
``joints.csv``, and ``motion.bvh`` and the plots follow them. ``--resume`` continues the
filtered files and the records and smooths again at the end.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .config import Config, default_config
from .outputs import (
    BODY_JSON,
    BVH_FILE,
    FILTERED_SUFFIX,
    POSES_CSV,
    RunWriter,
    _CsvStream,
    read_joints,
    read_poses,
    read_run_state,
    table_names,
    write_body_model,
    write_bvh,
    write_run_state,
    write_run_tables,
)

log = logging.getLogger("voxmocap")

TIMINGS_CSV = "timings.csv"
# Where the frames come from: silhouettes when the sequence has them (DESIGN.md: silhouettes
# win), else raw frames; or forced: silhouettes, raw (video, else images), video or images.
INPUTS = ("auto", "silhouettes", "raw", "video", "images")


@dataclass
class RunSummary:
    """What a run did: frame counts by status, speed, the files written."""

    out: Path
    frames: int = 0
    counts: dict[str, int] = field(default_factory=dict)
    seconds: float = 0.0
    resumed_from: int | None = None
    interrupted: bool = False
    files: list[Path] = field(default_factory=list)
    mean_timings_ms: dict[str, float] = field(default_factory=dict)
    model_check: dict | None = None  # the Tracker's last check of its body model
    warnings: list[str] = field(default_factory=list)

    @property
    def fps(self) -> float:
        return self.frames / self.seconds if self.seconds > 0 else math.nan

    @property
    def acquired(self) -> bool:
        return self.counts.get("tracking", 0) > 0


def parse_frames(text: str | None, n_frames: int) -> range:
    """``"A:B"`` (B exclusive, either may be empty, negative counts from the end) → range.

    Raises ValueError for text that is not of that form or a range with no frame.
    """
    if text is None or text == "":
        return range(n_frames)
    parts = text.split(":")
    if len(parts) != 2:
        raise ValueError(f"--frames: expected A:B (e.g. 0:100, 50:, :-10), got {text!r}")
    try:
        a = int(parts[0]) if parts[0].strip() else None
        b = int(parts[1]) if parts[1].strip() else None
    except ValueError:
        raise ValueError(f"--frames: A and B must be integers, got {text!r}") from None
    r = range(n_frames)[slice(a, b)]
    if len(r) == 0:
        raise ValueError(f"--frames {text}: no frame selected (the sequence has {n_frames})")
    return r


class _Input:
    """The frames of a sequence: its silhouettes, or else its raw frames (video/ or images/)
    with a background model per camera fitted to background/ (Sec. 4 segmentation)."""

    def __init__(self, seq: Any, config: Config, kind: str = "auto"):
        if kind not in INPUTS:
            raise ValueError(f"input: expected one of {INPUTS}, got {kind!r}")
        self.seq = seq
        self.reader = None
        self.background = None
        if kind == "silhouettes" and seq.silhouettes_dir is None:
            raise ValueError(f"{seq.path}: no silhouettes/ folder")
        if kind in ("auto", "silhouettes") and seq.silhouettes_dir is not None:
            self.kind = "silhouettes"
            self.frames = list(seq.frames)
            return
        from .segment import BackgroundModel
        from .video import MultiCameraReader, background_source, raw_sources, read_background

        self.kind = "raw"
        names = seq.camera_names
        sizes = [(c.width, c.height) for c in seq.cameras]
        raw_kind = None if kind in ("auto", "raw") else kind
        self.reader = MultiCameraReader(raw_sources(seq.path, names, raw_kind), sizes=sizes)
        self.background = []
        for cam, size in zip(names, sizes, strict=True):
            with background_source(seq.path, cam) as src:
                frames = read_background(src, config.segment.background_frames, size)
            self.background.append(
                BackgroundModel.fit(
                    frames,
                    config.segment.detection_rate,
                    alpha_max=config.segment.alpha_max,
                    window=config.segment.window,
                )
            )
            log.info("camera %s: background model from %d frames", cam, len(frames))
        self.frames = list(range(self.reader.n_frames))

    def read(self, frame: int) -> list[np.ndarray]:
        if self.reader is None:
            return self.seq.masks(frame)
        return self.reader.read(frame)

    def close(self) -> None:
        if self.reader is not None:
            self.reader.close()


def run_sequence(
    seq_path: str | Path,
    out: str | Path,
    config: Config | None = None,
    frames: str | None = None,
    resume: bool = False,
    overwrite: bool = False,
    progress: bool = True,
    on_frame: Callable[[Any], None] | None = None,
    input: str = "auto",
) -> RunSummary:
    """Track every selected frame of the sequence in ``seq_path`` and write the outputs to
    ``out``.

    Parameters
    ----------
    seq_path : a sequence folder (DESIGN.md)
    out : the output folder
    config : the run configuration (default: all defaults)
    frames : ``"A:B"`` frame range (default: all)
    resume : continue the interrupted run in ``out`` (same sequence, range and configuration)
    overwrite : replace an earlier run in ``out`` (otherwise that is an error)
    progress : show a progress bar with frames per second
    on_frame : called with each FrameResult (e.g. for a live view)
    input : "auto" (silhouettes if present, else raw frames), "silhouettes", "raw", "video" or
        "images" (raw frames are segmented against background/)

    Raises
    ------
    FileExistsError
        ``out`` holds a run and neither ``resume`` nor ``overwrite`` is set.
    ValueError
        Bad frame range, or ``resume`` with a checkpoint from another sequence, range or
        configuration.
    """
    from .sequence import Sequence
    from .tracker import Tracker

    config = config or default_config()
    if config.output.rerun:  # fail before any output is touched
        from .recording import import_rerun

        import_rerun()
    out = Path(out)
    seq = Sequence(seq_path)
    checkpoint = read_run_state(out) if resume else None
    if resume and checkpoint is None:
        raise ValueError(f"--resume: {out} has no run_state.json to continue from")
    smooth = config.smooth.enabled
    filtered = table_names(FILTERED_SUFFIX)
    earlier = (out / POSES_CSV).exists() or (out / filtered[0]).exists()
    if not resume and earlier and not overwrite:
        raise FileExistsError(
            f"{out} already holds a run; use --resume to continue it or --overwrite to replace it"
        )
    identity = {
        "sequence": str(Path(seq_path).resolve()),
        "frames": None,
        "config": config.to_dict(),
        "input": input,
    }
    source = _Input(seq, config, input)
    if not source.frames:
        raise ValueError(f"{seq_path}: the sequence has no frames")
    selected = [source.frames[i] for i in parse_frames(frames, len(source.frames))]
    identity["frames"] = [selected[0], selected[-1], len(selected)]
    volume = config.carve.volume or seq.volume
    tracker = Tracker(seq.cameras, config, volume=volume, background=source.background)
    done = 0
    settled = None  # (frames done, tracker snapshot) with no body acquisition in progress
    if checkpoint is not None:
        for key, value in identity.items():
            if checkpoint.get(key) != value:
                what = key
                if key == "config" and isinstance(checkpoint.get(key), dict):
                    # name the keys, e.g. output.rerun when --rerun was left out on --resume
                    then = checkpoint[key]
                    changed = [
                        f"{section}.{name}"
                        for section, keys in value.items()
                        for name, v in keys.items()
                        if then.get(section, {}).get(name) != v
                    ]
                    what = f"configuration ({', '.join(changed) or 'its sections'})"
                raise ValueError(
                    f"--resume: the run in {out} was made with a different {what}; "
                    "run again without --resume (and with --overwrite)"
                )
        done = int(checkpoint["done"])
        replay = checkpoint.get("replay")
        settled = (done, checkpoint["tracker"])
        if replay is not None:
            settled = (int(replay["done"]), replay["tracker"])
        tracker.restore(settled[1])
    fps = float(getattr(seq, "fps", None) or 10.0)
    if not resume:  # an earlier run's tables that this run would not write over
        from .smooth import FILTER_LOG

        stale = [*filtered, FILTER_LOG] if not smooth else [*table_names(), BVH_FILE]
        stale += _stale_wrist_files(config)
        for name in stale:
            (out / name).unlink(missing_ok=True)
    writer = RunWriter(
        out, resume_frames=done if resume else None, suffix=FILTERED_SUFFIX if smooth else ""
    )
    records = None
    if smooth:
        from .smooth import FILTER_LOG, FilterLog

        records = FilterLog(out / FILTER_LOG, resume_frames=done if resume else None)
    wrists = _WristWriter(out, config, done if resume else None)
    timings = _CsvStream(
        out / TIMINGS_CSV,
        ["frame", "time_s", *(f"{s}_ms" for s in tracker.STAGES), "total_ms"],
        done if resume else None,
    )
    summary = RunSummary(out=out, resumed_from=done if resume else None)
    todo = selected[done:]
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(selected), initial=done, unit="frame", desc="tracking", leave=True)
    overlay = _Overlay(out, seq, config, tracker, selected, fps)
    recording, extra_state = None, {}
    if not resume:  # a recording left by an earlier run in ``out`` is not this run's
        from .recording import discard_recording

        discard_recording(out)
    if config.output.rerun:
        from .recording import RecordingWriter, new_recording_id

        extra_state["recording_id"] = (checkpoint or {}).get("recording_id") or new_recording_id()
        recording = RecordingWriter(
            out,
            seq.cameras,
            extra_state["recording_id"],
            resume=resume,
            name=Path(seq_path).resolve().name,
        )
    # A body acquisition in progress is not in the tracker's snapshot: the checkpoint keeps the
    # snapshot from before its first frame, and a resumed run replays the frames since then
    # (their outputs are already written), so it continues exactly as the uninterrupted run.
    if settled is None:
        settled = (0, tracker.snapshot())
    for frame in selected[settled[0] : done]:  # none unless an acquisition was in progress
        tracker.process(source.read(frame), frame=frame)
    started = time.perf_counter()
    totals: dict[str, float] = {}
    try:
        for k, frame in enumerate(todo, start=done):
            images = source.read(frame)
            result = tracker.process(images, frame=frame)
            time_s = frame / fps
            writer.write_frame(frame, time_s, result.status, result.state, result.joints)
            if wrists.enabled:
                t_wrist = time.perf_counter()
                wrists.write_frame(frame, time_s, result, tracker.model)
                totals["wrist"] = totals.get("wrist", 0.0) + 1e3 * (time.perf_counter() - t_wrist)
            if records is not None:
                records.append(result.filter_record, frame)
            if config.output.voxels and result.voxels is not None:
                _save_voxels(out, frame, result.voxels)
            row = [result.timings_ms.get(s, math.nan) for s in tracker.STAGES]
            timings.write(
                [str(frame), f"{time_s:.6f}", *(f"{v:.3f}" for v in row), f"{np.nansum(row):.3f}"]
            )
            for s, v in result.timings_ms.items():
                totals[s] = totals.get(s, 0.0) + v
            summary.counts[result.status] = summary.counts.get(result.status, 0) + 1
            summary.frames += 1
            if recording is not None:  # before the checkpoint: a frame is never missing
                recording.add(frame, time_s, result)
            snapshot, replay = tracker.snapshot(), None
            if tracker.acquiring_body:
                replay = {"done": settled[0], "tracker": settled[1]}
            else:
                settled = (k + 1, snapshot)
            write_run_state(
                out,
                {**identity, "done": k + 1, "tracker": snapshot, "replay": replay, **extra_state},
            )
            overlay.add(frame, images, result)
            if on_frame is not None:
                on_frame(result)
            if bar is not None:
                bar.update(1)
                elapsed = time.perf_counter() - started
                bar.set_postfix(status=result.status, fps=f"{summary.frames / elapsed:.1f}")
    except KeyboardInterrupt:
        summary.interrupted = True
        raise
    finally:
        summary.seconds = time.perf_counter() - started
        if bar is not None:
            bar.close()
        writer.close()
        wrists.close()
        if records is not None:
            records.close()
        timings.close()
        overlay.close()
        source.close()
        if recording is not None and (path := recording.close()) is not None:
            summary.files.append(path)
        summary.mean_timings_ms = {s: v / max(summary.frames, 1) for s, v in totals.items()}
        summary.model_check = tracker.model_check
        summary.warnings += _model_warnings(tracker.acquisition_history)
        summary.files += _finish(out, tracker, config, fps, seq_path, summary.interrupted)
    return summary


def _model_warnings(history: list[dict]) -> list[str]:
    """One sentence per body model that failed the check against the voxels
    (voxmocap.model_check), saying what was done about it."""
    out = []
    for h in history:
        check = h.get("model_check")
        if h.get("status") != "rejected" or not check:
            continue
        done = (
            "the body was acquired again"
            if check.get("action") == "reacquired"
            else "the model was kept: its poses may be wrong"
        )
        out.append(f"frame {h['frame']}: {check['message']}; {done}")
    return out


def _save_voxels(out: Path, frame: int, voxels: Any) -> None:
    """OUT/voxels/<frame>.npz (the ``voxmocap carve`` format), written under a temporary name
    and renamed, so an interrupted run leaves only whole files."""
    import os

    path = out / "voxels" / f"{frame:06d}.npz"
    tmp = voxels.save(path.with_name(f".{path.name}.tmp"))
    os.replace(tmp, path)


def _finish(out: Path, tracker: Any, config: Config, fps: float, seq_path, interrupted: bool):
    """Whole-file outputs from what has been tracked (also after an interruption)."""
    files = []
    if config.smooth.enabled:
        files += _write_smoothed(out, config)
    if tracker.model is not None:
        files.append(
            write_body_model(
                out / BODY_JSON,
                tracker.model,
                orientation=tracker.orientation,
                history=tracker.acquisition_history,
                extra={"model_check": tracker.model_check},
            )
        )
    poses = read_poses(out / POSES_CSV)
    if config.output.bvh and tracker.model is not None and np.isfinite(poses.values).all(1).any():
        files.append(
            write_bvh(
                out / BVH_FILE, tracker.model, poses.values, 1.0 / fps, config.output.bvh_scale
            )
        )
    if config.output.plots and not interrupted and len(poses):
        from .plots import make_plots

        try:
            files += make_plots(out, seq_path)
        except Exception as exc:  # a plot must not lose the run's data files
            log.warning("plots not written: %s", exc)
    return files


def _write_smoothed(out: Path, config: Config) -> list[Path]:
    """poses.csv, joint_angles.csv, joints.csv from the filtered tables and the filter
    records (voxmocap.smooth): smoothed rows where a chain was smoothed, the filter's rows
    elsewhere; the joints of a smoothed row from its model's forward kinematics."""
    from .smooth import (
        FILTER_LOG,
        params_from_config,
        read_filter_log,
        record_model,
        smooth_states,
    )

    filtered = table_names(FILTERED_SUFFIX)
    poses = read_poses(out / filtered[0])
    _, _, joints = read_joints(out / filtered[2])
    records = read_filter_log(out / FILTER_LOG)
    n = min(len(poses), len(joints), len(records))  # an interruption between two writes
    records = records[:n]
    for k, rec in enumerate(records):
        if rec is not None and rec.frame != poses.frame[k]:
            raise ValueError(
                f"{out / FILTER_LOG}: record {k} is of frame {rec.frame}, "
                f"{filtered[0]} has frame {poses.frame[k]} there"
            )
    states, smoothed = smooth_states(records, params_from_config(config))
    out_states = poses.values[:n].copy()
    out_joints = joints[:n].copy()
    models: dict = {}
    for k in np.flatnonzero(smoothed):
        out_states[k] = states[k]
        out_joints[k] = record_model(records[k], models).points(states[k])
    log.info("smoothed %d of %d frames", int(smoothed.sum()), n)
    files = write_run_tables(
        out, poses.frame[:n], poses.time_s[:n], poses.status[:n], out_states, out_joints
    )
    wrists_filtered = out / _wrists_name(FILTERED_SUFFIX)
    if config.wrist.enabled and wrists_filtered.is_file():
        files.append(_write_smoothed_wrists(out, poses, records, states, smoothed, models, n))
    return files


def _wrists_name(suffix: str = "") -> str:
    from .evaluate import WRISTS_CSV

    return WRISTS_CSV.replace(".csv", f"{suffix}.csv")


def _stale_wrist_files(config: Config) -> list[str]:
    """The wrist files an earlier run left that this run would not write over."""
    from .wrist import WRIST_FIT_CSV

    if not config.wrist.enabled:
        return [_wrists_name(), _wrists_name(FILTERED_SUFFIX), WRIST_FIT_CSV]
    return [_wrists_name(FILTERED_SUFFIX)] if not config.smooth.enabled else []


class _WristWriter:
    """wrists.csv (wrists_filtered.csv with [smooth]) and wrist_fit.csv, a row per frame
    (voxmocap.wrist), continued like the other per-frame tables on --resume."""

    def __init__(self, out: Path, config: Config, resume_frames: int | None):
        self.enabled = bool(config.wrist.enabled)
        if not self.enabled:
            return
        from .wrist import WRIST_FIT_CSV, WristParams, wrist_columns, wrist_fit_columns

        self.params = WristParams.from_config(config)
        suffix = FILTERED_SUFFIX if config.smooth.enabled else ""
        head = ["frame", "time_s"]
        self._wrists = _CsvStream(
            out / _wrists_name(suffix), [*head, *wrist_columns()], resume_frames
        )
        self._fit = _CsvStream(out / WRIST_FIT_CSV, [*head, *wrist_fit_columns()], resume_frames)

    def write_frame(self, frame: int, time_s: float, result: Any, model: Any) -> None:
        from .wrist import frame_wrists

        points, sources, bends = frame_wrists(result, model, self.params)
        head = [str(int(frame)), f"{time_s:.6f}"]
        self._wrists.write([*head, *(_cell(v, 4) for v in points.reshape(-1))])
        self._fit.write([*head, *(_cell(v, 0) for v in sources), *(_cell(v, 2) for v in bends)])

    def close(self) -> None:
        if self.enabled:
            self._wrists.close()
            self._fit.close()


def _cell(value: float, digits: int) -> str:
    return "" if not math.isfinite(value) else f"{value:.{digits}f}"


def _write_smoothed_wrists(out, poses, records, states, smoothed, models, n: int) -> Path:
    """wrists.csv from wrists_filtered.csv: a smoothed frame's wrists carried from the filter's
    pose to the smoothed one in their lower arms' frames (voxmocap.wrist.wrists_on_pose)."""
    from .outputs import atomic_write
    from .smooth import record_model
    from .wrist import wrist_columns, wrists_on_pose

    table, _, points = read_joints(out / _wrists_name(FILTERED_SUFFIX))
    frames = list(poses.frame[:n])
    index = {int(f): k for k, f in enumerate(frames)}
    lines = [",".join(["frame", "time_s", *wrist_columns()])]
    for j, frame in enumerate(table.frame):
        w = points[j]
        k = index.get(int(frame))
        if k is not None and smoothed[k] and np.isfinite(w).all():
            model = record_model(records[k], models)
            w = wrists_on_pose(model, poses.values[k], states[k], w)
        cells = [str(int(frame)), f"{table.time_s[j]:.6f}", *(_cell(v, 4) for v in w.reshape(-1))]
        lines.append(",".join(cells))
    return atomic_write(out / _wrists_name(), "\n".join(lines) + "\n")


class _Overlay:
    """The overlay frames of a run (evenly spaced, at most ``output.overlay_max_frames``)."""

    def __init__(
        self, out: Path, seq: Any, config: Config, tracker: Any, selected: list, fps: float
    ):
        self.writer = None
        self.tracker = tracker
        self.seq = seq
        if not config.output.overlay:
            return
        from .plots import OverlayWriter

        names = list(seq.camera_names)
        name = config.output.overlay_camera or names[0]
        if name not in names:
            raise ValueError(f"output.overlay_camera: no camera {name!r} (cameras: {names})")
        self.cam_index = names.index(name)
        limit = config.output.overlay_max_frames
        step = max(1, math.ceil(len(selected) / limit)) if limit else 1
        self.frames = set(selected[::step])
        fmt = config.output.overlay_format
        path = out / "overlay" if fmt == "png" else out / "overlay.mp4"
        self.writer = OverlayWriter(path, seq.cameras[self.cam_index], fmt, fps / step)

    def add(self, frame: int, masks: list, result: Any) -> None:
        if self.writer is None or frame not in self.frames or self.tracker.model is None:
            return
        image = _camera_image(self.seq, self.cam_index, frame, masks)
        composed = self.writer.compose(
            image,
            self.tracker.model,
            result.state,
            result.voxels,
            None if result.labels is None else result.labels.labels,
            caption=f"frame {frame}  {result.status}",
        )
        self.writer.add(frame, composed)

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()


def _camera_image(seq: Any, cam: int, frame: int, images: list) -> np.ndarray:
    """The camera's colour image: the frame given to the tracker, else images/<cam>/ when the
    sequence has it, else the silhouette in grey."""
    import cv2

    image = np.asarray(images[cam])
    if image.ndim == 3:
        return image
    path = Path(seq.path) / "images" / seq.camera_names[cam] / f"{frame:06d}.png"
    if path.is_file():
        colour = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if colour is not None and colour.shape[:2] == image.shape:
            return colour
    return cv2.cvtColor(np.where(image > 0, 160, 30).astype(np.uint8), cv2.COLOR_GRAY2BGR)
