"""Systematic bias of the labeled measurement points (Sec. 6.2, Table 2) against the truth.

Carves the studio's exact silhouettes (six cameras, 20 mm voxels, as ``voxmocap run``), labels
every frame with the TRUE state and the TRUE body as the prediction (so that only the labeling
and the visual hull are measured), and prints the signed mean error of each point in the true
torso frame (x forward, y left, z up) and its mean distance, over all frames of all motions:

    PYTHONPATH=python python bench/point_bias.py [--frames 30] [--step 2]
        [--motions walk,squat,turn,run,cmu_walk]
"""

from __future__ import annotations

import argparse

import numpy as np

import voxmocap
import voxmocap.synth as synth
from accuracy import CLIPS  # bench/: run as a script, its folder is on the path
from label_bench import BVH, fit_state
from voxmocap import BodyModel
from voxmocap.body import POINT_NAMES, make_state
from voxmocap.carving import Carver
from voxmocap.labeling import label_voxels
from voxmocap.synth.rig import VOLUME


def true_states(model: BodyModel, mo, points: np.ndarray) -> np.ndarray:
    """The motion's states, or (BVH clips: the spine bends) the model pose nearest the true
    points of each frame."""
    if mo.states is not None:
        return np.asarray(mo.states)
    out, state = [], None
    for pts in points:
        start = make_state(pts[0], np.eye(3), np.zeros(16)) if state is None else state
        state = fit_state(model, pts, start, iterations=4)
        out.append(state)
    return np.array(out)


def collect(names, frames: int, step: int):
    """Per frame: (torso-frame signed errors (23, 3), valid (23,))."""
    sm = synth.SubjectModel("adult_male")
    model = BodyModel(sm.dimensions)
    cams = synth.default_rig(6)
    renderer = synth.Renderer(cams)
    carver = Carver(cams, 20.0, np.asarray(VOLUME, float).reshape(2, 3))
    errs, valids = [], []
    for name in names:
        if name in CLIPS:
            mo = synth.retarget(synth.read_bvh(BVH / CLIPS[name]), sm.spec, fps=10.0,
                                frames=frames)  # fmt: skip
        else:
            mo = synth.make_motion(name, sm, fps=10.0, frames=frames)
        pts_true = sm.points(mo)
        states = true_states(model, mo, pts_true)
        for f in range(0, mo.n_frames, step):
            masks = renderer.masks(sm.primitives(mo, f))
            vox = carver.carve(masks)
            lab = label_voxels(vox, model, states[f])
            R0 = np.asarray(model.part_poses(states[f])[0][:3, :3])
            e = (lab.points - pts_true[f]) @ R0  # rows: R0^T (p - p_true)
            errs.append(np.where(lab.valid[:, None], e, np.nan))
            valids.append(lab.valid)
    return np.array(errs), np.array(valids)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--frames", type=int, default=30)
    ap.add_argument("--step", type=int, default=2)
    ap.add_argument("--motions", default="walk,squat,turn,run,cmu_walk")
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args()
    voxmocap.set_num_threads(args.threads)
    names = args.motions.split(",")
    errs, valid = collect(names, args.frames, args.step)
    print(f"{len(errs)} frames of {', '.join(names)}; true state and body as the prediction")
    print("| point | valid | x mm | y mm | z mm | mean dist mm |")
    print("|---|---|---|---|---|---|")
    for i, n in enumerate(POINT_NAMES):
        m = np.nanmean(errs[:, i], axis=0)
        d = np.nanmean(np.linalg.norm(errs[:, i], axis=1))
        print(f"| {n} | {valid[:, i].mean():.2f} | {m[0]:+.1f} | {m[1]:+.1f} | {m[2]:+.1f} "
              f"| {d:.1f} |")  # fmt: skip


if __name__ == "__main__":
    main()
