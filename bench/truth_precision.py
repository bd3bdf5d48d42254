"""The paper's precision measure (Sec. 8.2) of the ground truth itself, per motion and seed.

The measure takes a Savitzky-Golay fit (M = 3 over 2n + 1 = 15 frames) as the reference curve
of each joint angle; a perfect tracker scores what the true angles score, so a motion whose
true angles are not smooth over 1.5 s at 10 Hz (a run's legs, a jumping jack's arms) cannot
reach the 4° criterion however good the tracking. No rendering: the studio's motions are
sampled as ``voxmocap synth`` samples them (same subject, fps, frames and seed).

    PYTHONPATH=python python bench/truth_precision.py [--frames 60] [--seeds 0,1,2,3]

Procedural motions: the mean over their true θ1…θ16 (groundtruth/state.csv's angles), and
without the upper-arm twists θ7, θ8. The BVH clips (the shared CMU clips) have no true θ: the
body model's least-squares fit to the true joints stands for them (what a tracker that found
the model's best pose in every frame would output; the clip's bending spine and shoulders
leave a residual, printed), and the four elbow and knee flexions measured between the true
joints (``evaluate.flexion_from_points``, which the evaluation also reports for a run on a
clip) need no model. The BVH clips do not depend on the seed (the seed shifts only the
procedural motions' phase). All frames are used; a run's report scores the truth on its
tracked frames only (the acquisition's first frames left out).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from accuracy import CLIPS, SHARED_BVH  # noqa: E402


def model_fit(model, points: np.ndarray) -> tuple[np.ndarray, float]:
    """The body model's least-squares fit to true points, frame by frame: (F, 23) states and
    the mean point residual (mm).

    The iterated EKF with 1 mm points, no gate and a prior of 10 mm / 10 rad (it does not
    count) started from the previous frame's fit; the first frame from the best of eight
    headings. On a procedural motion it gives back the true angles (within 0.05°).
    """
    from scipy.spatial.transform import Rotation

    from voxmocap import PoseFilter
    from voxmocap.body import make_state

    flt = PoseFilter(model, measurement_sigma=1.0, gate=None, max_iterations=50)

    def fit(z, x):
        flt.reset(x, np.full(22, 10.0))
        flt.update(z)
        return flt.state, float(np.linalg.norm(model.points(flt.state) - z, axis=1).mean())

    starts = [
        make_state(points[0, 0], Rotation.from_euler("z", yaw).as_matrix(), np.zeros(16))
        for yaw in np.radians(np.arange(0.0, 360.0, 45.0))
    ]
    x = min((fit(points[0], s) for s in starts), key=lambda r: r[1])[0]
    states, residual = [], []
    for z in points:
        x, r = fit(z, x)
        states.append(x)
        residual.append(r)
    return np.array(states), float(np.mean(residual))


def truth_precision(motion: str, frames: int, seed: int) -> dict[str, float]:
    """The Sec. 8.2 precision (degrees) of the true motion: ``all`` (θ1…θ16),
    ``without_twist`` (θ7, θ8 left out), ``flexion`` (the four elbow and knee flexions
    measured between the true joints) and ``residual`` (mm: for a BVH clip, which has no true
    θ, θ is the body model's fit to the true joints, :func:`model_fit`; 0 for a procedural
    motion, whose θ are the truth's own)."""
    from voxmocap import BodyModel
    from voxmocap.body import POINT_NAMES
    from voxmocap.evaluate import flexion_from_points, precision
    from voxmocap.synth.studio import SubjectModel, load_motion

    subject = SubjectModel("adult_male")  # make_sequence's defaults
    mot = load_motion(motion, subject, 10.0, frames, seed)
    points = subject.points(mot)
    if mot.states is not None:
        states, residual = mot.states, 0.0
    else:
        states, residual = model_fit(BodyModel(subject.dimensions), points)
    p = precision(np.degrees(states[:, 7:]))
    flex = flexion_from_points(points, POINT_NAMES)
    pf = precision(np.concatenate([flex["elbows"], flex["knees"]], axis=1))
    return {
        "all": p["mean"],
        "without_twist": p["mean_without"]["theta7,theta8"],
        "flexion": pf["mean"],
        "residual": residual,
    }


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
    print(
        f"| motion | θ | {cols} | mean | without θ7, θ8 | the four flexions (joints) "
        "| fit residual mm |"
    )
    print("|---|---|" + "---|" * (len(seeds) + 4))
    for name, motion in motions.items():
        rows = [truth_precision(motion, args.frames, s) for s in seeds]
        vals = [r["all"] for r in rows]
        kind = "model fit" if rows[0]["residual"] > 0 else "true"
        print(
            f"| {name} | {kind} | "
            + " | ".join(f"{v:.1f}" for v in vals)
            + f" | {np.mean(vals):.1f} | {np.mean([r['without_twist'] for r in rows]):.1f}"
            f" | {np.mean([r['flexion'] for r in rows]):.1f}"
            f" | {np.mean([r['residual'] for r in rows]):.1f} |"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
