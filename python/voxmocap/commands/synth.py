"""``voxmocap synth ... --out SEQ``: write a synthetic sequence folder with ground truth."""

from __future__ import annotations

import argparse
import logging
import time
from pathlib import Path

from ..cli import UserError

log = logging.getLogger(__name__)


def add_parser(subparsers) -> None:
    from ..synth.motions import MOTIONS
    from ..synth.subjects import SUBJECTS

    p = subparsers.add_parser(
        "synth",
        help="write a synthetic multi-camera sequence with ground truth",
        description="Render a synthetic subject (a preset spanning the five people of Sec. 8) "
        "performing a built-in motion or a BVH clip, seen by N calibrated cameras: exact "
        "silhouettes, optional colour frames and noise, and ground truth (joints, body "
        "dimensions, state and joint angles for the built-in motions, voxel part labels).",
    )
    p.add_argument(
        "--motion",
        default="walk",
        metavar="NAME|PATH.bvh",
        help=f"built-in motion ({', '.join(MOTIONS)}) or a BVH file (default: walk)",
    )
    p.add_argument(
        "--subject",
        default="adult_male",
        choices=SUBJECTS,
        help="subject preset (default: adult_male)",
    )
    p.add_argument(
        "--clothing",
        choices=("tight", "loose"),
        default=None,
        help="clothing (default: the preset's)",
    )
    p.add_argument("--cameras", type=int, default=6, help="number of cameras (default: 6)")
    p.add_argument(
        "--size",
        type=int,
        nargs=2,
        default=(640, 480),
        metavar=("W", "H"),
        help="image size in pixels (default: 640 480)",
    )
    p.add_argument("--fps", type=float, default=10.0, help="capture rate in Hz (default: 10)")
    p.add_argument("--frames", type=int, default=None, help="number of frames (default: all)")
    p.add_argument("--rgb", action="store_true", help="also write colour and background frames")
    p.add_argument(
        "--noise", choices=("none", "mild", "strong"), default="none", help="silhouette noise"
    )
    p.add_argument("--labels", action="store_true", help="write per-voxel part labels")
    p.add_argument(
        "--skip-reference-pose",
        action="store_true",
        help="a BVH motion starts after a leading reference pose (a T-pose the recording jumps "
        "out of, as the cgspeed CMU 01_01 clip's first frame)",
    )
    p.add_argument("--seed", type=int, default=0, help="random seed (default: 0)")
    p.add_argument("--out", required=True, metavar="SEQ", help="sequence folder to write")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..synth.motions import MOTIONS
    from ..synth.studio import make_sequence

    if args.motion not in MOTIONS:
        path = Path(args.motion)
        if path.suffix.lower() != ".bvh":
            raise UserError(f"--motion: expected one of {', '.join(MOTIONS)} or a .bvh file")
        if not path.is_file():
            raise UserError(f"--motion: BVH file not found: {path}")
    if args.cameras < 2:
        raise UserError(f"--cameras: need at least 2, got {args.cameras}")
    if args.fps <= 0:
        raise UserError(f"--fps: must be > 0, got {args.fps}")
    if args.frames is not None and args.frames < 1:
        raise UserError(f"--frames: must be >= 1, got {args.frames}")
    t = time.perf_counter()
    out = make_sequence(
        args.out,
        motion=args.motion,
        subject=args.subject,
        cameras=args.cameras,
        fps=args.fps,
        frames=args.frames,
        rgb=args.rgb,
        noise=None if args.noise == "none" else args.noise,
        seed=args.seed,
        labels=args.labels,
        size=tuple(args.size),
        clothing=args.clothing,
        progress=logging.getLogger().isEnabledFor(logging.INFO),
        skip_reference_pose=args.skip_reference_pose,
    )
    log.info("wrote %s in %.1f s", out, time.perf_counter() - t)
    return 0
