"""Labeling and acquisition on the synthetic studio: accuracy and speed (issue 5).

Exact body voxels of posed studio subjects (``voxmocap.synth.body_voxels``, 25 mm grid; not
carved silhouettes, so the visual-hull excess is not included). Times are wall-clock medians;
the CPU time of the process (all threads) beside them is less sensitive to other load on a
shared machine. Run:

    PYTHONPATH=python python bench/label_bench.py [--frames-per-clip N] [--threads 2]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

import voxmocap
import voxmocap.synth as synth
from voxmocap import BodyModel, PoseFilter
from voxmocap.acquisition import localize
from voxmocap.labeling import label_voxels

_ROOT = Path(__file__).resolve().parents[1]
# ../shared/data from the repository (from a worktree under wt/, one level further up).
BVH = next(
    (p / "shared" / "data" / "bvh" for p in (_ROOT.parent, _ROOT.parent.parent)
     if (p / "shared" / "data" / "bvh").is_dir()),
    _ROOT.parent / "shared" / "data" / "bvh",
)  # fmt: skip


def voxels_of(sm, motion, f):
    centers, part = synth.body_voxels(sm.primitives(motion, f), sm.surface.part)
    return (np.round(centers / 25.0).astype(np.int32), np.zeros(3), 25.0), part.astype(int)


def fit_state(model, points, start, iterations: int = 3):
    """The model pose closest to the true points of a frame (the 'previous frame' a good
    tracker would have produced)."""
    pf = PoseFilter(model)
    pf.reset(start, {"translation": 300.0, "orientation": 1.5, "neck": 2.0, "shoulder": 2.0,
                     "elbow": 2.0, "hip": 2.0, "knee": 2.0})  # fmt: skip
    for _ in range(iterations):
        pf.update(points)
        pf.reset(pf.state, {"translation": 100.0, "orientation": 0.5})
    return pf.state


def head_sweep(n_per_clip: int, rng) -> None:
    found, total, times, cpu = 0, 0, [], []
    for subject in synth.SUBJECTS:
        sm = synth.SubjectModel(subject)
        for name in synth.MOTIONS:
            mo = synth.make_motion(name, sm, fps=10.0, seed=int(rng.integers(0, 7)))
            for f in rng.choice(mo.n_frames, size=min(n_per_clip, mo.n_frames), replace=False):
                vox, _ = voxels_of(sm, mo, int(f))
                t, c = time.perf_counter(), time.process_time()
                est = localize(vox)
                times.append(time.perf_counter() - t)
                cpu.append(time.process_time() - c)
                total += 1
                r = sm.dimensions["head"]["radius"]
                if est.head_center is not None:
                    found += np.linalg.norm(est.head_center - mo.points[f][1]) <= r
    print(f"head found within one head radius: {found}/{total} = {found / total:.1%}")
    print(
        f"first-frame localisation: median {1e3 * np.median(times):.1f} ms, "
        f"90th pct {1e3 * np.percentile(times, 90):.1f} ms (CPU of the process: median "
        f"{1e3 * np.median(cpu):.1f} ms)"
    )


def label_clip(label: str, sm, mo, frames) -> None:
    model = BodyModel(sm.dimensions)
    points = sm.points(mo)
    acc, times, cpu, state = [], [], [], None
    from voxmocap.body import make_state

    state = make_state(points[frames[0]][0], np.eye(3), np.zeros(16))
    state = fit_state(model, points[frames[0]], state)
    disp = []
    for f in frames[1:]:
        vox, part = voxels_of(sm, mo, f)
        t, c = time.perf_counter(), time.process_time()
        lab = label_voxels(vox, model, state)
        times.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
        acc.append(float((lab.labels == part).mean()))
        disp.append(float(np.linalg.norm(points[f] - points[f - 1], axis=1).max()))
        state = fit_state(model, points[f], state)
    acc = np.array(acc)
    print(
        f"{label:28s} labels correct: mean {acc.mean():.1%}, min {acc.min():.1%} "
        f"over {len(acc)} frames (max part motion/frame {max(disp):.0f} mm); "
        f"label_voxels median {1e3 * np.median(times):.2f} ms (CPU {1e3 * np.median(cpu):.2f} ms)"
    )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames-per-clip", type=int, default=7)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--clip-frames", type=int, default=30)
    ap.add_argument("--skip-head", action="store_true", help="only the labeling clips")
    args = ap.parse_args()
    voxmocap.set_num_threads(args.threads)
    rng = np.random.default_rng(0)
    if not args.skip_head:
        head_sweep(args.frames_per_clip, rng)
    sm = synth.SubjectModel("adult_male")
    n = args.clip_frames
    for name, path in (("CMU 131_01 walk", "cmu_131_01_walk_startstop.bvh"),
                       ("CMU 60_10 salsa", "cmu_60_10_salsa_dance.bvh"),
                       ("CMU 01_01 jumps", "cmu_01_01_forward_jumps.bvh")):  # fmt: skip
        if not (BVH / path).is_file():
            print(f"{name}: {BVH / path} not found, skipped")
            continue
        mo = synth.retarget(synth.read_bvh(BVH / path), sm.spec, fps=10.0, frames=n)
        label_clip(name + " @10 Hz", sm, mo, list(range(mo.n_frames)))
    for name in ("run", "jumping_jack", "walk", "turn"):
        mo = synth.make_motion(name, sm, fps=10.0, frames=n)
        label_clip(f"studio {name} @10 Hz", sm, mo, list(range(mo.n_frames)))


if __name__ == "__main__":
    main()
