"""Per acquisition frame, where a synthetic sequence's whole-arm measurements go wrong.

    PYTHONPATH=python python bench/acq_arm_diag.py SEQ [--config FILE] [--frames 20]
        [--input images]

For each refinement frame (``limb_measurements`` on the labels of the filter's prediction):
the torso centre's error (``torso``, mm, x y z) and the measurements (``arm``, left and
right); for each arm measured to its fingertips (an arm dropped by ``arm_shoulder_gap``
first is not shown), the model shoulder to the measured fingertips against the true
shoulder to fingertips (``chord``), the model shoulder's error along the true arm and off
it (``sh``), the fingertips' the same way (``tip``) and the model shoulder's distance from
its upper arm's voxel axis (``gap``, ``acquisition.arm_shoulder_gap``), the fingertips'
distance from the nearer thigh's surface (``thigh``, ``acquisition.arm_side_shorter``,
``arm_thigh_longer``). Then the acquired arm against the truth's. Arms are named by the
model (L, R) and matched to the person's side (l, r) by the nearer true shoulder. With
``groundtruth/labels`` (``make_sequence(..., labels=True)``): the true parts (Fig. 17
indices) of the voxels labeled lower arm.
"""

from __future__ import annotations

import argparse
import json
import os

import numpy as np

from voxmocap import acquisition as acq_mod
from voxmocap.config import default_config, load_config
from voxmocap.runner import _Input
from voxmocap.sequence import Sequence
from voxmocap.synth import label_points
from voxmocap.tracker import Tracker


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("sequence")
    ap.add_argument("--config", help="a run configuration (TOML)")
    ap.add_argument("--frames", type=int, default=20, help="at most this many frames")
    ap.add_argument("--input", default="auto", help="as voxmocap run's (images: colour frames)")
    args = ap.parse_args()
    seq = Sequence(args.sequence)
    gt = np.genfromtxt(f"{args.sequence}/groundtruth/joints.csv", delimiter=",", names=True)
    body = json.loads(open(f"{args.sequence}/groundtruth/body.json").read())["parts"]
    true_arm = body["upper_arm_l"]["length"] + body["lower_arm_l"]["length"]
    cfg = load_config(args.config) if args.config else default_config()

    def truth(f, name):
        return np.array([gt[f"{name}_{c}"][f] for c in "xyz"])

    state = {"frame": 0, "prims": None, "ends": [], "labels": None}
    arm_end, measure = acq_mod._arm_end, acq_mod.limb_measurements

    def recording_end(centers, mask, start, vs, *rest):
        e = arm_end(centers, mask, start, vs, *rest)
        parts = None
        if state["prims"] is not None and mask.any():
            p = state["prims"]
            parts = np.bincount(
                label_points(p["primitives"], p["primitive_part"], centers[mask]), minlength=10
            )
        k_arm = 0 if np.array_equal(mask, state["labels"] == 6) else 1  # lower arm l / r
        state["ends"].append((k_arm, e, parts))
        return e

    def recording_measure(grid, lab, model, *a, **k):
        state["ends"].clear()
        state["labels"] = lab.labels
        z = measure(grid, lab, model, *a, **k)
        f = state["frame"]
        joints = np.asarray(model.points(lab.state))
        tc = joints[0] - truth(f, "torso")
        line = f"{f:2d} torso {tc[0]:+4.0f} {tc[1]:+4.0f} {tc[2]:+4.0f}"
        line += f" arm {z['arm'][0]:4.0f} {z['arm'][1]:4.0f} (truth {true_arm:.0f})"
        for k_arm, e, parts in state["ends"]:
            if e is None:
                continue
            sh = joints[11 + k_arm]
            side = min("lr", key=lambda s: np.linalg.norm(truth(f, f"shoulder_{s}") - sh))
            tsh, ttip = truth(f, f"shoulder_{side}"), truth(f, f"fingertips_{side}")
            u = (ttip - tsh) / np.linalg.norm(ttip - tsh)
            ds, de = sh - tsh, e - ttip
            upper = acq_mod._part_line(
                grid.centers, lab.labels, 2 + k_arm, toward=lab.points[15 + k_arm]
            )
            gap = np.nan
            if upper is not None:
                w = sh - upper[0]
                gap = np.linalg.norm(w - (w @ upper[1]) * upper[1])
            chord = np.linalg.norm(e - sh) - np.linalg.norm(ttip - tsh)
            # the fingertips' distance from the nearer thigh's surface at the labeled pose
            by_thigh = min(
                float(acq_mod._segment_distance(e[None], joints[hip], joints[knee])[0])
                - float(model.dimensions_view[acq_mod._PART[thigh]]["radius"])
                for _, thigh, _, hip, knee, _ in acq_mod.LIMBS[2:]
            )
            line += (
                f" | {'LR'[k_arm]}={side} chord {chord:+4.0f}"
                f" sh {ds @ u:+4.0f}/{np.linalg.norm(ds - (ds @ u) * u):3.0f}"
                f" tip {de @ u:+4.0f}/{np.linalg.norm(de - (de @ u) * u):3.0f} gap {gap:3.0f}"
                f" thigh {by_thigh:+4.0f}"
            )
            if parts is not None:
                line += " lower arm " + ",".join(f"{i}:{n}" for i, n in enumerate(parts) if n)
        print(line)
        return z

    acq_mod._arm_end, acq_mod.limb_measurements = recording_end, recording_measure
    source = _Input(seq, cfg, args.input)
    tracker = Tracker(seq.cameras, cfg, volume=seq.volume, background=source.background)
    for f in range(min(len(gt), args.frames)):
        state["frame"] = f
        path = f"{args.sequence}/groundtruth/labels/{f:06d}.npz"
        state["prims"] = np.load(path) if os.path.exists(path) else None
        r = tracker.process(source.read(f))
        if r.status == "tracking":
            d = tracker.model.dimensions
            arm = d["upper_arm_l"]["length"] + d["lower_arm_l"]["length"]
            print(f"acquired at frame {f}: arm {arm:.0f} mm ({arm - true_arm:+.1f})")
            break


if __name__ == "__main__":
    main()
