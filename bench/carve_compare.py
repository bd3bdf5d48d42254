"""Carving benchmark: voxmocap against Open3D and a vectorized numpy carve, in one run.

Scene: an articulated person (capsules and ellipsoids, ``voxmocap.scene.person``) in a
2.5 x 2.5 x 2.2 m room, seen by N 640x480 cameras on a 2.4 m ring (distortion k1 = -0.12).

* voxmocap, bounded: what ``voxmocap.carve`` does by default (bounding volume from the
  silhouettes, Sec. 4), 2x2x2 samples, distorted cameras.
* voxmocap, dense: every voxel of the room (``bound=False``), the grid the others carve.
* Open3D ``VoxelGrid.create_dense`` + ``carve_silhouette`` per camera: no lens distortion, so
  it gets undistorted cameras and masks rendered through them; it keeps a voxel when any
  corner projects onto foreground. Its time includes building the dense grid, which carving
  consumes (one grid per frame).
* numpy: the dense grid, 2x2x2 samples through ``cv2.projectPoints`` (with distortion), the
  same majority rule, voxels dropped after each camera that rejects them.

Agreement is the IoU of the voxel sets on the room grid (voxmocap dense vs numpy on the same
distorted input; voxmocap dense on the undistorted input vs Open3D).

    PYTHONPATH=python python bench/carve_compare.py [--reps 7] [--no-open3d-10mm]
"""

from __future__ import annotations

import argparse
import platform
import time

import cv2
import numpy as np

import voxmocap
from voxmocap import scene
from voxmocap.carving import Carver, sample_pattern

ROOM = np.array([(-1250.0, -1250.0, 0.0), (1250.0, 1250.0, 2200.0)])


def rig(n, distorted=True):
    dist = (-0.12, 0.03, 0.0005, -0.0005, 0.0) if distorted else (0.0,) * 5
    return scene.camera_ring(n, radius=2400.0, height=2100.0, target=(0, 0, 950), dist=dist)


def median_ms(f, reps):
    t = []
    out = None
    for _ in range(reps):
        t0 = time.perf_counter()
        out = f()
        t.append(1000 * (time.perf_counter() - t0))
    return float(np.median(t)), out


def room_keys(idx, shape):
    idx = np.asarray(idx, dtype=np.int64)
    return (idx[:, 0] * shape[1] + idx[:, 1]) * shape[2] + idx[:, 2]


def iou(a, b):
    inter = np.intersect1d(a, b).size
    return inter / max(1, np.union1d(a, b).size)


def room_shape(vs):
    return tuple(int(n) for n in np.ceil((ROOM[1] - ROOM[0]) / vs - 1e-9))


def voxmocap_keys(vox, vs):
    rel = np.round((vox.centers - (ROOM[0] + vs / 2)) / vs).astype(np.int64)
    return room_keys(rel, room_shape(vs))


def numpy_carve(masks, cams, vs, chunk=1_000_000):
    """Dense grid, 2x2x2 samples, strict majority, cameras ignore what they do not see."""
    shape = room_shape(vs)
    samples = sample_pattern(2)
    k = len(samples)
    keep_all = []
    n = int(np.prod(shape))
    for start in range(0, n, chunk):
        flat = np.arange(start, min(n, start + chunk))
        idx = np.stack(np.unravel_index(flat, shape), -1)
        pts = (ROOM[0] + (idx + 0.5) * vs)[:, None, :] + samples[None] * vs
        alive = np.ones(len(idx) * k, dtype=bool)
        views = np.zeros(len(idx) * k, dtype=np.int8)
        pts = pts.reshape(-1, 3)
        for cam, mask in zip(cams, masks, strict=True):
            sel = np.flatnonzero(alive)
            if not len(sel):
                break
            rvec = cv2.Rodrigues(cam.R)[0]
            uv = cv2.projectPoints(pts[sel], rvec, cam.t, cam.K, cam.dist)[0].reshape(-1, 2)
            z = pts[sel] @ cam.R[2] + cam.t[2]
            iu = np.floor(uv[:, 0] + 0.5).astype(np.int64)
            iv = np.floor(uv[:, 1] + 0.5).astype(np.int64)
            seen = (z > 0) & (iu >= 0) & (iv >= 0) & (iu < cam.width) & (iv < cam.height)
            fg = np.zeros(len(sel), dtype=bool)
            fg[seen] = mask[iv[seen], iu[seen]] != 0
            alive[sel[seen & ~fg]] = False
            views[sel[fg]] += 1
        inside = (alive & (views >= 1)).reshape(-1, k).sum(1) * 2 > k
        keep_all.append(room_keys(idx[inside], shape))
    return np.concatenate(keep_all)


def open3d_carve(masks, cams, vs):
    import open3d as o3d

    size = ROOM[1] - ROOM[0]
    vg = o3d.geometry.VoxelGrid.create_dense(
        ROOM[0], np.ones(3), vs, float(size[0]), float(size[1]), float(size[2])
    )
    for cam, mask in zip(cams, masks, strict=True):
        p = o3d.camera.PinholeCameraParameters()
        K = cam.K
        p.intrinsic = o3d.camera.PinholeCameraIntrinsic(
            cam.width, cam.height, K[0, 0], K[1, 1], K[0, 2], K[1, 2]
        )
        E = np.eye(4)
        E[:3, :3], E[:3, 3] = cam.R, cam.t
        p.extrinsic = E
        vg.carve_silhouette(
            o3d.geometry.Image((mask > 0).astype(np.float32)), p, keep_voxels_outside_image=False
        )
    return vg


def open3d_keys(vg, vs):
    idx = np.array([v.grid_index for v in vg.get_voxels()], dtype=np.int64).reshape(-1, 3)
    # Open3D's grid origin is ROOM[0] and voxel (i, j, k) spans origin + [i, i+1) * vs.
    assert np.allclose(vg.origin, ROOM[0])
    return room_keys(idx, room_shape(vs))


def run_case(n_cams, vs, reps, do_numpy, do_open3d, shapes):
    cams_d, cams_u = rig(n_cams), rig(n_cams, distorted=False)
    masks_d = scene.render_silhouettes(shapes, cams_d)
    masks_u = scene.render_silhouettes(shapes, cams_u)
    row = {"cams": n_cams, "voxel_mm": vs, "dense_voxels": int(np.prod(room_shape(vs)))}
    bounded = Carver(cams_d, vs)
    row["vmc_ms"], vox = median_ms(lambda: bounded.carve(masks_d), reps)
    row["vmc_voxels"] = len(vox)
    row["vmc_candidates"] = vox.stats["candidates"]
    # CPU time of one thread: what the carve costs, whatever else runs on the machine.
    threads = voxmocap.get_num_threads()
    voxmocap.set_num_threads(1)
    t0 = time.process_time()
    for _ in range(reps):
        bounded.carve(masks_d)
    row["vmc_cpu_ms_1thread"] = 1000 * (time.process_time() - t0) / reps
    voxmocap.set_num_threads(threads)
    dense = Carver(cams_d, vs, volume=ROOM, bound=False)
    row["vmc_dense_ms"], vox_dense = median_ms(lambda: dense.carve(masks_d), reps)
    keys_dense = voxmocap_keys(vox_dense, vs)
    row["bounded_equals_dense"] = bool(
        np.array_equal(np.sort(voxmocap_keys(vox, vs)), np.sort(keys_dense))
    )
    dense_u = Carver(cams_u, vs, volume=ROOM, bound=False)
    row["vmc_dense_undist_ms"], vox_u = median_ms(lambda: dense_u.carve(masks_u), reps)
    keys_u = voxmocap_keys(vox_u, vs)
    if do_open3d:
        o3d_reps = max(1, min(reps, 3 if vs >= 20 else 1))
        row["o3d_ms"], vg = median_ms(lambda: open3d_carve(masks_u, cams_u, vs), o3d_reps)
        k_o3d = open3d_keys(vg, vs)
        row["o3d_voxels"] = len(k_o3d)
        row["iou_vmc_o3d"] = iou(keys_u, k_o3d)
        row["vmc_in_o3d"] = np.intersect1d(keys_u, k_o3d).size / max(1, len(keys_u))
    if do_numpy:
        np_reps = max(1, min(reps, 3 if vs >= 20 else 1))
        row["numpy_ms"], k_np = median_ms(lambda: numpy_carve(masks_d, cams_d, vs), np_reps)
        row["numpy_voxels"] = len(k_np)
        row["iou_vmc_numpy"] = iou(keys_dense, k_np)
    return row


def fmt(v):
    if isinstance(v, float):
        return f"{v:.3f}" if v < 10 else f"{v:.1f}"
    return str(v)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--reps", type=int, default=7)
    ap.add_argument("--no-open3d-10mm", action="store_true", help="skip Open3D's 13.75M grid")
    ap.add_argument("--quick", action="store_true", help="6 cameras at 25 mm only")
    args = ap.parse_args()
    shapes = scene.person(phase=0.6, heading=0.2)
    print(
        f"voxmocap {voxmocap.__version__}, {voxmocap.get_num_threads()} threads, "
        f"{platform.processor() or platform.machine()}"
    )
    cases = [(6, 25.0, True, True)]
    if not args.quick:
        cases += [(6, 10.0, True, not args.no_open3d_10mm)]
        cases += [(n, 25.0, False, False) for n in (2, 4, 8)]
    rows = [run_case(n, vs, args.reps, dn, do3d, shapes) for n, vs, dn, do3d in cases]
    keys = [
        "cams", "voxel_mm", "dense_voxels", "vmc_candidates", "vmc_voxels", "vmc_ms",
        "vmc_cpu_ms_1thread",
        "vmc_dense_ms", "vmc_dense_undist_ms", "bounded_equals_dense", "o3d_ms", "o3d_voxels",
        "iou_vmc_o3d", "vmc_in_o3d", "numpy_ms", "numpy_voxels", "iou_vmc_numpy",
    ]  # fmt: skip
    print("| " + " | ".join(keys) + " |")
    print("|" + "---|" * len(keys))
    for r in rows:
        print("| " + " | ".join(fmt(r.get(k, "")) for k in keys) + " |")
    for r in rows:
        if "o3d_ms" in r:
            print(
                f"{r['cams']} cams {r['voxel_mm']:g} mm: Open3D / voxmocap dense = "
                f"{r['o3d_ms'] / r['vmc_dense_undist_ms']:.1f}x, Open3D / voxmocap bounded = "
                f"{r['o3d_ms'] / r['vmc_ms']:.0f}x"
            )
        if "numpy_ms" in r:
            print(
                f"{r['cams']} cams {r['voxel_mm']:g} mm: numpy / voxmocap dense = "
                f"{r['numpy_ms'] / r['vmc_dense_ms']:.1f}x, numpy / voxmocap bounded = "
                f"{r['numpy_ms'] / r['vmc_ms']:.0f}x"
            )


if __name__ == "__main__":
    main()
