"""Horprasert background subtraction on synthetic colour frames made here.

The scene: a textured background (colour waves, a checkerboard, fixed per-pixel texture), a
person-like figure (red shirt, skin-coloured head, near-black trousers of the background's
chromaticity), a cast shadow on the
floor (the background darkened to 55 %, same chromaticity), a highlight (background brightened
to 125 %) and Gaussian sensor noise in every frame.
"""

import cv2
import numpy as np
import pytest

from voxmocap import _core
from voxmocap.config import default_config
from voxmocap.segment import (
    BACKGROUND,
    FOREGROUND,
    HIGHLIGHT,
    SHADOW,
    BackgroundModel,
    Cleanup,
    class_image,
    segment,
)

H, W = 120, 160
SHIRT, SKIN, TROUSERS_ALPHA = (40, 50, 170), (90, 120, 170), 0.22


def make_background(rng):
    yy, xx = np.mgrid[0:H, 0:W].astype(np.float64)
    bg = np.stack(
        [
            90 + 50 * np.sin(xx / 13.0),
            110 + 45 * np.cos(yy / 9.0 + xx / 31.0),
            130 + 40 * np.sin((xx + yy) / 7.0),
        ],
        -1,
    )
    bg += rng.uniform(-20, 20, (H, W, 3))
    bg[(xx // 16 + yy // 16) % 2 == 0] *= 0.8
    return np.clip(bg, 15, 200)


def person_parts(cx):
    m = np.zeros((H, W), np.uint8)
    cv2.ellipse(m, (cx, int(H * 0.42)), (int(W * 0.07), int(H * 0.17)), 0, 0, 360, 1, -1)
    cv2.circle(m, (cx, int(H * 0.21)), int(H * 0.08), 2, -1)
    cv2.rectangle(
        m, (cx - int(W * 0.06), int(H * 0.55)), (cx - int(W * 0.015), int(H * 0.9)), 3, -1
    )
    cv2.rectangle(
        m, (cx + int(W * 0.015), int(H * 0.55)), (cx + int(W * 0.06), int(H * 0.9)), 3, -1
    )
    return m


def render(bg, rng, cx=None, shadow=False, highlight=False, noise=2.5):
    """Frame, person mask, shadow-only mask, highlight-only mask."""
    img = bg.copy()
    shadow_mask = np.zeros((H, W), np.uint8)
    highlight_mask = np.zeros((H, W), np.uint8)
    if shadow:
        cv2.ellipse(
            shadow_mask,
            (int(W * 0.62), int(H * 0.9)),
            (int(W * 0.16), int(H * 0.06)),
            0,
            0,
            360,
            1,
            -1,
        )
        img[shadow_mask > 0] *= 0.55
    if highlight:
        cv2.circle(highlight_mask, (int(W * 0.15), int(H * 0.25)), int(H * 0.1), 1, -1)
        img[highlight_mask > 0] *= 1.25
    parts = np.zeros((H, W), np.uint8) if cx is None else person_parts(cx)
    for k, colour in ((1, SHIRT), (2, SKIN)):
        img[parts == k] = colour
    # Near-black trousers with exactly the background's chromaticity: to the distortions they
    # look like a very deep shadow (the hardest case for the dark-pixel guard).
    img[parts == 3] = bg[parts == 3] * TROUSERS_ALPHA
    img = img + rng.normal(0, noise, img.shape)
    person = parts > 0
    frame = np.clip(np.rint(img), 0, 255).astype(np.uint8)
    return frame, person, (shadow_mask > 0) & ~person, (highlight_mask > 0) & ~person


@pytest.fixture(scope="module")
def training():
    rng = np.random.default_rng(7)
    bg = make_background(rng)
    frames = [render(bg, rng)[0] for _ in range(30)]
    return bg, BackgroundModel.fit(frames), rng, frames


@pytest.fixture(scope="module")
def scene(training):
    return training[:3]


def iou(a, b):
    return (a & b).sum() / (a | b).sum()


def test_shadow_is_shadow_not_person(scene):
    bg, model, rng = scene
    frame, person, shadow, highlight = render(bg, rng, cx=70, shadow=True, highlight=True)
    classes = model.classify(frame)
    assert shadow.sum() > 500 and highlight.sum() > 300
    assert (classes[shadow] == SHADOW).mean() > 0.97
    assert (classes[shadow] == FOREGROUND).mean() < 0.01
    assert (classes[highlight] == HIGHLIGHT).mean() > 0.97
    assert (classes[highlight] == FOREGROUND).mean() < 0.01
    assert (classes[person] == FOREGROUND).mean() > 0.97
    # The near-black trousers darken the background like a deep shadow: alpha_min keeps them.
    trousers = person_parts(70) == 3
    assert (classes[trousers] == FOREGROUND).mean() > 0.97
    rest = ~(person | shadow | highlight)
    assert (classes[rest] == BACKGROUND).mean() > 0.98
    # With shadows and highlights around, the cleaned silhouette still matches the person.
    assert iou(segment(frame, model) > 0, person) >= 0.95


def _classify_with(model, frame, **thresholds):
    """``model.classify(frame)`` with some thresholds changed for the call (the module's
    shared model keeps its own)."""
    old = {k: getattr(model.thresholds, k) for k in thresholds}
    try:
        for k, v in thresholds.items():
            setattr(model.thresholds, k, v)
        return model.classify(frame)
    finally:
        for k, v in old.items():
            setattr(model.thresholds, k, v)


def test_without_dark_guard_trousers_become_shadow(scene):
    """The alpha_min guard is what keeps dark clothing: without it the test above would fail."""
    bg, model, rng = scene
    frame, person, _, _ = render(bg, rng, cx=70)
    classes = _classify_with(model, frame, alpha_min=0.0)
    trousers = person_parts(70) == 3
    assert (classes[trousers] == SHADOW).mean() > 0.5


def test_a_specular_spot_brighter_than_alpha_max_is_person(scene):
    """A spot 1.8 times as bright as the background, of its chromaticity (the specular
    highlight on hair or skin in front of a similar wall): person with the default alpha_max
    (1.5), highlight under Horprasert's rule (no bound); the 1.25 highlight of the test above
    stays highlight either way."""
    bg, model, rng = scene
    frame, person, _, highlight = render(bg, rng, cx=70, highlight=True)
    spot = np.zeros((H, W), np.uint8)
    cv2.circle(spot, (int(W * 0.85), int(H * 0.3)), int(H * 0.1), 1, -1)
    spot = (spot > 0) & (bg.max(axis=-1) * 1.8 < 245)  # not saturated
    assert spot.sum() > 200
    bright = np.clip(np.rint(bg * 1.8 + rng.normal(0, 2.5, bg.shape)), 0, 255).astype(np.uint8)
    frame[spot] = bright[spot]
    assert model.thresholds.alpha_max == pytest.approx(1.5)
    classes = model.classify(frame)
    assert (classes[spot] == FOREGROUND).mean() > 0.97
    assert (classes[highlight] == HIGHLIGHT).mean() > 0.97
    classes = _classify_with(model, frame, alpha_max=1e30)
    assert (classes[spot] == HIGHLIGHT).mean() > 0.97


def test_segmenter_passes_alpha_max_on(training):
    from voxmocap.segment import Segmenter

    frames = training[3][:5]
    assert Segmenter.fit([frames]).models[0].thresholds.alpha_max == pytest.approx(1.5)
    seg = Segmenter.fit([frames], {"alpha_max": 2.5, "open_radius": 0})
    assert seg.models[0].thresholds.alpha_max == pytest.approx(2.5)
    assert seg.cleanup.open_radius == 0


@pytest.mark.parametrize("cx", [40, 80, 115])
def test_clean_silhouette_iou(scene, cx):
    bg, model, rng = scene
    frame, person, _, _ = render(bg, rng, cx=cx)
    mask = segment(frame, model)
    assert mask.dtype == np.uint8 and mask.shape == (H, W)
    assert set(np.unique(mask)) <= {0, 255}
    assert iou(mask > 0, person) >= 0.95
    # The empty scene gives (almost) nothing after clean-up.
    empty = segment(render(bg, rng)[0], model)
    assert (empty > 0).sum() < 0.001 * H * W


def test_thresholds_follow_detection_rate(scene):
    _, model, _ = scene
    model.set_detection_rate(0.99)
    loose = model.thresholds
    t99 = (loose.tau_cd, loose.tau_alpha1, loose.tau_alpha2)
    model.set_detection_rate(0.9999)
    strict = model.thresholds
    assert strict.tau_cd > t99[0] > 0
    assert strict.tau_alpha1 > t99[1] > 0 > t99[2] > strict.tau_alpha2
    with pytest.raises(ValueError, match="detection_rate"):
        model.set_detection_rate(1.0)


@pytest.mark.parametrize("rate", [0.95, 0.99])
def test_detection_rate_is_met_on_training_frames(training, rate):
    """Each test keeps >= rate of the training samples, so both together keep >= 1 - 2(1-rate)."""
    _, model, _, frames = training
    model.set_detection_rate(rate)
    try:
        share = np.mean([(model.classify(f) == BACKGROUND).mean() for f in frames])
    finally:
        model.set_detection_rate(0.9999)
    assert 1 - 2 * (1 - rate) <= share < rate + 0.5 * (1 - rate)


def test_statistics_match_numpy():
    rng = np.random.default_rng(1)
    frames = rng.integers(30, 220, (12, 9, 11, 3), dtype=np.uint8)
    model = BackgroundModel.fit(frames)
    f = frames.astype(np.float64)
    mean = f.mean(0)
    sigma = np.maximum(f.std(0), 2.0)
    np.testing.assert_allclose(model.mean, mean, rtol=1e-5)
    np.testing.assert_allclose(model.sigma, sigma, rtol=1e-4)
    # Eqs. 3-6 of Horprasert et al. written out in numpy.
    num = (f * mean / sigma**2).sum(-1)
    den = ((mean / sigma) ** 2).sum(-1)
    alpha = num / den
    cd = np.sqrt((((f - alpha[..., None] * mean) / sigma) ** 2).sum(-1))
    a = np.maximum(np.sqrt(((alpha - 1) ** 2).mean(0)), 0.005)
    b = np.maximum(np.sqrt((cd**2).mean(0)), 1.0)
    alpha_hat, cd_hat = model.distortions(frames[3])
    np.testing.assert_allclose(alpha_hat, (alpha[3] - 1) / a, rtol=1e-3, atol=1e-3)
    np.testing.assert_allclose(cd_hat, cd[3] / b, rtol=1e-3, atol=1e-3)


def test_dark_and_saturated_pixels_stay_finite():
    rng = np.random.default_rng(2)
    frames = np.zeros((10, 8, 8, 3), np.uint8)
    frames[:, :, 4:] = 255  # saturated: no spread at all
    frames[:, 4:, :4] = rng.integers(0, 3, (10, 4, 4, 3))  # almost black
    model = BackgroundModel.fit(frames)
    alpha_hat, cd_hat = model.distortions(frames[0])
    assert np.isfinite(alpha_hat).all() and np.isfinite(cd_hat).all()
    assert (model.classify(frames[0]) == BACKGROUND).mean() > 0.9
    lit = frames[0].copy()
    lit[:4, :4] = (40, 200, 90)  # a colour in front of the black background
    assert (model.classify(lit)[:4, :4] == FOREGROUND).all()


def test_save_load_round_trip(scene, tmp_path):
    bg, model, rng = scene
    frame = render(bg, rng, cx=60, shadow=True)[0]
    model.save(tmp_path / "bg.npz")
    loaded = BackgroundModel.load(tmp_path / "bg.npz")
    assert loaded.shape == model.shape
    assert loaded.detection_rate == model.detection_rate
    np.testing.assert_array_equal(loaded.classify(frame), model.classify(frame))
    with pytest.raises(ValueError, match="histograms"):
        loaded.set_detection_rate(0.99)
    np.savez(tmp_path / "other.npz", x=np.zeros(3))
    with pytest.raises(ValueError, match="not a background model"):
        BackgroundModel.load(tmp_path / "other.npz")


def test_cleanup_steps():
    mask = np.zeros((60, 60), np.uint8)
    mask[10:50, 10:40] = 255
    mask[25:28, 20:23] = 0  # small hole: filled
    mask[2, 55] = 255  # speckle: opened away
    mask[52:56, 50:54] = 255  # 16 px blob: removed by min_area
    out = Cleanup(open_radius=1, close_radius=0, min_area=50, max_hole_area=20).apply(mask)
    assert out[26, 21] == 255 and out[2, 55] == 0 and out[53, 51] == 0
    assert out[30, 30] == 255
    # A big hole (the gap between an arm and the torso) stays open under the area limit.
    ring = np.zeros((60, 60), np.uint8)
    cv2.rectangle(ring, (10, 10), (50, 50), 255, 4)
    assert Cleanup(max_hole_area=100).apply(ring)[30, 30] == 0
    assert Cleanup(max_hole_area=None).apply(ring)[30, 30] == 255
    assert Cleanup(keep_largest=1, min_area=0, open_radius=0).apply(mask)[53, 51] == 0
    with pytest.raises(ValueError, match="min_area"):
        Cleanup(min_area=-1)
    with pytest.raises(ValueError, match="unknown"):
        Cleanup.from_dict({"radius": 3})
    with pytest.raises(ValueError, match="mask"):
        Cleanup().apply(np.zeros((4, 4, 3), np.uint8))


def test_default_cleanup_keeps_the_gap_between_arm_and_torso():
    # An arm hanging beside the torso, the hand touching the hip: the background between them
    # is a closed gap of 4 x 30 px, as in the studio's CMU walk; a missed pixel patch inside
    # the torso is a 12 px pinhole. The default fills the pinhole and keeps the gap open (a
    # limit of 500 px closed it and fattened the carved arm).
    mask = np.zeros((120, 100), np.uint8)
    mask[20:100, 30:60] = 255  # torso
    mask[20:95, 64:72] = 255  # arm, 4 px from the torso
    mask[55:62, 60:64] = 255  # the arm touches the torso at the elbow ...
    mask[88:95, 60:64] = 255  # ... and the hand at the hip
    gap = (slice(64, 86), slice(60, 64))  # of the 104 px enclosed (closing rounds the corners)
    mask[50:53, 40:44] = 0  # pinhole
    out = Cleanup().apply(mask)
    assert np.all(out[gap] == 0)
    assert np.all(out[50:53, 40:44] == 255)
    assert np.all(Cleanup(max_hole_area=500).apply(mask)[gap] == 255)  # the old default
    assert default_config().segment.max_hole_area == Cleanup().max_hole_area


def test_class_image_colours():
    classes = np.array([[0, 1], [2, 3]], np.uint8)
    img = class_image(classes)
    assert img.shape == (2, 2, 3) and (img[0, 1] == 255).all()
    with pytest.raises(ValueError):
        class_image(np.full((2, 2), 7, np.uint8))


# Boundary tests of the binding (wrong dtype, shape, empty, Fortran order, non-contiguous).


def test_fit_rejects_bad_frames():
    good = np.zeros((3, 8, 8, 3), np.uint8)
    with pytest.raises(ValueError, match="uint8"):
        BackgroundModel.fit(good.astype(np.float32))
    with pytest.raises(ValueError, match=r"\(K, H, W, 3\)"):
        BackgroundModel.fit(np.zeros((3, 8, 8), np.uint8))
    with pytest.raises(ValueError, match="at least 2"):
        BackgroundModel.fit(good[:1])
    with pytest.raises(ValueError, match="at least 2"):
        BackgroundModel.fit([])
    with pytest.raises(ValueError, match="one shape"):
        BackgroundModel.fit([np.zeros((8, 8, 3), np.uint8), np.zeros((8, 9, 3), np.uint8)])
    with pytest.raises(ValueError, match="empty"):
        _core.fit_background(np.zeros((3, 0, 8, 3), np.uint8))


def test_classify_layouts_and_errors(scene):
    bg, model, rng = scene
    frame = render(bg, rng, cx=90, shadow=True)[0]
    expected = model.classify(frame)
    np.testing.assert_array_equal(model.classify(np.asfortranarray(frame)), expected)
    big = np.zeros((H, 2 * W, 3), np.uint8)
    big[:, ::2] = frame
    np.testing.assert_array_equal(model.classify(big[:, ::2]), expected)
    with pytest.raises(ValueError, match=r"expected shape \(120, 160, 3\)"):
        model.classify(frame[:, :100])
    with pytest.raises(ValueError, match="uint8"):
        model.classify(frame.astype(np.float64))
    with pytest.raises(ValueError, match=r"\(H, W, 3\)"):
        model.classify(frame[..., 0])
    with pytest.raises(ValueError, match="empty"):
        model.classify(np.zeros((0, W, 3), np.uint8))
    with pytest.raises(ValueError, match="sigma"):
        _core.BackgroundStats(
            np.ones((4, 4, 3), np.float32),
            np.zeros((4, 4, 3), np.float32),
            np.ones((4, 4), np.float32),
            np.ones((4, 4), np.float32),
        )
    with pytest.raises(ValueError, match="mean"):
        _core.BackgroundStats(
            np.ones((4, 5, 3), np.float32),
            np.ones((4, 4, 3), np.float32),
            np.ones((4, 4), np.float32),
            np.ones((4, 4), np.float32),
        )


def _reference_cleanup(mask, c):
    """The clean-up written the plain way: whole-image label look-ups, no shortcuts."""
    out = np.where(mask > 0, 255, 0).astype(np.uint8)
    for op, r in ((cv2.MORPH_OPEN, c.open_radius), (cv2.MORPH_CLOSE, c.close_radius)):
        if r > 0:
            disk = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
            out = cv2.morphologyEx(out, op, disk)
    x, y, w, h = cv2.boundingRect(out)
    if w == 0:
        return out
    roi = out[y : y + h, x : x + w]
    if c.min_area > 0 or c.keep_largest > 0:
        n, labels, stats, _ = cv2.connectedComponentsWithStats(roi, connectivity=8)
        areas = stats[1:, cv2.CC_STAT_AREA]
        keep = areas >= c.min_area
        if c.keep_largest > 0 and keep.sum() > c.keep_largest:
            keep[np.argsort(-areas)[c.keep_largest :]] = False
        roi[...] = np.where(np.isin(labels, np.flatnonzero(keep) + 1), 255, 0)
    if c.max_hole_area is None or c.max_hole_area > 0:
        n, labels, stats, _ = cv2.connectedComponentsWithStats(255 - roi, connectivity=4)
        bx, by, bw, bh, area = stats.T
        hole = (bx > 0) & (by > 0) & (bx + bw < w) & (by + bh < h)
        if c.max_hole_area is not None:
            hole &= area <= c.max_hole_area
        hole[0] = False
        roi[hole[labels]] = 255
    return out


@pytest.mark.parametrize("box_loop", [True, False])
def test_cleanup_matches_plain_implementation(monkeypatch, box_loop):
    # Both ways of painting components (per bounding box, or one gather) give the same mask.
    from voxmocap import segment as seg

    if not box_loop:
        monkeypatch.setattr(seg, "_PAINT_MAX_COMPONENTS", -1)
    rng = np.random.default_rng(3)
    cleanups = [
        Cleanup(),
        Cleanup(max_hole_area=None),
        Cleanup(keep_largest=1),
        Cleanup(min_area=0, max_hole_area=30),
        Cleanup(open_radius=0, close_radius=0, min_area=20, max_hole_area=40),
    ]
    for density in (0.01, 0.2, 0.5, 0.8):
        blobs = cv2.GaussianBlur(rng.random((90, 120)).astype(np.float32), (0, 0), 1.5)
        mask = (blobs > np.quantile(blobs, 1 - density)).astype(np.uint8) * 255
        mask[20:70, 30:80] = 255
        mask[rng.random(mask.shape) < 0.05] ^= 255  # specks and pinholes
        for c in cleanups:
            np.testing.assert_array_equal(c.apply(mask), _reference_cleanup(mask, c), str(c))


def test_cleanup_of_pure_noise_overflowing_16_bit_labels():
    # 76800 one-pixel blobs and as many pinholes: more labels than 16 bits hold.
    mask = np.zeros((480, 640), np.uint8)
    mask[::2, ::2] = 255
    c = Cleanup(open_radius=0, close_radius=0, min_area=2, max_hole_area=None)
    np.testing.assert_array_equal(c.apply(mask), _reference_cleanup(mask, c))
    np.testing.assert_array_equal(c.apply(255 - mask), _reference_cleanup(255 - mask, c))
