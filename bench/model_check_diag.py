"""What the acquired-model check (voxmocap.model_check) sees, frame by frame, on one sequence.

    PYTHONPATH=python python bench/model_check_diag.py SEQUENCE [--config FILE.toml]
        [--frames N]

Tracks the sequence's silhouettes with the configuration and prints, for each frame, its status,
every limb part's fraction outside the voxels (``limb_outside``; only tracked frames), each
arm's frames in a row scored below ``tracking.arm_lost_score`` (``*`` when that makes it lost),
each hand's and foot's error against the ground truth (mm, when the sequence has it) and the
acquisition history's checks.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np


def fixed_dimensions(sequence: Path, spec: str) -> dict:
    """The body of ``--model`` ``spec``: 'truth' (the sequence's groundtruth/body.json),
    'truth*F' (every size times F) or 'truth,PART+MM,...' (both PARTs' lengths changed)."""
    import json

    what, *changes = spec.split(",")
    what, _, factor = what.partition("*")
    if what != "truth":
        raise ValueError("--model: 'truth[*FACTOR]' or 'truth,PART+MM,...'")
    dims = json.loads((sequence / "groundtruth" / "body.json").read_text())["parts"]
    if factor:  # every size scaled (a body acquired that much too large or small)
        dims = {k: {q: v * float(factor) for q, v in d.items()} for k, d in dims.items()}
    for change in changes:
        part, mm = change.replace("-", "+-").split("+", 1)
        for s in ("_l", "_r") if part not in dims else ("",):
            dims[part + s]["length"] += float(mm)
    return dims


def main(argv: list[str] | None = None) -> int:
    from voxmocap.body import PART_NAMES, POINT_NAMES
    from voxmocap.config import default_config, load_config
    from voxmocap.model_check import _SEGMENTS, limb_outside
    from voxmocap.sequence import Sequence
    from voxmocap.tracker import Tracker

    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("sequence", type=Path)
    p.add_argument("--config", type=Path)
    p.add_argument("--frames", type=int, default=0, help="at most this many frames (0: all)")
    p.add_argument(
        "--model",
        help="track with fixed dimensions instead of acquiring them: 'truth' (the sequence's "
        "groundtruth/body.json), 'truth*1.17' (every size 17 %% larger) or 'truth,PART+MM,...' "
        "with PART a part name without its side "
        "(lower_arm+150: both lower arms 150 mm longer)",
    )
    p.add_argument("--check-frames", type=int, default=10, help="frames the summary judges")
    args = p.parse_args(argv)
    config = load_config(args.config) if args.config else default_config()
    seq = Sequence(args.sequence)
    truth = None
    gt = args.sequence / "groundtruth" / "joints.csv"
    if gt.is_file():
        from voxmocap.outputs import read_joints

        _, _, truth = read_joints(gt)
    ends = [POINT_NAMES.index(n) for n in ("fingertips_l", "fingertips_r", "foot_l", "foot_r")]
    dims = None
    if args.model:
        try:
            dims = fixed_dimensions(args.sequence, args.model)
        except ValueError as e:
            p.error(str(e))
    tracker = Tracker(
        seq.cameras, config, volume=config.carve.volume or seq.volume, dimensions=dims
    )
    tracked = []
    n = seq.n_frames if args.frames <= 0 else min(args.frames, seq.n_frames)
    names = [
        PART_NAMES[s[0]].replace("upper_arm", "ua").replace("lower_arm", "la") for s in _SEGMENTS
    ]
    print("frame status    " + " ".join(f"{c:>7}" for c in names) + "  bad(l,r)  hands/feet mm")
    seen = 0
    for f in range(n):
        r = tracker.process(seq.masks(f), frame=f)
        line = f"{f:5d} {r.status:9s}"
        if r.status == "tracking" and r.joints is not None and r.voxels is not None:
            out = limb_outside(r.voxels.centers, r.voxels.voxel_size, r.joints)
            line += " " + " ".join(f"{v:7.2f}" for v in out)
            tracked.append(out)
            bad = tracker._arm_bad_frames
            lost = config.tracking.arm_lost_frames
            line += "  " + ",".join(
                f"{bad[k]}{'*' if bad[k] >= lost else ''}" for k in ("arm_l", "arm_r")
            )
            if truth is not None and f < len(truth):
                err = np.linalg.norm(r.joints[ends] - truth[f][ends], axis=1)
                line += "  " + " ".join(f"{e:4.0f}" for e in err)
        if r.reason:
            line += f"  ({r.reason[:70]})"
        print(line)
        hist = tracker.acquisition_history
        while seen < len(hist):
            h = hist[seen]
            seen += 1
            if h.get("model_check"):
                c = h["model_check"]
                print(
                    f"      check at {c['frame']}: ok={c['ok']} worst={c['worst']} {c['outside']}"
                )
    if tracked:
        med = np.median(np.asarray(tracked[: args.check_frames]), axis=0)
        # the parts in _SEGMENTS order: ua_l la_l ua_r la_r thigh_l calf_l thigh_r calf_r
        sides = med.reshape(2, 2, 2)  # (arm/leg, side, upper/lower)
        both = sides.min(axis=1)
        print(
            f"first {min(len(tracked), args.check_frames)} tracked frames: worst part "
            f"{med.max():.3f} ({names[int(med.argmax())]}), worst of both sides "
            f"{both.max():.3f}"
        )
        # the verdict with the configuration's check, and with session 11's (check_one_side 0)
        from voxmocap.model_check import ModelCheck

        a = config.acquisition
        for label, one_side in (("configured", a.check_one_side), ("one_side 0", 0.0)):
            check = ModelCheck(
                args.check_frames, a.check_outside, a.check_other_side, one_side,
                a.check_one_side_frames,
            )  # fmt: skip
            check.restore([v.tolist() for v in tracked[: args.check_frames]])
            print(f"check ({label}): {check.result().message}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
