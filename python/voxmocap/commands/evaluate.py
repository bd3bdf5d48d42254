"""``voxmocap evaluate OUT SEQ``: precision (Sec. 8.2) and errors against ground truth."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from ..cli import EXIT_FAILED, UserError


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "evaluate",
        help="precision (Savitzky-Golay, Sec. 8.2) and ground-truth errors of a run",
        description="Evaluate the output folder of a run: the paper's precision measure "
        "(mean absolute deviation of each joint angle from a Savitzky-Golay fit, M=3, n=7) and, "
        "when SEQ/groundtruth exists, the error of every joint, of the joint angles and of the "
        "body-part sizes, and the frames lost. Writes OUT/evaluation.json.",
    )
    p.add_argument("out", metavar="OUT", help="output folder of `voxmocap run`")
    p.add_argument("seq", metavar="SEQ", nargs="?", help="the sequence folder (for ground truth)")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.add_argument(
        "--check",
        action="store_true",
        help="exit with code 1 when an acceptance criterion fails",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..evaluate import evaluate_run, format_report
    from ..outputs import atomic_write

    out = Path(args.out)
    if not out.is_dir():
        raise UserError(f"output folder not found: {out}")
    if args.seq is not None and not Path(args.seq).is_dir():
        raise UserError(f"sequence folder not found: {args.seq}")
    report = evaluate_run(out, args.seq)
    atomic_write(out / "evaluation.json", json.dumps(_clean(report), indent=2) + "\n")
    print(json.dumps(_clean(report), indent=2) if args.json else format_report(report))
    if args.check and not all(a["pass"] for a in report.get("acceptance", {}).values()):
        return EXIT_FAILED
    return 0


def _clean(value):
    """NaN → null so that the JSON is standard."""
    import math

    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_clean(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value
