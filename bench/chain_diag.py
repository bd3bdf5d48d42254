"""Per frame, what the chain re-aiming (``OccupancyGrid.label_by_chains``) does to the arms
on a synthetic sequence with ground-truth labels: the predicted and re-aimed upper-arm
directions against the true ones, how many true torso voxels the upper arms take, and (with
``--verbose``) what the voxels they take truly are and which head crust the search chose.

    PYTHONPATH=python python -c "from voxmocap.synth import make_sequence; \\
        make_sequence('/tmp/seq/jj', motion='jumping_jack', frames=60, noise='mild', labels=True)"
    PYTHONPATH=python python bench/chain_diag.py /tmp/seq/jj [--min-stolen 50]
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from voxmocap import _core
from voxmocap.body import POINT_NAMES
from voxmocap.config import default_config
from voxmocap.sequence import Sequence
from voxmocap.synth import label_points
from voxmocap.tracker import Tracker

# (name, upper-arm row in the chain call, upper part label, shoulder, elbow) Table 2 indices.
ARMS = (("arm_l", 0, 2, 11, 15), ("arm_r", 2, 3, 12, 16))


def _angle(a: np.ndarray, b: np.ndarray) -> float:
    c = np.dot(a, b) / (np.linalg.norm(a) * np.linalg.norm(b))
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("sequence")
    ap.add_argument("--min-stolen", type=int, default=50)
    ap.add_argument("--verbose", action="store_true")
    ap.add_argument("--true-dims", action="store_true", help="skip acquisition (true body)")
    args = ap.parse_args()
    seq = Sequence(args.sequence)
    gt = np.genfromtxt(f"{args.sequence}/groundtruth/joints.csv", delimiter=",", names=True)
    body = json.load(open(f"{args.sequence}/groundtruth/body.json"))
    dims = body["parts"] if args.true_dims else None
    tracker = Tracker(seq.cameras, default_config(), volume=seq.volume, dimensions=dims)
    calls: list[dict] = []
    original = _core.OccupancyGrid.label_by_chains

    def record(self, labels, keep, starts, ends, *rest, **kw):
        before = (starts.copy(), ends.copy())
        out = original(self, labels, keep, starts, ends, *rest, **kw)
        calls.append({"pred": before, "aimed": out, "centers": np.asarray(self.centers)})
        return out

    _core.OccupancyGrid.label_by_chains = record
    heads: list[tuple] = []
    original_heads = _core.OccupancyGrid.find_head_candidates

    def record_heads(self, *a):
        out = original_heads(self, *a)
        if len(a) > 5:  # the tracking search near the predicted head (labeling.find_head)
            heads.append((np.asarray(a[5], float), out))
        return out

    _core.OccupancyGrid.find_head_candidates = record_heads
    total = 0
    for f in range(len(gt)):
        calls.clear()
        heads.clear()
        r = tracker.process(seq.masks(f))
        if r.labels is None or not calls:
            continue
        truth = np.stack([[gt[f"{p}_{a}"][f] for a in "xyz"] for p in POINT_NAMES])
        z = np.load(f"{args.sequence}/groundtruth/labels/{f:06d}.npz")
        true = label_points(z["primitives"], z["primitive_part"], r.voxels.centers).astype(int)
        lab = r.labels.labels
        c = calls[-1]
        for name, row, part, sh, el in ARMS:
            stolen = int(np.sum((true == 0) & (lab == part)))
            total += stolen
            if stolen < args.min_stolen:
                continue
            t_dir = truth[el] - truth[sh]
            p_dir = c["pred"][1][row] - c["pred"][0][row]
            a_dir = c["aimed"][1][row] - c["aimed"][0][row]
            # How deep the re-aimed elbow is inside the fitted torso (the last part).
            print(
                f"frame {f:2d} {name}: {stolen:4d} torso voxels taken; upper arm off the truth "
                f"predicted {_angle(p_dir, t_dir):5.1f}°, re-aimed {_angle(a_dir, t_dir):5.1f}°, "
                f"turn {_angle(p_dir, a_dir):5.1f}°; true arm voxels {int(np.sum(true == part))}, "
                f"labeled {int(np.sum(lab == part))} (true parts: "
                f"{np.bincount(true[lab == part] + 1, minlength=11)[1:].tolist()})"
            )
            if args.verbose:
                head_row = np.bincount(lab[true == 1] + 1, minlength=12)
                print(
                    f"   true head voxels by label (-1, 0, 1, ...): {head_row[:5].tolist()} "
                    f"status {r.status}; labeled head is true "
                    f"{np.bincount(true[lab == 1] + 1, minlength=11)[1:].tolist()}"
                )
                for key in ("pred", "aimed"):
                    print(f"   {key} starts {np.round(c[key][0][[row, row + 1, -1]], 0).tolist()}")
                    print(f"   {key} ends   {np.round(c[key][1][[row, row + 1, -1]], 0).tolist()}")
                if heads:
                    center, cands = heads[-1]
                    th = truth[POINT_NAMES.index("head")]
                    print(f"   predicted head {np.linalg.norm(center - th):.0f} mm off; candidates")
                    for k in cands:
                        kc = np.asarray(k.center)
                        print(
                            f"     score {k.score:.3f} at {np.linalg.norm(kc - center):4.0f} mm "
                            f"from the predicted head, {np.linalg.norm(kc - th):4.0f} from the true"
                        )
                print(
                    f"   truth shoulder/elbow/hand {np.round(truth[[sh, el, el + 2]], 0).tolist()}"
                )
    print(f"true torso voxels labeled upper arm, all frames: {total}")


if __name__ == "__main__":
    main()
