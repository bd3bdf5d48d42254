"""Carving: analytic shapes against a brute-force numpy visual hull, the Middlebury temple,
the bounding volume, the options and every array argument."""

import itertools
from pathlib import Path

import cv2
import numpy as np
import pytest

import voxmocap
from voxmocap import scene
from voxmocap.carving import Carver, VoxelSet, carve, load_voxels, sample_pattern

VS = 25.0


def reference_carve(
    masks, cams, origin, shape, vs, samples, outside="ignore", min_views=1, max_misses=0
):
    """Brute-force visual hull with the exact camera model (no lookup table, no pruning)."""
    idx = np.stack(np.meshgrid(*[np.arange(n) for n in shape], indexing="ij"), -1).reshape(-1, 3)
    pts = (origin + idx * vs)[:, None, :] + samples[None] * vs
    pts = pts.reshape(-1, 3)
    misses = np.zeros(len(pts), dtype=int)
    views = np.zeros(len(pts), dtype=int)
    for cam, mask in zip(cams, masks, strict=True):
        uv = cam.project(pts)
        with np.errstate(invalid="ignore"):
            iu, iv = np.floor(uv + 0.5).T
        seen = np.isfinite(uv).all(1) & (iu >= 0) & (iv >= 0) & (iu < cam.width) & (iv < cam.height)
        fg = np.zeros(len(pts), dtype=bool)
        fg[seen] = mask[iv[seen].astype(int), iu[seen].astype(int)] != 0
        misses += (seen & ~fg) if outside == "ignore" else ~fg
        views += fg
    inside = (misses <= max_misses) & (views >= min_views)
    occ = inside.reshape(len(idx), len(samples)).sum(1) > len(samples) // 2
    return idx[occ]


def as_reference_indices(vox: VoxelSet, origin, vs):
    """Indices of `vox` in the grid of origin `origin` (same voxel size)."""
    rel = (vox.centers - origin) / vs
    assert np.allclose(rel, np.round(rel), atol=1e-6)
    return np.round(rel).astype(int)


def iou(a, b):
    sa = {tuple(r) for r in a}
    sb = {tuple(r) for r in b}
    return len(sa & sb) / max(1, len(sa | sb)), sa, sb


def tsai_ring(size=(320, 240), n=6):
    cams = []
    for cam in scene.camera_ring(n, size=size, dist=(0, 0, 0, 0, 0)):
        K = cam.K
        cams.append(
            voxmocap.Camera.tsai(
                cam.name, cam.size, f=6.0, kappa1=2e-3, Cx=K[0, 2], Cy=K[1, 2], sx=1.0,
                dx=6.0 / K[0, 0], dy=6.0 / K[1, 1], R=cam.R, T=cam.t,
            )
        )  # fmt: skip
    return cams


SHAPES = {
    "sphere": [scene.Sphere((30, -20, 1000), 280)],
    "box": [scene.Box((0, 0, 1000), (200, 120, 330), cv2.Rodrigues(np.array([0.3, 0.2, 0.5]))[0])],
    "cylinder": [scene.Cylinder((-150, 100, 650), (120, -80, 1350), 140)],
    "two_blobs": [scene.Sphere((-330, 0, 900), 170), scene.Sphere((320, 80, 1150), 150)],
}


def shape_volume(shapes, margin=100.0):
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    for s in scene._convex_parts(shapes):
        c, r = s.bounding_sphere()
        lo, hi = np.minimum(lo, c - r), np.maximum(hi, c + r)
    return np.array([lo - margin, hi + margin])


@pytest.mark.parametrize("model", ["opencv", "tsai"])
@pytest.mark.parametrize("name", list(SHAPES))
def test_analytic_shapes_match_brute_force(name, model):
    shapes = SHAPES[name]
    cams = scene.camera_ring(6, size=(640, 480)) if model == "opencv" else tsai_ring((640, 480))
    assert model == "tsai" or np.abs(cams[0].dist).max() > 0.1  # distorted cameras
    masks = scene.render_silhouettes(shapes, cams)
    volume = shape_volume(shapes)
    vox = carve(masks, cams, VS, volume=volume)
    origin = volume[0] + VS / 2
    shape = np.ceil((volume[1] - volume[0]) / VS - 1e-9).astype(int)
    samples = sample_pattern(2)
    ref = reference_carve(masks, cams, origin, shape, VS, samples)
    got = as_reference_indices(vox, origin, VS)
    score, s_got, s_ref = iou(got, ref)
    assert score >= 0.99, (score, len(s_got), len(s_ref))
    # voxels truly inside (a majority of their samples inside the solid) are kept
    idx = np.stack(np.meshgrid(*[np.arange(n) for n in shape], indexing="ij"), -1).reshape(-1, 3)
    pts = ((origin + idx * VS)[:, None, :] + samples[None] * VS).reshape(-1, 3)
    truly = idx[scene.contains(shapes, pts).reshape(len(idx), -1).sum(1) > 4]
    kept = np.mean([tuple(r) in s_got for r in truly])
    assert len(truly) > 200 and kept >= 0.99, kept
    # the hull is not much bigger than the solid for 6 views (it could not be all of the box)
    assert len(s_got) < 2.0 * len(truly)


def test_bounding_volume_and_pruning_lose_nothing():
    cams = scene.camera_ring(6, size=(320, 240))
    shapes = scene.person()
    masks = scene.render_silhouettes(shapes, cams)
    room = [(-1250, -1250, 0), (1250, 1250, 2200)]
    full = carve(masks, cams, VS, volume=room, bound=False, block=1)
    bounded = carve(masks, cams, VS, volume=room)
    assert len(full) > 1000
    assert bounded.stats["candidates"] < 0.1 * full.stats["candidates"]
    assert bounded.stats["blocks_empty"] > 0
    assert np.array_equal(np.sort(full.centers, axis=0), np.sort(bounded.centers, axis=0))
    # without a volume: a grid aligned to the world origin, the same voxels
    free = carve(masks, cams, VS)
    assert np.allclose((free.origin - VS / 2) / VS, np.round((free.origin - VS / 2) / VS))
    assert len(free) == pytest.approx(len(full), rel=0.02)
    lo, hi = bounded.bounds()
    assert lo[2] > -60 and hi[2] < 1800 and np.all(bounded.stats["bound_min"] <= lo + 1e-6)
    c = bounded.stats["centroid"]
    assert abs(c[0]) < 100 and abs(c[1]) < 100 and 700 < c[2] < 1300


def damaged_person_masks(cams):
    """The person's silhouettes with segmentation faults: one view lost the chest, one has
    holes and specks, one a spurious blob (what max_misses > 0 is for)."""
    masks = [m.copy() for m in scene.render_silhouettes(scene.person(), cams)]
    ys, _ = np.nonzero(masks[0])
    y0, h = ys.min(), ys.max() - ys.min()
    masks[0][y0 + h // 4 : y0 + h // 2, :] = 0
    rng = np.random.default_rng(3)
    ys, xs = np.nonzero(masks[2])
    for k in rng.integers(0, len(xs), 40):
        cv2.circle(masks[2], (int(xs[k]), int(ys[k])), 3, 0, -1)  # holes
    for u, v in zip(rng.integers(0, 320, 40), rng.integers(0, 240, 40), strict=True):
        cv2.circle(masks[2], (int(u), int(v)), 2, 255, -1)  # specks
    cv2.circle(masks[4], (40, 60), 25, 255, -1)
    return masks


@pytest.mark.parametrize("outside", ["ignore", "carve"])
def test_pruning_with_misses_is_exact(outside):
    # Blocks pass the cameras they settled (all samples on or off the silhouette) down to
    # their octants and voxels: the pruned carve must equal the voxel-by-voxel one exactly,
    # and the brute-force hull (exact projection) up to the lookup table's error.
    cams = scene.camera_ring(6, size=(320, 240))
    masks = damaged_person_masks(cams)
    room = np.array([(-800, -800, 0), (800, 800, 1900)], float)  # the person and some room
    shape = np.ceil((room[1] - room[0]) / VS - 1e-9).astype(int)
    sizes = []
    for max_misses in (0, 1, 2):
        for min_views in (1, 4):
            opts = dict(volume=room, outside=outside, max_misses=max_misses, min_views=min_views)
            pruned = carve(masks, cams, VS, **opts)
            unpruned = carve(masks, cams, VS, block=1, **opts)
            assert pruned.stats["blocks_empty"] > 0
            assert np.array_equal(pruned.indices, unpruned.indices), (max_misses, min_views)
            assert np.array_equal(pruned.surface, unpruned.surface)
            assert np.allclose(pruned.origin, unpruned.origin)
            sizes.append(len(pruned))
    assert sizes[0] < sizes[2] < sizes[4]  # each miss allowed keeps more
    vox = carve(masks, cams, VS, volume=room, outside=outside, max_misses=1)
    ref = reference_carve(
        masks, cams, room[0] + VS / 2, shape, VS, sample_pattern(2), outside, 1, 1
    )
    # The silhouettes' bounding volume applies with misses too (Carver's docstring).
    lo = np.floor((vox.stats["bound_min"] - room[0]) / VS)
    hi = np.floor((vox.stats["bound_max"] - room[0]) / VS)
    ref = ref[np.all((ref >= lo) & (ref <= hi), axis=1)]
    assert iou(as_reference_indices(vox, room[0] + VS / 2, VS), ref)[0] >= 0.99


def test_pruning_with_misses_is_exact_on_the_temple(shared_data):
    # Real silhouettes and calibration (16 views), at 2 mm: pruned == voxel by voxel.
    root = shared_data / "multiview" / "templeSparseRing"
    if not (root / "templeSR_par.txt").exists():
        pytest.skip(f"{root} not found")
    cams, masks = load_temple(root)
    box = np.array([(-0.073568, 0.021728, -0.012445), (0.028855, 0.181892, 0.062736)]) * 1000
    for max_misses in (1, 3):
        pruned = carve(masks, cams, 2.0, volume=box, max_misses=max_misses)
        unpruned = carve(masks, cams, 2.0, volume=box, max_misses=max_misses, block=1)
        assert len(pruned) > 1000
        assert np.array_equal(pruned.indices, unpruned.indices), max_misses


def test_sample_patterns():
    cams = scene.camera_ring(4, size=(320, 240))
    shapes = SHAPES["sphere"]
    masks = scene.render_silhouettes(shapes, cams)
    volume = shape_volume(shapes)
    origin = volume[0] + VS / 2
    shape = np.ceil((volume[1] - volume[0]) / VS - 1e-9).astype(int)
    for samples in (1, 3, (1, 1, 2)):
        vox = carve(masks, cams, VS, volume=volume, samples=samples)
        ref = reference_carve(masks, cams, origin, shape, VS, sample_pattern(samples))
        assert iou(as_reference_indices(vox, origin, VS), ref)[0] >= 0.99
    assert sample_pattern((1, 1, 2)).shape == (2, 3)
    with pytest.raises(ValueError, match="samples"):
        carve(masks, cams, VS, samples=np.array([[0.0, 0.0, 0.7]]))


def test_outside_policy():
    # One camera sees only the upper part of the shape (its silhouette touches the border).
    cams = scene.camera_ring(5, size=(320, 240))
    R, t = scene.look_at([0, -2200, 1900], [0, 0, 1500])
    K = np.array([[500.0, 0, 160], [0, 500, 120], [0, 0, 1]])
    cams.append(voxmocap.Camera.opencv("top", (320, 240), K, np.zeros(5), R, t))
    shapes = [scene.Cylinder((0, 0, 500), (0, 0, 1500), 180)]
    masks = scene.render_silhouettes(shapes, cams)
    assert masks[-1][-1].any()  # cut by the bottom border
    volume = shape_volume(shapes)
    ignore = carve(masks, cams, VS, volume=volume)
    strict = carve(masks, cams, VS, volume=volume, outside="carve")
    uv = cams[-1].project(ignore.centers)
    in_view = (uv[:, 1] < 239.5) & (uv[:, 1] >= -0.5)
    assert (~in_view).sum() > 100  # the lower part is kept although "top" does not see it
    assert ignore.bounds()[0][2] < 560
    uv = cams[-1].project(strict.centers)
    assert np.all(uv[:, 1] < 240) and len(strict) < len(ignore) - 100
    origin = volume[0] + VS / 2
    shape = np.ceil((volume[1] - volume[0]) / VS - 1e-9).astype(int)
    for policy, vox in (("ignore", ignore), ("carve", strict)):
        ref = reference_carve(masks, cams, origin, shape, VS, sample_pattern(2), outside=policy)
        assert iou(as_reference_indices(vox, origin, VS), ref)[0] >= 0.99
    # min_views: a sample must be foreground in that many cameras
    assert len(carve(masks, cams, VS, min_views=6)) < len(ignore)
    with pytest.raises(ValueError, match="min_views"):
        carve(masks, cams, VS, min_views=7)
    with pytest.raises(ValueError, match="outside"):
        carve(masks, cams, VS, outside="sometimes")


def test_empty_silhouettes_give_empty_set(tmp_path):
    cams = scene.camera_ring(3, size=(320, 240))
    masks = [np.zeros((240, 320), np.uint8) for _ in cams]
    vox = carve(masks, cams, VS)
    assert len(vox) == 0 and vox.indices.shape == (0, 3) and vox.centers.shape == (0, 3)
    assert vox.dense().size == 0 and vox.surface.shape == (0,)
    back = load_voxels(vox.save(tmp_path / "empty.npz"))
    assert len(back) == 0
    # a person seen by some cameras only: the others do not see it, so nothing survives
    masks[0][100:140, 150:170] = 255
    assert len(carve(masks, cams, VS, volume=[(-500, -500, 0), (500, 500, 2000)])) == 0


def test_single_camera_needs_a_volume():
    cams = scene.camera_ring(1, size=(320, 240))
    masks = scene.render_silhouettes(SHAPES["sphere"], cams)
    with pytest.raises(ValueError, match="volume"):
        carve(masks, cams, VS)
    vox = carve(masks, cams, VS, volume=shape_volume(SHAPES["sphere"]))
    assert len(vox) > 0


def test_voxelset_api(tmp_path):
    cams = scene.camera_ring(6, size=(320, 240))
    shapes = SHAPES["two_blobs"]
    vox = carve(scene.render_silhouettes(shapes, cams), cams, VS)
    assert vox.indices.dtype == np.int32 and vox.indices.flags.c_contiguous
    assert np.allclose(vox.centers, vox.origin + vox.indices * VS)
    dense = vox.dense()
    assert dense.shape == vox.grid_shape and dense.sum() == len(vox)
    # surface from the core equals the numpy definition (recomputed from the indices)
    again = VoxelSet.from_indices(vox.indices, vox.origin, VS)
    assert np.array_equal(again.surface, vox.surface)
    assert 0 < vox.surface.sum() < len(vox)
    # npz round trip with the DESIGN.md keys
    path = vox.save(tmp_path / "voxels" / "000000.npz")
    with np.load(path) as data:
        assert {"centers_mm", "indices", "origin_mm", "voxel_size_mm"} <= set(data)
    back = load_voxels(path)
    assert np.array_equal(back.indices, vox.indices) and back.voxel_size == VS
    assert np.allclose(back.centers, vox.centers) and back.grid_shape == vox.grid_shape
    with pytest.raises(ValueError, match="indices"):
        VoxelSet(np.zeros((3, 2)), (0, 0, 0), VS)
    with pytest.raises(ValueError, match="voxel_size"):
        VoxelSet(np.zeros((3, 3), int), (0, 0, 0), 0.0)
    # PLY that a viewer opens
    ply = vox.to_ply(tmp_path / "v.ply")
    o3d = pytest.importorskip("open3d")
    pc = o3d.io.read_point_cloud(str(ply))
    assert len(pc.points) == len(vox)
    assert np.allclose(np.asarray(pc.points), vox.centers, atol=1e-3)


# Boundary tests for the array arguments of carve().


@pytest.fixture(scope="module")
def small_scene():
    cams = scene.camera_ring(3, size=(160, 120))
    masks = scene.render_silhouettes(SHAPES["sphere"], cams)
    return cams, masks, carve(masks, cams, 50.0)


def test_mask_layouts_give_the_same_result(small_scene):
    cams, masks, ref = small_scene
    assert len(ref) > 50

    def same(ms):
        vox = carve(ms, cams, 50.0)
        return np.array_equal(vox.indices, ref.indices) and np.allclose(vox.origin, ref.origin)

    assert same([np.asfortranarray(m) for m in masks])
    big = [np.zeros((m.shape[0] * 2, m.shape[1] * 2), np.uint8) for m in masks]
    for b, m in zip(big, masks, strict=True):
        b[::2, ::2] = m
    assert same([b[::2, ::2] for b in big])  # non-contiguous
    pad = [np.pad(m, ((3, 3), (5, 7))) for m in masks]
    assert same([p[3:-3, 5:-7] for p in pad])  # a crop: strided rows
    assert same([m > 0 for m in masks])  # bool
    assert same([np.where(m > 0, 1, 0).astype(np.uint8) for m in masks])  # any nonzero value
    assert same(tuple(masks))
    assert same(np.stack(masks))


def test_carved_set_is_the_constructors(small_scene):
    # Carver.carve builds its VoxelSet without the constructor's checks: the same set.
    cams, masks, _ = small_scene
    carver = Carver(cams, 50.0)
    vox = carver.carve(masks)
    r = carver._core.carve(masks)
    ref = VoxelSet(r["indices"], r["origin"], 50.0, r["shape"], r["surface"], r["stats"])
    assert len(vox) > 50
    for name in ("indices", "origin", "surface", "centers"):
        a, b = getattr(vox, name), getattr(ref, name)
        assert a.dtype == b.dtype and np.array_equal(a, b) and not a.flags.writeable
    assert vox.grid_shape == ref.grid_shape and vox.voxel_size == ref.voxel_size
    assert vox.stats.keys() == ref.stats.keys()
    assert np.array_equal(vox.dense(), ref.dense())


def test_mask_errors(small_scene):
    cams, masks, _ = small_scene
    with pytest.raises(ValueError, match="2 masks for 3 cameras"):
        carve(masks[:2], cams, 50.0)
    with pytest.raises(ValueError, match=r"masks\[1\] \(camera 'cam1'\): expected dtype uint8"):
        carve([masks[0], masks[1].astype(np.float32), masks[2]], cams, 50.0)
    with pytest.raises(ValueError, match="dtype uint8"):
        carve([m.astype(np.int16) for m in masks], cams, 50.0)
    with pytest.raises(ValueError, match=r"masks\[2\].*\(120, 161\).*expected \(120, 160\)"):
        carve([masks[0], masks[1], np.zeros((120, 161), np.uint8)], cams, 50.0)
    with pytest.raises(ValueError, match="2-D"):
        carve([masks[0][..., None], masks[1], masks[2]], cams, 50.0)
    with pytest.raises(ValueError, match="expected"):
        carve([np.zeros((0, 0), np.uint8)] * 3, cams, 50.0)
    with pytest.raises(ValueError, match="masks"):
        carve(masks[0], cams, 50.0)
    with pytest.raises(ValueError, match="cameras"):
        carve(masks, ["not a camera"] * 3, 50.0)
    with pytest.raises(ValueError, match="voxel_size"):
        carve(masks, cams, -1.0)
    with pytest.raises(ValueError, match="volume"):
        carve(masks, cams, 50.0, volume=[(0, 0, 0), (0, 1, 1)])
    with pytest.raises(ValueError, match="volume"):
        carve(masks, cams, 50.0, volume=[0, 0, 0, 1, 1, 1])
    with pytest.raises(ValueError, match="volume"):
        carve(masks, cams, 50.0, bound=False)


def test_carver_reuse_and_threads(small_scene):
    cams, masks, ref = small_scene
    carver = Carver(cams, 50.0)
    for _ in range(3):
        assert np.array_equal(carver.carve(masks).indices, ref.indices)
    n = voxmocap.get_num_threads()
    try:
        voxmocap.set_num_threads(1)
        assert np.array_equal(carver.carve(masks).indices, ref.indices)
    finally:
        voxmocap.set_num_threads(n if n > 0 else 0)


# The Middlebury temple (real silhouettes, real calibration).


def load_temple(root: Path):
    cams, masks = [], []
    for line in (root / "templeSR_par.txt").read_text().split("\n")[1:]:
        if not line.strip():
            continue
        parts = line.split()
        v = np.array(parts[1:], float)
        K, R, t = v[:9].reshape(3, 3), v[9:18].reshape(3, 3), v[18:] * 1000.0  # m → mm
        mask = cv2.imread(str(root / "silhouettes" / parts[0]), cv2.IMREAD_UNCHANGED)
        cams.append(voxmocap.Camera.opencv(parts[0], mask.shape[::-1], K, np.zeros(5), R, t))
        masks.append(mask)
    return cams, masks


def splat(vox, cam):
    """Image of the voxels: each surface voxel as the square its size covers at its depth
    (the surface projects onto the same pixels as the solid)."""
    centers = vox.centers[vox.surface]
    uv = cam.project(centers)
    z = (centers @ cam.R.T + cam.t)[:, 2]
    r = 0.5 * vox.voxel_size * cam.K[0, 0] / z * 1.2
    img = np.zeros((cam.height, cam.width), bool)
    rmax = int(np.ceil(r.max()))
    for du in range(-rmax, rmax + 1):
        for dv in range(-rmax, rmax + 1):
            ok = (abs(du) <= r + 0.5) & (abs(dv) <= r + 0.5)
            iu = np.floor(uv[ok, 0] + 0.5).astype(int) + du
            iv = np.floor(uv[ok, 1] + 0.5).astype(int) + dv
            keep = (iu >= 0) & (iv >= 0) & (iu < cam.width) & (iv < cam.height)
            img[iv[keep], iu[keep]] = True
    return img


def test_middlebury_temple(shared_data):
    root = shared_data / "multiview" / "templeSparseRing"
    if not (root / "templeSR_par.txt").exists():
        pytest.skip(f"{root} not found")
    cams, masks = load_temple(root)
    assert len(cams) == 16
    # the tight bounding box of the README, m → mm
    box = np.array([(-0.073568, 0.021728, -0.012445), (0.028855, 0.181892, 0.062736)]) * 1000
    vox = carve(masks, cams, 1.0, volume=box)
    n_box = np.prod(np.ceil((box[1] - box[0]) / 1.0 - 1e-9))
    fill = len(vox) / n_box
    assert 0.25 < fill < 0.35, fill  # measured 0.291
    corners = np.array(list(itertools.product(*box.T)))
    for cam, mask in zip(cams, masks, strict=True):
        img = splat(vox, cam)
        # The carve is inside the box, so compare with the silhouette inside the box's image:
        # four views' silhouettes also hold the gantry's shadow outside it (README: "shadows
        # where the gantry occludes the light source"; whole-image IoU 0.74-0.87 there).
        window = np.zeros((cam.height, cam.width), np.uint8)
        hull = cv2.convexHull(cam.project(corners).astype(np.float32)).astype(np.int32)
        cv2.fillConvexPoly(window, hull, 1)
        sil = (mask > 0) & (window > 0)
        assert (img & sil).sum() / img.sum() >= 0.95, cam.name  # the hull projects inside
        score = (img & sil).sum() / (img | sil).sum()
        assert score >= 0.9, (cam.name, score)  # measured 0.94-0.98
