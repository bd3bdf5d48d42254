"""The model overlay: drawn where the camera projects the model, for both outputs formats."""

import types

import cv2
import numpy as np
import pytest

from voxmocap import Camera
from voxmocap.body import POINT_NAMES, BodyModel, make_state
from voxmocap.plots import OverlayWriter, draw_model, render_voxels


def _camera():
    # 4 m in front of the person (world x), looking back along -x, z up in the image.
    K = np.array([[500.0, 0, 320], [0, 500.0, 240], [0, 0, 1]])
    R = np.array([[0.0, 1, 0], [0, 0, -1], [-1, 0, 0]])  # world→camera
    C = np.array([4000.0, 0, 1000])
    return Camera.opencv("front", (640, 480), K, np.zeros(5), R, -R @ C)


def _state():
    return make_state([0.0, 0.0, 1000.0], np.eye(3), np.zeros(16))


def test_draw_model_marks_the_projected_points():
    cam, model, state = _camera(), BodyModel(), _state()
    blank = np.zeros((480, 640, 3), np.uint8)
    img = draw_model(blank, cam, model, state)
    assert blank.max() == 0  # input untouched
    uv = cam.project(model.points(state))
    for name in ("head", "foot_l", "fingertips_r", "knee_l"):
        u, v = np.round(uv[POINT_NAMES.index(name)]).astype(int)
        assert img[v - 1 : v + 2, u - 1 : u + 2].max() > 0, f"{name} not drawn"
    # nothing far from the body: the top-left corner stays black
    assert img[:40, :40].max() == 0
    # a grey image is accepted
    assert draw_model(np.zeros((480, 640), np.uint8), cam, model, state).shape == (480, 640, 3)
    with pytest.raises(ValueError, match="image: expected"):
        draw_model(np.zeros((480, 640, 3), np.float32), cam, model, state)


def test_render_voxels_colours_by_label():
    cam = _camera()
    centers = np.array([[0.0, 0, 1000], [0.0, 300, 1000]])
    img = render_voxels(cam, centers, 25.0, labels=np.array([0, 1]))
    uv = np.round(cam.project(centers)).astype(int)
    a = img[uv[0, 1], uv[0, 0]]
    b = img[uv[1, 1], uv[1, 0]]
    assert a.max() > 0 and b.max() > 0 and not np.array_equal(a, b)
    with pytest.raises(ValueError, match="labels: expected shape"):
        render_voxels(cam, centers, 25.0, labels=np.array([0]))


@pytest.mark.parametrize("fmt", ["png", "mp4"])
def test_overlay_writer(tmp_path, fmt):
    cam, model, state = _camera(), BodyModel(), _state()
    voxels = types.SimpleNamespace(centers=model.points(state), voxel_size=25.0)
    path = tmp_path / ("overlay" if fmt == "png" else "overlay.mp4")
    with OverlayWriter(path, cam, fmt, fps=10) as w:
        for k in range(3):
            frame = w.compose(None, model, state if k != 1 else None, voxels, caption=f"{k}")
            assert frame.shape == (480, 1280, 3)
            w.add(k, frame)
    if fmt == "png":
        files = sorted(p.name for p in path.iterdir())
        assert files == ["000000.png", "000001.png", "000002.png"]
        assert cv2.imread(str(path / "000000.png")).shape == (480, 1280, 3)
    else:
        cap = cv2.VideoCapture(str(path))
        assert cap.isOpened() and int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == 3
        cap.release()
        assert [p.name for p in tmp_path.iterdir()] == ["overlay.mp4"]  # no temporary left
