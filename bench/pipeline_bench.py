"""End-to-end throughput: ms per stage and frames per second from decoded frames.

Six 640x480 colour cameras, 25 mm voxels, a synthetic walk from the studio (``rgb=True``).
Frames are decoded into memory first, so the numbers are segmentation → carving → labeling →
EKF, without file reading. Each stage is timed on its own (the median over the frames), then
the streaming ``Tracker`` runs the whole loop and reports frames per second.

    PYTHONPATH=python python bench/pipeline_bench.py [--frames 30] [--seq DIR] [--threads N]
        [--config FILE]

Stages that are not available in the build (e.g. labeling before it lands) are reported as
such and the end-to-end figure is then not measured.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def _median_ms(fn, items) -> float:
    times = []
    for item in items:
        t0 = time.perf_counter()
        fn(item)
        times.append(1e3 * (time.perf_counter() - t0))
    return statistics.median(times)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--frames", type=int, default=30)
    parser.add_argument("--seq", type=Path, help="an existing rgb sequence (default: make one)")
    parser.add_argument("--threads", type=int, default=0, help="OpenMP threads (0: all)")
    parser.add_argument("--config", type=Path, help="a run configuration (TOML) for the Tracker")
    args = parser.parse_args(argv)

    import voxmocap
    from voxmocap.carving import Carver
    from voxmocap.outputs import read_csv
    from voxmocap.pose_filter import PoseFilter
    from voxmocap.segment import DEFAULT_CLEANUP, BackgroundModel, segment, segment_frames
    from voxmocap.sequence import Sequence
    from voxmocap.synth import make_sequence
    from voxmocap.video import MultiCameraReader, background_source, raw_sources, read_background

    voxmocap.set_num_threads(args.threads)
    tmp = None
    seq_path = args.seq
    if seq_path is None:
        tmp = tempfile.TemporaryDirectory(prefix="voxmocap-bench-")
        seq_path = Path(tmp.name) / "walk"
        t0 = time.perf_counter()
        make_sequence(seq_path, motion="walk", frames=args.frames, rgb=True, noise="mild")
        print(f"synthetic rgb sequence: {args.frames} frames in {time.perf_counter() - t0:.1f} s")
    seq = Sequence(seq_path)
    cams = seq.cameras
    names = seq.camera_names
    sizes = [(c.width, c.height) for c in cams]
    with MultiCameraReader(raw_sources(seq_path, names, kind="images"), sizes=sizes) as reader:
        n = min(args.frames, reader.n_frames)
        frames = [reader.read(k) for k in range(n)]
    from voxmocap.config import load_config

    cfg = load_config(args.config)  # segment.window: the neighbourhood chromaticity test
    backgrounds = []
    for cam, size in zip(names, sizes, strict=True):
        with background_source(seq_path, cam) as src:
            frames_bg = read_background(src, 100, size)
            backgrounds.append(
                BackgroundModel.fit(
                    frames_bg, alpha_max=cfg.segment.alpha_max, window=cfg.segment.window
                )
            )
    w, h = sizes[0]
    print(
        f"{len(cams)} cameras {w}x{h}, {n} frames, 25 mm voxels, "
        f"{voxmocap.get_num_threads()} threads"
    )

    results: dict[str, float] = {}
    # All cameras in one call into reused buffers, as the Tracker does; and camera by camera.
    out = [np.empty(b.shape, np.uint8) for b in backgrounds]
    workspace = voxmocap._core.SegmentWorkspace()
    results[f"segment ({len(cams)} cameras)"] = _median_ms(
        lambda imgs: segment_frames(imgs, backgrounds, out=out, workspace=workspace), frames
    )
    results["  one call per camera"] = _median_ms(
        lambda imgs: [
            segment(f, b, DEFAULT_CLEANUP) for f, b in zip(imgs, backgrounds, strict=True)
        ],
        frames,
    )
    masks = [
        [segment(f, b, DEFAULT_CLEANUP) for f, b in zip(imgs, backgrounds, strict=True)]
        for imgs in frames
    ]
    carver = Carver(cams, 25.0, seq.volume)
    results["carve"] = _median_ms(carver.carve, masks)
    voxels = [carver.carve(m) for m in masks]
    print(f"voxels per frame: median {int(np.median([len(v) for v in voxels]))}")

    # The EKF on the true points of the synthetic body (its cost does not depend on where
    # the measurements come from).
    import json

    body = json.loads((seq_path / "groundtruth" / "body.json").read_text())
    model = voxmocap.BodyModel(body["parts"])
    states = read_csv(seq_path / "groundtruth" / "state.csv").values[:n]
    flt = PoseFilter(model)
    flt.reset(states[0])
    rng = np.random.default_rng(0)
    zs = [model.points(s) + rng.normal(scale=10.0, size=(23, 3)) for s in states]

    def ekf(z):
        flt.predict()
        flt.update(z)

    results["EKF predict+update"] = _median_ms(ekf, zs)

    try:
        from voxmocap.labeling import label_voxels
    except ImportError:
        label_voxels = None
    if label_voxels is None:
        results["label"] = float("nan")
        print("label: voxmocap.labeling not available in this build; end to end not measured")
    else:
        results["label"] = _median_ms(lambda k: label_voxels(voxels[k], model, states[k]), range(n))

    for stage, ms in results.items():
        print(f"  {stage:<22} {ms:8.2f} ms")
    if label_voxels is not None:
        from voxmocap.config import load_config

        tracker = voxmocap.Tracker(
            cams, load_config(args.config), volume=seq.volume, background=backgrounds
        )
        per_stage: dict[str, list[float]] = {}
        t0 = time.perf_counter()
        statuses = []
        for k, imgs in enumerate(frames):
            r = tracker.process(imgs, frame=k)
            statuses.append(r.status)
            for s, v in r.timings_ms.items():
                per_stage.setdefault(s, []).append(v)
        elapsed = time.perf_counter() - t0
        print(
            f"Tracker.process, colour frames in → pose out: {n / elapsed:.1f} frames/s "
            f"({1e3 * elapsed / n:.1f} ms per frame; statuses "
            f"{ {s: statuses.count(s) for s in set(statuses)} })"
        )
        for s, v in per_stage.items():
            print(f"  {s:<22} {statistics.mean(v):8.2f} ms mean")
    if tmp is not None:
        tmp.cleanup()
    return 0


if __name__ == "__main__":
    sys.exit(main())
