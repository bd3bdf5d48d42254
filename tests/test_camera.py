"""Cameras: OpenCV agreement, Tsai model, the lookup table bound, calibration files."""

import pickle

import cv2
import numpy as np
import pytest

import voxmocap
from voxmocap import CalibrationError, Camera, load_calibration, save_calibration


def look_at(center, target, up=(0.0, 0.0, 1.0)):
    """World→camera R, t for a camera at `center` looking at `target` (OpenCV axes)."""
    center, target = np.asarray(center, float), np.asarray(target, float)
    z = target - center
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.stack([x, y, z])
    return R, -R @ center


DISTORTIONS = [
    np.zeros(5),
    np.array([-0.28, 0.09, 0.001, -0.0015, -0.01]),  # strong barrel, tangential
    np.array([0.12, -0.05, -0.002, 0.001]),  # pincushion, 4 coefficients
    np.array([-0.05, 0.0, 0.0, 0.0, 0.0]),
]


def opencv_camera(dist, f=(520.0, 515.0), size=(640, 480), name="cam", seed=0):
    rng = np.random.default_rng(seed)
    K = np.array([[f[0], 0, size[0] / 2 + 3.2], [0, f[1], size[1] / 2 - 2.1], [0, 0, 1]])
    R, t = look_at(rng.uniform(-3000, 3000, 3) + [0, 0, 1500], [0, 0, 1000])
    return Camera.opencv(name, size, K, dist, R, t)


def points_in_view(cam, n, seed=1):
    """World points whose projections fall inside the image (sampled on rays of pixels)."""
    rng = np.random.default_rng(seed)
    uv = rng.uniform([-0.5, -0.5], [cam.width - 0.5, cam.height - 0.5], (n, 2))
    xn = cam.pixels_to_normalized(uv)
    depth = rng.uniform(500, 8000, n)
    pc = np.column_stack([xn * depth[:, None], depth])
    return (pc - cam.t) @ cam.R, uv  # R^T (pc - t), row-wise


@pytest.mark.parametrize("dist", DISTORTIONS)
def test_project_matches_cv2(dist):
    cam = opencv_camera(dist)
    rng = np.random.default_rng(3)
    pts = rng.uniform([-1500, -1500, 0], [1500, 1500, 2200], (2000, 3))
    rvec = cv2.Rodrigues(cam.R)[0]
    ref = cv2.projectPoints(pts, rvec, cam.t, cam.K, dist)[0].reshape(-1, 2)
    uv = cam.project(pts)
    assert np.abs(uv - ref).max() < 1e-6


def test_project_behind_camera_is_nan():
    cam = opencv_camera(DISTORTIONS[1])
    front = cam.center + 1000 * cam.R[2]
    behind = cam.center - 1000 * cam.R[2]
    uv = cam.project(np.array([front, behind, cam.center]))
    assert np.all(np.isfinite(uv[0]))
    assert np.all(np.isnan(uv[1:]))
    assert np.all(np.isnan(cam.to_normalized(np.array([behind]))))


@pytest.mark.parametrize("dist", DISTORTIONS)
def test_pixels_to_normalized_inverts_projection(dist):
    cam = opencv_camera(dist)
    pts, uv = points_in_view(cam, 3000)
    assert np.abs(cam.project(pts) - uv).max() < 1e-8
    xn = cam.to_normalized(pts)
    assert np.abs(cam.pixels_to_normalized(uv) - xn).max() < 1e-10


def tsai_camera(kappa1=4e-4, sx=1.02, name="tsai", pose=None):
    R, t = pose if pose is not None else look_at([2500, -1800, 2000], [0, 0, 1000])
    return Camera.tsai(
        name, (640, 480), f=6.0, kappa1=kappa1, Cx=321.5, Cy=238.0, sx=sx, dx=0.0098, dy=0.0101,
        R=R, T=t,
    )  # fmt: skip


@pytest.mark.parametrize("kappa1", [4e-3, 0.0, -2e-3])
def test_tsai_model_definition(kappa1):
    cam = tsai_camera(kappa1)
    p = cam.tsai_params
    pts, uv = points_in_view(cam, 2000)
    # Sec. 4 equations, forward from the pixel: X_d, Y_d, then X_u = X_d (1 + κ1 r_d²).
    Xd = (uv[:, 0] - p["Cx"]) * p["dx"] / p["sx"]
    Yd = (uv[:, 1] - p["Cy"]) * p["dy"]
    s = 1 + kappa1 * (Xd**2 + Yd**2)
    xn = cam.to_normalized(pts)
    assert np.allclose(xn[:, 0] * p["f"], Xd * s, rtol=0, atol=1e-12)
    assert np.allclose(xn[:, 1] * p["f"], Yd * s, rtol=0, atol=1e-12)
    # project solves the cubic the other way.
    assert np.abs(cam.project(pts) - uv).max() < 1e-8


def test_tsai_equals_opencv_without_distortion():
    pose = look_at([2500, -1800, 2000], [0, 0, 1000])
    tsai = tsai_camera(0.0, pose=pose)
    ocv = Camera.opencv("o", (640, 480), tsai.K, np.zeros(5), *pose)
    assert tsai.K[0, 0] == pytest.approx(6.0 * 1.02 / 0.0098)
    pts, _ = points_in_view(ocv, 2000)
    assert np.abs(tsai.project(pts) - ocv.project(pts)).max() < 1e-9


def test_tsai_matches_opencv_series():
    # Inverting r_u = r_d (1 + κ' r_d²), κ' = κ1 f² in normalized units, gives the OpenCV
    # radial series k1 = -κ', k2 = 3κ'², k3 = -12κ'³ (Lagrange inversion): the two models
    # agree up to the O(κ'^4) remainder. The sensor radius is isotropic in Tsai's model, so
    # dx != dy and sx only enter K.
    pose = look_at([2500, -1800, 2000], [0, 0, 1000])
    kappa1 = 6e-4
    tsai = tsai_camera(kappa1, pose=pose)
    kp = kappa1 * 6.0**2
    ocv = Camera.opencv("o", (640, 480), tsai.K, [-kp, 3 * kp**2, 0, 0, -12 * kp**3], *pose)
    pts, _ = points_in_view(tsai, 2000)
    assert np.abs(tsai.project(pts) - ocv.project(pts)).max() < 0.05
    # while ignoring the distortion would be visibly wrong
    plain = Camera.opencv("p", (640, 480), tsai.K, np.zeros(5), *pose)
    assert np.abs(tsai.project(pts) - plain.project(pts)).max() > 2.0


LUT_CAMERAS = [
    lambda: opencv_camera(DISTORTIONS[0]),
    lambda: opencv_camera(DISTORTIONS[1]),
    lambda: opencv_camera(DISTORTIONS[2]),
    lambda: opencv_camera(DISTORTIONS[1], f=(1400.0, 1400.0), size=(1920, 1080)),
    lambda: opencv_camera(np.array([-0.3, 0.08, 0, 0, 0]), f=(350.0, 350.0)),
    lambda: tsai_camera(4e-3),
    lambda: tsai_camera(-2e-3),
]


@pytest.mark.parametrize("make", LUT_CAMERAS)
def test_lookup_table_error_below_bound(make):
    cam = make()
    rng = np.random.default_rng(7)
    # Every pixel position of the image, including its outermost half pixels.
    uv = rng.uniform([-0.5, -0.5], [cam.width - 0.5, cam.height - 0.5], (200_000, 2))
    corners = np.array([[-0.5, -0.5], [cam.width - 0.5, -0.5], [-0.5, cam.height - 0.5]])
    uv = np.vstack([uv, corners])
    xn = cam.pixels_to_normalized(uv)
    assert np.all(np.isfinite(xn))
    err = np.hypot(*(cam.lut_pixels(xn) - uv).T)
    assert err.max() < 0.1
    assert cam.lut_info["max_error_px"] < 0.1


def test_lookup_table_outside_is_nan():
    cam = opencv_camera(DISTORTIONS[1])
    far = np.array([[50.0, 0.0], [0.0, -50.0], [np.nan, 0.0]])
    assert np.all(np.isnan(cam.lut_pixels(far)))


def test_with_pose_shares_table():
    cam = opencv_camera(DISTORTIONS[1])
    R2, t2 = look_at([-2000, 2500, 1800], [0, 0, 900])
    moved = cam.with_pose(R2, t2)
    assert moved.lut_info["id"] == cam.lut_info["id"]
    fresh = Camera.opencv("x", cam.size, cam.K, cam.dist, R2, t2)
    pts, _ = points_in_view(fresh, 500)
    assert np.abs(moved.project(pts) - fresh.project(pts)).max() < 1e-9
    assert np.allclose(moved.center, [-2000, 2500, 1800])
    xn = moved.to_normalized(pts)
    assert np.abs(moved.lut_pixels(xn) - fresh.project(pts)).max() < 0.1


def test_properties_and_pickle():
    cam = opencv_camera(DISTORTIONS[2])
    assert cam.model == "opencv" and cam.name == "cam" and (cam.width, cam.height) == (640, 480)
    assert cam.dist.shape == (5,) and cam.dist[4] == 0.0
    assert np.allclose(cam.R @ cam.center + cam.t, 0)
    cam2 = pickle.loads(pickle.dumps(cam))
    pts, _ = points_in_view(cam, 100)
    assert np.array_equal(cam.project(pts), cam2.project(pts))
    tsai = tsai_camera()
    assert tsai.model == "tsai" and tsai.dist.shape == (0,)
    assert np.array_equal(pickle.loads(pickle.dumps(tsai)).project(pts), tsai.project(pts))


# Boundary tests for the array arguments.


ARRAY_METHODS = [
    ("project", 3),
    ("to_normalized", 3),
    ("pixels_to_normalized", 2),
    ("lut_pixels", 2),
]


@pytest.mark.parametrize("method,cols", ARRAY_METHODS)
def test_array_arguments(method, cols):
    cam = opencv_camera(DISTORTIONS[1])
    f = getattr(cam, method)
    rng = np.random.default_rng(0)
    base = rng.uniform(-0.3, 0.3, (50, cols)) if cols == 2 else points_in_view(cam, 50)[0]
    if method == "pixels_to_normalized":
        base = rng.uniform(0, 400, (50, 2))
    ref = f(base)
    assert ref.shape == (50, 2)
    assert np.array_equal(f(np.asfortranarray(base)), ref)
    wide = np.zeros((50, cols * 2))
    wide[:, ::2] = base
    assert np.array_equal(f(wide[:, ::2]), ref)  # non-contiguous
    assert np.array_equal(f(base.astype(np.float32)), f(base.astype(np.float32).astype(float)))
    assert f(np.zeros((0, cols))).shape == (0, 2)
    with pytest.raises(ValueError, match=rf"expected shape \(N, {cols}\), got \(50, {cols + 1}\)"):
        f(np.zeros((50, cols + 1)))
    with pytest.raises(ValueError, match="expected shape"):
        f(np.zeros(cols))
    with pytest.raises(ValueError, match="numeric"):
        f(np.array([["a"] * cols]))


def test_constructor_errors():
    K = np.array([[500.0, 0, 320], [0, 500, 240], [0, 0, 1]])
    R, t = look_at([2000, 0, 1000], [0, 0, 1000])
    with pytest.raises(ValueError, match="rotation"):
        Camera.opencv("a", (640, 480), K, np.zeros(5), R * 1.1, t)
    with pytest.raises(ValueError, match="focal"):
        Camera.opencv("a", (640, 480), np.diag([0.0, 500, 1]), np.zeros(5), R, t)
    with pytest.raises(ValueError, match="4 or 5"):
        Camera.opencv("a", (640, 480), K, np.zeros(3), R, t)
    with pytest.raises(ValueError, match=r"K: expected shape \(3, 3\)"):
        Camera.opencv("a", (640, 480), K[:2], np.zeros(5), R, t)
    with pytest.raises(ValueError, match="non-finite"):
        Camera.opencv("a", (640, 480), K, np.zeros(5), R, t * np.nan)
    with pytest.raises(ValueError, match="size"):
        Camera.opencv("a", (640,), K, np.zeros(5), R, t)
    with pytest.raises(ValueError, match="f .*> 0"):
        Camera.tsai("a", (640, 480), 0.0, 0.0, 320, 240, 1, 0.01, 0.01, R, t)
    with pytest.raises(ValueError, match="rotation"):
        cam = Camera.opencv("a", (640, 480), K, np.zeros(5), R, t)
        cam.with_pose(np.eye(3) * 2, t)


# calibration.toml


def some_cameras():
    return [
        opencv_camera(DISTORTIONS[1], name="A", seed=1),
        opencv_camera(DISTORTIONS[2], name="B", seed=2, size=(800, 600)),
        tsai_camera(3e-3, name="C"),
    ]


@pytest.mark.parametrize("units", ["m", "mm"])
def test_calibration_round_trip(tmp_path, units):
    cams = some_cameras()
    path = save_calibration(tmp_path / "calibration.toml", cams, units=units)
    text = path.read_text()
    assert ('units = "mm"' in text) == (units == "mm")
    back = load_calibration(path)
    assert [c.name for c in back] == ["A", "B", "C"]
    for a, b in zip(cams, back, strict=True):
        assert (a.model, a.size) == (b.model, b.size)
        assert np.allclose(a.R, b.R, atol=1e-12) and np.allclose(a.t, b.t, atol=1e-9)
        pts, _ = points_in_view(a, 200)
        assert np.abs(a.project(pts) - b.project(pts)).max() < 1e-7
    # metres on disk: a 3 m translation reads as 3 in the file
    if units == "m":
        assert np.allclose(np.abs(cams[0].t).max() / 1000, np.abs(back[0].t).max() / 1000)


ANIPOSE = """
[cam_0]
name = "left"
size = [ 1920.0, 1080.0,]
matrix = [ [ 1400.0, 0.0, 960.0,], [ 0.0, 1400.0, 540.0,], [ 0.0, 0.0, 1.0,],]
distortions = [ -0.1, 0.02, 0.0, 0.0, 0.0,]
rotation = [ 0.1, 0.2, 0.3,]
translation = [ 0.5, -0.2, 3.0,]
fisheye = false

[cam_1]
name = "right"
size = [ 1920, 1080,]
matrix = [ [ 1400.0, 0.0, 960.0,], [ 0.0, 1400.0, 540.0,], [ 0.0, 0.0, 1.0,],]
distortions = [ -0.1, 0.02, 0.0, 0.0,]
rotation = [ 0.0, -0.5, 0.0,]
translation = [ -0.5, 0.2, 3.0,]

[metadata]
adjusted = false
error = 0.0
"""


def test_load_pose2sim_file(tmp_path):
    path = tmp_path / "calibration.toml"
    path.write_text(ANIPOSE)
    left, right = load_calibration(path)
    assert left.name == "left" and left.size == (1920, 1080)
    assert np.allclose(left.t, [500, -200, 3000])  # metres → mm
    assert np.allclose(left.R, cv2.Rodrigues(np.array([0.1, 0.2, 0.3]))[0])
    assert right.dist.shape == (5,)
    (tmp_path / "mm.toml").write_text(ANIPOSE.replace("error = 0.0", 'units = "mm"'))
    assert np.allclose(load_calibration(tmp_path / "mm.toml")[0].t, [0.5, -0.2, 3.0])


def _set(table, key, value):
    def edit(doc):
        if value is None:
            del doc[table][key]
        else:
            doc[table][key] = value

    return edit


BAD_FILES = [
    (_set("cam_1", "matrix", None), "right", "matrix", "missing"),
    (_set("cam_0", "matrix", [[1400.0, 0, 960], [0, 1400, 540]]), "left", "matrix", r"\(3, 3\)"),
    (_set("cam_0", "rotation", np.diag([1.0, 2, 1]).tolist()), "left", "rotation", "rotation"),
    (_set("cam_0", "translation", [float("nan"), 0.0, 3.0]), "left", "translation", "NaN"),
    (_set("cam_1", "matrix", [[0.0, 0, 9], [0, 1, 5], [0, 0, 1]]), "right", "matrix", "focal"),
    (_set("cam_1", "name", "left"), "left", "name", "duplicate"),
    (_set("cam_1", "distortions", [0.1, 0.2]), "right", "distortions", "shape"),
    (_set("cam_0", "size", [640, 0]), "left", "size", "positive"),
]


@pytest.mark.parametrize("edit,camera,field,what", BAD_FILES)
def test_bad_calibration_files(tmp_path, edit, camera, field, what):
    import tomli_w
    import tomllib

    doc = tomllib.loads(ANIPOSE)
    edit(doc)
    path = tmp_path / "bad_calibration.toml"
    path.write_text(tomli_w.dumps(doc))
    with pytest.raises(CalibrationError, match=what) as info:
        load_calibration(path)
    msg = str(info.value)
    assert str(path) in msg and f"'{camera}'" in msg and f"'{field}'" in msg


def test_bad_tsai_and_missing_file(tmp_path):
    path = save_calibration(tmp_path / "c.toml", [tsai_camera(1e-3, name="T")], units="mm")
    path.write_text(path.read_text().replace("f = 6.0", "f = 0.0"))
    with pytest.raises(CalibrationError, match=r"camera 'T'.*field 'f'"):
        load_calibration(path)
    with pytest.raises(FileNotFoundError):
        load_calibration(tmp_path / "nope.toml")
    assert voxmocap.load_calibration is load_calibration


def test_constructor_array_arguments():
    K = np.array([[500.0, 0, 320], [0, 500, 240], [0, 0, 1]])
    R, t = look_at([2000, 0, 1000], [0, 0, 1000])
    ref = Camera.opencv("a", (640, 480), K, np.zeros(5), R, t)
    pts, _ = points_in_view(ref, 20)
    variants = [
        dict(K=np.asfortranarray(K), R=np.asfortranarray(R)),
        dict(K=K.astype(np.float32).astype(np.float64), t=t.reshape(3, 1)),
        dict(K=np.repeat(K, 2, axis=1)[:, ::2], R=np.repeat(R, 2, axis=1)[:, ::2]),  # strided
        dict(K=K.tolist(), R=R.tolist(), t=t.tolist()),
        dict(dist=np.zeros(4)),
        dict(dist=np.zeros(0)),
    ]
    for v in variants:
        args = dict(K=K, dist=np.zeros(5), R=R, t=t) | v
        cam = Camera.opencv("a", (640, 480), args["K"], args["dist"], args["R"], args["t"])
        assert np.allclose(cam.project(pts), ref.project(pts), atol=1e-9)
    assert np.allclose(Camera.opencv("i", (640, 480), K.astype(int), [0] * 5, R, t).K, K)
    with pytest.raises(ValueError, match=r"R: expected shape \(3, 3\), got \(3, 2\)"):
        Camera.opencv("a", (640, 480), K, np.zeros(5), R[:, :2], t)
    with pytest.raises(ValueError, match=r"t: expected shape \(3,\), got \(4,\)"):
        Camera.opencv("a", (640, 480), K, np.zeros(5), R, np.zeros(4))
    with pytest.raises(ValueError, match="numeric"):
        Camera.opencv("a", (640, 480), np.full((3, 3), "x"), np.zeros(5), R, t)
    with pytest.raises(ValueError, match=r"R: expected shape"):
        ref.with_pose(np.eye(2), t)
    with pytest.raises(ValueError, match=r"T: expected shape"):
        Camera.tsai("a", (640, 480), 6.0, 0.0, 320, 240, 1, 0.01, 0.01, R, np.zeros(2))
