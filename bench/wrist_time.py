"""Time voxmocap.wrist.fit_wrists per tracked frame of a sequence (default: a studio CMU walk).

    PYTHONPATH=python python bench/wrist_time.py SEQ [--frames 25] [--repeat 20]

Tracks the first frames with the defaults and times both wrists' fit on each tracked frame
(mean of ``--repeat`` calls), printing the median, minimum and maximum in ms.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from voxmocap import Tracker
from voxmocap.sequence import Sequence
from voxmocap.wrist import fit_wrists


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("seq", help="a sequence folder (e.g. one made by voxmocap synth)")
    ap.add_argument("--frames", type=int, default=25)
    ap.add_argument("--repeat", type=int, default=20)
    args = ap.parse_args()
    seq = Sequence(args.seq)
    tracker = Tracker(seq.cameras)
    times = []
    for i in range(min(args.frames, seq.n_frames)):
        r = tracker.process(seq.masks(i), frame=i)
        if r.status != "tracking":
            continue
        t0 = time.perf_counter()
        for _ in range(args.repeat):
            fit_wrists(
                tracker.model, r.joints, r.voxels.centers, r.labels.labels, r.voxels.voxel_size
            )
        times.append((time.perf_counter() - t0) / args.repeat * 1000.0)
    if not times:
        raise SystemExit("no tracked frame")
    print(
        f"fit_wrists: median {np.median(times):.2f} ms, min {min(times):.2f}, "
        f"max {max(times):.2f} over {len(times)} tracked frames"
    )


if __name__ == "__main__":
    main()
