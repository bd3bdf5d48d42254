"""All cameras segmented in one C++ call (``segment_frames``, ``_core.segment_views``) and the
C++ mask clean-up (``Cleanup.apply``), against the previous path: the per-pixel classifier
(``BackgroundModel.classify``) and the OpenCV clean-up (``Cleanup.apply_opencv``), on colour
frames of the synthetic studio."""

import cv2
import numpy as np
import pytest

from voxmocap import Tracker, _core
from voxmocap.segment import (
    DEFAULT_CLEANUP,
    FOREGROUND,
    BackgroundModel,
    Cleanup,
    Segmenter,
    segment,
    segment_frames,
)
from voxmocap.sequence import Sequence
from voxmocap.synth import make_sequence
from voxmocap.video import background_source, read_background

VARIANTS = [
    DEFAULT_CLEANUP,
    Cleanup(open_radius=2, close_radius=3, min_area=40, max_hole_area=None),
    Cleanup(open_radius=0, close_radius=0, min_area=300, max_hole_area=0),
    Cleanup(open_radius=1, close_radius=0, min_area=0, max_hole_area=2000),
    Cleanup(keep_largest=1),
]


@pytest.fixture(scope="module")
def studio(tmp_path_factory):
    """3 cameras, 2 frames of the studio walk in colour (mild noise), fitted models."""
    path = tmp_path_factory.mktemp("views") / "walk"
    make_sequence(path, motion="walk", frames=2, cameras=3, size=(320, 240), rgb=True, noise="mild")
    seq = Sequence(path)
    models, frames = [], [[], []]
    for cam in seq.cameras:
        with background_source(path, cam.name) as src:
            models.append(BackgroundModel.fit(read_background(src, 50, (cam.width, cam.height))))
        for k in range(2):
            frames[k].append(cv2.imread(str(path / "images" / cam.name / f"{k:06d}.png")))
    return seq, models, frames


@pytest.fixture(params=["avx2", "sse2"])
def kernel(request):
    """Run a test with each version of the foreground kernel this CPU has."""
    before = _core._foreground_avx2()
    if _core._foreground_avx2(request.param == "avx2") != (request.param == "avx2"):
        pytest.skip("this CPU has no AVX2")
    yield request.param
    _core._foreground_avx2(before)


def test_segment_frames_equal_the_previous_path(studio, kernel):
    _, models, frames = studio
    for imgs in frames:
        raw_ref = [
            np.where(m.classify(f) == FOREGROUND, 255, 0) for f, m in zip(imgs, models, strict=True)
        ]
        assert any(np.count_nonzero(r) > 500 for r in raw_ref)  # somebody is there
        raw = segment_frames(imgs, models, None)
        for a, b in zip(raw, raw_ref, strict=True):
            np.testing.assert_array_equal(a, b)
        for cleanup in VARIANTS:
            ref = [cleanup.apply_opencv(r.astype(np.uint8)) for r in raw_ref]
            got = segment_frames(imgs, models, cleanup)
            for a, b in zip(got, ref, strict=True):
                np.testing.assert_array_equal(a, b, err_msg=str(cleanup))
            np.testing.assert_array_equal(segment(imgs[0], models[0], cleanup), ref[0])


def test_foreground_kernel_tail_and_black_background(studio, kernel):
    """Widths that are not a multiple of 4 (the scalar tail) and black background pixels
    (no brightness to scale: alpha = 1) classify exactly like the per-pixel rule."""
    seq, _, frames = studio
    cam = seq.cameras[0]
    with background_source(seq.path, cam.name) as src:
        bg = np.stack(read_background(src, 50, (cam.width, cam.height)))[:, :, :157].copy()
    bg[:, :20, :30] = 0
    model = BackgroundModel.fit(bg, 0.99)
    frame = np.ascontiguousarray(frames[1][0][:, :157])
    frame[:10, :30] = 0
    frame[10:20, :30] = 40
    expected = np.where(model.classify(frame) == FOREGROUND, 255, 0)
    np.testing.assert_array_equal(model.foreground(frame), expected)
    np.testing.assert_array_equal(segment_frames([frame], [model], None)[0], expected)
    assert expected[10:20, :30].all() and not expected[:10, :30].any()


@pytest.mark.parametrize("density", [0.02, 0.2, 0.5, 0.8])
def test_clean_mask_equals_opencv_on_noise(density):
    rng = np.random.default_rng(int(density * 100))
    for shape in [(2, 7), (5, 3), (37, 53), (120, 161)]:  # cv2 reads (1, 1) as a scalar
        noise = ((rng.random(shape) < density) * rng.integers(1, 256)).astype(np.uint8)
        blobs = cv2.dilate(noise, np.ones((3, 3), np.uint8)) if min(shape) > 2 else noise
        for mask in (noise, blobs):
            for cleanup in VARIANTS[:4]:
                np.testing.assert_array_equal(
                    cleanup.apply(mask), cleanup.apply_opencv(mask), err_msg=f"{shape} {cleanup}"
                )


def test_clean_mask_holes_and_largest():
    ring = np.zeros((60, 60), np.uint8)
    cv2.rectangle(ring, (10, 10), (50, 50), 255, 4)
    outside = Cleanup(max_hole_area=0).apply(ring)  # after opening and closing
    cv2.floodFill(outside, None, (0, 0), 255)
    hole = int(np.count_nonzero(outside == 0))  # pixels enclosed by the ring
    assert hole > 1000
    # The limit is inclusive: a hole of exactly max_hole_area pixels is filled.
    for limit, filled in [(100, 0), (hole - 1, 0), (hole, 255), (None, 255)]:
        out = Cleanup(max_hole_area=limit).apply(ring)
        assert out[30, 30] == filled
        np.testing.assert_array_equal(out, Cleanup(max_hole_area=limit).apply_opencv(ring))
    # A hole touching the image border is not enclosed.
    cup = ring.copy()
    cup[30:34, 50:60] = 0
    assert Cleanup(max_hole_area=None).apply(cup)[30, 30] == 0
    two = np.zeros((40, 80), np.uint8)
    two[5:30, 5:30] = 255  # 625 px
    two[5:25, 50:70] = 7  # 400 px, any nonzero value is person
    out = Cleanup(keep_largest=1).apply(two)
    assert out[10, 10] == 255 and out[10, 60] == 0
    assert Cleanup(keep_largest=2).apply(two)[10, 60] == 255
    assert Cleanup().apply(np.zeros((9, 9), bool)).max() == 0


def test_ellipse_rows_equal_opencv():
    for r in range(25):
        element = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
        rebuilt = np.zeros_like(element)
        for i, (begin, end) in enumerate(_core.ellipse_rows(r)):
            rebuilt[i, begin:end] = 1
        np.testing.assert_array_equal(rebuilt, element, err_msg=f"radius {r}")
    with pytest.raises(ValueError, match="radius"):
        _core.ellipse_rows(-1)


def test_out_buffers_and_layouts(studio):
    _, models, frames = studio
    expected = segment_frames(frames[1], models)
    out = [np.full(m.shape, 7, np.uint8) for m in models]
    ws = _core.SegmentWorkspace()
    for imgs in (frames[0], frames[1]):  # the second call reuses both
        got = segment_frames(imgs, models, out=out, workspace=ws)
    assert all(g is o for g, o in zip(got, out, strict=True))
    for a, b in zip(out, expected, strict=True):
        np.testing.assert_array_equal(a, b)
    # Fortran-ordered and strided frames are copied to C order, same masks.
    odd = [np.asfortranarray(frames[1][0]), frames[1][1], frames[1][2]]
    wide = np.zeros((240, 640, 3), np.uint8)
    wide[:, ::2] = frames[1][1]
    odd[1] = wide[:, ::2]
    for a, b in zip(segment_frames(odd, models), expected, strict=True):
        np.testing.assert_array_equal(a, b)
    assert Segmenter(models).masks(frames[1])[2].tobytes() == expected[2].tobytes()


def test_bad_inputs(studio):
    _, models, frames = studio
    imgs = frames[0]
    stats = [m._stats for m in models]
    th = [m.thresholds for m in models]
    with pytest.raises(ValueError, match="one per background model"):
        segment_frames(imgs[:2], models)
    with pytest.raises(ValueError, match="one model, thresholds and frame"):
        _core.segment_views(stats, th[:2], imgs)
    with pytest.raises(ValueError, match=r"frames\[1\]: expected shape \(240, 320, 3\)"):
        segment_frames([imgs[0], imgs[1][:, :100], imgs[2]], models)
    with pytest.raises(ValueError, match=r"frames\[2\]: expected dtype uint8"):
        segment_frames([imgs[0], imgs[1], imgs[2].astype(np.float32)], models)
    with pytest.raises(ValueError, match=r"frames\[0\]: expected shape \(H, W, 3\)"):
        segment_frames([imgs[0][..., 0], imgs[1], imgs[2]], models)
    with pytest.raises(ValueError, match=r"frames\[0\]: empty"):
        segment_frames([imgs[0][:0], imgs[1], imgs[2]], models)
    with pytest.raises(ValueError, match=r"stats\[1\]: expected BackgroundStats"):
        _core.segment_views([stats[0], "x", stats[2]], th, imgs)
    with pytest.raises(ValueError, match=r"thresholds\[0\]: expected Thresholds"):
        _core.segment_views(stats, [1.0, th[1], th[2]], imgs)
    good = [np.empty(m.shape, np.uint8) for m in models]
    bad_outs = {
        r"uint8 array, got \(240, 321\) uint8": np.empty((240, 321), np.uint8),
        r"got \(240, 320\) int32": np.empty((240, 320), np.int32),
        "writable C-contiguous": np.empty((320, 240), np.uint8).T,
        "writable": np.frombuffer(bytes(240 * 320), np.uint8).reshape(240, 320),
    }
    for what, bad in bad_outs.items():
        with pytest.raises(ValueError, match=r"out\[1\]: expected .*" + what):
            segment_frames(imgs, models, out=[good[0], bad, good[2]])
    with pytest.raises(ValueError, match="expected 3 masks"):
        segment_frames(imgs, models, out=good[:1])
    with pytest.raises(ValueError, match="min_area"):
        _core.CleanupOptions(min_area=-1)
    with pytest.raises(ValueError, match="mask"):
        _core.clean_mask(np.zeros((4, 4, 3), np.uint8), _core.CleanupOptions())
    with pytest.raises(ValueError, match="mask"):
        _core.clean_mask(np.zeros((0, 4), np.uint8), _core.CleanupOptions())
    with pytest.raises(ValueError, match="mask"):
        _core.clean_mask(np.zeros((4, 4), np.float32), _core.CleanupOptions())


def test_tracker_segments_into_reused_buffers(studio):
    seq, models, frames = studio
    tracker = Tracker(seq.cameras, volume=seq.volume, background=models)
    first = [m.copy() for m in tracker._silhouettes(frames[0], {})]
    second = tracker._silhouettes(frames[1], {})
    assert second[0] is tracker._silhouettes(frames[1], {})[0]  # no allocation per frame
    cleanup = tracker._cleanup
    for k, imgs in enumerate(frames):
        ref = [cleanup.apply_opencv(m.foreground(f)) for f, m in zip(imgs, models, strict=True)]
        for a, b in zip(first if k == 0 else second, ref, strict=True):
            np.testing.assert_array_equal(a, b)


def test_shared_workspace_across_threads(studio):
    """The GIL is released while segmenting: two threads sharing one workspace (a shared
    Segmenter) still get their own correct masks."""
    from concurrent.futures import ThreadPoolExecutor

    _, models, frames = studio
    expected = [segment_frames(imgs, models) for imgs in frames]
    seg = Segmenter(models)
    with ThreadPoolExecutor(2) as pool:
        got = list(pool.map(lambda k: seg.masks(frames[k % 2]), range(16)))
    for k, masks in enumerate(got):
        for a, b in zip(masks, expected[k % 2], strict=True):
            np.testing.assert_array_equal(a, b)


def test_clean_mask_layouts(studio):
    _, models, frames = studio
    raw = models[0].foreground(frames[1][0])
    before = raw.copy()
    expected = DEFAULT_CLEANUP.apply_opencv(raw)
    wide = np.zeros((raw.shape[0], 2 * raw.shape[1]), np.uint8)
    wide[:, ::2] = raw
    for mask in (raw, np.asfortranarray(raw), wide[:, ::2], raw > 0, (raw > 0).astype(np.int32)):
        np.testing.assert_array_equal(DEFAULT_CLEANUP.apply(mask), expected)
    np.testing.assert_array_equal(raw, before)  # the input is not cleaned in place
    assert not np.array_equal(expected, raw)  # (the clean-up does change this mask)
