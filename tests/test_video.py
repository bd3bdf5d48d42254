"""Readers on small videos and image folders written here (MJPG .avi, PNG)."""

import logging

import cv2
import numpy as np
import pytest

from voxmocap.video import (
    FrameReadError,
    ImageFolderSource,
    InputError,
    MultiCameraReader,
    VideoSource,
    background_source,
    raw_sources,
    read_background,
    write_skipped,
)

W, H, N = 64, 48, 20


def frame_image(i, cam=0):
    """A frame whose top-left 16x16 block encodes the frame index (survives JPEG)."""
    rng = np.random.default_rng(100 * cam + i)
    img = rng.integers(0, 255, (H, W, 3), dtype=np.uint8)
    img[:16, :16] = i * 8  # i < 32
    return img


def frame_index(img):
    return round(float(img[4:12, 4:12].mean()) / 8)


def write_video(path, n=N, cam=0, size=(W, H)):
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10, size)
    assert w.isOpened()
    for i in range(n):
        img = frame_image(i, cam)
        w.write(cv2.resize(img, size) if size != (W, H) else img)
    w.release()
    return path


def write_images(folder, n=N, cam=0, skip=()):
    folder.mkdir(parents=True, exist_ok=True)
    for i in range(n):
        if i not in skip:
            cv2.imwrite(str(folder / f"{i:06d}.png"), frame_image(i, cam))
    return folder


def test_video_frames_in_order_and_random_access(tmp_path):
    src = VideoSource("c1", write_video(tmp_path / "c1.avi"))
    assert len(src) == N and src.size == (W, H)
    assert [frame_index(src.read(i)) for i in range(N)] == list(range(N))
    assert frame_index(src.read(7)) == 7 and frame_index(src.read(3)) == 3
    img = src.read(0)
    assert img.dtype == np.uint8 and img.shape == (H, W, 3) and img.flags.c_contiguous
    with pytest.raises(FrameReadError, match="c1, frame 000020: out of range"):
        src.read(N)


def test_truncated_video(tmp_path):
    path = write_video(tmp_path / "c2.avi")
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * 0.6)])
    src = VideoSource("c2", path)
    readable = src.count_readable()
    assert 0 < readable < N  # the container still claims N frames
    assert len(src) == N
    assert frame_index(src.read(readable - 1)) == readable - 1
    with pytest.raises(FrameReadError) as err:
        src.read(readable)
    assert err.value.camera == "c2" and err.value.frame == readable
    assert "truncated or corrupt" in str(err.value) and f"{readable:06d}" in str(err.value)
    # The reader recovers: earlier frames still read after the failure.
    assert frame_index(src.read(2)) == 2


def test_corrupt_frame_in_the_middle_is_skipped(tmp_path, caplog):
    path = write_video(tmp_path / "c1.avi")
    data = bytearray(path.read_bytes())
    at = data.find(b"00dc", len(data) // 2)  # an MJPG frame chunk in the second half
    data[at + 8 : at + 300] = bytes(292)
    path.write_bytes(bytes(data))
    good = write_video(tmp_path / "c2.avi", cam=1)
    reader = MultiCameraReader([VideoSource("c1", path), VideoSource("c2", good)], policy="skip")
    with caplog.at_level(logging.WARNING):
        got = [(i, frame_index(imgs[0]), frame_index(imgs[1])) for i, imgs in reader]
    assert len(reader.skipped) == 1
    bad = reader.skipped[0]
    assert bad.camera == "c1" and 0 < bad.frame < N
    assert [g[0] for g in got] == [i for i in range(N) if i != bad.frame]
    assert all(a == i and b == i for i, a, b in got)
    assert "frame skipped" in caplog.text and f"{bad.frame:06d}" in caplog.text
    write_skipped(tmp_path / "skipped.csv", reader.skipped)
    assert f"{bad.frame},c1," in (tmp_path / "skipped.csv").read_text()
    # Under the default policy the same frame stops the iteration with the camera and frame.
    reader = MultiCameraReader([VideoSource("c1", path), VideoSource("c2", good)])
    with pytest.raises(FrameReadError, match=f"camera c1, frame {bad.frame:06d}"):
        list(reader)


def test_streams_of_different_lengths(tmp_path, caplog):
    a = VideoSource("c1", write_video(tmp_path / "c1.avi", n=N))
    b = ImageFolderSource("c2", write_images(tmp_path / "c2", n=N - 5, cam=1))
    with caplog.at_level(logging.WARNING):
        reader = MultiCameraReader([a, b])
    assert reader.n_frames == N - 5 == len(reader)
    assert any("different lengths" in p and "c2: 15" in p for p in reader.problems)
    assert "different lengths" in caplog.text
    frames = [i for i, _ in reader]
    assert frames == list(range(N - 5))
    with pytest.raises(FrameReadError, match="out of range"):
        reader.read(N - 5)


def test_image_folder_with_missing_frame(tmp_path):
    src = ImageFolderSource("c1", write_images(tmp_path / "c1", skip=(4,)))
    assert len(src) == N and src.missing == [4] and src.size == (W, H)
    np.testing.assert_array_equal(src.read(3), frame_image(3))  # PNG is lossless
    with pytest.raises(FrameReadError, match="camera c1, frame 000004: no image"):
        src.read(4)
    (tmp_path / "c1" / "000006.png").write_bytes(b"not a png")
    with pytest.raises(FrameReadError, match="frame 000006: cannot read the image"):
        src.read(6)
    reader = MultiCameraReader([src], policy="skip")
    assert any("missing image" in p and "000004" in p for p in reader.problems)
    assert [i for i, _ in reader] == [i for i in range(N) if i not in (4, 6)]
    assert [(s.frame, s.camera) for s in reader.skipped] == [(4, "c1"), (6, "c1")]


def test_size_disagreeing_with_calibration(tmp_path):
    a = VideoSource("c1", write_video(tmp_path / "c1.avi"))
    b = VideoSource("c2", write_video(tmp_path / "c2.avi", size=(80, 60)))
    reader = MultiCameraReader([a, b], sizes=[(W, H), (W, H)])
    with pytest.raises(
        FrameReadError,
        match=r"camera c2, frame 000000: frame is 80x60 but the calibration says 64x48",
    ):
        reader.read(0)
    with pytest.raises(ValueError, match="sizes"):
        MultiCameraReader([a, b], sizes=[(W, H)])
    with pytest.raises(ValueError, match="policy"):
        MultiCameraReader([a, b], policy="ignore")


def test_sequence_folder_sources_and_missing_camera(tmp_path):
    seq = tmp_path / "seq"
    write_video((seq / "video").mkdir(parents=True) or seq / "video" / "c1.avi")
    write_video(seq / "video" / "c2.avi", cam=1)
    sources = raw_sources(seq, ["c1", "c2"])
    assert [s.kind for s in sources] == ["video", "video"]
    with pytest.raises(
        InputError, match=r"camera c3: no video video/c3\.<ext>.*found: c1\.avi, c2\.avi"
    ):
        raw_sources(seq, ["c1", "c3"])
    write_images(seq / "images" / "c1")
    with pytest.raises(InputError, match="camera c2: no image folder images/c2/"):
        raw_sources(seq, ["c1", "c2"], kind="images")
    with pytest.raises(InputError, match="does not exist"):
        VideoSource("c9", seq / "video" / "c9.avi")
    (seq / "video" / "junk.avi").write_bytes(b"junk" * 50)
    with pytest.raises(InputError, match="cannot open"):
        VideoSource("junk", seq / "video" / "junk.avi")


def test_background_from_video_and_images(tmp_path):
    seq = tmp_path / "seq"
    (seq / "background").mkdir(parents=True)
    write_video(seq / "background" / "c1.avi", n=30)
    write_images(seq / "background" / "c2", n=6, cam=1, skip=(2,))
    frames = read_background(background_source(seq, "c1"), max_frames=10)
    assert len(frames) == 10 and frames[0].shape == (H, W, 3)
    assert [frame_index(f) for f in frames] == [0, 3, 6, 10, 13, 16, 19, 23, 26, 29]
    frames = read_background(background_source(seq, "c2"))
    assert len(frames) == 5  # the missing one is left out with a warning
    with pytest.raises(InputError, match="calibration says 80x60"):
        read_background(background_source(seq, "c2"), size=(80, 60))
    with pytest.raises(InputError, match="camera c3: no background"):
        background_source(seq, "c3")
