"""The neighbourhood chromaticity test (``BackgroundModel.window``) and the leave-one-out
thresholds, on frames of the synthetic studio (exact silhouettes as truth) and on small
scenes made here."""

import cv2
import numpy as np
import pytest

from test_segment import H, W, make_background, render
from voxmocap import _core
from voxmocap.segment import BackgroundModel, segment, segment_frames
from voxmocap.sequence import Sequence
from voxmocap.synth import make_sequence
from voxmocap.video import background_source, read_background


@pytest.fixture(scope="module")
def studio(tmp_path_factory):
    """3 cameras, 3 frames of the studio walk in colour, no noise: silhouettes/ are exact."""
    path = tmp_path_factory.mktemp("window") / "walk"
    make_sequence(path, motion="walk", frames=3, cameras=3, size=(320, 240), rgb=True)
    seq = Sequence(path)
    background, frames, truth = [], [], []
    for cam in seq.cameras:
        with background_source(path, cam.name) as src:
            background.append(read_background(src, 50, (cam.width, cam.height)))
        for k in range(3):
            frames.append(
                (len(background) - 1, cv2.imread(str(path / "images" / cam.name / f"{k:06d}.png")))
            )
            truth.append(cv2.imread(str(path / "silhouettes" / cam.name / f"{k:06d}.png"), 0) > 0)
    return background, frames, truth


def _scores(studio, window):
    background, frames, truth = studio
    models = [BackgroundModel.fit(b, window=window) for b in background]
    miss, iou, shadow = [], [], []
    for (cam, frame), person in zip(frames, truth, strict=True):
        mask = segment(frame, models[cam]) > 0
        miss.append((person & ~mask).sum() / person.sum())
        iou.append((person & mask).sum() / (person | mask).sum())
        # Cast shadow: outside the silhouette (and 3 px off it), darker than 85 % of the room.
        off = cv2.distanceTransform((~person).astype(np.uint8), cv2.DIST_L2, 3) > 3
        dark = frame.astype(np.float32).sum(-1) < 0.85 * models[cam].mean.sum(-1)
        shadow.append(mask[off & dark].mean())
    return np.mean(miss), np.mean(iou), np.max(shadow)


def test_window_keeps_the_person_and_not_the_shadow(studio):
    miss0, iou0, shadow0 = _scores(studio, window=0)
    miss1, iou1, shadow1 = _scores(studio, window=1)
    # Skin over the brown floor and grey cloth look like shadow pixel by pixel; their mean
    # colour over 3x3 pixels does not (measured here: window 0 misses 21 % of the person,
    # IoU 0.78; window 1: 2.9 %, IoU 0.947).
    assert miss1 < 0.04 < 0.15 < miss0
    assert iou1 > 0.93 and iou1 > iou0 + 0.1
    assert shadow1 < 0.01  # the floor shadows stay background


def test_fast_window_sums_equal_the_general_path(studio):
    """The unrolled 3x3 neighbourhood sums of the window test (``_core._window_fast``) give
    the masks of the general loop that clamps at the frame's edge, on studio frames where the
    test changes the mask (one camera and all cameras in one call)."""
    background, frames, _ = studio
    models = [BackgroundModel.fit(b, window=1) for b in background]
    before = _core._window_fast()
    try:
        masks = {}
        for fast in (True, False):
            assert _core._window_fast(fast) == fast
            masks[fast] = [segment(f, models[cam], None) for cam, f in frames]
            by_frame = [[f for cam, f in frames if cam == k] for k in range(len(models))]
            for imgs in zip(*by_frame, strict=True):
                masks[fast] += segment_frames(list(imgs), models, None)
    finally:
        _core._window_fast(before)
    plain = [m.window for m in models]
    for m in models:
        m.window = None
    try:
        no_window = [segment(f, models[cam], None) for cam, f in frames]
    finally:
        for m, w in zip(models, plain, strict=True):
            m.window = w
    changed = sum(int((a != b).sum()) for a, b in zip(masks[True], no_window, strict=False))
    assert changed > 1000  # the window test has work to do on these frames
    for a, b in zip(masks[True], masks[False], strict=True):
        np.testing.assert_array_equal(a, b)


def test_box_filter_matches_numpy():
    rng = np.random.default_rng(3)
    frames = rng.integers(0, 256, (2, 13, 17, 3), dtype=np.uint8)
    for radius in (1, 2):
        n = (2 * radius + 1) ** 2
        padded = np.pad(
            frames.astype(np.int64), ((0, 0), (radius,) * 2, (radius,) * 2, (0, 0)), mode="edge"
        )
        sums = sum(
            padded[:, dy : dy + 13, dx : dx + 17]
            for dy in range(2 * radius + 1)
            for dx in range(2 * radius + 1)
        )
        expected = ((sums + n // 2) // n).astype(np.uint8)
        np.testing.assert_array_equal(_core.box_filter(frames, radius), expected)
        np.testing.assert_array_equal(_core.box_filter(frames[1], radius), expected[1])
    with pytest.raises(ValueError, match="radius"):
        _core.box_filter(frames, 0)
    with pytest.raises(ValueError, match="shape"):
        _core.box_filter(frames[0, :, :, :2], 1)


def test_thresholds_hold_on_new_empty_frames():
    """Leave-one-out thresholds: the detection rate holds on empty frames not trained on, even
    from 5 training frames (in-sample thresholds called ~19 % of such a frame foreground)."""
    rng = np.random.default_rng(5)
    bg = make_background(rng)
    model = BackgroundModel.fit([render(bg, rng)[0] for _ in range(5)], 0.99, window=0)
    fresh = [render(bg, rng)[0] for _ in range(5)]
    background = np.mean([model.classify(f) == 0 for f in fresh])
    foreground = np.mean([model.foreground(f) > 0 for f in fresh])
    assert background > 0.95 and foreground < 0.04  # measured 0.967 and 0.023


def skin_scene(rng, bg):
    """A red 'shirt' with a 'forearm' below it: the background darkened to 70 % with a small
    consistent colour shift (within the per-pixel noise band), and a true shadow beside it
    (the background at 60 %, same chromaticity). Returns frame, arm, shadow masks."""
    img = bg.copy()
    shirt = np.zeros((H, W), bool)
    shirt[30:60, 60:90] = True
    arm = np.zeros((H, W), bool)
    arm[60:95, 66:84] = True
    shadow = np.zeros((H, W), bool)
    shadow[60:95, 95:130] = True
    img[shirt] = (40, 50, 170)
    img[arm] = img[arm] * 0.7 + np.array([4.0, 0.0, -4.0])
    img[shadow] *= 0.6
    frame = np.clip(np.rint(img + rng.normal(0, 2.5, img.shape)), 0, 255).astype(np.uint8)
    return frame, arm, shadow


def test_window_takes_a_shadow_like_limb_joined_to_the_person():
    rng = np.random.default_rng(11)
    bg = make_background(rng)
    empty = [render(bg, rng)[0] for _ in range(20)]
    frame, arm, shadow = skin_scene(rng, bg)
    per_pixel = segment(frame, BackgroundModel.fit(empty, window=0)) > 0
    window = segment(frame, BackgroundModel.fit(empty, window=1)) > 0
    assert per_pixel[arm].mean() < 0.5
    assert window[arm].mean() > 0.85  # measured 0.895
    assert window[shadow].mean() < 0.01


def test_window_save_load_and_bad_input(tmp_path):
    rng = np.random.default_rng(2)
    bg = make_background(rng)
    empty = [render(bg, rng)[0] for _ in range(10)]
    model = BackgroundModel.fit(empty, window=1)
    frame = skin_scene(rng, bg)[0]
    model.save(tmp_path / "m.npz")
    loaded = BackgroundModel.load(tmp_path / "m.npz")
    assert loaded.window.radius == 1 and loaded.window.tau_cd == model.window.tau_cd
    np.testing.assert_array_equal(segment(frame, loaded), segment(frame, model))
    np.testing.assert_array_equal(loaded.classify(frame), model.classify(frame))
    with pytest.raises(ValueError, match="window"):
        BackgroundModel.fit(empty, window=8)
    other = BackgroundModel.fit([f[:60] for f in empty], window=1)
    with pytest.raises(ValueError, match="camera 1: window"):
        _core.segment_views(
            [model._stats, model._stats], [model.thresholds] * 2, [frame, frame],
            windows=[model.window, other.window],
        )  # fmt: skip
    with pytest.raises(ValueError, match="windows"):
        _core.segment_views([model._stats], [model.thresholds], [frame], windows=[None, None])
    with pytest.raises(ValueError, match="candidate"):
        _core.ChromaWindow(model.window.stats, 1, 1.0, 0.0)
    # None per camera: that camera uses the per-pixel rule alone.
    plain = BackgroundModel.fit(empty, window=0)
    (mask,) = segment_frames([frame], [plain], None)
    (same,) = _core.segment_views([plain._stats], [plain.thresholds], [frame], windows=[None])
    np.testing.assert_array_equal(mask, same)
