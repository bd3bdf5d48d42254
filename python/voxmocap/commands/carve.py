"""``voxmocap carve SEQ --out DIR``: voxel reconstruction of every frame (Sec. 4).

Reads ``SEQ/calibration.toml`` and ``SEQ/silhouettes/<cam>/<frame>.png`` and writes
``DIR/voxels/<frame>.npz`` (``centers_mm, indices, origin_mm, voxel_size_mm``); ``--ply`` also
writes ``DIR/voxels/<frame>.ply`` point clouds (MeshLab, CloudCompare). The volume of interest
is ``--volume``, else the one in ``SEQ/sequence.toml``, else the silhouettes alone bound it.
"""

from __future__ import annotations

import argparse
import logging
import time
from pathlib import Path

import numpy as np

from ..cli import UserError

log = logging.getLogger(__name__)


def _frames(text: str | None, frames: list[int]) -> list[int]:
    if text is None:
        return frames
    try:
        parts = [int(p) if p.strip() else None for p in text.split(":")]
        if len(parts) == 1:
            return [f for f in frames if f == parts[0]]
        if len(parts) > 3:
            raise ValueError
        lo, hi = parts[0], parts[1]
        step = parts[2] if len(parts) == 3 and parts[2] else 1
        sel = [f for f in frames if (lo is None or f >= lo) and (hi is None or f < hi)]
        return sel[::step]
    except (ValueError, TypeError):
        raise UserError(f"--frames: expected START:STOP[:STEP] or a frame, got {text!r}") from None


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "carve",
        help="voxels only: DIR/voxels/<frame>.npz (+ .ply)",
        description=__doc__.split("\n\n", 1)[1],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("seq", type=Path, help="sequence folder (calibration.toml, silhouettes/)")
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument("--ply", action="store_true", help="also write .ply point clouds")
    p.add_argument(
        "--voxel-size", type=float, default=25.0, help="voxel edge in mm (default 25, as Sec. 4)"
    )
    p.add_argument(
        "--volume",
        type=float,
        nargs=6,
        default=None,
        metavar=("XMIN", "YMIN", "ZMIN", "XMAX", "YMAX", "ZMAX"),
        help="volume of interest in mm (default: sequence.toml's, else none)",
    )
    p.add_argument("--samples", type=int, default=2, help="samples per voxel edge (default 2)")
    p.add_argument(
        "--outside",
        choices=("ignore", "carve"),
        default="ignore",
        help="a camera that does not see a point: does not carve it (default) or carves it",
    )
    p.add_argument("--frames", default=None, metavar="START:STOP[:STEP]", help="frame numbers")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from ..carving import Carver
    from ..sequence import Sequence

    if not args.seq.is_dir():
        raise UserError(f"sequence folder not found: {args.seq}")
    seq = Sequence(args.seq)
    if seq.silhouettes_dir is None:
        raise UserError(
            f"{args.seq}: no silhouettes/ folder (run `voxmocap segment` on video or images first)"
        )
    frames = _frames(args.frames, seq.frames)
    if not frames:
        raise UserError(f"{args.seq}: no frames to carve")
    if not args.voxel_size > 0:
        raise UserError(f"--voxel-size must be > 0, got {args.voxel_size}")
    volume = np.reshape(args.volume, (2, 3)) if args.volume is not None else seq.volume
    carver = Carver(
        seq.cameras, args.voxel_size, volume, samples=args.samples, outside=args.outside
    )
    out = args.out / "voxels"
    out.mkdir(parents=True, exist_ok=True)
    counts, times = [], []
    bar = tqdm(frames, unit="frame", desc="carving", disable=args.no_progress or None)
    for frame in bar:
        masks = seq.masks(frame)
        t0 = time.perf_counter()
        vox = carver.carve(masks)
        times.append(time.perf_counter() - t0)
        counts.append(len(vox))
        vox.save(out / f"{frame:06d}.npz")
        if args.ply:
            vox.to_ply(out / f"{frame:06d}.ply")
        bar.set_postfix(voxels=len(vox))
    log.info(
        "carved %d frames of %d cameras at %g mm: %d-%d voxels (median %d), median %.1f ms/frame"
        " -> %s",
        len(frames),
        len(seq.cameras),
        args.voxel_size,
        min(counts),
        max(counts),
        int(np.median(counts)),
        1000 * float(np.median(times)),
        out,
    )
    return 0
