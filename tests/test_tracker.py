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
