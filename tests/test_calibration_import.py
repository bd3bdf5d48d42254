"""Import of OpenCV FileStorage camera files; z-down worlds re-expressed with z up."""

import cv2
import numpy as np
import pytest

from voxmocap.calibration_import import (
    WORLD_ROTATIONS,
    ImportedCamera,
    import_cameras,
    read_opencv_cameras,
    write_opencv_camera,
)


def look_at(centre, target, up):
    """World→camera R, t (mm) of a camera at `centre` looking at `target`; image y along -up."""
    z = np.asarray(target, float) - centre
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.stack([x, y, z])
    return R, -R @ centre


def z_down_rig():
    """Four cameras around a person in a world whose z axis points into the floor (mm)."""
    cams = []
    for i, angle in enumerate(np.linspace(0, 2 * np.pi, 4, endpoint=False)):
        centre = np.array([3000 * np.cos(angle), 3000 * np.sin(angle), -1800.0])  # above floor
        R, t = look_at(centre, np.array([0.0, 0.0, -900.0]), up=np.array([0.0, 0.0, -1.0]))
        K = np.array([[800.0 + 10 * i, 0, 320 + i], [0, 805.0, 240 - i], [0, 0, 1]])
        dist = np.array([-0.2 + 0.01 * i, 0.05, 0.001, -0.0005, 0.01])
        cams.append(ImportedCamera(f"cam{i}", (640, 480), K, dist, R, t))
    return cams


def project(cam, points):
    # To camera coordinates here, not through a Rodrigues vector (ill-conditioned near pi).
    p_cam = points @ cam.R.T + cam.t
    zero = np.zeros(3)
    uv, _ = cv2.projectPoints(p_cam.reshape(-1, 1, 3), zero, zero, cam.K, cam.dist)
    return uv.reshape(-1, 2)


def test_yaml_and_xml_round_trip(tmp_path):
    cams = z_down_rig()
    for ext in ("yml", "xml"):
        for cam in cams:
            write_opencv_camera(tmp_path / f"{cam.name}.{ext}", cam, units="m")
        got = [read_opencv_cameras(tmp_path / f"{c.name}.{ext}", units="m")[0] for c in cams]
        for a, b in zip(cams, got, strict=True):
            assert b.name == a.name and b.size == a.size
            np.testing.assert_allclose(b.K, a.K)
            np.testing.assert_allclose(b.dist, a.dist)
            np.testing.assert_allclose(b.R, a.R, atol=1e-12)
            np.testing.assert_allclose(b.t, a.t, atol=1e-9)  # metres in the file, mm here


def test_common_key_spellings_and_units(tmp_path):
    cam = z_down_rig()[1]
    fs = cv2.FileStorage(str(tmp_path / "left.xml"), cv2.FILE_STORAGE_WRITE)
    fs.write("cameraMatrix", cam.K)
    fs.write("distCoeffs", cam.dist[:4].reshape(-1, 1))
    fs.write("R", cam.R)
    fs.write("T", cam.t.reshape(3, 1) / 10.0)  # cm
    fs.startWriteStruct("imageSize", cv2.FileNode_SEQ)
    fs.write("", 640)
    fs.write("", 480)
    fs.endWriteStruct()
    fs.release()
    (got,) = read_opencv_cameras(tmp_path / "left.xml", units="cm")
    assert got.name == "left" and got.size == (640, 480)
    np.testing.assert_allclose(got.dist, cam.dist[:4])
    np.testing.assert_allclose(got.R, cam.R)
    np.testing.assert_allclose(got.t, cam.t, rtol=1e-12)


def test_multi_camera_file_with_extrinsic_matrix(tmp_path):
    cams = z_down_rig()[:2]
    fs = cv2.FileStorage(str(tmp_path / "rig.yaml"), cv2.FILE_STORAGE_WRITE)
    for c in cams:
        fs.startWriteStruct(c.name, cv2.FileNode_MAP)
        fs.write("K", c.K)
        fs.write("D", c.dist.reshape(1, -1))
        fs.write("extrinsics", np.hstack([c.R, c.t.reshape(3, 1)]))
        fs.write("image_width", 640)
        fs.write("image_height", 480)
        fs.endWriteStruct()
    fs.release()
    got = read_opencv_cameras(tmp_path / "rig.yaml")
    assert [c.name for c in got] == ["cam0", "cam1"]
    for a, b in zip(cams, got, strict=True):
        np.testing.assert_allclose(b.R, a.R)
        np.testing.assert_allclose(b.t, a.t)


def test_camera_to_world_pose_is_inverted(tmp_path):
    cam = z_down_rig()[2]
    centre = -cam.R.T @ cam.t
    fs = cv2.FileStorage(str(tmp_path / "c.yml"), cv2.FILE_STORAGE_WRITE)
    fs.write("camera_matrix", cam.K)
    fs.write("rotation_vector", cv2.Rodrigues(cam.R.T)[0])  # R_world_cam
    fs.write("translation", centre)
    fs.write("image_width", 640)
    fs.write("image_height", 480)
    fs.release()
    (got,) = read_opencv_cameras(tmp_path / "c.yml", camera_to_world=True)
    np.testing.assert_allclose(got.R, cam.R, atol=1e-12)
    np.testing.assert_allclose(got.t, cam.t, atol=1e-9)
    assert got.dist.size == 0


def test_z_down_world_to_z_up_keeps_every_projection(tmp_path):
    cams = z_down_rig()
    for c in cams:
        write_opencv_camera(tmp_path / f"{c.name}.yml", c)
    up = import_cameras(sorted(tmp_path.glob("*.yml")), world="z-down")
    rng = np.random.default_rng(3)
    points_old = rng.uniform([-800, -800, -1900], [800, 800, 0], (200, 3))  # z <= 0: above floor
    points_new = points_old @ WORLD_ROTATIONS["z-down"].T
    assert (points_new[:, 2] >= 0).all()
    for old, new in zip(cams, up, strict=True):
        uv = project(old, points_old)
        seen = (uv >= 0).all(1) & (uv < [640, 480]).all(1)  # the distortion model holds in view
        assert seen.sum() > 50
        np.testing.assert_allclose(project(new, points_new)[seen], uv[seen], atol=1e-9)
        # The camera centres, above the floor, now have positive z.
        assert (-new.R.T @ new.t)[2] == pytest.approx(1800.0)
        assert np.linalg.det(new.R) == pytest.approx(1.0)
    # Without the conversion the same points would not project the same way.
    assert not np.allclose(project(cams[0], points_new), project(cams[0], points_old))


def test_y_up_rotation_is_a_rotation():
    M = WORLD_ROTATIONS["y-up"]
    np.testing.assert_allclose(M @ M.T, np.eye(3))
    assert np.linalg.det(M) == pytest.approx(1.0)
    np.testing.assert_allclose(M @ [0, 1, 0], [0, 0, 1])


def test_bad_files_give_clear_errors(tmp_path):
    cam = z_down_rig()[0]
    with pytest.raises(FileNotFoundError):
        read_opencv_cameras(tmp_path / "none.yml")
    (tmp_path / "junk.yml").write_text("this: [is: not, valid")
    with pytest.raises(ValueError, match="junk.yml"):
        read_opencv_cameras(tmp_path / "junk.yml")

    def write(name, **entries):
        fs = cv2.FileStorage(str(tmp_path / name), cv2.FILE_STORAGE_WRITE)
        for k, v in entries.items():
            fs.write(k, v)
        fs.release()
        return tmp_path / name

    base = {"camera_matrix": cam.K, "R": cam.R, "T": cam.t, "image_width": 640, "image_height": 480}
    with pytest.raises(ValueError, match="no camera found"):
        read_opencv_cameras(write("a.yml", foo=1.0))
    with pytest.raises(ValueError, match="no translation"):
        read_opencv_cameras(write("b.yml", **{k: v for k, v in base.items() if k != "T"}))
    with pytest.raises(ValueError, match="not a rotation matrix"):
        read_opencv_cameras(write("c.yml", **{**base, "R": 2 * cam.R}))
    with pytest.raises(ValueError, match="no image size"):
        read_opencv_cameras(write("d.yml", **{k: v for k, v in base.items() if "image" not in k}))
    (ok,) = read_opencv_cameras(tmp_path / "d.yml", size=(320, 240))
    assert ok.size == (320, 240)
    with pytest.raises(ValueError, match="3x3"):
        read_opencv_cameras(write("e.yml", **{**base, "camera_matrix": np.eye(4)}))
    with pytest.raises(ValueError, match="distortion"):
        read_opencv_cameras(write("f.yml", **{**base, "dist": np.zeros((1, 3))}))
    with pytest.raises(ValueError, match="units"):
        read_opencv_cameras(tmp_path / "d.yml", units="inch")
    with pytest.raises(ValueError, match="world"):
        import_cameras([tmp_path / "d.yml"], world="x-up", size=(640, 480))
    write_opencv_camera(tmp_path / "g.yml", cam)
    with pytest.raises(ValueError, match="unique"):
        import_cameras([tmp_path / "g.yml", tmp_path / "g.yml"])


def test_import_to_calibration_toml_keeps_camera_projection(tmp_path):
    """File → calibration.toml → load_calibration; Camera.project agrees with the z-down rig."""
    from voxmocap import load_calibration
    from voxmocap.calibration_import import import_calibration

    cams = z_down_rig()
    files = []
    for c in cams:
        write_opencv_camera(tmp_path / f"{c.name}.xml", c, units="m")
        files.append(tmp_path / f"{c.name}.xml")
    written = import_calibration(files, tmp_path / "calibration.toml", units="m", world="z-down")
    loaded = load_calibration(tmp_path / "calibration.toml")
    assert [c.name for c in loaded] == [c.name for c in cams]
    rng = np.random.default_rng(4)
    points_old = rng.uniform([-800, -800, -1900], [800, 800, 0], (300, 3))
    points_new = points_old @ WORLD_ROTATIONS["z-down"].T
    for old, new, back in zip(cams, written, loaded, strict=True):
        camera_old = old.to_camera()  # the same camera in the z-down world
        uv = camera_old.project(points_old)
        seen = (uv >= 0).all(1) & (uv < [640, 480]).all(1)
        assert seen.sum() > 50
        np.testing.assert_allclose(new.project(points_new)[seen], uv[seen], atol=1e-6)
        np.testing.assert_allclose(back.project(points_new)[seen], uv[seen], atol=1e-6)
        np.testing.assert_allclose(back.center, new.center, atol=1e-6)
        assert back.center[2] == pytest.approx(1800.0)  # cameras above the floor: z > 0
        np.testing.assert_allclose(project(old, points_old)[seen], uv[seen], atol=1e-6)


def test_rational_model_is_rejected_unless_zero():
    cam = z_down_rig()[0]
    cam8 = ImportedCamera(cam.name, cam.size, cam.K, np.r_[cam.dist, 0, 0, 0], cam.R, cam.t)
    np.testing.assert_allclose(cam8.to_camera().dist, cam.dist)
    cam8.dist[6] = 0.1
    with pytest.raises(ValueError, match="only k1 k2 p1 p2 k3"):
        cam8.to_camera()
