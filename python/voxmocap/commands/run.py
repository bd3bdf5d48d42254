"""``voxmocap run SEQ --out OUT``: the whole pipeline on a sequence folder."""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

from ..cli import EXIT_FAILED, UserError

log = logging.getLogger("voxmocap")


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "run",
        help="track a sequence folder: body model, poses, joints, BVH, plots",
        description="Run the whole pipeline (segment, carve, acquire the body model, track) on "
        "a sequence folder and write body_model.json, poses.csv, joint_angles.csv, joints.csv, "
        "motion.bvh, plots/, the overlay and, with --rerun, recording.rrd into OUT (with "
        "smooth.enabled, the default, the poses smoothed offline over each tracked segment; the "
        "filter's own in poses_filtered.csv, joint_angles_filtered.csv, joints_filtered.csv). "
        "Exit code "
        "0: done; 1: the run failed on its data (nobody was ever tracked); 2: bad usage or "
        "input; 130: interrupted (the outputs hold every finished frame; --resume continues).",
    )
    p.add_argument(
        "seq", metavar="SEQ", help="sequence folder (calibration.toml, silhouettes/ ...)"
    )
    p.add_argument("--out", required=True, metavar="OUT", help="output folder")
    p.add_argument("--config", metavar="FILE", help="TOML configuration (see `voxmocap config`)")
    p.add_argument("--frames", metavar="A:B", help="frame range, B exclusive (e.g. 0:100, 50:)")
    p.add_argument(
        "--input",
        choices=("auto", "silhouettes", "raw", "video", "images"),
        default="auto",
        help="frames to use: silhouettes/ when present (auto), or raw frames segmented "
        "against background/ (raw: video/, else images/)",
    )
    p.add_argument(
        "--rerun",
        action="store_true",
        help="also write OUT/recording.rrd, a Rerun recording of the voxels, labels and model "
        "per frame (output.rerun; needs pip install 'voxmocap[viz]')",
    )
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("--resume", action="store_true", help="continue an interrupted run in OUT")
    mode.add_argument("--overwrite", action="store_true", help="replace an earlier run in OUT")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..config import load_config
    from ..recording import RerunUnavailable
    from ..runner import run_sequence
    from ..tracker import StageUnavailable

    seq = Path(args.seq)
    if not seq.is_dir():
        raise UserError(f"sequence folder not found: {seq}")
    overrides = {"output": {"rerun": True}} if args.rerun else None
    config = load_config(args.config, overrides) if args.config or overrides else None
    try:
        summary = run_sequence(
            seq,
            args.out,
            config,
            frames=args.frames,
            resume=args.resume,
            overwrite=args.overwrite,
            progress=not args.quiet,
            input=args.input,
        )
    except (FileExistsError, RerunUnavailable) as exc:
        raise UserError(str(exc)) from None
    except StageUnavailable as exc:
        log.error("voxmocap run: %s; the outputs hold the frames finished before", exc)
        return EXIT_FAILED
    print_summary(summary, quiet=args.quiet)
    return 0 if summary.acquired else EXIT_FAILED


def print_summary(summary, quiet: bool = False) -> None:
    counts = ", ".join(f"{v} {k}" for k, v in sorted(summary.counts.items()))
    if not summary.acquired:
        log.error("no frame was tracked (%s): is the person inside the volume?", counts or "0")
    for warning in summary.warnings:  # even when quiet: the user must know
        log.warning("%s", warning)
    if quiet:
        return
    log.info(
        "%d frames in %.1f s (%.1f frames/s): %s",
        summary.frames,
        summary.seconds,
        summary.fps,
        counts,
    )
    if summary.mean_timings_ms:
        stages = ", ".join(f"{k} {v:.1f}" for k, v in summary.mean_timings_ms.items())
        log.info("mean ms per frame: %s", stages)
    log.info("outputs in %s", summary.out)
    for path in summary.files:
        if path.name == "recording.rrd":
            log.info("view the recording with: rerun %s", path)
