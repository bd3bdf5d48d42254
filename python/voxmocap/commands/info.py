"""``voxmocap info SEQ``: validate a sequence folder and describe it.

Prints the cameras of ``calibration.toml``, which input kinds are present (``video/``,
``images/``, ``silhouettes/``, ``background/``), the frame count and resolution of every
camera in each, and every problem found: a camera without frames, streams of different
lengths, missing or unreadable frames, truncated videos, resolutions that disagree with the
calibration, files for cameras the calibration does not know. Exit code 0 when the folder is
usable as it is, 2 when there are problems.

``--import-calibration FILE...`` first writes ``SEQ/calibration.toml`` from OpenCV
FileStorage camera files (XML/YAML; see ``voxmocap.calibration_import``), with
``--world z-down`` or ``y-up`` to re-express such a world with z up.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import cv2

from ..cli import UserError

KINDS = ("video", "images", "silhouettes", "background")


@dataclasses.dataclass
class StreamInfo:
    """What one camera has in one input kind."""

    frames: int | None = None  # frames present (None: not there)
    size: tuple[int, int] | None = None  # (width, height)
    source: str = ""


@dataclasses.dataclass
class SequenceReport:
    """Result of :func:`inspect_sequence`."""

    path: Path
    cameras: list = dataclasses.field(default_factory=list)  # voxmocap.Camera
    streams: dict = dataclasses.field(default_factory=dict)  # kind -> {camera: StreamInfo}
    problems: list[str] = dataclasses.field(default_factory=list)
    notes: list[str] = dataclasses.field(default_factory=list)

    @property
    def camera_names(self) -> list[str]:
        return [c.name for c in self.cameras]

    @property
    def input_kinds(self) -> list[str]:
        """Input kinds with frames for at least one camera, in DESIGN.md order."""
        return [k for k in KINDS if any(s.frames for s in self.streams.get(k, {}).values())]


def _image_folder(
    cam: str, folder: Path, size, check: bool, kind: str, problems: list
) -> StreamInfo:
    from ..video import ImageFolderSource, InputError

    try:
        src = ImageFolderSource(cam, folder)
    except InputError as exc:
        problems.append(f"{kind}: {exc}")
        return StreamInfo(0, None, str(folder))
    info = StreamInfo(len(src), src.size, str(folder))
    if src.missing:
        m = src.missing
        problems.append(
            f"{kind}: camera {cam}: {len(m)} missing frame(s) below {len(src) - 1:06d}, "
            f"first {m[0]:06d} ({folder})"
        )
    if check:
        bad, wrong = [], []
        flags = cv2.IMREAD_UNCHANGED if kind == "silhouettes" else cv2.IMREAD_COLOR
        for i, path in sorted(src.files.items()):
            img = cv2.imread(str(path), flags)
            if img is None:
                bad.append(i)
            elif size is not None and (img.shape[1], img.shape[0]) != tuple(size):
                wrong.append((i, img.shape[1], img.shape[0]))
            elif kind == "silhouettes" and img.ndim != 2:
                problems.append(
                    f"silhouettes: camera {cam}, frame {i:06d}: expected a single-channel mask, "
                    f"got {img.shape[2]} channels ({path})"
                )
        if bad:
            problems.append(
                f"{kind}: camera {cam}: {len(bad)} unreadable image(s), first frame {bad[0]:06d}"
            )
        if wrong:
            i, w, h = wrong[0]
            problems.append(
                f"{kind}: camera {cam}: {len(wrong)} image(s) of the wrong size, first frame "
                f"{i:06d} is {w}x{h}, calibration says {size[0]}x{size[1]}"
            )
    elif size is not None and info.size is not None and info.size != tuple(size):
        problems.append(
            f"{kind}: camera {cam}: images are {info.size[0]}x{info.size[1]}, "
            f"calibration says {size[0]}x{size[1]}"
        )
    return info


def _video(cam: str, path: Path, size, check: bool, kind: str, problems: list) -> StreamInfo:
    from ..video import InputError, VideoSource

    try:
        src = VideoSource(cam, path)
    except InputError as exc:
        problems.append(f"{kind}: {exc}")
        return StreamInfo(0, None, str(path))
    with src:
        info = StreamInfo(len(src), src.size, str(path))
        if check:
            readable = src.count_readable()
            if readable < len(src):
                problems.append(
                    f"{kind}: camera {cam}: {path.name} reports {len(src)} frames but only "
                    f"{readable} decode (truncated or corrupt; first bad frame {readable:06d})"
                )
                info.frames = readable
        if size is not None and info.size != tuple(size):
            problems.append(
                f"{kind}: camera {cam}: video is {info.size[0]}x{info.size[1]}, "
                f"calibration says {size[0]}x{size[1]} ({path})"
            )
    return info


def inspect_sequence(seq: str | Path, check_frames: bool = True) -> SequenceReport:
    """Validate a sequence folder; never raises for problems in the folder, lists them.

    Parameters
    ----------
    seq : the sequence folder
    check_frames : decode every video frame and read every image (slower, finds truncated
        videos and corrupt images); False trusts the containers' frame counts
    """
    from .. import load_calibration
    from ..video import IMAGE_EXTENSIONS, VIDEO_EXTENSIONS, find_video

    seq = Path(seq)
    report = SequenceReport(seq)
    problems = report.problems
    if not seq.is_dir():
        problems.append(f"{seq}: no such folder")
        return report
    calib = seq / "calibration.toml"
    if not calib.is_file():
        problems.append("calibration.toml is missing (required)")
    else:
        try:
            report.cameras = list(load_calibration(calib))
        except (ValueError, OSError) as exc:
            problems.append(f"calibration.toml: {exc}")
    if (seq / "sequence.toml").is_file():
        try:
            import tomllib
        except ModuleNotFoundError:  # pragma: no cover (Python 3.10)
            import tomli as tomllib
        try:
            meta = tomllib.loads((seq / "sequence.toml").read_text())
            if "fps" in meta:
                report.notes.append(f"sequence.toml: fps = {meta['fps']}")
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
            problems.append(f"sequence.toml: {exc}")
    if (seq / "groundtruth").is_dir():
        report.notes.append("groundtruth/ present (synthetic or measured reference)")

    names = report.camera_names
    sizes = {c.name: (c.width, c.height) for c in report.cameras}
    for kind in KINDS:
        folder = seq / kind
        if not folder.is_dir():
            continue
        streams = {}
        for cam in names:
            if kind in ("images", "silhouettes") or (
                kind == "background" and (folder / cam).is_dir()
            ):
                if (folder / cam).is_dir():
                    streams[cam] = _image_folder(
                        cam, folder / cam, sizes[cam], check_frames, kind, problems
                    )
                continue
            path = find_video(folder, cam)
            if path is not None:
                streams[cam] = _video(cam, path, sizes[cam], check_frames, kind, problems)
        report.streams[kind] = streams
        missing = [c for c in names if c not in streams]
        if missing and (streams or kind != "background"):
            problems.append(f"{kind}: no frames for camera(s) {', '.join(missing)}")
        elif missing:
            problems.append(
                f"background: no empty-scene recording for camera(s) {', '.join(missing)}"
            )
        for entry in sorted(folder.iterdir()):
            stem = entry.name if entry.is_dir() else entry.stem
            is_media = entry.is_dir() or entry.suffix.lower() in VIDEO_EXTENSIONS + IMAGE_EXTENSIONS
            if names and is_media and stem not in names:
                problems.append(
                    f"{kind}/{entry.name}: no camera named {stem!r} in calibration.toml"
                )
        counts = {c: s.frames for c, s in streams.items() if s.frames}
        if kind != "background" and len(set(counts.values())) > 1:
            desc = ", ".join(f"{c}: {n}" for c, n in counts.items())
            problems.append(f"{kind}: cameras have different frame counts ({desc})")
        if kind == "background":
            for c, s in streams.items():
                if s.frames is not None and s.frames < 2:
                    problems.append(
                        f"background: camera {c}: needs at least 2 frames, has {s.frames}"
                    )
            few = sorted({s.frames for s in streams.values() if s.frames and 2 <= s.frames < 20})
            if few:
                report.notes.append(
                    f"background: only {few[0]} empty-scene frame(s) for some camera(s); 30 or "
                    "more give steadier per-pixel statistics"
                )

    kinds = report.input_kinds
    frame_kinds = [k for k in kinds if k != "background"]
    if not frame_kinds:
        problems.append("no input frames: expected video/, images/ or silhouettes/")
    elif "silhouettes" not in kinds and "background" not in kinds:
        problems.append(
            "raw frames but neither silhouettes/ nor background/: segmentation needs an empty "
            "scene recording per camera (background/<cam>.<ext> or background/<cam>/)"
        )
    lengths = {k: max((s.frames or 0) for s in report.streams[k].values()) for k in frame_kinds}
    if len(set(lengths.values())) > 1:
        desc = ", ".join(f"{k}: {n}" for k, n in lengths.items())
        report.notes.append(f"input kinds have different lengths ({desc})")
    return report


def format_report(r: SequenceReport) -> str:
    lines = [f"sequence   {r.path}"]
    if r.cameras:
        lines.append(f"cameras    {len(r.cameras)}")
        for c in r.cameras:
            centre = ", ".join(str(int(round(v))) for v in c.center)
            lines.append(f"  {c.name:<12} {c.width}x{c.height}  {c.model:<6}  centre ({centre}) mm")
    kinds = r.input_kinds
    lines.append(f"inputs     {', '.join(kinds) if kinds else 'none'}")
    shown = [k for k in KINDS if k in r.streams]
    if shown and r.cameras:
        width = max(12, *(len(n) for n in r.camera_names))
        lines.append("  " + "camera".ljust(width) + "".join(k.ljust(22) for k in shown))
        for name in r.camera_names:
            cells = []
            for k in shown:
                s = r.streams[k].get(name)
                if s is None or not s.frames:
                    cells.append("-".ljust(22))
                else:
                    res = f"{s.size[0]}x{s.size[1]}" if s.size else "?"
                    cells.append(f"{s.frames} frames {res}".ljust(22))
            lines.append("  " + name.ljust(width) + "".join(cells))
    for n in r.notes:
        lines.append(f"note       {n}")
    if r.problems:
        lines.append(f"problems   {len(r.problems)}")
        lines += [f"  - {p}" for p in r.problems]
    else:
        lines.append("problems   none")
    return "\n".join(lines)


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "info",
        help="validate a sequence folder and describe it",
        description=__doc__.split("\n\n", 1)[1],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("seq", type=Path, help="sequence folder")
    p.add_argument(
        "--quick",
        action="store_true",
        help="trust the containers' frame counts (do not decode every frame)",
    )
    g = p.add_argument_group("calibration import (writes SEQ/calibration.toml first)")
    g.add_argument(
        "--import-calibration",
        nargs="+",
        type=Path,
        metavar="FILE",
        help="OpenCV FileStorage camera files (.xml/.yml/.yaml), one or several cameras each",
    )
    g.add_argument(
        "--world",
        choices=("z-up", "z-down", "y-up"),
        default="z-up",
        help="the files' world convention; re-expressed with z up (default z-up: as is)",
    )
    g.add_argument(
        "--units", choices=("mm", "cm", "m"), default="mm", help="translation units (default mm)"
    )
    g.add_argument(
        "--camera-to-world",
        action="store_true",
        help="the files store camera poses in the world instead of world->camera transforms",
    )
    g.add_argument("--force", action="store_true", help="overwrite an existing calibration.toml")
    p.set_defaults(func=run)


def run(args) -> int:
    seq: Path = args.seq
    if args.import_calibration:
        from ..calibration_import import import_calibration

        if not seq.is_dir():
            raise UserError(f"{seq}: no such sequence folder")
        out = seq / "calibration.toml"
        if out.exists() and not args.force:
            raise UserError(f"{out} exists; pass --force to overwrite it")
        cams = import_calibration(
            args.import_calibration,
            out,
            units=args.units,
            world=args.world,
            camera_to_world=args.camera_to_world,
        )
        print(f"wrote {out} ({len(cams)} camera(s): {', '.join(c.name for c in cams)})")
    report = inspect_sequence(seq, check_frames=not args.quick)
    print(format_report(report))
    sys.stdout.flush()
    return 2 if report.problems else 0
