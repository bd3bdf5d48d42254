"""Per frame, the acquisition-to-tracking handover on a synthetic sequence: the status, the
torso centre's error and the angle of the torso axis (torso to neck) from the true one for
the prediction, the labeled torso and the fit, whether the prediction was re-centred on the
labeled torso, and the mean joint error of the frame.

    PYTHONPATH=python python bench/handover_diag.py SEQ [--input images] [--frames 20]
        [--config FILE]

Columns: ``pred`` / ``lab`` / ``fit`` torso centre error mm and the angle (deg) between its
torso axis and the true one (``up``), ``rc`` r: the prediction re-centred, x: refused (the
labeled torso turned against the prediction), -: not needed; ``joints`` mean error of the 23
points (mm). Colour sequences (``--input images``) are segmented as ``voxmocap run`` does.
"""

from __future__ import annotations

import argparse

import numpy as np

from voxmocap.body import POINT_NAMES, axis_angle_to_rotation
from voxmocap.config import default_config, load_config
from voxmocap.outputs import read_joints
from voxmocap.runner import _Input
from voxmocap.sequence import Sequence
from voxmocap.tracker import Tracker

_TORSO, _NECK = POINT_NAMES.index("torso"), POINT_NAMES.index("neck")


def _up(x: np.ndarray) -> np.ndarray:
    return axis_angle_to_rotation(x[3:6], x[6])[:, 2]


def _angle(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip(np.dot(a, b), -1.0, 1.0))))


def _cell(x: np.ndarray | None, truth: np.ndarray) -> str:
    """Torso centre error mm / torso axis angle deg of state ``x`` against the true points."""
    if x is None:
        return "     -    "
    up = truth[_NECK] - truth[_TORSO]
    turn = _angle(_up(x), up / np.linalg.norm(up))
    return f"{np.linalg.norm(x[:3] - truth[_TORSO]):5.0f}/{turn:4.0f}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("sequence")
    ap.add_argument("--input", default="auto", help="auto, silhouettes or images")
    ap.add_argument("--frames", type=int, default=20)
    ap.add_argument("--config", help="a run configuration (TOML)")
    args = ap.parse_args()
    seq = Sequence(args.sequence)
    _, _, gt = read_joints(f"{args.sequence}/groundtruth/joints.csv")
    cfg = load_config(args.config) if args.config else default_config()
    source = _Input(seq, cfg, args.input)
    tracker = Tracker(seq.cameras, cfg, volume=seq.volume, background=source.background)
    seen: dict = {}
    recenter = Tracker._recenter

    def record(self, flt, predicted, labeled, prior, *args):
        out, labels = recenter(self, flt, predicted, labeled, prior, *args)
        seen.update(predicted=np.array(predicted), labeled=labeled.state, out=np.array(out))
        return out, labels

    Tracker._recenter = record
    print(" f status     pred mm/up  lab mm/up   fit mm/up  rc joints")
    for f in range(min(args.frames, len(gt))):
        seen.clear()
        r = tracker.process(source.read(source.frames[f]))
        truth = gt[f]

        joints = "-"
        if r.joints is not None:
            joints = f"{np.mean(np.linalg.norm(r.joints - truth, axis=1)):.0f}"
        rc = "  "
        if "predicted" in seen:
            moved = not np.array_equal(seen["out"], seen["predicted"])
            far = seen["labeled"] is not None and (
                np.linalg.norm(seen["labeled"][:3] - seen["predicted"][:3])
                > cfg.tracking.recenter_distance
            )
            rc = " r" if moved else " x" if far else " -"
        print(
            f"{f:2d} {r.status:10s} {_cell(seen.get('predicted'), truth)}  "
            f"{_cell(seen.get('labeled'), truth)}  {_cell(r.state, truth)} {rc} {joints} "
            f"{r.reason or ''}"
        )
    source.close()


if __name__ == "__main__":
    main()
