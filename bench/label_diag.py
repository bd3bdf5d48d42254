"""Tracking with the true body dimensions on a synthetic sequence: per-point tracking and
measurement errors, and the labels against the studio's ground-truth part of each voxel.

The sequence needs ``groundtruth/labels`` (``make_sequence(..., labels=True)``), e.g.

    PYTHONPATH=python python -c "from voxmocap.synth import make_sequence; \\
        make_sequence('/tmp/seq/walk', motion='walk', frames=60, noise='mild', labels=True)"
    PYTHONPATH=python python bench/label_diag.py /tmp/seq/walk [--frames-from 15]

Errors are means over the frames from ``--frames-from`` on (after the first frames), mm.
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from voxmocap.body import PART_NAMES, POINT_NAMES
from voxmocap.config import default_config
from voxmocap.sequence import Sequence
from voxmocap.synth import label_points
from voxmocap.tracker import Tracker

GROUPS = {"elbows": [15, 16], "knees": [19, 20], "hands": [17, 18], "feet": [21, 22],
          "shoulders": [11, 12]}  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("sequence")
    ap.add_argument("--frames-from", type=int, default=15)
    args = ap.parse_args()
    seq = Sequence(args.sequence)
    gt = np.genfromtxt(f"{args.sequence}/groundtruth/joints.csv", delimiter=",", names=True)
    body = json.load(open(f"{args.sequence}/groundtruth/body.json"))
    tracker = Tracker(seq.cameras, default_config(), volume=seq.volume, dimensions=body["parts"])
    n = len(gt)
    track = np.full((n, 23), np.nan)
    meas = np.full((n, 23), np.nan)
    conf = np.zeros((10, 11), int)
    status = []
    for f in range(n):
        r = tracker.process(seq.masks(f))
        status.append(r.status[0])
        truth = np.stack([[gt[f"{p}_{a}"][f] for a in "xyz"] for p in POINT_NAMES])
        if r.joints is None:
            continue
        track[f] = np.linalg.norm(r.joints - truth, axis=1)
        lab = r.labels
        if r.status != "tracking" or f < args.frames_from:
            continue
        err = np.linalg.norm(np.nan_to_num(lab.points) - truth, axis=1)
        meas[f] = np.where(lab.valid, err, np.nan)
        z = np.load(f"{args.sequence}/groundtruth/labels/{f:06d}.npz")
        true = label_points(z["primitives"], z["primitive_part"], r.voxels.centers).astype(int)
        np.add.at(conf, (true, np.where(lab.labels < 0, 10, lab.labels)), 1)
    print("status per frame:", "".join(status))
    t, m = np.nanmean(track[args.frames_from :], 0), np.nanmean(meas[args.frames_from :], 0)
    valid = np.mean(~np.isnan(meas[args.frames_from :]), 0)
    for i, name in enumerate(POINT_NAMES):
        print(f"{name:14s} tracked {t[i]:6.1f}  measured {m[i]:6.1f}  valid {valid[i]:.2f}")
    print("groups (tracked):", ", ".join(f"{k} {np.nanmean(t[v]):.1f}" for k, v in GROUPS.items()))
    print(f"labels correct: {100 * np.trace(conf[:, :10]) / conf.sum():.1f} %")
    names = [p[:7] for p in PART_NAMES] + ["none"]
    print("true part (rows) -> label (columns), % of the true part's voxels")
    print(" " * 12 + "".join(f"{p:>8s}" for p in names))
    for i in range(10):
        row = 100 * conf[i] / max(conf[i].sum(), 1)
        print(f"{PART_NAMES[i]:12s}" + "".join(f"{v:8.1f}" for v in row))


if __name__ == "__main__":
    main()
