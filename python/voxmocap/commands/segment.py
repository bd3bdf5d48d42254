"""``voxmocap segment SEQ --out DIR``: silhouettes from raw video or images (Horprasert 1999).

For every camera a background model is fitted to ``SEQ/background/<cam>``; every synchronized
frame of ``SEQ/video`` or ``SEQ/images`` is classified and cleaned up, and the mask written to
``DIR/silhouettes/<cam>/<frame>.png`` (255 = person). ``--debug`` also writes the four classes
as colour pictures to ``DIR/debug/<cam>/<frame>.png`` (black background, white foreground,
blue shadow, orange highlight). Frames skipped under ``--on-error skip`` are listed in
``DIR/skipped_frames.csv``.
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

import cv2
import numpy as np

from ..cli import UserError

log = logging.getLogger(__name__)


def parse_frames(text: str | None, n_frames: int) -> range:
    """``"start:stop[:step]"`` (Python slice syntax, any part may be empty) to a frame range."""
    if text is None:
        return range(n_frames)
    try:
        parts = [int(p) if p.strip() else None for p in text.split(":")]
        if len(parts) == 1:
            parts = [parts[0], parts[0] + 1 if parts[0] is not None else None]
        if len(parts) > 3:
            raise ValueError
        return range(n_frames)[slice(*parts)]
    except (ValueError, TypeError):
        raise UserError(
            f"--frames: expected START:STOP[:STEP] or a frame number, got {text!r}"
        ) from None


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "segment",
        help="silhouettes from raw frames (Horprasert background subtraction)",
        description=__doc__.split("\n\n", 1)[1],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "seq", type=Path, help="sequence folder (calibration.toml, video/ or images/, background/)"
    )
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument("--debug", action="store_true", help="also write class images to DIR/debug/")
    p.add_argument(
        "--input",
        choices=("video", "images"),
        default=None,
        help="raw frames to use (default: video/ if present)",
    )
    p.add_argument(
        "--frames",
        default=None,
        metavar="START:STOP[:STEP]",
        help="frames to segment (default: all)",
    )
    p.add_argument(
        "--on-error",
        choices=("stop", "skip"),
        default="stop",
        help="an unreadable frame stops the run (default) or is skipped (skipped_frames.csv)",
    )
    g = p.add_argument_group("background model")
    g.add_argument(
        "--detection-rate",
        type=float,
        default=None,
        help="share of the empty frames' pixels kept as background (default 0.999; "
        "0.99-0.95 for clean cameras, 0.9999 for heavily compressed video)",
    )
    g.add_argument(
        "--background-frames",
        type=int,
        default=100,
        help="at most this many background frames (default 100)",
    )
    g.add_argument(
        "--alpha-min",
        type=float,
        default=0.4,
        help="darker than this brightness ratio is foreground, not shadow (default 0.4)",
    )
    g.add_argument(
        "--alpha-max",
        type=float,
        default=None,
        help="brighter than this brightness ratio is foreground, not highlight (default: "
        "voxmocap.segment.DEFAULT_ALPHA_MAX; inf: never)",
    )
    g.add_argument(
        "--window",
        type=int,
        default=1,
        help="radius of the neighbourhood chromaticity test, pixels (default 1; 0: "
        "per-pixel Horprasert only)",
    )
    g.add_argument(
        "--save-models",
        action="store_true",
        help="write the fitted models to DIR/background_models/<cam>.npz",
    )
    c = p.add_argument_group("clean-up (pixels; 0 disables a step)")
    c.add_argument(
        "--open", type=int, default=None, dest="open_radius", help="opening radius (default 1)"
    )
    c.add_argument(
        "--close", type=int, default=None, dest="close_radius", help="closing radius (default 1)"
    )
    c.add_argument(
        "--min-area", type=int, default=None, help="remove blobs smaller than this (default 100)"
    )
    c.add_argument(
        "--max-hole-area",
        type=int,
        default=None,
        help="fill holes up to this area; -1 fills all (default 50)",
    )
    c.add_argument("--no-cleanup", action="store_true", help="write the raw Horprasert foreground")
    p.set_defaults(func=run)


def cleanup_from_args(args):
    from ..segment import Cleanup

    if args.no_cleanup:
        return None
    values = {
        k: getattr(args, k)
        for k in ("open_radius", "close_radius", "min_area", "max_hole_area")
        if getattr(args, k) is not None
    }
    if values.get("max_hole_area") == -1:
        values["max_hole_area"] = None
    try:
        return Cleanup(**values)
    except ValueError as exc:
        raise UserError(str(exc)) from None


def run(args) -> int:
    from tqdm import tqdm

    from .. import load_calibration
    from ..segment import (
        DEFAULT_ALPHA_MAX,
        DEFAULT_DETECTION_RATE,
        FOREGROUND,
        BackgroundModel,
        class_image,
    )
    from ..video import (
        FrameReadError,
        InputError,
        MultiCameraReader,
        background_source,
        raw_sources,
        read_background,
        write_skipped,
    )

    seq: Path = args.seq
    if not seq.is_dir():
        raise UserError(f"{seq}: no such sequence folder")
    calib = seq / "calibration.toml"
    if not calib.is_file():
        raise UserError(f"{seq}: no calibration.toml")
    cameras = load_calibration(calib)
    names = [c.name for c in cameras]
    sizes = [(c.width, c.height) for c in cameras]
    if not 0 <= args.window <= 7:
        raise UserError(f"--window: expected a radius in 0..7 pixels, got {args.window}")
    rate = DEFAULT_DETECTION_RATE if args.detection_rate is None else args.detection_rate
    if not 0 < rate < 1:
        raise UserError(f"--detection-rate: expected a value in (0, 1), got {rate}")
    alpha_max = DEFAULT_ALPHA_MAX if args.alpha_max is None else args.alpha_max
    if not alpha_max > 1.0:
        raise UserError(f"--alpha-max: expected a brightness ratio > 1, got {alpha_max}")
    cleanup = cleanup_from_args(args)

    try:
        sources = raw_sources(seq, names, kind=args.input)
    except InputError as exc:
        raise UserError(str(exc)) from None
    models = {}
    for cam, size in zip(names, sizes, strict=True):
        try:
            with background_source(seq, cam) as src:
                frames = read_background(src, max_frames=args.background_frames, size=size)
        except InputError as exc:
            raise UserError(
                f"{exc} (segmentation needs an empty-scene recording per camera)"
            ) from None
        models[cam] = BackgroundModel.fit(
            frames, rate, alpha_min=args.alpha_min, alpha_max=alpha_max, window=args.window
        )
        log.debug(
            "camera %s: background from %d frames, %s", cam, len(frames), models[cam].thresholds
        )

    out: Path = args.out
    for cam in names:
        (out / "silhouettes" / cam).mkdir(parents=True, exist_ok=True)
        if args.debug:
            (out / "debug" / cam).mkdir(parents=True, exist_ok=True)
    if args.save_models:
        (out / "background_models").mkdir(parents=True, exist_ok=True)
        for cam, m in models.items():
            m.save(out / "background_models" / f"{cam}.npz")

    written = 0
    with MultiCameraReader(sources, sizes=sizes, policy=args.on_error) as reader:
        frames = parse_frames(args.frames, reader.n_frames)
        try:
            progress = tqdm(
                reader.iter_frames(frames),
                total=len(frames),
                unit="frame",
                disable=getattr(args, "quiet", False),
            )
            for frame, images in progress:
                for cam, img in zip(names, images, strict=True):
                    model = models[cam]
                    name = f"{frame:06d}.png"
                    if args.debug:
                        classes = model.classify(img)
                        cv2.imwrite(str(out / "debug" / cam / name), class_image(classes))
                        raw = np.where(classes == FOREGROUND, np.uint8(255), np.uint8(0))
                    else:
                        raw = model.foreground(img)
                    mask = raw if cleanup is None else cleanup.apply(raw)
                    if not cv2.imwrite(str(out / "silhouettes" / cam / name), mask):
                        raise UserError(f"cannot write {out / 'silhouettes' / cam / name}")
                written += 1
        except FrameReadError as exc:
            raise UserError(f"{exc} (use --on-error skip to leave such frames out)") from None
        problems, skipped = reader.problems, reader.skipped
    if skipped:
        write_skipped(out / "skipped_frames.csv", skipped)
    for p in problems:
        log.warning("warning: %s", p)
    log.info(
        "segmented %d frame(s) of %d camera(s) into %s%s",
        written,
        len(names),
        out / "silhouettes",
        f"; {len(skipped)} frame(s) skipped (see skipped_frames.csv)" if skipped else "",
    )
    return 0
