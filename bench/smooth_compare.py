"""The offline smoother against the filter on the runs of an accuracy bench (same tracking runs).

Run the accuracy bench with ``[smooth] enabled = true`` (its runs then keep the filter's own
tables, ``*_filtered.csv``, and the filter records, ``filter_states.bin``), then:

    PYTHONPATH=python python bench/smooth_compare.py --work /tmp/voxmocap-accuracy \
        [--variants filtered,random_walk:1.5:data,constant_velocity:1:filter]

Each variant is evaluated from the same runs: ``filtered`` (the streaming filter's poses: what a
run writes with the smoother off), ``MODEL:SCALE:NOISE`` (voxmocap.smooth with that
smooth.model, smooth.noise_scale and smooth.noise, then any other ``[smooth]`` key as
``:KEY=VALUE``, e.g. ``random_walk:1.5:data:outlier=3``, computed again from the records). Prints,
per motion, the means over its seeds of MPJPE, the five limb groups, the elbow/knee flexion
errors and the paper's precision (Sec. 8.2); the wrists are NaN for sequences made before
``groundtruth/wrists.csv`` existed.
"""

from __future__ import annotations

import argparse
import math
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np

GROUPS = ("elbows", "knees", "hands", "wrists", "feet")  # wrists: with groundtruth/wrists.csv
MEASURES = ("MPJPE", *GROUPS, "elbow flex", "knee flex", "precision")


def _measures(report: dict) -> dict[str, float]:
    j = report.get("joints", {})
    fl = report.get("angles", {}).get("flexion") or report.get("flexion_from_joints", {})
    out = {"MPJPE": j.get("mpjpe", math.nan)}
    out.update({g: j.get("groups", {}).get(g, math.nan) for g in GROUPS})
    out["elbow flex"] = fl.get("elbows", math.nan)
    out["knee flex"] = fl.get("knees", math.nan)
    out["precision"] = report["precision"]["mean"]
    return out


def _variant_dir(run: Path, variant: str, tmp: Path) -> Path:
    from voxmocap.config import default_config
    from voxmocap.outputs import FILTERED_SUFFIX, table_names
    from voxmocap.runner import _write_smoothed

    d = tmp / variant.replace(":", "_")
    if d.exists():
        shutil.rmtree(d)
    d.mkdir(parents=True)
    for name in ("body_model.json", "filter_states.bin"):
        shutil.copy(run / name, d / name)
    for filtered in table_names(FILTERED_SUFFIX):
        shutil.copy(run / filtered, d / filtered)
    if variant == "filtered":
        for filtered, main in zip(table_names(FILTERED_SUFFIX), table_names(), strict=True):
            shutil.copy(run / filtered, d / main)
        return d
    model, scale, noise, *more = variant.split(":")
    smooth = {"enabled": True, "model": model, "noise_scale": float(scale), "noise": noise}
    for item in more:  # KEY=VALUE of another [smooth] key, e.g. outlier=3
        key, value = item.split("=")
        smooth[key] = float(value)
    config = default_config().replace(smooth=smooth)
    _write_smoothed(d, config)
    return d


def main(argv: list[str] | None = None) -> int:
    from voxmocap.evaluate import evaluate_run

    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--work", type=Path, required=True)
    p.add_argument("--variants", default="filtered,random_walk:1.5:data")
    args = p.parse_args(argv)
    variants = args.variants.split(",")
    runs = sorted(args.work.glob("*/run"))
    runs = [r for r in runs if (r / "filter_states.bin").is_file()]
    if not runs:
        p.error(f"{args.work}: no run with filter_states.bin (run the bench with [smooth] on)")
    by_motion: dict[str, dict[str, list[dict]]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for run in runs:
            name = run.parent.name.split("_seed")[0]
            seq = run.parent / "sequence"
            for v in variants:
                report = evaluate_run(_variant_dir(run, v, Path(tmp)), seq)
                by_motion.setdefault(name, {}).setdefault(v, []).append(_measures(report))
    header = "| motion | variant | runs | " + " | ".join(MEASURES) + " |"
    print(header)
    print("|" + "---|" * (header.count("|") - 1))
    for name, res in by_motion.items():
        for v in variants:
            rows = res[v]
            means = [float(np.nanmean([r[m] for r in rows])) for m in MEASURES]
            cells = " | ".join(f"{x:.2f}" for x in means)
            print(f"| {name} | {v} | {len(rows)} | {cells} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
