"""Segmentation inside the previous silhouettes' regions (``segment.roi_margin``): the same
masks as whole frames while the person stays inside, the whole frame again when the person
leaves the region, whole frames whenever the tracker does not know where the person is."""

import cv2
import numpy as np
import pytest

from voxmocap import _core
from voxmocap.config import load_config
from voxmocap.segment import DEFAULT_CLEANUP, BackgroundModel, segment_frames
from voxmocap.sequence import Sequence
from voxmocap.synth import make_sequence
from voxmocap.tracker import Tracker
from voxmocap.video import background_source, read_background

H, W = 240, 320


def _room(rng, n):
    """n noisy frames of a textured empty room (a colour gradient with blotches)."""
    y, x = np.mgrid[0:H, 0:W]
    base = np.stack([90 + 60 * x / W, 110 + 40 * y / H, 140 - 50 * x / W], axis=2)
    base += 15 * np.sin(x / 7.0)[..., None] * np.cos(y / 11.0)[..., None]
    return [
        np.clip(base + rng.normal(0, 2.0, base.shape), 0, 255).astype(np.uint8) for _ in range(n)
    ]


def _with_people(frame, centres, axes=(22, 60)):
    """The frame with an upright person-sized blob of another colour at each (row, column)."""
    out = frame.copy()
    for r, c in centres:
        cv2.ellipse(out, (int(c), int(r)), axes, 0, 0, 360, (40, 200, 60), -1)
    return out


@pytest.fixture(scope="module")
def room():
    rng = np.random.default_rng(3)
    model = BackgroundModel.fit(_room(rng, 20))
    return model, rng


def _both(frames, model, margin):
    """Masks of each frame set with whole frames and with the region (one workspace each)."""
    full_ws, roi_ws = _core.SegmentWorkspace(), _core.SegmentWorkspace()
    out = []
    for imgs in frames:
        full = segment_frames(imgs, [model] * len(imgs), DEFAULT_CLEANUP, workspace=full_ws)
        roi = segment_frames(
            imgs, [model] * len(imgs), DEFAULT_CLEANUP, workspace=roi_ws, roi_margin=margin
        )
        out.append((full, roi, list(roi_ws.rois), roi_ws.roi_fallbacks, list(roi_ws.boxes)))
    return out


def test_the_region_gives_the_whole_frames_masks_and_follows_a_person_who_leaves_it(room):
    model, rng = room
    # Camera 0: walks 6 px a frame, then jumps 120 px (beyond the margin); camera 1 stays.
    path0 = [(120, 100), (120, 106), (122, 112), (120, 232), (120, 238)]
    frames = [
        [_with_people(_room(rng, 1)[0], [p]), _with_people(_room(rng, 1)[0], [(110, 160)])]
        for p in path0
    ]
    results = _both(frames, model, margin=24)
    for k, (full, roi, rois, fallbacks, boxes) in enumerate(results):
        for cam in range(2):
            assert np.count_nonzero(full[cam]) > 2000  # the person is there
            np.testing.assert_array_equal(roi[cam], full[cam], err_msg=f"frame {k} camera {cam}")
        whole = [r == (0, H, 0, W) for r in rois]
        if k == 0:
            assert all(whole) and fallbacks == 0  # no previous mask: whole frames
        elif k == 3:
            assert whole == [True, False] and fallbacks == 1  # the jump: camera 0 redone
        else:
            assert not any(whole) and fallbacks == 0
            r0, r1, c0, c1 = rois[0]
            assert (r1 - r0) * (c1 - c0) < 0.5 * H * W and c0 % 16 == 0
        ys, xs = np.nonzero(full[0])
        assert boxes[0] == (ys.min(), ys.max() + 1, xs.min(), xs.max() + 1)


def test_a_person_entering_an_empty_view_is_found(room):
    model, rng = room
    empty = _room(rng, 1)[0]
    frames = [[empty], [_with_people(_room(rng, 1)[0], [(120, 250)])]]
    (full0, roi0, _, _, boxes0), (full1, roi1, rois1, _, _) = _both(frames, model, margin=24)
    assert np.count_nonzero(roi0[0]) == 0 and boxes0 == [None]
    assert rois1 == [(0, H, 0, W)]  # nobody was seen: the whole frame
    assert np.count_nonzero(roi1[0]) > 2000
    np.testing.assert_array_equal(roi1[0], full1[0])


def test_a_second_person_entirely_outside_the_region_is_left_to_whole_frames(room):
    """What the region cannot see: the reason the tracker segments whole frames regularly."""
    model, rng = room
    one = (120, 80)
    frames = [
        [_with_people(_room(rng, 1)[0], [one])],
        [_with_people(_room(rng, 1)[0], [one, (120, 260)])],
    ]
    _, (full, roi, rois, fallbacks, _) = _both(frames, model, margin=24)
    assert rois[0][3] < 200 and fallbacks == 0
    assert np.count_nonzero(full[0][:, 200:]) > 2000
    assert np.count_nonzero(roi[0][:, 200:]) == 0
    np.testing.assert_array_equal(roi[0][:, :200], full[0][:, :200])


def test_bad_region_arguments_are_refused(room):
    model, rng = room
    imgs = _room(rng, 1)
    with pytest.raises(ValueError, match="roi_margin"):
        segment_frames(imgs, [model], workspace=_core.SegmentWorkspace(), roi_margin=-1)
    with pytest.raises(ValueError, match="needs a workspace"):
        segment_frames(imgs, [model], roi_margin=8)


@pytest.fixture(scope="module")
def walk_rgb(tmp_path_factory):
    """14 frames of the studio walk in colour (6 cameras, 320x240), fitted models."""
    path = tmp_path_factory.mktemp("roi") / "walk"
    make_sequence(path, motion="walk", frames=14, size=(320, 240), rgb=True, noise="mild")
    seq = Sequence(path)
    models, empty = [], []
    for cam in seq.cameras:
        with background_source(path, cam.name) as src:
            bg = read_background(src, 50, (cam.width, cam.height))
        models.append(BackgroundModel.fit(bg))
        empty.append(bg[-1])
    frames = [
        [cv2.imread(str(path / "images" / c.name / f"{k:06d}.png")) for c in seq.cameras]
        for k in range(14)
    ]
    return seq, models, frames, empty


def _track(seq, models, frames, config, monkeypatch):
    import voxmocap.segment as segment_module

    margins = []
    real = segment_module.segment_frames

    def recording(*args, **kwargs):
        margins.append(kwargs.get("roi_margin", 0))
        return real(*args, **kwargs)

    monkeypatch.setattr(segment_module, "segment_frames", recording)
    tracker = Tracker(seq.cameras, config, volume=seq.volume, background=models)
    results = [tracker.process(f, frame=k) for k, f in enumerate(frames)]
    return results, margins


def test_the_tracker_uses_the_region_only_while_tracking_and_tracks_the_same(
    walk_rgb, monkeypatch, tmp_path
):
    seq, models, frames, empty = walk_rgb
    # Nobody for two frames, then the person walks in: acquired from whole frames.
    frames = [empty, empty] + frames
    cfg_file = tmp_path / "roi.toml"
    cfg_file.write_text("[segment]\nroi_margin = 32\nroi_full_every = 4\n")
    got, margins = _track(seq, models, frames, load_config(cfg_file), monkeypatch)
    cfg_file.write_text("[segment]\nroi_margin = 0\n")
    ref, ref_margins = _track(seq, models, frames, load_config(cfg_file), monkeypatch)
    assert set(ref_margins) == {0}
    statuses = [r.status for r in got]
    assert statuses[:2] == ["lost", "lost"] and "tracking" in statuses
    for k, (a, b) in enumerate(zip(got, ref, strict=True)):
        assert a.status == b.status
        np.testing.assert_array_equal(a.voxels.indices, b.voxels.indices, err_msg=f"frame {k}")
        if b.state is not None:
            np.testing.assert_array_equal(a.state, b.state)
    for k, m in enumerate(margins):
        # The region only after a good frame that ended with a pose to track from (a tracked
        # frame, or the acquisition's last), never while acquiring or after a loss.
        if m:
            assert m == 32 and statuses[k - 1] != "lost" and not got[k - 1].reason
            assert k >= 2 and statuses[k - 2] != "lost"
    assert margins.count(32) >= 4
    runs = "".join("r" if m else "w" for m in margins)
    assert "rrrr" not in runs  # every 4th frame at least is a whole frame
