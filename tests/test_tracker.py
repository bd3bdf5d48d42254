"""Tracker stages that need a person in the scene (a small synthetic sequence)."""

import numpy as np
import pytest

from voxmocap.config import default_config
from voxmocap.sequence import Sequence
from voxmocap.synth import make_sequence
from voxmocap.tracker import Tracker


@pytest.fixture(scope="module")
def walk(tmp_path_factory):
    path = tmp_path_factory.mktemp("walk") / "seq"
    make_sequence(path, motion="walk", frames=3, size=(320, 240))
    return Sequence(path)


def test_a_dropped_view_does_not_carve_the_person_away(walk):
    masks = walk.masks(1)
    blank = [m.copy() for m in masks]
    blank[2][:] = 0  # camera 2 delivered an empty frame
    kept = Tracker(walk.cameras, volume=walk.volume)
    off = Tracker(
        walk.cameras,
        default_config().replace(carve={"ignore_empty_views": False}),
        volume=walk.volume,
    )
    full = kept._carver.carve(masks)
    assert len(full) > 500
    with_drop, ignored = kept._drop_empty_views(blank)
    assert ignored == [2]
    recovered = kept._carver.carve(with_drop)
    # the other five views still bound the person: at least every voxel of the six-view hull
    assert len(recovered) >= len(full)
    assert len(recovered) < 2 * len(full)
    assert len(off._carver.carve(off._drop_empty_views(blank)[0])) == 0
    # an empty scene is not a dropped view
    nobody = [np.zeros_like(m) for m in masks]
    assert kept._drop_empty_views(nobody)[1] == []


def test_colour_frames_are_segmented(tmp_path):
    from voxmocap.segment import BackgroundModel
    from voxmocap.video import background_source, read_background

    path = make_sequence(tmp_path / "rgb", motion="walk", frames=2, size=(160, 120), rgb=True)
    seq = Sequence(path)
    backgrounds, empty = [], []
    for cam in seq.cameras:
        with background_source(path, cam.name) as src:
            frames = read_background(src, 50, (cam.width, cam.height))
        backgrounds.append(BackgroundModel.fit(frames))
        empty.append(frames[-1])
    with pytest.raises(ValueError, match="expected 6 models"):
        Tracker(seq.cameras, background=backgrounds[:2])
    tracker = Tracker(seq.cameras, volume=seq.volume, background=backgrounds)
    # the empty room: segmentation finds nobody, so nothing is carved and the frame is lost
    result = tracker.process(empty)
    assert "segment" in result.timings_ms and result.n_voxels == 0 and result.status == "lost"
    # the person: segmentation and carving agree with carving the true silhouettes
    import cv2

    images = [cv2.imread(str(path / "images" / c.name / "000001.png")) for c in seq.cameras]
    masks = [tracker._silhouettes(images, {})[i] for i in range(len(images))]
    true = seq.masks(1)
    for m, t in zip(masks, true, strict=True):
        inter = np.count_nonzero((m > 0) & (t > 0))
        union = np.count_nonzero((m > 0) | (t > 0))
        assert inter / union > 0.7  # small 160x120 views: the outline pixels weigh a lot


@pytest.fixture(scope="module")
def walk_long(tmp_path_factory):
    path = tmp_path_factory.mktemp("walk_long") / "seq"
    make_sequence(path, motion="walk", frames=26, size=(320, 240))
    return Sequence(path)


def test_acquires_tracks_and_reacquires_with_the_learned_body(walk_long):
    pytest.importorskip("voxmocap.acquisition")
    from voxmocap.outputs import read_joints

    seq = walk_long
    _, names, truth = read_joints(seq.path / "groundtruth" / "joints.csv")
    tracker = Tracker(seq.cameras, volume=seq.volume)
    statuses, errors = [], []
    gone = (20, 21)  # the person leaves the volume for two frames
    dims = None
    for k in seq.frames:
        masks = seq.masks(k)
        if k in gone:
            dims = tracker.model.dimensions if tracker.model is not None else None
            masks = [np.zeros_like(m) for m in masks]
        r = tracker.process(masks, frame=k)
        statuses.append(r.status)
        if r.joints is not None:
            errors.append(np.linalg.norm(r.joints - truth[k], axis=1).mean())
            assert r.state.shape == (23,) and r.joints.shape == (23, 3)
    assert statuses[0] == "acquiring"
    first = statuses.index("tracking")  # acquisition ends within acquisition.max_frames
    assert first <= tracker.config.acquisition.max_frames, statuses
    assert set(statuses[:first]) == {"acquiring"}
    assert [statuses[k] for k in gone] == ["lost", "lost"]
    # back in view: the body learned before is kept for the re-acquisition
    assert dims is not None and tracker.model.dimensions == dims
    assert np.median(errors) < 250.0  # poses on the person, not a drift away
