"""Per frame, how the limb search's voxel score judges the tracked arms against the true ones
on a synthetic sequence: whether any search could recover a wrong arm from the voxels.

    PYTHONPATH=python python -c "from voxmocap.synth import make_sequence; \\
        make_sequence('/tmp/seq/cw3', motion='../shared/data/bvh/cmu_131_01_walk_startstop.bvh', \\
        frames=60, noise='mild', seed=3)"
    PYTHONPATH=python python bench/arm_score_diag.py /tmp/seq/cw3 --frames 3,4,28,29 [--arm r]
        [--config FILE]

(A studio sequence must be made with the bench's frame count: the clip is centred on the span
it covers, so 40 frames are not the first 40 of 60.) For each frame asked for and each arm,
when the tracker's ``_search_limbs`` runs: the fitted arm's score (``limb_score`` with the
search's parameters) and forearm support (``lower_part_support``), its fingertip error, the
prediction's and the measurement's fingertip errors (``-``: not measured) and which of the
arm's points the first fit used; then the true arm (its angles fitted to the true elbow and
fingertips, the rest of the fitted pose kept) scored the same way, with how far that fit
lies from the true points; and along the true lower arm how many axis samples (every half
voxel) have no voxel near, on the elbow-fingertips chord against the path through the true
wrist (``groundtruth/wrists.csv``), with the wrist's distance off that chord. Every
``search_limb`` call is shown with its stay weight, score, start score and the found arm's
errors and support; and the tracker's debug messages of the search.
"""

from __future__ import annotations

import argparse
import logging
from types import SimpleNamespace

import numpy as np

from voxmocap.body import POINT_NAMES
from voxmocap.config import default_config, load_config
from voxmocap.limb_search import LIMB_ANGLES, VoxelEvidence, limb_score, lower_part_support
from voxmocap.sequence import Sequence
from voxmocap.tracker import Tracker, _arm_search_params


def _empty_samples(evidence: VoxelEvidence, path: list[np.ndarray]) -> tuple[int, int]:
    """(samples with no voxel near, samples) every half voxel along the polyline ``path``."""
    near = evidence.near
    empty = total = 0
    for a, b in zip(path[:-1], path[1:], strict=True):
        n = max(int(np.linalg.norm(b - a) / (0.5 * evidence.voxel_size)), 1)
        for t in np.linspace(0.0, 1.0, n + 1):
            q = a + t * (b - a)
            i = np.floor((q - evidence.corner) / evidence.voxel_size).astype(int) - evidence.lo
            inside = bool(np.all(i >= 0) and np.all(i < np.array(near.shape)))
            empty += int(not inside or near[tuple(i)] == 0)
            total += 1
    return empty, total


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("sequence")
    ap.add_argument("--frames", required=True, help="comma-separated frames to report")
    ap.add_argument("--arm", choices=("l", "r", "both"), default="both")
    ap.add_argument("--config", help="a run configuration (TOML)")
    args = ap.parse_args()
    frames = {int(f) for f in args.frames.split(",")}
    arms = ("arm_l", "arm_r") if args.arm == "both" else (f"arm_{args.arm}",)
    seq = Sequence(args.sequence)
    gt = np.genfromtxt(f"{args.sequence}/groundtruth/joints.csv", delimiter=",", names=True)
    try:
        wrists = np.genfromtxt(f"{args.sequence}/groundtruth/wrists.csv", delimiter=",", names=True)
    except OSError:
        wrists = None
    cfg = load_config(args.config) if args.config else default_config()
    tracker = Tracker(seq.cameras, cfg, volume=seq.volume)
    now = {"frame": -1}

    def truth(f: int) -> np.ndarray:
        return np.stack([[gt[f"{p}_{a}"][f] for a in "xyz"] for p in POINT_NAMES])

    search = Tracker._search_limbs

    def report(self, voxels, labeled, update, fitted, prior_mean, prior):
        f = now["frame"]
        if f not in frames:
            return search(self, voxels, labeled, update, fitted, prior_mean, prior)
        ev = VoxelEvidence.of(voxels)
        params = _arm_search_params(self.config.tracking)
        true = truth(f)
        for limb in arms:
            upper, lower, _, middle, end, up_a, lo_a = LIMB_ANGLES[limb]
            idx = 7 + np.array(up_a + lo_a)
            pts = np.array(labeled.points, dtype=float, copy=True)
            pts[[middle, end]] = true[[middle, end]]
            valid = np.zeros(len(pts), bool)
            valid[[middle, end]] = True
            state = fitted.copy()
            state[idx] = self._fit_limb_to(
                SimpleNamespace(points=pts, valid=valid), fitted, [middle, end], idx
            )[idx]
            P, F = self.model.points(state), self.model.points(fitted)
            pred = self.model.points(prior_mean)
            meas = (
                f"{np.linalg.norm(labeled.points[end] - true[end]):.0f}"
                if labeled.valid[end]
                else "-"
            )
            used = "".join("u" if u else "." for u in update.used[[upper, lower, middle, end]])
            score = limb_score(ev, self.model, fitted, limb, params)
            print(
                f"{f:2d} {limb} fitted: score {score:4.0f}"
                f" support {lower_part_support(ev, self.model, fitted, limb, params):.2f} tip "
                f"{np.linalg.norm(F[end] - true[end]):3.0f} | predicted tip "
                f"{np.linalg.norm(pred[end] - true[end]):3.0f}, measured {meas}, used {used} | "
                f"true arm: score {limb_score(ev, self.model, state, limb, params):4.0f} support "
                f"{lower_part_support(ev, self.model, state, limb, params):.2f} (fit off: elbow "
                f"{np.linalg.norm(P[middle] - true[middle]):.0f}, tip "
                f"{np.linalg.norm(P[end] - true[end]):.0f})"
            )
            if wrists is not None:
                side = limb[-1]
                w = np.array([wrists[f"wrist_{side}_{a}"][f] for a in "xyz"])
                chord = true[middle] + 0.6 * (true[end] - true[middle])
                e_chord = _empty_samples(ev, [true[middle], true[end]])
                e_wrist = _empty_samples(ev, [true[middle], w, true[end]])
                print(
                    f"   true lower arm: empty samples on the chord {e_chord[0]}/{e_chord[1]}, "
                    f"through the true wrist {e_wrist[0]}/{e_wrist[1]}; the wrist "
                    f"{np.linalg.norm(w - chord):.0f} mm off the chord"
                )
        logging.getLogger("voxmocap").setLevel(logging.DEBUG)
        try:
            out = search(self, voxels, labeled, update, fitted, prior_mean, prior)
        finally:
            logging.getLogger("voxmocap").setLevel(logging.WARNING)
        return out

    import voxmocap.limb_search as ls

    grid_search = ls.search_limb

    def searched(evidence, model, state, limb, params=None, candidates=()):
        out = grid_search(evidence, model, state, limb, params, candidates=candidates)
        f = now["frame"]
        if f in frames and limb in arms:
            true = truth(f)
            _, _, _, middle, end, *_ = LIMB_ANGLES[limb]
            P = model.points(out[0])
            print(
                f"   search {limb} (stay {params.stay_weight:g}, grid {params.grid}): score "
                f"{out[1]:.0f} from {out[2]:.0f}, elbow "
                f"{np.linalg.norm(P[middle] - true[middle]):.0f} tip "
                f"{np.linalg.norm(P[end] - true[end]):.0f} mm, support "
                f"{lower_part_support(evidence, model, out[0], limb, params):.2f}"
            )
        return out

    Tracker._search_limbs = report
    ls.search_limb = searched
    logging.basicConfig(level=logging.WARNING, format="   %(message)s")
    for f in range(max(frames) + 1):
        now["frame"] = f
        r = tracker.process(seq.masks(f))
        if f in frames and r.joints is not None:
            true = truth(f)
            errs = ", ".join(
                f"{limb} elbow {np.linalg.norm(r.joints[m] - true[m]):.0f} tip "
                f"{np.linalg.norm(r.joints[e] - true[e]):.0f}"
                for limb in arms
                for _, _, _, m, e, *_ in [LIMB_ANGLES[limb]]
            )
            print(f"{f:2d} {r.status}: {errs} mm")


if __name__ == "__main__":
    main()
