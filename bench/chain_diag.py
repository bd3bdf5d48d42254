"""Per frame, what the chain re-aiming (``OccupancyGrid.label_by_chains``) does to the arms
on a synthetic sequence with ground-truth labels: the predicted and re-aimed upper-arm
directions against the true ones, how many true torso voxels the upper arms take, and (with
``--verbose``) what the voxels they take truly are and which head crust the search chose.
``--heads`` prints, for every tracked frame, where the predicted head was against the true
one (along the predicted torso axis and beside it) and which candidate crust the head search
chose (its true part, its distance from the true head) against the one nearest the truth.

    PYTHONPATH=python python -c "from voxmocap.synth import make_sequence; \\
        make_sequence('/tmp/seq/jj', motion='jumping_jack', frames=60, noise='mild', labels=True)"
    PYTHONPATH=python python bench/chain_diag.py /tmp/seq/jj [--min-stolen 50]
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from voxmocap import _core
from voxmocap import labeling as labeling_module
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


def _print_head_choice(f, status, true_head, searched, chosen, z) -> None:
    """One line: the first labeling pass's head search in frame f."""
    (center, cands), (_, up, pick) = searched, chosen
    if not cands:
        return
    c = np.array([np.asarray(k.center) for k in cands])
    part = label_points(z["primitives"], z["primitive_part"], c)
    off = center - true_head
    along = float(off @ up)
    beside = float(np.sqrt(max(off @ off - along * along, 0.0)))
    dist = np.linalg.norm(c - true_head, axis=1)
    i = int(np.argmin(np.linalg.norm(c - pick, axis=1)))
    j = int(np.argmin(dist))
    other = "" if i == j else f", nearest part {part[j]} ({cands[j].score:.2f}) {dist[j]:4.0f} mm"
    print(
        f"frame {f:2d} {status}: predicted head {along:+5.0f} along the torso axis, "
        f"{beside:4.0f} beside; chose part {part[i]} ({cands[i].score:.2f}) {dist[i]:4.0f} mm "
        f"from the true head{other}"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("sequence")
    ap.add_argument("--min-stolen", type=int, default=50)
    ap.add_argument("--verbose", action="store_true")
    ap.add_argument("--true-dims", action="store_true", help="skip acquisition (true body)")
    ap.add_argument("--heads", action="store_true", help="the head search's choice per frame")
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
    chosen: list[tuple] = []  # (predicted head, predicted torso axis, chosen crust centre)
    original_find_head = labeling_module.find_head

    def record_find_head(grid, labels, crust, outer, center=None, *a, **kw):
        out = original_find_head(grid, labels, crust, outer, center, *a, **kw)
        up = a[3] if len(a) > 3 else kw.get("up")
        if center is not None and up is not None and out[0].found:
            chosen.append((np.asarray(center, float), np.asarray(up), np.asarray(out[0].center)))
        return out

    labeling_module.find_head = record_find_head
    total = 0
    for f in range(len(gt)):
        calls.clear()
        heads.clear()
        chosen.clear()
        r = tracker.process(seq.masks(f))
        if r.labels is None or not calls:
            continue
        truth = np.stack([[gt[f"{p}_{a}"][f] for a in "xyz"] for p in POINT_NAMES])
        z = np.load(f"{args.sequence}/groundtruth/labels/{f:06d}.npz")
        if args.heads and heads and chosen:
            _print_head_choice(
                f, r.status, truth[POINT_NAMES.index("head")], heads[0], chosen[0], z
            )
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
