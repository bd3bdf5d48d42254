"""CPU time per frame of the streaming Tracker on one thread: a load-robust companion to
pipeline_bench.py (on a shared machine wall-clock frames/s measure the contention more than
the code; one thread's CPU time is much less affected).

    PYTHONPATH=python python bench/tracker_cpu.py --seq DIR [--frames 40] [--config FILE]
        [--repeats 4]

The tracker's stage timers are pointed at ``time.process_time``; each frame's figures are the
minimum over the repeats (a fresh Tracker each time, so every repeat tracks the same way);
numpy's BLAS runs on one thread too.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

# BLAS helper threads would add their CPU time to this process's: one thread for everything.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seq", type=Path, required=True, help="an rgb sequence folder")
    parser.add_argument("--frames", type=int, default=40)
    parser.add_argument("--config", type=Path, help="a run configuration (TOML)")
    parser.add_argument("--repeats", type=int, default=4)
    args = parser.parse_args(argv)

    import voxmocap
    import voxmocap.tracker as tracker_module
    from voxmocap.config import load_config
    from voxmocap.segment import BackgroundModel
    from voxmocap.sequence import Sequence
    from voxmocap.video import MultiCameraReader, background_source, raw_sources, read_background

    voxmocap.set_num_threads(1)
    tracker_module.time.perf_counter = time.process_time  # the stage timers read CPU time
    seq = Sequence(args.seq)
    cams, names = seq.cameras, seq.camera_names
    sizes = [(c.width, c.height) for c in cams]
    with MultiCameraReader(raw_sources(args.seq, names, kind="images"), sizes=sizes) as reader:
        frames = [reader.read(k) for k in range(min(args.frames, reader.n_frames))]
    config = load_config(args.config)
    seg = config.segment
    backgrounds = []
    for cam, size in zip(names, sizes, strict=True):
        with background_source(args.seq, cam) as src:
            backgrounds.append(
                BackgroundModel.fit(
                    read_background(src, seg.background_frames, size),
                    seg.detection_rate,
                    alpha_max=seg.alpha_max,
                    window=seg.window,
                )
            )
    n = len(frames)
    total = np.full(n, np.inf)
    stages: dict[str, np.ndarray] = {}
    statuses = []
    for _ in range(args.repeats):
        tracker = voxmocap.Tracker(cams, config, volume=seq.volume, background=backgrounds)
        statuses = []
        for k, imgs in enumerate(frames):
            t0 = time.process_time()
            r = tracker.process(imgs, frame=k)
            total[k] = min(total[k], time.process_time() - t0)
            statuses.append(r.status)
            for s, v in r.timings_ms.items():
                a = stages.setdefault(s, np.full(n, np.inf))
                a[k] = min(a[k], v)
    acquiring = np.array([s == "acquiring" for s in statuses])
    print(
        f"{len(cams)} cameras, {n} frames ({acquiring.sum()} acquiring), 1 thread, CPU time, "
        f"minimum of {args.repeats} per frame"
    )
    print(
        f"Tracker.process: {1e3 * total.mean():.1f} ms per frame ({1 / total.mean():.1f} "
        f"frames/s on one core); acquiring frames {1e3 * total[acquiring].mean():.1f} ms, "
        f"tracking {1e3 * total[~acquiring].mean():.1f} ms"
    )
    for s, v in stages.items():
        ran = np.isfinite(v)
        print(f"  {s:<12} {v[ran].sum() / n:6.2f} ms per frame (ran in {ran.sum()} frames)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
