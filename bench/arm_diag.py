"""Per frame, what goes wrong with the arms on a synthetic sequence with ground-truth labels:
tracked and measured elbow / fingertip errors, whether the filter used the measured points,
what the voxels labeled lower arm truly are (torso, thigh, forearm) and where the limb search
moved an arm.

    PYTHONPATH=python python -c "from voxmocap.synth import make_sequence; \\
        make_sequence('/tmp/seq/salsa', motion='../shared/data/bvh/cmu_60_10_salsa_dance.bvh', \\
        frames=60, noise='mild', labels=True)"
    PYTHONPATH=python python bench/arm_diag.py /tmp/seq/salsa [--config FILE]

Columns per arm: ``trk`` tracked elbow / fingertip error, ``meas`` measured (``-`` invalid),
``use`` u (used) / g (gated out) / - (invalid) for the elbow and fingertip in the first fit,
``lower arm`` its labeled voxels by true part (arm, torso, thigh); ``S`` marks a frame where
the limb search replaced the arm. The last lines sum the tracked fingertip error by whether
the fingertip measurement was within 120 mm of the truth.
"""

from __future__ import annotations

import argparse

import numpy as np

from voxmocap.body import POINT_NAMES
from voxmocap.config import default_config, load_config
from voxmocap.limb_search import LIMB_ANGLES
from voxmocap.sequence import Sequence
from voxmocap.synth import label_points
from voxmocap.tracker import Tracker

# (name, upper part, lower part, elbow, fingertips, limb) in Table 2 / Fig. 17 indices
ARMS = (("L", 2, 6, 15, 17, "arm_l"), ("R", 3, 7, 16, 18, "arm_r"))
THIGHS = (4, 5)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("sequence")
    ap.add_argument("--config", help="a run configuration (TOML)")
    args = ap.parse_args()
    seq = Sequence(args.sequence)
    gt = np.genfromtxt(f"{args.sequence}/groundtruth/joints.csv", delimiter=",", names=True)
    cfg = load_config(args.config) if args.config else default_config()
    tracker = Tracker(seq.cameras, cfg, volume=seq.volume)
    first: dict = {}
    search = Tracker._search_limbs

    def record(self, voxels, labeled, update, fitted, prior_mean, prior):
        out = search(self, voxels, labeled, update, fitted, prior_mean, prior)
        first.update(update=update, fitted=fitted, searched=out[0])
        return out

    Tracker._search_limbs = record
    good, bad = [], []
    for f in range(len(gt)):
        first.clear()
        r = tracker.process(seq.masks(f))
        if r.status != "tracking" or r.joints is None:
            print(f"{f:2d} {r.status}")
            continue
        truth = np.stack([[gt[f"{p}_{a}"][f] for a in "xyz"] for p in POINT_NAMES])
        z = np.load(f"{args.sequence}/groundtruth/labels/{f:06d}.npz")
        true = label_points(z["primitives"], z["primitive_part"], r.voxels.centers).astype(int)
        lab = r.labels
        line = f"{f:2d}"
        for name, _, lower, elbow, tip, limb in ARMS:
            trk = np.linalg.norm(r.joints[[elbow, tip]] - truth[[elbow, tip]], axis=1)
            meas = [
                np.linalg.norm(lab.points[p] - truth[p]) if lab.valid[p] else np.nan
                for p in (elbow, tip)
            ]
            u = first.get("update")
            use = "".join(
                "?" if u is None else "u" if u.used[p] else "g" if lab.valid[p] else "-"
                for p in (elbow, tip)
            )
            mine = lab.labels == lower
            src = (
                int(np.sum(mine & (true == lower))),
                int(np.sum(mine & (true == 0))),
                int(np.sum(mine & np.isin(true, THIGHS))),
            )
            angles = 7 + np.array(LIMB_ANGLES[limb][5] + LIMB_ANGLES[limb][6])
            moved = "fitted" in first and not np.array_equal(
                first["searched"][angles], first["fitted"][angles]
            )
            m = "  ".join("   -" if np.isnan(v) else f"{v:4.0f}" for v in meas)
            line += (
                f" | {name} trk {trk[0]:4.0f} {trk[1]:4.0f} meas {m} use {use} lower arm "
                f"{src[0]:3d}/{src[1]:3d}/{src[2]:3d}{' S' if moved else '  '}"
            )
            (good if meas[1] <= 120.0 else bad).append(trk[1])
        print(line)
    total = sum(good) + sum(bad)
    print(
        f"fingertips measured within 120 mm: {len(good)} arm-frames, tracked {np.mean(good):.0f} "
        f"mm; farther or invalid: {len(bad)}, tracked {np.mean(bad):.0f} mm "
        f"({100 * sum(bad) / total:.0f} % of the tracked fingertip error)"
    )


if __name__ == "__main__":
    main()
