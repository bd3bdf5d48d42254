"""`voxmocap segment` and `voxmocap info` on a small sequence folder written here (MJPG video)."""

import shutil

import cv2
import numpy as np
import pytest

from test_segment import H, W, make_background, render
from voxmocap import Camera, save_calibration
from voxmocap.cli import main

N_FRAMES = 6
CAMS = ("c1", "c2")


def write_video(path, frames):
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10, (W, H))
    assert w.isOpened()
    for f in frames:
        w.write(f)
    w.release()


def write_images(folder, frames):
    folder.mkdir(parents=True)
    for i, f in enumerate(frames):
        cv2.imwrite(str(folder / f"{i:06d}.png"), f)


def mjpg(frame):
    """The frame as it comes back from an MJPG video (JPEG at OpenCV's default quality)."""
    return cv2.imdecode(cv2.imencode(".jpg", frame)[1], cv2.IMREAD_COLOR)


def iou(mask, person):
    return ((mask > 0) & person).sum() / ((mask > 0) | person).sum()


@pytest.fixture()
def seq(tmp_path):
    """Two cameras with the same frames as MJPG video and as PNG images, the empty scene as
    video (c2) and as PNG images extracted from such a video (c1), the true person masks and
    the lossless empty frames."""
    root = tmp_path / "seq"
    for d in ("video", "background"):
        (root / d).mkdir(parents=True)
    K = np.array([[200.0, 0, W / 2], [0, 200.0, H / 2], [0, 0, 1]])
    cams = [
        Camera.opencv(c, (W, H), K, np.zeros(5), np.eye(3), np.array([0.0, 0.0, 3000.0 + 100 * i]))
        for i, c in enumerate(CAMS)
    ]
    save_calibration(root / "calibration.toml", cams)
    truth, lossless = {}, {}
    for k, cam in enumerate(CAMS):
        rng = np.random.default_rng(10 + k)
        bg = make_background(rng)
        empty = [render(bg, rng)[0] for _ in range(30)]
        lossless[cam] = empty
        if k == 0:
            write_images(root / "background" / cam, [mjpg(f) for f in empty])
        else:
            write_video(root / "background" / f"{cam}.avi", empty)
        frames, masks = [], []
        for i in range(N_FRAMES):
            frame, person, _, _ = render(bg, rng, cx=50 + 10 * i, shadow=True, highlight=True)
            frames.append(frame)
            masks.append(person)
        write_video(root / "video" / f"{cam}.avi", frames)
        write_images(root / "images" / cam, frames)
        truth[cam] = masks
    return root, truth, lossless


def test_segment_writes_silhouettes_and_debug(seq, tmp_path, capsys):
    root, truth, _ = seq
    out = tmp_path / "out"
    # --window 0: the neighbourhood test finds JPEG's colour bleeding around this small
    # figure consistent enough to take (IoU 0.75-0.84, up to 127 px beyond 3 px of it;
    # test_default_window_on_mjpg below), so these bounds are for the per-pixel rule.
    args = ["segment", str(root), "--out", str(out), "--debug", "--save-models", "--window", "0"]
    assert main(args) == 0
    for cam in CAMS:
        files = sorted((out / "silhouettes" / cam).glob("*.png"))
        assert [f.name for f in files] == [f"{i:06d}.png" for i in range(N_FRAMES)]
        for i, f in enumerate(files):
            mask = cv2.imread(str(f), cv2.IMREAD_UNCHANGED)
            assert mask.shape == (H, W) and mask.dtype == np.uint8
            person = truth[cam][i]
            # JPEG rings and bleeds colour up to 2-3 px around the (small) figure; that halo is
            # the main error (IoU ~0.82-0.88 here); the shadow and highlight are not taken.
            near = cv2.distanceTransform((~person).astype(np.uint8), cv2.DIST_L2, 3) <= 3
            assert iou(mask, person) > 0.8
            assert ((mask > 0) & ~near).sum() < 60  # measured at most 29 of 19200 px
            assert (mask[person] > 0).mean() > 0.98
        debug = cv2.imread(str(out / "debug" / cam / "000000.png"))
        assert debug.shape == (H, W, 3)
        assert (out / "background_models" / f"{cam}.npz").is_file()
    assert not (out / "skipped_frames.csv").exists()


def test_default_window_on_mjpg(seq, tmp_path):
    """The default neighbourhood test on MJPG: the whole figure, a wider halo (measured)."""
    root, truth, _ = seq
    out = tmp_path / "out"
    assert main(["segment", str(root), "--out", str(out)]) == 0
    for cam in CAMS:
        for i in range(N_FRAMES):
            mask = cv2.imread(str(out / "silhouettes" / cam / f"{i:06d}.png"), cv2.IMREAD_UNCHANGED)
            person = truth[cam][i]
            near = cv2.distanceTransform((~person).astype(np.uint8), cv2.DIST_L2, 3) <= 3
            assert iou(mask, person) > 0.72  # measured 0.75-0.84
            assert ((mask > 0) & ~near).sum() < 200  # measured at most 127 of 19200 px
            assert (mask[person] > 0).mean() > 0.98


def test_segment_lossless_images(seq, tmp_path):
    root, truth, lossless = seq
    for cam in CAMS:  # a lossless empty scene to go with the lossless frames of images/
        shutil.rmtree(root / "background" / cam, ignore_errors=True)
        (root / "background" / f"{cam}.avi").unlink(missing_ok=True)
        write_images(root / "background" / cam, lossless[cam])
    out = tmp_path / "out"
    assert main(["segment", str(root), "--out", str(out), "--input", "images"]) == 0
    for cam in CAMS:
        for i in range(N_FRAMES):
            mask = cv2.imread(str(out / "silhouettes" / cam / f"{i:06d}.png"), cv2.IMREAD_UNCHANGED)
            assert iou(mask, truth[cam][i]) >= 0.95


def test_segment_frame_range_and_skip_policy(seq, tmp_path):
    root, _, _ = seq
    path = root / "video" / "c2.avi"
    data = bytearray(path.read_bytes())
    at = data.find(b"00dc", len(data) // 2)
    data[at + 8 : at + 400] = bytes(392)  # corrupt one frame of c2
    path.write_bytes(bytes(data))
    out = tmp_path / "out"
    assert main(["segment", str(root), "--out", str(out)]) == 2  # default policy: stop
    assert main(["segment", str(root), "--out", str(out), "--on-error", "skip"]) == 0
    skipped = (out / "skipped_frames.csv").read_text().splitlines()
    assert len(skipped) == 2 and skipped[1].split(",")[1] == "c2"
    bad = int(skipped[1].split(",")[0])
    written = sorted(p.stem for p in (out / "silhouettes" / "c1").glob("*.png"))
    assert written == [f"{i:06d}" for i in range(N_FRAMES) if i != bad]
    out2 = tmp_path / "out2"
    assert main(["segment", str(root), "--out", str(out2), "--frames", "1:3", "--no-cleanup"]) == 0
    assert sorted(p.name for p in (out2 / "silhouettes" / "c1").glob("*.png")) == [
        "000001.png",
        "000002.png",
    ]


def test_segment_errors(seq, tmp_path, capsys):
    root, _, _ = seq
    (root / "background" / "c2.avi").unlink()
    assert main(["segment", str(root), "--out", str(tmp_path / "o")]) == 2
    assert "camera c2: no background" in capsys.readouterr().err
    assert main(["segment", str(tmp_path / "nope"), "--out", str(tmp_path / "o")]) == 2
    assert main(["segment", str(root), "--out", str(tmp_path / "o"), "--frames", "a:b"]) == 2
    assert main(["segment", str(root), "--out", str(tmp_path / "o"), "--min-area", "-3"]) == 2


def test_info_on_a_good_sequence(seq, capsys):
    root, _, _ = seq
    assert main(["info", str(root)]) == 0
    out = capsys.readouterr().out
    assert "inputs     video, images, background" in out
    assert "problems   none" in out
    assert f"{N_FRAMES} frames {W}x{H}" in out and "c1" in out and "c2" in out


def test_info_lists_every_problem(seq, capsys):
    root, _, _ = seq
    data = (root / "video" / "c1.avi").read_bytes()
    (root / "video" / "c1.avi").write_bytes(data[: int(len(data) * 0.5)])  # truncated
    (root / "video" / "c9.avi").write_bytes(data[:100])  # a camera the calibration lacks
    (root / "images" / "c2" / "000003.png").unlink()
    sil = root / "silhouettes" / "c1"
    sil.mkdir(parents=True)
    for i in (0, 1, 3):  # frame 2 missing
        cv2.imwrite(str(sil / f"{i:06d}.png"), np.zeros((H, W), np.uint8))
    cv2.imwrite(str(sil / "000004.png"), np.zeros((H + 2, W, 3), np.uint8))  # wrong size, colour
    assert main(["info", str(root)]) == 2
    out = capsys.readouterr().out
    assert "camera c1: c1.avi reports 6 frames but only" in out
    assert "video/c9.avi: no camera named 'c9'" in out
    assert "silhouettes: no frames for camera(s) c2" in out
    assert "silhouettes: camera c1: 1 missing frame(s)" in out and "first 000002" in out
    assert "first frame 000004 is 160x122, calibration says 160x120" in out
    assert "images: camera c2: 1 missing frame(s)" in out
    # --quick trusts the container: the truncation goes unnoticed, the rest is still found.
    assert main(["info", str(root), "--quick"]) == 2
    assert "reports 6 frames" not in capsys.readouterr().out


def test_info_without_calibration_or_input(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    assert main(["info", str(tmp_path / "empty")]) == 2
    out = capsys.readouterr().out
    assert "calibration.toml is missing" in out and "no input frames" in out


def test_info_imports_calibration(seq, tmp_path, capsys):
    from test_calibration_import import z_down_rig
    from voxmocap import load_calibration
    from voxmocap.calibration_import import write_opencv_camera

    root, _, _ = seq
    rig = z_down_rig()[:2]
    files = []
    for cam, name in zip(rig, CAMS, strict=True):
        cam.name, cam.size = name, (W, H)
        write_opencv_camera(tmp_path / f"{name}.yml", cam)
        files.append(str(tmp_path / f"{name}.yml"))
    args = ["info", str(root), "--import-calibration", *files, "--world", "z-down"]
    assert main(args) == 2
    assert "exists; pass --force" in capsys.readouterr().err
    assert main([*args, "--force"]) == 0
    assert "wrote" in capsys.readouterr().out
    cams = load_calibration(root / "calibration.toml")
    assert [c.name for c in cams] == list(CAMS)
    assert all(c.center[2] == pytest.approx(1800.0) for c in cams)


def test_sequence_gives_raw_frames_background_and_masks(seq):
    from voxmocap.sequence import Sequence
    from voxmocap.video import FrameReadError

    root, truth, _ = seq
    s = Sequence(root, segmentation={"detection_rate": 0.9999, "min_area": 50})
    assert s.input_kinds == ["video", "images", "background"]
    assert s.raw_kind == "video" and s.n_frames == N_FRAMES and s.frames == list(range(N_FRAMES))
    frames = s.raw_frames(2)
    assert len(frames) == 2 and frames[0].shape == (H, W, 3) and frames[0].dtype == np.uint8
    assert len(s.background("c1")) == 30 and len(s.background("c2", max_frames=7)) == 7
    masks = s.masks(2)  # no silhouettes/: segmented from the video
    assert s.segmenter().models[0].detection_rate == 0.9999
    for cam, mask in zip(CAMS, masks, strict=True):
        assert mask.shape == (H, W) and iou(mask, truth[cam][2]) > 0.8
    with pytest.raises(FrameReadError, match="out of range"):
        s.raw_frames(N_FRAMES)
    with pytest.raises(ValueError, match="camera"):
        s.background("c7")
    s.close()
    with pytest.raises(ValueError, match="unknown"):
        Sequence(root, segmentation={"radius": 2}).masks(0)


def test_sequence_silhouettes_win(seq):
    from voxmocap.sequence import Sequence

    root, _, _ = seq
    for cam in CAMS:
        (root / "silhouettes" / cam).mkdir(parents=True)
        for i in range(3):
            cv2.imwrite(
                str(root / "silhouettes" / cam / f"{i:06d}.png"), np.full((H, W), i, np.uint8)
            )
    s = Sequence(root)
    assert s.input_kinds == ["video", "images", "silhouettes", "background"]
    assert s.n_frames == 3
    assert (s.masks(1)[0] == 1).all()  # read from silhouettes/, not segmented
    assert s.raw_frames(1)[1].shape == (H, W, 3)


def test_sequence_without_background_cannot_segment(seq):
    from voxmocap.sequence import Sequence

    root, _, _ = seq
    shutil.rmtree(root / "background")
    s = Sequence(root)
    with pytest.raises(ValueError, match="camera c1: no background"):
        s.masks(0)
