"""``voxmocap demo``: a synthetic walk → the whole pipeline → every output → accuracy summary."""

from __future__ import annotations

import argparse
import logging
import time
from pathlib import Path

from ..cli import EXIT_FAILED

log = logging.getLogger("voxmocap")

DEFAULT_FRAMES = 60


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "demo",
        help="synthetic walk → full run → outputs and accuracy (no input needed)",
        description="Build the built-in synthetic sequence (a procedural walk seen by six "
        "640x480 cameras at 10 Hz, mildly noisy silhouettes), track it with the whole pipeline, "
        "write every output and print the accuracy against the ground truth.",
    )
    p.add_argument(
        "--out",
        type=Path,
        default=Path("voxmocap-demo"),
        help="folder for the sequence and the run (default: ./voxmocap-demo)",
    )
    p.add_argument("--frames", type=int, default=DEFAULT_FRAMES, help="number of frames")
    p.add_argument("--motion", default="walk", help="procedural motion (default: walk)")
    p.add_argument("--subject", default="adult_male", help="subject preset")
    p.add_argument(
        "--noise",
        default="mild",
        choices=("none", "mild", "strong"),
        help="silhouette and calibration noise (default: mild)",
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--rerun",
        action="store_true",
        help="also write run/recording.rrd, a Rerun recording of the voxels, labels and model "
        "per frame (needs pip install 'voxmocap[viz]')",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..cli import UserError
    from ..config import default_config
    from ..evaluate import evaluate_run
    from ..recording import RerunUnavailable, import_rerun
    from ..runner import run_sequence
    from ..synth import MOTIONS, SUBJECTS, make_sequence
    from ..tracker import StageUnavailable

    if args.motion not in MOTIONS:
        raise UserError(f"--motion: expected one of {', '.join(MOTIONS)}, got {args.motion!r}")
    if args.subject not in SUBJECTS:
        raise UserError(f"--subject: expected one of {', '.join(SUBJECTS)}, got {args.subject!r}")
    if args.frames < 20:
        raise UserError(f"--frames: need at least 20 frames, got {args.frames}")
    config = None
    if args.rerun:
        try:
            import_rerun()  # before the synthetic sequence is made
        except RerunUnavailable as exc:
            raise UserError(str(exc)) from None
        config = default_config().replace(output={"rerun": True})
    seq, out = args.out / "sequence", args.out / "run"
    started = time.perf_counter()
    log.info(
        "synthetic %s of %s, %d frames, 6 cameras: %s", args.motion, args.subject, args.frames, seq
    )
    make_sequence(
        seq,
        motion=args.motion,
        subject=args.subject,
        cameras=6,
        fps=10.0,
        frames=args.frames,
        noise=None if args.noise == "none" else args.noise,
        seed=args.seed,
        progress=not args.quiet,
    )
    made = time.perf_counter()
    try:
        summary = run_sequence(seq, out, config, overwrite=True, progress=not args.quiet)
    except StageUnavailable as exc:
        log.error("voxmocap demo: %s", exc)
        return EXIT_FAILED
    report = evaluate_run(out, seq)
    if not args.quiet:
        print(demo_summary(report, summary, made - started))
    return 0 if summary.acquired else EXIT_FAILED


def _fmt(v) -> str:
    return "n/a" if v is None or v != v else f"{v:.1f}"


def demo_summary(report: dict, summary, synth_seconds: float) -> str:
    fr = report["frames"]
    lines = [
        "",
        f"voxmocap demo: {fr['total']} frames, {fr['acquiring']} acquiring, "
        f"{fr['tracking']} tracking, {fr['lost']} lost",
        f"  synthetic sequence {synth_seconds:.1f} s; tracking {summary.seconds:.1f} s "
        f"({summary.fps:.1f} frames/s)",
    ]
    if "joints" in report:
        j = report["joints"]
        g = j["groups"]
        lines.append(
            f"  joint error (mm, tracked frames): MPJPE {_fmt(j['mpjpe'])}; elbows "
            f"{_fmt(g.get('elbows'))}, knees {_fmt(g.get('knees'))}, hands "
            f"{_fmt(g.get('hands'))}, feet {_fmt(g.get('feet'))}"
            + (f", wrists {_fmt(g['wrists'])}" if "wrists" in g else "")
        )
    if "angles" in report:
        fl = report["angles"]["flexion"]
        lines.append(
            f"  flexion error (deg): elbows {_fmt(fl.get('elbows'))}, knees "
            f"{_fmt(fl.get('knees'))}; all angles {_fmt(report['angles']['mean'])}"
        )
    p = report["precision"]
    lines.append(f"  precision (Sec. 8.2, Savitzky-Golay M=3 n=7): {_fmt(p['mean'])} deg")
    if "body" in report:
        lines.append(f"  body-part length error: {_fmt(report['body']['mean_length'])} mm")
    lines.append(f"  outputs: {summary.out}   (voxmocap evaluate {summary.out} <seq> for details)")
    lines += [f"  rerun recording: rerun {p}" for p in summary.files if p.name == "recording.rrd"]
    return "\n".join(lines)
