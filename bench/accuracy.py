"""The accuracy table: synthetic sequences → voxmocap run → voxmocap evaluate, one row each.

Six 640x480 cameras at 10 Hz, mild silhouette noise, the studio's procedural motions and the
shared CMU clips (../shared/data/bvh: walk, forward jumps, salsa). Prints a Markdown table of
the acceptance measures (issue 7) and writes every run under --work.

    PYTHONPATH=python python bench/accuracy.py [--frames 60] [--work /tmp/voxmocap-accuracy]
        [--motions walk,run,...] [--rgb [--silhouettes | --pair]] [--config FILE]
        [--seed N | --seeds 0,1,2,3]

``--rgb`` runs from the studio's colour frames through segmentation instead of its
silhouettes (the second acceptance line); ``--rgb --silhouettes`` runs the same colour
sequences from their silhouettes, the paired reference (same motion, seed, calibration error;
the silhouette noise draws differ from those of a sequence made without ``--rgb``);
``--rgb --pair`` synthesises each colour sequence once, runs it both ways and prints both
tables and the colour run's excess over the paired silhouettes per measure (the acceptance's
"within 10 %"), in half the time of the two separate commands (rendering the colour frames is
most of it).
``--seeds`` runs each sequence with several noise seeds and prints the first seed's table and
then the MPJPE of each seed, their mean, the joint groups' and flexions' means and the mean
precision (Sec. 8.2) with the true angles' own on the same frames (single seeds swing by
10-40 mm on the walks: compare settings over several).

"hands" are the fingertips (Table 2); "wrists" the lower arm's axis point at
``voxmocap.evaluate.WRIST_FRACTION`` (anthropometric) against the studio's true wrists
(``groundtruth/wrists.csv``); the notes give the wrists' floor, the same rule on the true
elbows and fingertips. The acceptance (issue 7) names elbows, knees, wrists and feet.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

SHARED_BVH = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "bvh"
CLIPS = {
    "cmu_walk": "cmu_131_01_walk_startstop.bvh",
    "cmu_jumps": "cmu_01_01_forward_jumps.bvh",
    "cmu_salsa": "cmu_60_10_salsa_dance.bvh",
}


def _f(v: float | None, digits: int = 1) -> str:
    return "n/a" if v is None or not math.isfinite(v) else f"{v:.{digits}f}"


def main(argv: list[str] | None = None) -> int:
    from voxmocap.synth import MOTIONS

    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--frames", type=int, default=60)
    parser.add_argument("--work", type=Path, default=Path("/tmp/voxmocap-accuracy"))
    parser.add_argument("--motions", help="comma-separated subset (default: all)")
    parser.add_argument("--rgb", action="store_true", help="from colour frames (segmentation)")
    parser.add_argument(
        "--silhouettes",
        action="store_true",
        help="with --rgb: run the colour sequences from their silhouettes (paired reference)",
    )
    parser.add_argument(
        "--pair",
        action="store_true",
        help="with --rgb: run each colour sequence from its frames and from its silhouettes",
    )
    parser.add_argument("--config", type=Path, help="a run configuration (TOML)")
    parser.add_argument(
        "--skip-reference-pose",
        action="store_true",
        help="the BVH motions start after a leading reference pose (CMU jumps' T-pose)",
    )
    parser.add_argument("--seed", type=int, default=0, help="the studio's noise seed")
    parser.add_argument("--seeds", help="comma-separated seeds: the spread table")
    args = parser.parse_args(argv)
    from voxmocap.config import load_config

    config = load_config(args.config) if args.config else None
    if args.silhouettes and not args.rgb:
        parser.error("--silhouettes goes with --rgb (without it the silhouettes are the default)")
    if args.pair and (not args.rgb or args.silhouettes):
        parser.error("--pair goes with --rgb and runs the silhouettes too (not --silhouettes)")

    motions: dict[str, str] = {m: m for m in MOTIONS}
    for name, file in CLIPS.items():
        if (SHARED_BVH / file).is_file():
            motions[name] = str(SHARED_BVH / file)
        elif not args.motions:
            print(f"{name}: left out, {SHARED_BVH / file} not found", file=sys.stderr)
    if args.motions:
        wanted = args.motions.split(",")
        unknown = set(wanted) - set(motions)
        if unknown:
            parser.error(f"unknown motions {sorted(unknown)}; known: {sorted(motions)}")
        motions = {m: motions[m] for m in wanted}

    if args.seeds:
        return _spread(args, motions, config, [int(x) for x in args.seeds.split(",")])
    if args.pair:
        return _spread(args, motions, config, [args.seed])
    rows, notes = _table_header(), []
    for name, motion in motions.items():
        ((r, summary),) = _run(args, name, motion, args.seed, config)
        rows.append(_table_row(name, r, summary))
        notes += _table_notes(name, r)
    print("\n".join(rows + [""] + notes if notes else rows))
    return 0


def _table_header() -> list[str]:
    header = (
        "| sequence | frames | lost after acq. | elbows mm | knees mm | hands mm | wrists mm "
        "| feet mm "
        "| MPJPE mm | elbow flex ° | knee flex ° | precision ° | truth's precision ° | jitter ° "
        "| lengths mm | frames/s |"
    )
    return [header, "|" + "|".join("---" for _ in range(header.count("|") - 1)) + "|"]


def _table_row(name: str, r: dict, summary) -> str:
    g = r.get("joints", {}).get("groups", {})
    fl = r.get("angles", {}).get("flexion") or r.get("flexion_from_joints", {})
    return (
        f"| {name} | {r['frames']['total']} | {r['frames']['lost_after_acquisition']} "
        f"| {_f(g.get('elbows'))} | {_f(g.get('knees'))} | {_f(g.get('hands'))} "
        f"| {_f(g.get('wrists'))} | {_f(g.get('feet'))} | {_f(r.get('joints', {}).get('mpjpe'))} "
        f"| {_f(fl.get('elbows'))} | {_f(fl.get('knees'))} "
        f"| {_f(r['precision']['mean'])} "
        f"| {_f(r.get('precision_truth', {}).get('mean'))} "
        f"| {_f(r.get('jitter', {}).get('mean'))} "
        f"| {_f(r.get('body', {}).get('mean_length'))} "
        f"| {_f(summary.fps)} |"
    )


def _table_notes(name: str, r: dict) -> list[str]:
    notes = []
    if "wrists" in r:
        w = r["wrists"]
        how = (
            "measured from the voxels (OUT/wrists.csv)"
            if w.get("source") == "run"
            else f"at {w['fraction']:.3f} of elbow -> fingertips"
        )
        notes.append(
            f"{name}: wrists {_f(w['mpjpe'])} mm {how}; "
            f"the rule's floor on the true elbows and fingertips {_f(w['floor'])} mm"
        )
    if "precision_flexion" in r:
        pf = r["precision_flexion"]  # no true angles: flexion measured from the joints
        axis = "forearm to the wrist" if r.get("flexion_elbow_axis") == "forearm" else "centroid"
        notes.append(
            f"{name}: flexion from the joints (elbows: {axis}); precision of the four flexion "
            f"angles tracked {_f(pf['tracked'])}°, the true motion's own {_f(pf['truth'])}°"
        )
    return notes


def _run(args, name: str, motion: str, seed: int, config) -> list[tuple[dict, object]]:
    """Synthesise one studio sequence, run the pipeline on it and evaluate the run: one
    (report, summary) pair, or two with ``--pair`` (from the colour frames, then from the same
    sequence's silhouettes)."""
    from voxmocap.evaluate import evaluate_run
    from voxmocap.runner import run_sequence
    from voxmocap.synth import make_sequence

    seq = args.work / f"{name}{'_rgb' if args.rgb else ''}{f'_seed{seed}' if seed else ''}"
    seq = seq / "sequence"
    t0 = time.perf_counter()
    make_sequence(
        seq,
        motion=motion,
        frames=args.frames,
        noise="mild",
        rgb=args.rgb,
        seed=seed,
        skip_reference_pose=args.skip_reference_pose,
    )
    t_synth = time.perf_counter() - t0
    if args.pair:
        inputs = ["images", "silhouettes"]
    else:
        inputs = ["silhouettes" if args.silhouettes else "images" if args.rgb else "auto"]
    results = []
    for kind in inputs:
        out = seq.parent / ("run_silhouettes" if kind == "silhouettes" and args.rgb else "run")
        summary = run_sequence(seq, out, config=config, overwrite=True, progress=False, input=kind)
        print(
            f"{name} seed {seed} ({kind}): synth {t_synth:.0f} s, run {summary.seconds:.0f} s",
            file=sys.stderr,
        )
        results.append((evaluate_run(out, seq), summary))
    return results


GROUPS = ("elbows", "knees", "hands", "wrists", "feet")


def _spread_row(name: str, runs: list[tuple[dict, object]]) -> tuple[str, dict]:
    """The spread table's row of one sequence over its seeds, and its means by measure."""
    reports = [r for r, _ in runs]
    mpjpe = [r.get("joints", {}).get("mpjpe", math.nan) for r in reports]
    mean = {"MPJPE": float(np.mean(mpjpe))}
    for g in GROUPS:
        mean[g] = float(
            np.mean([r.get("joints", {}).get("groups", {}).get(g, math.nan) for r in reports])
        )
    for g in ("elbows", "knees"):
        mean[f"{g[:-1]} flex"] = float(
            np.mean(
                [
                    (r.get("angles", {}).get("flexion") or r.get("flexion_from_joints", {})).get(
                        g, math.nan
                    )
                    for r in reports
                ]
            )
        )
    # The paper's precision (Sec. 8.2) and the true angles' score on the same frames (NaN for
    # a BVH clip: no true θ): what a perfect tracker would score.
    mean["precision"] = float(np.mean([r["precision"]["mean"] for r in reports]))
    mean["truth precision"] = float(
        np.mean([r.get("precision_truth", {}).get("mean", math.nan) for r in reports])
    )
    lost = sum(r["frames"]["lost_after_acquisition"] for r in reports)
    # Runs whose body model failed the check against the voxels (voxmocap.model_check).
    failed = sum(1 for _, s in runs if s.warnings)
    row = (
        f"| {name} | {' | '.join(_f(v) for v in mpjpe)} | {_f(mean['MPJPE'])} | "
        + " | ".join(_f(mean[g]) for g in GROUPS)
        + f" | {_f(mean['elbow flex'])} | {_f(mean['knee flex'])} | {_f(mean['precision'])}"
        f" | {_f(mean['truth precision'])} | {lost} | {failed} |"
    )
    return row, mean


def _excess(colour: dict, paired: dict) -> str:
    """The colour run's means against the paired silhouettes', one table cell per measure."""
    cells = []
    for k in ("MPJPE", *GROUPS, "elbow flex", "knee flex"):
        a, b = colour[k], paired[k]
        pct = 100.0 * (a - b) / b if b > 0 else math.nan
        cells.append(f"{_f(a)} / {_f(b)} ({'+' if pct >= 0 else ''}{_f(pct, 0)} %)")
    return " | ".join(cells)


def _spread(args, motions: dict, config, seeds: list[int]) -> int:
    """MPJPE per seed and the means over the seeds of the MPJPE, the joint groups, the
    flexion errors, the precision (and the true angles' own) and the frames lost after
    acquisition (summed); with ``--pair`` the same
    for the paired silhouettes and the colour runs' excess over them."""
    cols = [f"seed {s}" for s in seeds]
    header = (
        f"| sequence | {' | '.join(cols)} | MPJPE mean | "
        + " | ".join(f"{g} mm" for g in GROUPS)
        + " | elbow flex ° | knee flex ° | precision ° | truth's precision ° | lost"
        " | model check failed |"
    )
    rule = "|" + "|".join("---" for _ in range(header.count("|") - 1)) + "|"
    rows, paired_rows = [header, rule], [header, rule]
    excess = [
        "| sequence | MPJPE mm | "
        + " | ".join(f"{g} mm" for g in GROUPS)
        + " | elbow flex ° | knee flex ° |",
        "|---" * (4 + len(GROUPS)) + "|",
    ]
    first, notes = _table_header(), []  # the whole table of the first seed, too
    for name, motion in motions.items():
        runs = [_run(args, name, motion, seed, config) for seed in seeds]
        first.append(_table_row(name, *runs[0][0]))
        notes += _table_notes(name, runs[0][0][0])
        row, mean = _spread_row(name, [r[0] for r in runs])
        rows.append(row)
        if args.pair:
            paired_row, paired = _spread_row(name, [r[1] for r in runs])
            paired_rows.append(paired_row)
            excess.append(f"| {name} | {_excess(mean, paired)} |")
        # as it goes (a run cut short keeps what it measured)
        print("\n".join(rows + (paired_rows[-1:] if args.pair else [])), file=sys.stderr)
    print(f"seed {seeds[0]}:")
    print("\n".join(first + [""] + notes if notes else first))
    print(f"\nseeds {', '.join(map(str, seeds))}{' (colour)' if args.pair else ''}:")
    print("\n".join(rows))
    if args.pair:
        print("\nthe same sequences from their silhouettes:")
        print("\n".join(paired_rows))
        print("\ncolour / silhouettes, means over the seeds:")
        print("\n".join(excess))
    return 0


if __name__ == "__main__":
    sys.exit(main())
