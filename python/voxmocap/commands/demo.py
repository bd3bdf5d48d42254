"""``voxmocap demo``: the built-in demo, no input needed.

At this stage: a synthetic articulated person (capsules and ellipsoids) seen by six distorted
640x480 cameras around a 2.5 x 2.5 m room; its exact silhouettes are carved into voxels
(Sec. 4) and the result is compared with the person's true volume. Writes a sequence folder
(``OUT/sequence``: calibration.toml, silhouettes/) that ``voxmocap carve`` reads, and the
voxels as ``OUT/voxels/<frame>.npz`` and ``.ply``.
"""

from __future__ import annotations

import argparse
import logging
import time
from pathlib import Path

import cv2
import numpy as np

from ..cli import UserError

log = logging.getLogger(__name__)


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "demo",
        help="synthetic scene -> silhouettes -> voxels, with a summary (no input needed)",
        description=__doc__.split("\n\n", 1)[1],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "--out", type=Path, default=Path("voxmocap_demo"), help="output folder (./voxmocap_demo)"
    )
    p.add_argument("--voxel-size", type=float, default=25.0, help="voxel edge in mm (25)")
    p.add_argument("--frames", type=int, default=1, help="frames of the walk to carve (1)")
    p.add_argument("--cameras", type=int, default=6, help="number of cameras (6)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from .. import scene
    from ..camera import save_calibration
    from ..carving import Carver

    if args.frames < 1 or args.cameras < 2 or not args.voxel_size > 0:
        raise UserError("--frames >= 1, --cameras >= 2 and --voxel-size > 0 are required")
    cams = scene.camera_ring(args.cameras, radius=2400.0, height=2100.0, target=(0, 0, 950))
    seq = args.out / "sequence"
    save_calibration(seq / "calibration.toml", cams)
    carver = Carver(cams, args.voxel_size)
    print(
        f"voxmocap demo: {len(cams)} cameras {cams[0].width}x{cams[0].height} "
        f"(k1 = {cams[0].dist[0]:+.2f}), voxel {args.voxel_size:g} mm"
    )
    for frame in range(args.frames):
        shapes = scene.person(phase=0.9 * frame, position=(60.0 * frame, 0.0), heading=0.2)
        masks = scene.render_silhouettes(shapes, cams)
        for cam, mask in zip(cams, masks, strict=True):
            path = seq / "silhouettes" / cam.name / f"{frame:06d}.png"
            path.parent.mkdir(parents=True, exist_ok=True)
            cv2.imwrite(str(path), mask)
        t0 = time.perf_counter()
        vox = carver.carve(masks)
        ms = 1000 * (time.perf_counter() - t0)
        if not len(vox):
            raise RuntimeError("the demo carve is empty")
        npz = vox.save(args.out / "voxels" / f"{frame:06d}.npz")
        ply = vox.to_ply(args.out / "voxels" / f"{frame:06d}.ply")
        # How well the hull matches the person, at the carve's own sampling: a voxel is
        # truly inside when most of its samples are inside the solid.
        kept, true_count = _truth(shapes, vox, carver.samples)
        lo, hi = vox.bounds()
        print(f"frame {frame:06d}: {len(vox)} voxels ({int(vox.surface.sum())} on the surface)")
        print(f"  bounding box  [{_fmt(lo)}] .. [{_fmt(hi)}] mm, size [{_fmt(hi - lo)}] mm")
        print(
            f"  the person fills {true_count} voxels of this grid; the carve holds "
            f"{kept / max(1, true_count):.1%} of them (hull / person = "
            f"{len(vox) / max(1, true_count):.2f}: the visual hull of {len(cams)} views)"
        )
        st = vox.stats
        print(
            f"  carve {ms:.1f} ms (bounding volume {st['ms_bound']:.2f} ms, {st['candidates']} "
            f"candidates, {st['blocks_empty']}/{st['blocks']} blocks pruned)"
        )
        print(f"  wrote {npz} and {ply}")
    print(f"sequence folder for `voxmocap carve`: {seq}")
    return 0


def _truth(shapes, vox, samples) -> tuple[int, int]:
    """(carved voxels truly inside, voxels truly inside) on the carve's grid plus a margin."""
    from .. import scene

    lo = vox.origin - vox.voxel_size
    shape = np.asarray(vox.grid_shape) + 2
    idx = np.stack(np.meshgrid(*[np.arange(n) for n in shape], indexing="ij"), -1).reshape(-1, 3)
    pts = (lo + idx * vox.voxel_size)[:, None, :] + samples[None] * vox.voxel_size
    inside = scene.contains(shapes, pts.reshape(-1, 3)).reshape(len(idx), -1)
    truly = inside.sum(axis=1) * 2 > len(samples)
    grid = np.pad(vox.dense(), 1).reshape(-1) > 0
    return int((truly & grid).sum()), int(truly.sum())


def _fmt(v) -> str:
    return ", ".join(f"{x:.0f}" for x in v)
