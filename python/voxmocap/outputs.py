"""The files a run writes (DESIGN.md, "Outputs of a run"), and reading them back.

``OUT/poses.csv``, ``OUT/joint_angles.csv`` and ``OUT/joints.csv`` are written one row per
frame as the run goes (:class:`RunWriter`): each row is one complete line written and flushed
at once, so an interrupted run leaves every finished frame on disk, and a reader drops a
trailing half-written line. ``body_model.json``, ``motion.bvh`` and the checkpoint
``run_state.json`` are whole files written under a temporary name and renamed into place
(:func:`atomic_write`), so a reader sees either the old file or the new one, never a torn one.
``motion.bvh`` is derived from ``body_model.json`` and ``poses.csv`` (:func:`write_bvh`), so it
can always be rebuilt after an interruption (``voxmocap run --resume`` does so).

Frames whose status is ``lost`` have empty pose, angle and joint cells (read back as NaN).

Units: ``poses.csv`` in mm and radians (the 23 parameters of Eq. 15), ``joint_angles.csv`` in
degrees, ``joints.csv`` in mm, world frame.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import tempfile
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "STATE_NAMES",
    "STATUSES",
    "CsvTable",
    "RunWriter",
    "atomic_write",
    "read_body_model",
    "read_csv",
    "read_joint_angles",
    "read_joints",
    "read_poses",
    "table_names",
    "write_body_model",
    "write_bvh",
    "write_run_tables",
]

# Eq. (15): x = [t0 (3), ω0 (3), θ0, θ1 … θ16].
STATE_NAMES: tuple[str, ...] = (
    "t0_x",
    "t0_y",
    "t0_z",
    "omega0_x",
    "omega0_y",
    "omega0_z",
    *(f"theta{i}" for i in range(17)),
)
STATUSES = ("acquiring", "tracking", "lost")

POSES_CSV = "poses.csv"
ANGLES_CSV = "joint_angles.csv"
JOINTS_CSV = "joints.csv"
BODY_JSON = "body_model.json"
BVH_FILE = "motion.bvh"
RUN_STATE = "run_state.json"
# With [smooth] enabled the filter's own poses go to these (the main names get the smoothed).
FILTERED_SUFFIX = "_filtered"


def table_names(suffix: str = "") -> tuple[str, str, str]:
    """(poses, joint angles, joints) file names, e.g. ``poses_filtered.csv`` for the suffix
    :data:`FILTERED_SUFFIX`."""
    return tuple(
        name.replace(".csv", f"{suffix}.csv") for name in (POSES_CSV, ANGLES_CSV, JOINTS_CSV)
    )


def atomic_write(path: str | Path, data: str | bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary file in the same folder and a rename.

    The rename is atomic on POSIX and Windows, so readers (and an interrupted run) see either
    the previous content or the new one.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    mode = "wb" if isinstance(data, bytes) else "w"
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, mode, **({} if mode == "wb" else {"encoding": "utf-8"})) as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    return path


def _fmt(value: float, digits: int) -> str:
    return "" if not math.isfinite(value) else f"{value:.{digits}f}"


def angle_columns(angle_names: Sequence[str]) -> list[str]:
    """joint_angles.csv columns after frame and time_s: ``theta<i>_<anatomical name>_deg``."""
    if len(angle_names) != 16:
        raise ValueError(f"angle_names: expected 16 names, got {len(angle_names)}")
    return [f"theta{i + 1}_{name}_deg" for i, name in enumerate(angle_names)]


def joint_columns(point_names: Sequence[str]) -> list[str]:
    """joints.csv columns after frame and time_s: ``<name>_x, <name>_y, <name>_z``."""
    return [f"{name}_{axis}" for name in point_names for axis in "xyz"]


def _default_names() -> tuple[tuple[str, ...], tuple[str, ...]]:
    from .body import ANGLE_NAMES, POINT_NAMES

    return tuple(POINT_NAMES), tuple(ANGLE_NAMES)


class _CsvStream:
    """One CSV file appended a complete line at a time (header written on creation)."""

    def __init__(self, path: Path, header: list[str], keep_frames: int | None):
        self.path = path
        self.header = header
        if keep_frames is None or not path.exists():
            with path.open("w", encoding="utf-8", newline="") as f:
                f.write(",".join(header) + "\n")
        else:
            _truncate_csv(path, header, keep_frames)
        self._f = path.open("a", encoding="utf-8", newline="")

    def write(self, cells: list[str]) -> None:
        # One write() of the whole line, then flush: a kill leaves at most one partial line.
        self._f.write(",".join(cells) + "\n")
        self._f.flush()

    def close(self) -> None:
        if not self._f.closed:
            self._f.flush()
            os.fsync(self._f.fileno())
            self._f.close()


def _truncate_csv(path: Path, header: list[str], keep_frames: int) -> None:
    """Keep the header and the first ``keep_frames`` complete rows (for --resume)."""
    with path.open("r", encoding="utf-8", newline="") as f:
        lines = f.read().split("\n")
    if not lines or lines[0].split(",") != header:
        raise ValueError(f"{path}: cannot resume, its header is not the expected one")
    complete = [line for line in lines[1:-1] if line]  # the last piece has no newline
    if len(complete) < keep_frames:
        raise ValueError(
            f"{path}: cannot resume, it has {len(complete)} rows but the checkpoint needs "
            f"{keep_frames}"
        )
    atomic_write(path, "\n".join([lines[0], *complete[:keep_frames]]) + "\n")


class RunWriter:
    """Appends one row per frame to poses.csv, joint_angles.csv and joints.csv in ``out``.

    Parameters
    ----------
    out : path
        The output folder (created).
    point_names : 23 names, optional
        Measurement-point names (Table 2 order); default ``voxmocap.body.POINT_NAMES``.
    angle_names : 16 names, optional
        Anatomical names of θ1…θ16; default ``voxmocap.body.ANGLE_NAMES``.
    resume_frames : int, optional
        Continue existing files, keeping their first ``resume_frames`` rows (rows after those
        are from frames whose checkpoint was not written and are dropped). None: start afresh.
    suffix : str
        Appended to the file names' stems (:func:`table_names`).
    """

    def __init__(
        self,
        out: str | Path,
        point_names: Sequence[str] | None = None,
        angle_names: Sequence[str] | None = None,
        resume_frames: int | None = None,
        suffix: str = "",
    ):
        if point_names is None or angle_names is None:
            default_points, default_angles = _default_names()
            point_names = default_points if point_names is None else point_names
            angle_names = default_angles if angle_names is None else angle_names
        self.point_names = tuple(point_names)
        self.angle_names = tuple(angle_names)
        self.out = Path(out)
        self.out.mkdir(parents=True, exist_ok=True)
        poses, angles, joints = table_names(suffix)
        headers = _table_headers(self.point_names, self.angle_names)
        self._poses = _CsvStream(self.out / poses, headers[0], resume_frames)
        self._angles = _CsvStream(self.out / angles, headers[1], resume_frames)
        self._joints = _CsvStream(self.out / joints, headers[2], resume_frames)

    def write_frame(
        self,
        frame: int,
        time_s: float,
        status: str,
        state: np.ndarray | None,
        joints: np.ndarray | None,
    ) -> None:
        """Append one frame.

        Parameters
        ----------
        frame : int
        time_s : float, seconds
        status : "acquiring", "tracking" or "lost"
        state : (23,) float64, Eq. (15) (mm, rad), or None when there is no pose
        joints : (23, 3) float64, mm, world frame, or None
        """
        rows = _frame_rows(frame, time_s, status, state, joints, len(self.point_names))
        for stream, cells in zip((self._poses, self._angles, self._joints), rows, strict=True):
            stream.write(cells)

    def close(self) -> None:
        for stream in (self._poses, self._angles, self._joints):
            stream.close()

    def __enter__(self) -> RunWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _table_headers(point_names: Sequence[str], angle_names: Sequence[str]) -> list[list[str]]:
    return [
        ["frame", "time_s", "status", *STATE_NAMES],
        ["frame", "time_s", *angle_columns(angle_names)],
        ["frame", "time_s", *joint_columns(point_names)],
    ]


def _frame_rows(frame, time_s, status, state, joints, n_points: int) -> list[list[str]]:
    """The cells of one frame's poses, joint angles and joints rows (see RunWriter)."""
    if status not in STATUSES:
        raise ValueError(f"status: expected one of {STATUSES}, got {status!r}")
    if state is None:
        state = np.full(23, np.nan)
    if joints is None:
        joints = np.full((n_points, 3), np.nan)
    state = np.asarray(state, dtype=float)
    joints = np.asarray(joints, dtype=float)
    if state.shape != (23,):
        raise ValueError(f"state: expected shape (23,), got {state.shape}")
    if joints.shape != (n_points, 3):
        raise ValueError(f"joints: expected shape ({n_points}, 3), got {joints.shape}")
    head = [str(int(frame)), f"{time_s:.6f}"]
    return [
        [*head, status, *(_fmt(v, 9) for v in state)],
        [*head, *(_fmt(v, 6) for v in np.degrees(state[7:]))],
        [*head, *(_fmt(v, 4) for v in joints.reshape(-1))],
    ]


def write_run_tables(
    out: str | Path,
    frames: Sequence[int],
    times: Sequence[float],
    statuses: Sequence[str],
    states: np.ndarray,
    joints: np.ndarray,
) -> list[Path]:
    """Write poses.csv, joint_angles.csv and joints.csv whole (each atomically), in the
    format of :class:`RunWriter`; rows whose state has NaN are written without a pose.

    Parameters
    ----------
    frames, times, statuses : (N,) per frame
    states : (N, 23) Eq. (15), mm and rad
    joints : (N, 23, 3) mm, world frame
    """
    point_names, angle_names = _default_names()
    states = np.asarray(states, dtype=float)
    joints = np.asarray(joints, dtype=float)
    n = len(frames)
    if states.shape != (n, 23) or joints.shape != (n, len(point_names), 3):
        raise ValueError(
            f"states, joints: expected shapes ({n}, 23), ({n}, {len(point_names)}, 3), got "
            f"{states.shape}, {joints.shape}"
        )
    lines = [[",".join(h)] for h in _table_headers(point_names, angle_names)]
    for k in range(n):
        has_pose = bool(np.isfinite(states[k]).all())
        rows = _frame_rows(
            frames[k],
            times[k],
            statuses[k],
            states[k] if has_pose else None,
            joints[k] if has_pose else None,
            len(point_names),
        )
        for table, cells in zip(lines, rows, strict=True):
            table.append(",".join(cells))
    return [
        atomic_write(Path(out) / name, "\n".join(table) + "\n")
        for name, table in zip(table_names(), lines, strict=True)
    ]


@dataclass
class CsvTable:
    """A per-frame CSV read back: ``frame`` (N,) int, ``time_s`` (N,), ``values`` (N, K) with
    NaN for empty cells, ``columns`` the K value column names, ``status`` (N,) or None."""

    frame: np.ndarray
    time_s: np.ndarray
    values: np.ndarray
    columns: list[str]
    status: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.frame)


def read_csv(path: str | Path) -> CsvTable:
    """Read one of the per-frame CSVs (poses, joint_angles, joints, or a ground-truth one).

    A last line without its newline (a run killed mid-write) is ignored; any other malformed
    line raises ``ValueError`` naming the file and the line.
    """
    path = Path(path)
    text = path.read_text(encoding="utf-8")
    lines = text.split("\n")
    if text.endswith("\n"):
        lines = lines[:-1]
    elif len(lines) > 1:
        lines = lines[:-1]  # half-written final row
    if not lines or not lines[0].strip():
        raise ValueError(f"{path}: empty file, expected a header line")
    header = [h.strip() for h in lines[0].rstrip("\r").split(",")]
    if header[:2] != ["frame", "time_s"]:
        raise ValueError(f"{path}: expected columns 'frame,time_s,...', got {lines[0][:60]!r}")
    has_status = len(header) > 2 and header[2] == "status"
    first_value = 3 if has_status else 2
    frames, times, statuses, rows = [], [], [], []
    for lineno, line in enumerate(lines[1:], start=2):
        line = line.rstrip("\r")
        if not line:
            continue
        cells = line.split(",")
        if len(cells) != len(header):
            raise ValueError(f"{path}:{lineno}: expected {len(header)} fields, got {len(cells)}")
        try:
            frames.append(int(cells[0]))
            times.append(float(cells[1]) if cells[1] else math.nan)
            rows.append([float(c) if c.strip() else math.nan for c in cells[first_value:]])
        except ValueError:
            raise ValueError(f"{path}:{lineno}: a field is not a number: {line[:80]!r}") from None
        if has_status:
            statuses.append(cells[2])
    n_values = len(header) - first_value
    return CsvTable(
        frame=np.asarray(frames, dtype=np.int64),
        time_s=np.asarray(times, dtype=float),
        values=np.asarray(rows, dtype=float).reshape(len(rows), n_values),
        columns=header[first_value:],
        status=np.asarray(statuses, dtype=object) if has_status else None,
    )


def read_poses(path: str | Path) -> CsvTable:
    """``poses.csv``: ``values`` is (N, 23), the Eq. (15) state (mm, rad); ``status`` set."""
    table = read_csv(path)
    if table.columns != list(STATE_NAMES) or table.status is None:
        raise ValueError(f"{path}: expected columns frame,time_s,status,{','.join(STATE_NAMES)}")
    return table


def read_joint_angles(path: str | Path) -> CsvTable:
    """``joint_angles.csv``: ``values`` is (N, 16), θ1…θ16 in degrees."""
    table = read_csv(path)
    if len(table.columns) != 16:
        raise ValueError(f"{path}: expected 16 angle columns, got {len(table.columns)}")
    return table


def read_joints(path: str | Path) -> tuple[CsvTable, list[str], np.ndarray]:
    """``joints.csv`` (or ``groundtruth/joints.csv``).

    Returns
    -------
    table : CsvTable
    names : list of point names, in column order
    points : (N, P, 3) float64, mm, NaN where a frame has no pose
    """
    table = read_csv(path)
    cols = table.columns
    if len(cols) % 3 or any(
        cols[3 * i + k] != cols[3 * i][:-2] + "_" + "xyz"[k]
        for i in range(len(cols) // 3)
        for k in range(3)
    ):
        raise ValueError(f"{path}: expected columns <name>_x,<name>_y,<name>_z per point")
    names = [cols[3 * i][:-2] for i in range(len(cols) // 3)]
    return table, names, table.values.reshape(len(table), len(names), 3)


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def write_body_model(
    path: str | Path,
    model: Any,
    orientation: int | None = None,
    history: list[dict] | None = None,
    extra: dict | None = None,
) -> Path:
    """Write ``body_model.json``: dimensions (mm), reference-configuration points and joints in
    the torso frame, the left/right orientation decision (Sec. 7.3) and the acquisition
    history (one entry per refinement frame, Sec. 7.2).

    ``model`` is a :class:`voxmocap.BodyModel`.
    """
    from .body import PART_NAMES

    point_names, _ = _default_names()
    reference = np.asarray(model.points(reference_state()))
    doc = {
        "format": "voxmocap.body_model",
        "version": 1,
        "units": "mm",
        "parts": _jsonable(model.dimensions),
        "part_names": list(PART_NAMES),
        "orientation": int(orientation if orientation is not None else model.orientation),
        "reference_points": {n: reference[i].tolist() for i, n in enumerate(point_names)},
        "acquisition": _jsonable(history or []),
    }
    if extra:
        doc.update(_jsonable(extra))
    return atomic_write(path, json.dumps(doc, indent=2) + "\n")


def read_body_model(path: str | Path) -> dict:
    """Read ``body_model.json`` (see :func:`write_body_model`); checks the format tag."""
    path = Path(path)
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: not valid JSON: {exc}") from None
    if not isinstance(doc, dict) or doc.get("format") != "voxmocap.body_model":
        raise ValueError(f"{path}: not a voxmocap body_model.json")
    if not isinstance(doc.get("parts"), dict):
        raise ValueError(f"{path}: missing 'parts' (body-part dimensions)")
    return doc


def body_model_from_json(path: str | Path):
    """The :class:`voxmocap.BodyModel` described by a ``body_model.json``."""
    from .body import BodyModel

    doc = read_body_model(path)
    return BodyModel(doc["parts"], orientation=int(doc.get("orientation", 1)))


def reference_state() -> np.ndarray:
    """(23,) the reference configuration: torso at the origin, identity orientation, θ = 0.

    ω0 is a unit axis with θ0 = 0 (Eq. 9), so R0 = I whatever the axis.
    """
    state = np.zeros(23)
    state[5] = 1.0
    return state


# ---------------------------------------------------------------------------------------------
# BVH

# The BVH hierarchy: (joint name, parent joint, the body part whose rotation the joint carries
# or None for a fixed joint, the measurement point at the joint). Rotation centres are the
# Table 2 joint points (neck, shoulders, elbows, hips, knees); part centroids are fixed joints
# (their channels stay zero) so that every one of the 23 points is a BVH joint or end site.
BVH_JOINTS: tuple[tuple[str, str | None, str | None, str], ...] = (
    ("torso", None, "torso", "torso"),
    ("neck", "torso", "head", "neck"),
    ("head", "neck", None, "head"),
    ("shoulder_l", "torso", "upper_arm_l", "shoulder_l"),
    ("upper_arm_l", "shoulder_l", None, "upper_arm_l"),
    ("elbow_l", "upper_arm_l", "lower_arm_l", "elbow_l"),
    ("lower_arm_l", "elbow_l", None, "lower_arm_l"),
    ("shoulder_r", "torso", "upper_arm_r", "shoulder_r"),
    ("upper_arm_r", "shoulder_r", None, "upper_arm_r"),
    ("elbow_r", "upper_arm_r", "lower_arm_r", "elbow_r"),
    ("lower_arm_r", "elbow_r", None, "lower_arm_r"),
    ("hip_l", "torso", "thigh_l", "hip_l"),
    ("thigh_l", "hip_l", None, "thigh_l"),
    ("knee_l", "thigh_l", "calf_l", "knee_l"),
    ("calf_l", "knee_l", None, "calf_l"),
    ("hip_r", "torso", "thigh_r", "hip_r"),
    ("thigh_r", "hip_r", None, "thigh_r"),
    ("knee_r", "thigh_r", "calf_r", "knee_r"),
    ("calf_r", "knee_r", None, "calf_r"),
)
# End sites: (parent joint, point).
BVH_END_SITES: tuple[tuple[str, str], ...] = (
    ("lower_arm_l", "fingertips_l"),
    ("lower_arm_r", "fingertips_r"),
    ("calf_l", "foot_l"),
    ("calf_r", "foot_r"),
)
# The head has no end point among the 23: its end site sits as far beyond the centroid as the
# neck is below it (the top of the head for a head centred on its centroid).
BVH_HEAD_END = "head"

# World (z up) → BVH (y up, the convention of Blender's and most importers' defaults):
# x stays, world z becomes BVH y, world y becomes BVH -z. A proper rotation (det = +1).
R_BVH_WORLD = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
BVH_EULER = "ZXY"  # channel order Zrotation Xrotation Yrotation: R = Rz @ Rx @ Ry


def _part_rotations(model: Any, state: np.ndarray, ref_inv: np.ndarray) -> np.ndarray:
    """(10, 3, 3) each part's rotation from its reference orientation, world frame."""
    poses = np.asarray(model.part_poses(state))
    return poses[:, :3, :3] @ ref_inv


def bvh_local_rotations(model: Any, state: np.ndarray) -> np.ndarray:
    """(len(BVH_JOINTS), 3, 3) each BVH joint's rotation relative to its parent, world axes.

    A rigid part p moves by T_p(θ) = M0 M_i1 … M_im (Eq. 10-12) from its reference place, so
    its part pose is T_p · pose_ref and T_p's rotation is R_part · R_part_refᵀ.
    """
    from .body import PART_NAMES

    ref_poses = np.asarray(model.part_poses(reference_state()))
    ref_inv = np.transpose(ref_poses[:, :3, :3], (0, 2, 1))
    G = _part_rotations(model, state, ref_inv)
    part_index = {name: i for i, name in enumerate(PART_NAMES)}
    # The rotation each joint's segment has in the world: the part it carries, or the part of
    # the nearest ancestor that carries one.
    global_rot: dict[str, np.ndarray] = {}
    local = np.empty((len(BVH_JOINTS), 3, 3))
    for j, (name, parent, part, _) in enumerate(BVH_JOINTS):
        parent_rot = global_rot[parent] if parent else np.eye(3)
        own = G[part_index[part]] if part else parent_rot
        global_rot[name] = own
        local[j] = parent_rot.T @ own
    return local


def _bvh_offsets(model: Any) -> tuple[np.ndarray, dict[str, np.ndarray], np.ndarray]:
    """Joint offsets (J, 3), end-site offsets by parent joint, head end offset; world axes, mm."""
    point_names, _ = _default_names()
    index = {n: i for i, n in enumerate(point_names)}
    ref = np.asarray(model.points(reference_state()))
    point_of = {name: point for name, _, _, point in BVH_JOINTS}
    offsets = np.zeros((len(BVH_JOINTS), 3))
    for j, (_, parent, _, point) in enumerate(BVH_JOINTS):
        if parent is not None:
            offsets[j] = ref[index[point]] - ref[index[point_of[parent]]]
    ends = {
        parent: ref[index[point]] - ref[index[point_of[parent]]] for parent, point in BVH_END_SITES
    }
    head_end = ref[index["head"]] - ref[index["neck"]]
    return offsets, ends, head_end


def write_bvh(
    path: str | Path,
    model: Any,
    states: np.ndarray,
    frame_time: float,
    scale: float = 1.0,
) -> Path:
    """Write the motion as a BVH skeleton built from the body model (Y up, ZXY Euler angles).

    Parameters
    ----------
    path : output file (written atomically)
    model : voxmocap.BodyModel with the acquired dimensions
    states : (N, 23) float64, Eq. (15) per frame; rows with NaN (lost frames) repeat the
        nearest earlier valid pose (the first valid pose before any), since BVH cannot skip one
    frame_time : seconds between frames
    scale : BVH length unit per mm (1 = mm, 0.1 = cm)

    Raises
    ------
    ValueError
        ``states`` is not (N, 23) or has no valid row; ``frame_time`` or ``scale`` not > 0.
    """
    from scipy.spatial.transform import Rotation

    states = np.asarray(states, dtype=float)
    if states.ndim != 2 or states.shape[1] != 23:
        raise ValueError(f"states: expected shape (N, 23), got {states.shape}")
    if not frame_time > 0 or not scale > 0:
        raise ValueError(f"frame_time and scale must be > 0, got {frame_time}, {scale}")
    valid = np.isfinite(states).all(axis=1)
    if not valid.any():
        raise ValueError("states: no frame has a pose, nothing to write to a BVH file")
    # Hold the last valid pose through lost frames.
    idx = np.where(valid, np.arange(len(states)), -1)
    idx = np.maximum.accumulate(idx)
    idx[idx < 0] = int(np.argmax(valid))
    states = states[idx]

    C = R_BVH_WORLD
    offsets, ends, head_end = _bvh_offsets(model)
    point_names, _ = _default_names()
    torso_index = point_names.index("torso")

    def vec(v: np.ndarray) -> str:
        w = C @ v * scale
        return " ".join(f"{x:.6f}" for x in w)

    children: dict[str | None, list[int]] = {}
    for j, (_, parent, _, _) in enumerate(BVH_JOINTS):
        children.setdefault(parent, []).append(j)
    end_of = dict(ends)
    lines: list[str] = ["HIERARCHY"]

    def emit(j: int, depth: int) -> None:
        name, parent, _, _ = BVH_JOINTS[j]
        pad = "  " * depth
        lines.append(f"{pad}{'ROOT' if parent is None else 'JOINT'} {name}")
        lines.append(f"{pad}{{")
        lines.append(f"{pad}  OFFSET {vec(offsets[j])}")
        if parent is None:
            lines.append(
                f"{pad}  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation"
            )
        else:
            lines.append(f"{pad}  CHANNELS 3 Zrotation Xrotation Yrotation")
        kids = children.get(name, [])
        for k in kids:
            emit(k, depth + 1)
        end = end_of.get(name)
        if end is None and name == BVH_HEAD_END:
            end = head_end
        if end is not None:
            lines.extend(
                [f"{pad}  End Site", f"{pad}  {{", f"{pad}    OFFSET {vec(end)}", f"{pad}  }}"]
            )
        elif not kids:
            raise AssertionError(f"BVH joint {name} has neither children nor an end site")
        lines.append(f"{pad}}}")

    emit(children[None][0], 0)
    lines += ["MOTION", f"Frames: {len(states)}", f"Frame Time: {frame_time:.6f}"]
    for state in states:
        root = C @ np.asarray(model.points(state))[torso_index] * scale
        local = C @ bvh_local_rotations(model, state) @ C.T
        with warnings.catch_warnings():
            # At gimbal lock scipy picks one of the equivalent angle triples (and says so);
            # any of them composes to the same rotation, which is all a BVH needs.
            warnings.simplefilter("ignore", UserWarning)
            euler = Rotation.from_matrix(local).as_euler(BVH_EULER, degrees=True)
        values = [*root, *euler.reshape(-1)]
        lines.append(" ".join(f"{v:.6f}" for v in values))
    return atomic_write(path, "\n".join(lines) + "\n")


def write_run_state(out: str | Path, state: dict) -> Path:
    """The checkpoint that ``--resume`` continues from (``OUT/run_state.json``, atomic)."""
    return atomic_write(Path(out) / RUN_STATE, json.dumps(_jsonable(state), indent=1) + "\n")


def read_run_state(out: str | Path) -> dict | None:
    """The checkpoint in ``out``, or None when there is none."""
    path = Path(out) / RUN_STATE
    if not path.exists():
        return None
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: not valid JSON: {exc}") from None
