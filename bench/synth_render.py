"""Synthetic studio speed: exact silhouettes of 6 x 640x480 cameras per frame.

Times the C++ ray caster (``Renderer.masks``) on a walking subject with 1 thread (baseline)
and 2 threads, the posing in Python, and a whole ``make_sequence`` (silhouette PNGs written).

    PYTHONPATH=python python bench/synth_render.py [--frames 60]
"""

from __future__ import annotations

import argparse
import tempfile
import time

import numpy as np

import voxmocap
from voxmocap.synth import Renderer, SubjectModel, default_rig, make_motion, make_sequence


def _rate(fn, n):
    """Frames per second from the median frame time (robust to a busy shared machine)."""
    times = []
    for i in range(n):
        t = time.perf_counter()
        fn(i)
        times.append(time.perf_counter() - t)
    return 1.0 / float(np.median(times))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--cameras", type=int, default=6)
    args = ap.parse_args()

    cams = default_rig(args.cameras, (640, 480))
    t = time.perf_counter()
    renderer = Renderer(cams)
    setup = time.perf_counter() - t
    subject = SubjectModel("adult_male")
    motion = make_motion("walk", subject, fps=10.0, frames=args.frames)
    prims = [subject.primitives(motion, f) for f in range(motion.n_frames)]
    fg = np.mean([np.mean([(m > 0).mean() for m in renderer.masks(p)]) for p in prims[:10]])
    print(f"{args.cameras} cameras 640x480, {len(prims[0])} primitives, "
          f"subject covers {100 * fg:.1f} % of each image; ray setup {setup:.2f} s")  # fmt: skip
    rates = {}
    for threads in (1, 2):
        voxmocap.set_num_threads(threads)
        renderer.masks(prims[0])  # warm up
        rates[threads] = _rate(lambda i: renderer.masks(prims[i % len(prims)]), len(prims))
        print(f"  ray casting, {threads} thread(s): {rates[threads]:7.1f} frames/s")
    voxmocap.set_num_threads(0)
    print(f"  speed-up 2 threads / 1 thread: {rates[2] / rates[1]:.2f}x")
    pose = _rate(lambda i: subject.primitives(motion, i % motion.n_frames), len(prims))
    print(f"  posing the subject (Python): {pose:7.1f} frames/s")
    with tempfile.TemporaryDirectory() as tmp:
        t = time.perf_counter()
        make_sequence(tmp, motion="walk", cameras=args.cameras, frames=args.frames)
        dt = time.perf_counter() - t
    print(f"  make_sequence (silhouette PNGs + ground truth): {args.frames / dt:7.1f} frames/s")


if __name__ == "__main__":
    main()
