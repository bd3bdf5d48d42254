"""The paper's precision measure (Sec. 8.2) of the ground truth itself, per motion and seed.

The measure takes a Savitzky-Golay fit (M = 3 over 2n + 1 = 15 frames) as the reference curve
of each joint angle; a perfect tracker scores what the true angles score, so a motion whose
true angles are not smooth over 1.5 s at 10 Hz (a run's legs, a jumping jack's arms) cannot
reach the 4° criterion however good the tracking. No rendering: the studio's motions are
sampled as ``voxmocap synth`` samples them (same subject, fps, frames and seed).

    PYTHONPATH=python python bench/truth_precision.py [--frames 60] [--seeds 0,1,2,3]

Procedural motions: the mean over θ1…θ16 (groundtruth/state.csv's angles) and without the
upper-arm twists θ7, θ8. BVH clips (the shared CMU clips) have no true θ: the four elbow and
knee flexions measured between the true joints (``evaluate.flexion_from_points``), the same
four the evaluation reports for a run on them. The BVH clips do not depend on the seed (the
seed shifts only the procedural motions' phase). All frames are used; a run's report scores
the truth on its tracked frames only (the acquisition's first frames left out), within
0.1-0.3° of these.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from accuracy import CLIPS, SHARED_BVH  # noqa: E402


def truth_precision(motion: str, frames: int, seed: int) -> dict[str, float]:
    """{"all": mean over the angles, "without_twist": θ7, θ8 left out (NaN for a BVH clip)}
    of the true motion (degrees)."""
    from voxmocap.body import POINT_NAMES
    from voxmocap.evaluate import flexion_from_points, precision
    from voxmocap.synth.studio import SubjectModel, load_motion

    subject = SubjectModel("adult_male")  # make_sequence's defaults
    mot = load_motion(motion, subject, 10.0, frames, seed)
    if mot.states is not None:
        p = precision(np.degrees(mot.states[:, 7:]))
        return {"all": p["mean"], "without_twist": p["mean_without"]["theta7,theta8"]}
    flex = flexion_from_points(subject.points(mot), POINT_NAMES)
    p = precision(np.concatenate([flex["elbows"], flex["knees"]], axis=1))
    return {"all": p["mean"], "without_twist": float("nan")}


def main(argv: list[str] | None = None) -> int:
    from voxmocap.synth import MOTIONS

    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--frames", type=int, default=60)
    p.add_argument("--seeds", default="0,1,2,3")
    args = p.parse_args(argv)
    seeds = [int(s) for s in args.seeds.split(",")]
    motions = {m: m for m in MOTIONS}
    for name, file in CLIPS.items():
        if (SHARED_BVH / file).is_file():
            motions[name] = str(SHARED_BVH / file)
    cols = " | ".join(f"seed {s}" for s in seeds)
    print(f"| motion | angles | {cols} | mean | without θ7, θ8 (mean) |")
    print("|---|---|" + "---|" * (len(seeds) + 2))
    for name, motion in motions.items():
        rows = [truth_precision(motion, args.frames, s) for s in seeds]
        vals = [r["all"] for r in rows]
        wo = np.mean([r["without_twist"] for r in rows])
        kind = "θ1…θ16" if np.isfinite(wo) else "4 flexions (joints)"
        print(
            f"| {name} | {kind} | "
            + " | ".join(f"{v:.1f}" for v in vals)
            + f" | {np.mean(vals):.1f} | {'' if not np.isfinite(wo) else f'{wo:.1f}'} |"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
