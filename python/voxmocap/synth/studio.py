"""Writing a synthetic sequence folder (DESIGN.md "Sequence folder") with its ground truth.

``make_sequence`` poses the subject for every capture time, ray-casts exact silhouettes in every
camera, optionally renders colour frames and corrupts the silhouettes, and writes

    calibration.toml, sequence.toml, silhouettes/<cam>/<frame>.png,
    [images/<cam>/<frame>.png, background/<cam>/<k>.png]                  (rgb=True)
    groundtruth/joints.csv, wrists.csv, body.json, subject.json, [state.csv, joint_angles.csv]
    [groundtruth/labels/<frame>.npz]                                        (labels=True)
    [groundtruth/calibration_true.toml, noise.json]                         (noise)
"""

from __future__ import annotations

import csv
import json
import logging
from pathlib import Path

import cv2
import numpy as np

from ..evaluate import WRIST_POINTS as WRIST_NAMES
from ..evaluate import WRISTS_CSV
from . import motions as motions_mod
from .bvh import read_bvh, retarget
from .noise import corrupt_mask, get_level, perturb_pose
from .render import Renderer
from .rig import VOLUME, default_rig
from .skeleton import SEGMENT_INDEX, Motion, motion_pivots, pose_points, pose_surface
from .subjects import (
    POINT_NAMES,
    SEGMENT_PART,
    SubjectSpec,
    body_surface,
    get_subject,
    reference_skeleton,
    tracker_dimensions,
    with_clothing,
)

log = logging.getLogger(__name__)

LABEL_VOXEL_SIZE = 25.0  # mm, the paper's voxel size (Sec. 8)
N_BACKGROUND_FRAMES = 5


def _frame_name(i: int) -> str:
    return f"{i:06d}.png"


class SubjectModel:
    """A subject ready to pose: spec, reference skeleton, surface, tracker dimensions."""

    def __init__(self, subject: str | SubjectSpec, clothing: str | None = None):
        self.spec = get_subject(subject)
        if clothing is not None:
            self.spec = with_clothing(self.spec, clothing)
        self.dimensions = tracker_dimensions(self.spec)
        self.skeleton = reference_skeleton(self.spec, self.dimensions)
        self.surface = body_surface(self.spec, self.skeleton)

    def primitives(self, motion: Motion, frame: int) -> np.ndarray:
        """(P, PRIMITIVE_COLS) world primitives of ``frame``."""
        piv = motion_pivots(self.skeleton, motion)[frame]
        return pose_surface(self.surface, self.skeleton, motion.rotations[frame], piv)

    def points(self, motion: Motion) -> np.ndarray:
        """(F, 23, 3) world measurement points (mm) of every frame."""
        if motion.points is not None:
            return motion.points
        piv = motion_pivots(self.skeleton, motion)
        return np.stack(
            [pose_points(self.skeleton, motion.rotations[f], piv[f]) for f in range(len(piv))]
        )

    def wrists(self, motion: Motion) -> np.ndarray:
        """(F, 2, 3) world wrist joints (mm), left then right (``WRIST_NAMES``): the pivot of
        each hand segment, ``forearm_length`` from the elbow along the forearm; where a BVH
        clip bends the hand, the fingertips leave the elbow-wrist line, the wrist does not."""
        piv = motion_pivots(self.skeleton, motion)
        return piv[:, [SEGMENT_INDEX["hand_l"], SEGMENT_INDEX["hand_r"]]].copy()


def load_motion(
    motion: str | Path,
    subject: SubjectModel,
    fps: float,
    frames: int | None,
    seed: int,
    skip_reference_pose: bool = False,
) -> Motion:
    """A procedural motion by name (``MOTIONS``) or a BVH file retargeted onto the subject
    (``skip_reference_pose``: see ``retarget``)."""
    if isinstance(motion, str) and motion in motions_mod.MOTIONS:
        return motions_mod.make_motion(motion, subject, fps=fps, frames=frames, seed=seed)
    path = Path(motion)
    if path.suffix.lower() != ".bvh":
        raise ValueError(
            f"motion: expected one of {motions_mod.MOTIONS} or a .bvh file, got {str(motion)!r}"
        )
    if not path.is_file():
        raise FileNotFoundError(f"motion: BVH file not found: {path}")
    return retarget(
        read_bvh(path),
        subject.spec,
        fps=fps,
        frames=frames,
        skip_reference_pose=skip_reference_pose,
    )


def make_sequence(
    out,
    motion="walk",
    subject="adult_male",
    cameras=6,
    fps: float = 10.0,
    frames: int | None = None,
    rgb: bool = False,
    noise: str | None = None,
    seed: int = 0,
    labels: bool = False,
    size: tuple[int, int] = (640, 480),
    clothing: str | None = None,
    progress: bool = False,
    skip_reference_pose: bool = False,
) -> Path:
    """Write a synthetic sequence folder with ground truth.

    Parameters
    ----------
    out : folder to write (created; an earlier synthetic sequence there is replaced, any
        other non-empty folder is refused)
    motion : a procedural motion name (``MOTIONS``) or the path of a BVH file
    subject : a preset name (``SUBJECTS``) or a ``SubjectSpec``
    cameras : number of cameras of the default rig, or a list of ``Camera``
    fps : capture rate, Hz (the paper: about 10)
    frames : number of frames (default: the motion's natural length)
    rgb : also write colour frames (``images/``) and empty-room frames (``background/``)
    noise : None, "mild" or "strong": noisy silhouettes and a small calibration error
    seed : every random choice (noise, sensor noise, flicker, textures) follows from it
    labels : write ``groundtruth/labels/<frame>.npz`` (part of every body voxel)
    size : (width, height) of the default rig's images
    clothing : None (the preset's), "tight" or "loose"
    progress : show a progress bar
    skip_reference_pose : a BVH motion starts after its leading reference pose, if it has one
        (``retarget``; the CMU 01_01 jumps clip's T-pose)

    Returns
    -------
    Path of the sequence folder.
    """
    from .. import save_calibration

    out = Path(out)
    if fps <= 0:
        raise ValueError(f"fps: must be > 0, got {fps}")
    if frames is not None and int(frames) < 1:
        raise ValueError(f"frames: must be >= 1, got {frames}")
    level = get_level(noise)
    cams = default_rig(int(cameras), size) if isinstance(cameras, (int, np.integer)) else cameras
    cams = list(cams)
    model = SubjectModel(subject, clothing)
    mot = load_motion(motion, model, fps, frames, seed, skip_reference_pose)
    rng = np.random.default_rng(seed)
    renderer = Renderer(cams)
    names = [c.name for c in cams]

    _prepare_folder(out)
    gt = out / "groundtruth"
    for name in names:
        (out / "silhouettes" / name).mkdir(parents=True, exist_ok=True)
    gt.mkdir(parents=True, exist_ok=True)

    # Calibration: the true cameras, or (noise) slightly wrong ones with the truth kept aside.
    if level is not None:
        save_calibration(gt / "calibration_true.toml", cams)
        written = [c.with_pose(*perturb_pose(np.asarray(c.R), np.asarray(c.t), level, rng))
                   for c in cams]  # fmt: skip
    else:
        written = cams
    save_calibration(out / "calibration.toml", written)

    color = None
    if rgb:
        from .shading import ColorStudio

        color = ColorStudio(cams, seed=seed)
        for c, name in enumerate(names):
            d = out / "background" / name
            d.mkdir(parents=True, exist_ok=True)
            for k in range(N_BACKGROUND_FRAMES):
                gain = 1.0 + rng.normal(0.0, 0.012)
                cv2.imwrite(str(d / _frame_name(k)), color.background(c, rng, gain))
            (out / "images" / name).mkdir(parents=True, exist_ok=True)

    if labels:
        (gt / "labels").mkdir(parents=True, exist_ok=True)

    dropped = []
    iterator = range(mot.n_frames)
    if progress:
        from tqdm import tqdm

        iterator = tqdm(iterator, desc="synth", unit="frame")
    for f in iterator:
        prims = model.primitives(mot, f)
        masks = renderer.masks(prims)
        hits = renderer.hits(prims) if color is not None else None
        gain = 1.0 + rng.normal(0.0, 0.012)  # illumination flicker, shared by the cameras
        for c, name in enumerate(names):
            m = masks[c]
            if level is not None:
                if rng.random() < level.drop_prob:
                    m = np.zeros_like(m)
                    dropped.append({"camera": name, "frame": f})
                else:
                    m = corrupt_mask(m, level, rng)
            cv2.imwrite(str(out / "silhouettes" / name / _frame_name(f)), m)
            if color is not None:
                cam_hits = (hits[0][c], hits[1][c], hits[2][c])
                img = color.frame(c, prims, model.surface.material, model.spec.colors, cam_hits,
                                  rng, gain * (1.0 + rng.normal(0.0, 0.005)))  # fmt: skip
                cv2.imwrite(str(out / "images" / name / _frame_name(f)), img)
        if labels:
            write_labels(gt / "labels" / f"{f:06d}.npz", prims, model.surface.part)

    _write_groundtruth(gt, model, mot)
    _write_sequence_toml(out, mot, model, motion, fps, seed, rgb, noise)
    if level is not None:
        (gt / "noise.json").write_text(json.dumps({"level": noise, "dropped": dropped}, indent=1))
    return out


def _prepare_folder(out: Path) -> None:
    """Make ``out`` ready: an earlier synthetic sequence there is replaced (so no stale frames
    remain); a folder holding anything else is refused rather than overwritten."""
    import shutil

    if not out.exists():
        out.mkdir(parents=True)
        return
    if not out.is_dir():
        raise ValueError(f"out: {out} exists and is not a folder")
    entries = list(out.iterdir())
    if not entries:
        return
    toml = out / "sequence.toml"
    if not toml.is_file() or "[synthetic]" not in toml.read_text(errors="replace"):
        raise ValueError(
            f"out: {out} is not empty and is not a synthetic sequence; choose another folder"
        )
    for sub in ("silhouettes", "images", "background", "groundtruth"):
        if (out / sub).is_dir():
            shutil.rmtree(out / sub)


def body_voxels(primitives: np.ndarray, part: np.ndarray, voxel_size: float = LABEL_VOXEL_SIZE):
    """Voxels of the grid ``k * voxel_size`` (mm) whose centre is inside the posed body.

    Returns
    -------
    centers : (M, 3) float64 mm; parts : (M,) int8 part index (Fig. 17) of the nearest
    primitive.
    """
    from .. import _core

    lo = np.minimum(
        primitives[:, 1:4], np.where(primitives[:, :1] == 1, primitives[:, 4:7], np.inf)
    )
    lo = lo.min(axis=0) - 400.0
    hi = (
        np.maximum(
            primitives[:, 1:4], np.where(primitives[:, :1] == 1, primitives[:, 4:7], -np.inf)
        ).max(axis=0)
        + 400.0
    )
    axes = [np.arange(np.floor(a / voxel_size), np.ceil(b / voxel_size) + 1) * voxel_size
            for a, b in zip(lo, hi, strict=True)]  # fmt: skip
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    index, dist = _core.nearest_primitive(primitives, np.ascontiguousarray(grid))
    inside = dist <= 0.0
    return grid[inside], np.asarray(part)[index[inside]].astype(np.int8)


def label_points(primitives: np.ndarray, part: np.ndarray, points: np.ndarray) -> np.ndarray:
    """True part (Fig. 17 index) of arbitrary points, e.g. carved voxel centres (N, 3) mm:
    the part of the nearest primitive of the posed body."""
    from .. import _core

    index, _ = _core.nearest_primitive(
        np.ascontiguousarray(primitives, dtype=float),
        np.ascontiguousarray(points, dtype=float).reshape(-1, 3),
    )
    return np.asarray(part)[index].astype(np.int8)


def write_labels(path: Path, primitives: np.ndarray, part: np.ndarray) -> None:
    """groundtruth/labels/<frame>.npz: body voxels with their parts, plus the posed primitives
    (so that any point set can be labelled later with :func:`label_points`)."""
    centers, parts = body_voxels(primitives, part)
    np.savez_compressed(
        path,
        centers_mm=centers,
        part=parts,
        voxel_size_mm=np.float64(LABEL_VOXEL_SIZE),
        primitives=primitives,
        primitive_part=np.asarray(part, np.int8),
    )


def _write_groundtruth(gt: Path, model: SubjectModel, mot: Motion) -> None:
    points = model.points(mot)
    with open(gt / "joints.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["frame", "time_s"] + [f"{n}_{a}" for n in POINT_NAMES for a in "xyz"])
        for f in range(mot.n_frames):
            w.writerow([f, f"{mot.times[f]:.6f}"] + [f"{v:.3f}" for v in points[f].ravel()])
    # The true wrists, in a file of their own (joints.csv keeps exactly the tracker's columns,
    # DESIGN.md): same frame, time_s and <name>_x/_y/_z conventions.
    wrists = model.wrists(mot)
    with open(gt / WRISTS_CSV, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["frame", "time_s"] + [f"{n}_{a}" for n in WRIST_NAMES for a in "xyz"])
        for f in range(mot.n_frames):
            w.writerow([f, f"{mot.times[f]:.6f}"] + [f"{v:.3f}" for v in wrists[f].ravel()])
    body = {"height": float(model.spec.height), "parts": model.dimensions}
    (gt / "body.json").write_text(json.dumps(body, indent=1))
    subject = {
        "name": model.spec.name,
        "description": model.spec.description,
        "clothing": model.spec.clothing,
        "segment_part": SEGMENT_PART,
    }
    (gt / "subject.json").write_text(json.dumps(subject, indent=1))
    if mot.states is not None:
        motions_mod.write_state_csv(gt / "state.csv", mot)
        motions_mod.write_angles_csv(gt / "joint_angles.csv", mot)


def _write_sequence_toml(out, mot, model, motion, fps, seed, rgb, noise) -> None:
    import tomli_w

    doc = {
        "fps": float(fps),
        "first_frame": 0,
        "last_frame": int(mot.n_frames) - 1,
        "volume": [list(VOLUME[0]), list(VOLUME[1])],  # mm, as voxmocap.sequence reads it
        "notes": (
            f"synthetic: voxmocap synth, motion {mot.name or motion}, subject "
            f"{model.spec.name} ({model.spec.height:.0f} mm), seed {seed}"
        ),
        "synthetic": {
            "motion": str(motion),
            "subject": model.spec.name,
            "seed": int(seed),
            "rgb": bool(rgb),
            "noise": noise or "none",
        },
    }
    (out / "sequence.toml").write_text(tomli_w.dumps(doc))
