"""The model check (voxmocap.model_check) on fixed bodies, right and wrong, over many sequences.

    PYTHONPATH=python python bench/model_check_sweep.py SEQUENCE... [--models M;M;...]
        [--config FILE.toml] [--frames 13] [--variant NAME:KEY=VALUE,...]

Tracks each sequence's first frames with each body of ``--models`` (``bench/model_check_diag.py``
``--model`` syntax: 'truth', 'truth*1.1', 'truth,lower_arm+80', ...), measures every tracked
frame's ``limb_outside`` and judges the first ``acquisition.check_frames`` of them with the
configuration's check and with each ``--variant`` (keys of ``voxmocap.model_check.ModelCheck``:
``one_side=0`` is session 11's check). Prints one line per sequence and body, then per check how
many true bodies ('truth') fail and how many wrong ones are caught.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

_MODELS = (
    "truth;truth,lower_arm+80;truth,lower_arm+50,upper_arm+50;truth,calf+80;"
    "truth,thigh+60,calf+40;truth,upper_arm+80;truth,lower_arm+120;truth,calf+120;"
    "truth,upper_arm+64,lower_arm+90;truth*1.1;truth*1.17"
)


def main(argv: list[str] | None = None) -> int:
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from model_check_diag import fixed_dimensions
    from voxmocap.config import default_config, load_config
    from voxmocap.model_check import ModelCheck, limb_outside
    from voxmocap.sequence import Sequence
    from voxmocap.tracker import Tracker

    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("sequences", type=Path, nargs="+")
    p.add_argument("--models", default=_MODELS, help="';'-separated bodies (default: %(default)s)")
    p.add_argument("--config", type=Path)
    p.add_argument("--frames", type=int, default=13, help="frames tracked per run")
    p.add_argument(
        "--variant",
        action="append",
        default=[],
        help="NAME:KEY=VALUE,... a check with these ModelCheck arguments changed",
    )
    args = p.parse_args(argv)
    config = load_config(args.config) if args.config else default_config()
    a = config.acquisition
    base = {
        "frames": a.check_frames,
        "max_outside": a.check_outside,
        "other_side": a.check_other_side,
        "one_side": a.check_one_side,
        "one_side_frames": a.check_one_side_frames,
    }
    checks = {"configured": base}
    for v in args.variant or ["session 11:one_side=0"]:
        name, _, kv = v.partition(":")
        changed = dict(base)
        for item in kv.split(","):
            key, _, value = item.partition("=")
            changed[key.strip()] = float(value)
        checks[name] = changed
    tally = {name: {"truth": [0, 0], "wrong": [0, 0]} for name in checks}
    for path in args.sequences:
        seq = Sequence(path)
        for spec in args.models.split(";"):
            dims = fixed_dimensions(path, spec)
            tracker = Tracker(
                seq.cameras, config, volume=config.carve.volume or seq.volume, dimensions=dims
            )
            values = []
            for f in range(min(args.frames, seq.n_frames)):
                r = tracker.process(seq.masks(f), frame=f)
                if r.status == "tracking" and r.joints is not None and r.voxels is not None:
                    values.append(limb_outside(r.voxels.centers, r.voxels.voxel_size, r.joints))
            line = f"{path.parent.name if path.name == 'sequence' else path.name:22s} {spec:34s}"
            kind = "truth" if spec == "truth" else "wrong"
            for name, kw in checks.items():
                check = ModelCheck(**{k: (int(v) if k == "frames" else v) for k, v in kw.items()})
                check.restore([v.tolist() for v in values[: check.frames]])
                verdict = check.result()
                tally[name][kind][0] += not verdict.ok
                tally[name][kind][1] += 1
                line += f"  {name}: {'ok  ' if verdict.ok else 'FAIL'} {verdict.worst:12s}"
            med = np.median(np.asarray(values[: a.check_frames]), axis=0) if values else []
            print(line + "  medians " + " ".join(f"{m:.2f}" for m in med), flush=True)
    for name, t in tally.items():
        print(
            f"{name}: true bodies failed {t['truth'][0]} of {t['truth'][1]}, "
            f"wrong bodies caught {t['wrong'][0]} of {t['wrong'][1]}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
