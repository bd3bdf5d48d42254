"""Silhouettes from colour frames: voxmocap's Horprasert segmentation against OpenCV MOG2 and KNN.

Data: the synthetic studio (``voxmocap.synth.make_sequence(..., rgb=True)``): a textured room
lit by a ceiling area light, so the subject casts soft shadows on floor and walls; shaded
clothes and skin; sensor noise and illumination flicker; exact silhouettes as ground truth.
The studio writes 5 empty-room frames per camera; ``--background-frames K`` renders K more
empty-room frames with the studio's own renderer (``ColorStudio.background``) so that every
method learns the empty scene from the same K frames.

Every method learns from the empty frames and is then frozen (MOG2/KNN with learningRate=0),
so none can absorb the subject. Reported per method:

* IoU with the true silhouettes (mean over frames and cameras), raw and after the same
  clean-up (``voxmocap.segment.Cleanup()`` defaults);
* the share of shadow pixels taken as person (shadow pixels: outside the true silhouette and
  darker than 90 % of the empty scene's mean brightness);
* milliseconds per 640x480 frame for the classification alone and with clean-up (median over
  frames, 2 threads for the core and for OpenCV). OpenMP threads wait passively
  (``OMP_WAIT_POLICY=passive`` unless set): on a shared, loaded machine spinning threads
  starve each other.

Usage::

    PYTHONPATH=python python bench/segment_compare.py [--seq DIR] [--frames 20] [--cameras 4]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_WAIT_POLICY", "passive")  # before the core starts OpenMP

import cv2  # noqa: E402
import numpy as np  # noqa: E402

import voxmocap  # noqa: E402
from voxmocap import load_calibration  # noqa: E402
from voxmocap.segment import BackgroundModel, Cleanup  # noqa: E402


def median_ms(times: list[float]) -> float:
    return 1000.0 * float(np.median(times))


class Horprasert:
    name = "voxmocap Horprasert"

    def __init__(self, background, rate):
        self.model = BackgroundModel.fit(background, rate)
        self.name = f"voxmocap Horprasert r={rate}"

    def apply(self, frame):
        return self.model.foreground(frame)


class OpenCVSubtractor:
    def __init__(self, kind, background):
        if kind == "MOG2":
            self.sub = cv2.createBackgroundSubtractorMOG2(detectShadows=True)
        else:
            self.sub = cv2.createBackgroundSubtractorKNN(detectShadows=True)
        self.name = f"OpenCV {kind} (shadows)"
        for f in background:
            self.sub.apply(f)

    def apply(self, frame):
        out = self.sub.apply(frame, learningRate=0)
        return np.where(out == 255, np.uint8(255), np.uint8(0))  # 127 = shadow


def background_frames(seq: Path, cams, extra: int, seed: int):
    """The studio's background/ frames plus `extra` more rendered by its ColorStudio."""
    frames = {}
    studio = None
    if extra > 0:
        from voxmocap.synth.shading import ColorStudio

        studio = ColorStudio(cams, seed=seed)
    for ci, cam in enumerate(cams):
        own = [cv2.imread(str(p)) for p in sorted((seq / "background" / cam.name).glob("*.png"))]
        rng = np.random.default_rng(1000 + ci)
        more = [studio.background(ci, rng, 1.0 + rng.normal(0.0, 0.012)) for _ in range(extra)]
        frames[cam.name] = own + more
    return frames


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seq", type=Path, help="an rgb synthetic sequence (default: make one)")
    ap.add_argument("--frames", type=int, default=20)
    ap.add_argument("--cameras", type=int, default=4)
    ap.add_argument("--background-frames", type=int, default=45, help="extra empty frames")
    ap.add_argument("--rates", type=float, nargs="+", default=[0.9999, 0.999, 0.99, 0.95])
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--seed", type=int, default=3)
    ap.add_argument(
        "--jpeg", type=int, default=0, help="JPEG-compress every frame at this quality (as MJPG)"
    )
    args = ap.parse_args()

    voxmocap.set_num_threads(args.threads)
    cv2.setNumThreads(args.threads)
    tmp = None
    seq = args.seq
    if seq is None:
        from voxmocap.synth import make_sequence

        tmp = tempfile.TemporaryDirectory()
        seq = Path(tmp.name) / "seq"
        t = time.perf_counter()
        make_sequence(seq, motion="walk", cameras=args.cameras, frames=args.frames, rgb=True,
                      seed=args.seed)  # fmt: skip
        print(f"synthetic studio: {args.cameras} cameras x {args.frames} frames "
              f"({time.perf_counter() - t:.0f} s)")  # fmt: skip
    cams = load_calibration(seq / "calibration.toml")
    seed = args.seed
    if args.seq is not None:  # the extra empty frames must show the same room: same seed
        import tomllib

        seed = tomllib.loads((seq / "sequence.toml").read_text())["synthetic"]["seed"]
    bg = background_frames(seq, cams, args.background_frames, seed)

    def codec(frame):
        if not args.jpeg:
            return frame
        ok, buf = cv2.imencode(".jpg", frame, [cv2.IMWRITE_JPEG_QUALITY, args.jpeg])
        return cv2.imdecode(buf, cv2.IMREAD_COLOR)

    bg = {k: [codec(f) for f in v] for k, v in bg.items()}
    cleanup = Cleanup()
    rows: dict[str, dict[str, list]] = {}
    for cam in cams:
        images = sorted((seq / "images" / cam.name).glob("*.png"))
        frames = [codec(cv2.imread(str(p))) for p in images]
        truth = [cv2.imread(str(seq / "silhouettes" / cam.name / p.name), 0) > 0 for p in images]
        mean_brightness = np.mean(bg[cam.name], axis=0).sum(-1)
        methods = [Horprasert(bg[cam.name], r) for r in args.rates]
        methods += [OpenCVSubtractor("MOG2", bg[cam.name]), OpenCVSubtractor("KNN", bg[cam.name])]
        for m in methods:
            r = rows.setdefault(
                m.name, {k: [] for k in ("iou", "iou_raw", "shadow", "ms", "ms_all")}
            )
            m.apply(frames[0])  # warm-up
            for frame, gt in zip(frames, truth, strict=True):
                t0 = time.perf_counter()
                raw = m.apply(frame)
                t1 = time.perf_counter()
                mask = cleanup.apply(raw)
                t2 = time.perf_counter()
                r["ms"].append(t1 - t0)
                r["ms_all"].append(t2 - t0)
                fg, raw_fg = mask > 0, raw > 0
                r["iou"].append((fg & gt).sum() / max((fg | gt).sum(), 1))
                r["iou_raw"].append((raw_fg & gt).sum() / max((raw_fg | gt).sum(), 1))
                shadow = ~gt & (frame.astype(np.float32).sum(-1) < 0.9 * mean_brightness)
                if shadow.any():
                    r["shadow"].append(fg[shadow].mean())
    h, w = frames[0].shape[:2]
    n_bg = len(next(iter(bg.values())))
    print(f"{len(cams)} cameras x {len(frames)} frames of {w}x{h}, {n_bg} empty frames per camera, "
          f"{args.threads} threads, " + (f"JPEG quality {args.jpeg}" if args.jpeg else "lossless"))  # fmt: skip  # noqa: E501
    header = f"{'method':<32} {'IoU':>6} {'IoU raw':>8} {'shadow->person':>15} {'ms/frame':>9} {'+clean-up':>10}"  # noqa: E501
    print(header)
    print("-" * len(header))
    for name, r in rows.items():
        print(f"{name:<32} {np.mean(r['iou']):6.3f} {np.mean(r['iou_raw']):8.3f} "
              f"{np.mean(r['shadow']):15.3%} {median_ms(r['ms']):9.2f} {median_ms(r['ms_all']):10.2f}")  # fmt: skip  # noqa: E501
    mog2 = rows["OpenCV MOG2 (shadows)"]
    for name, r in rows.items():
        if name.startswith("voxmocap"):
            print(f"{name}: IoU {np.mean(r['iou']) - np.mean(mog2['iou']):+.3f} vs MOG2, "
                  f"{median_ms(mog2['ms']) / median_ms(r['ms']):.1f}x its speed "
                  f"({median_ms(mog2['ms_all']) / median_ms(r['ms_all']):.1f}x with clean-up)")  # fmt: skip  # noqa: E501
    if tmp is not None:
        tmp.cleanup()


if __name__ == "__main__":
    main()
