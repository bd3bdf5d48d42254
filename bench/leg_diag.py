"""Per acquisition frame, the legs' measurement (``acquisition.limb_measurements``) against the
truth on a synthetic sequence: the knee found (where the thigh's and shank's axes meet) and the
foot point against the true knee and foot, the axes' angle and the true knee flexion, and the
calf it measured against the true one; at the end the acquired thigh and calf lengths.

    PYTHONPATH=python python bench/leg_diag.py SEQ [--config FILE]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from voxmocap import acquisition
from voxmocap.body import POINT_NAMES
from voxmocap.config import default_config, load_config
from voxmocap.sequence import Sequence
from voxmocap.synth import label_points
from voxmocap.tracker import Tracker

LEGS = (("leg_l", 13, 19, 21), ("leg_r", 14, 20, 22))


def _angle(a, b) -> float:
    c = np.dot(a, b) / (np.linalg.norm(a) * np.linalg.norm(b))
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("sequence")
    ap.add_argument("--config")
    args = ap.parse_args()
    seq = Sequence(args.sequence)
    gt = np.genfromtxt(f"{args.sequence}/groundtruth/joints.csv", delimiter=",", names=True)
    body = json.load(open(f"{args.sequence}/groundtruth/body.json"))["parts"]
    config = load_config(args.config) if args.config else default_config()
    tracker = Tracker(seq.cameras, config, volume=seq.volume)
    calls: list[tuple] = []
    legs: list[list] = []  # per _thigh_line call: [hip, closest-point result]
    original_thigh, original_closest = acquisition._thigh_line, acquisition._closest_point

    def record_thigh(centers, labels, upper, hip, *a, **kw):
        line = original_thigh(centers, labels, upper, hip, *a, **kw)
        legs.append([np.asarray(hip, float), None, None, line])
        return line

    def record_closest(a, b):
        out = original_closest(a, b)
        if legs and legs[-1][1] is None:
            legs[-1][1:3] = [b, out]
        return out

    acquisition._thigh_line, acquisition._closest_point = record_thigh, record_closest
    original_lm = acquisition.limb_measurements

    def record_lm(grid, lab, model, *a, **kw):
        legs.clear()
        out = original_lm(grid, lab, model, *a, **kw)
        calls.append(
            (out, [x for x in legs if x[1] is not None], np.asarray(lab.points), grid, lab)
        )
        return out

    acquisition.limb_measurements = record_lm
    for f in range(len(gt)):
        calls.clear()
        r = tracker.process(seq.masks(f))
        truth = np.stack([[gt[f"{p}_{a}"][f] for a in "xyz"] for p in POINT_NAMES])
        labels_file = Path(args.sequence) / "groundtruth" / "labels" / f"{f:06d}.npz"
        for out, found, pts, grid, lab in calls:
            print(f"frame {f:2d} {r.status}: calf {np.round(out['calf'], 0)}")
            for hip_m, shank, (m, bend), thigh in found:
                name, hip, knee, foot = min(
                    LEGS, key=lambda leg: np.linalg.norm(truth[leg[1]] - hip_m)
                )
                flex = 180.0 - _angle(truth[hip] - truth[knee], truth[foot] - truth[knee])
                off = np.nan if m is None else np.linalg.norm(m - truth[knee])
                along = np.nan if m is None else (m - truth[knee]) @ shank[1]
                print(
                    f"   {name}: axes {np.degrees(bend):5.1f} deg (true flexion {flex:5.1f}), "
                    f"knee {off:5.0f} mm off ({along:+5.0f} along the shank), border "
                    f"{np.linalg.norm(pts[knee] - truth[knee]):4.0f} mm off"
                )
                if labels_file.is_file():
                    z = np.load(labels_file)
                    true = label_points(z["primitives"], z["primitive_part"], grid.centers)
                    upper, lower = (4, 8) if name == "leg_l" else (5, 9)
                    lb = lab.labels
                    print(
                        f"      labeled thigh {int(np.sum(lb == upper))} (truly calf "
                        f"{int(np.sum((lb == upper) & (true == lower)))}, torso "
                        f"{int(np.sum((lb == upper) & (true == 0)))}), labeled calf "
                        f"{int(np.sum(lb == lower))} (truly thigh "
                        f"{int(np.sum((lb == lower) & (true == upper)))}); true thigh "
                        f"{int(np.sum(true == upper))}, calf {int(np.sum(true == lower))}"
                    )
                    tl = original_thigh(grid.centers, true, upper, hip_m)
                    if tl is not None:
                        w = truth[knee] - tl[0]
                        print(
                            f"      thigh line of the true labels: true knee "
                            f"{np.linalg.norm(w - (w @ tl[1]) * tl[1]):4.0f} mm from it"
                        )
                tk = truth[knee]
                for part, (c, d), t in (
                    ("thigh", thigh, truth[hip] - tk),
                    ("shank", shank, truth[foot] - tk),
                ):
                    w = tk - c
                    print(
                        f"      {part} axis {min(_angle(d, t), _angle(-d, t)):5.1f} deg off, "
                        f"true knee {np.linalg.norm(w - (w @ d) * d):4.0f} mm from it"
                    )
        if r.status == "tracking":
            break
    print("truth:", {k: body[k]["length"] for k in ("thigh_l", "calf_l")})
    d = tracker.model.dimensions
    print("acquired:", {k: round(d[k]["length"], 1) for k in ("thigh_l", "calf_l")})


if __name__ == "__main__":
    main()
