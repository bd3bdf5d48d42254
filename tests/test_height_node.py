"""The Height node's neck and sole from the voxels' shape (``acquisition.height_neck``,
``height_sole``): small synthetic bodies."""

from types import SimpleNamespace

import numpy as np
import pytest

from voxmocap.acquisition import height_measurement, neck_base
from voxmocap.labeling import HEAD, TORSO, make_grid

VS = 25.0
NECK_BASE = 1437.5  # the torso's top surface: voxel centres up to 1425


def _body(head_label_radius=100.0, toe=False):
    """Voxels of a blocky standing person (legs, an elliptic torso up to the base of the
    neck, a neck of radius 55 mm, a head of radius 100 mm centred at 1650) and labels whose
    head reaches ``head_label_radius`` from the head's centre (a larger one takes in the
    neck, as a model's head sphere placed low does). ``toe``: the left foot rolled onto its
    toes, a toe voxel at the floor 50 mm ahead and the rest of the leg 50 mm up."""
    g = np.mgrid[-12:13, -12:13, 0:72].reshape(3, -1).T * VS
    x, y, z = g.T
    lift = np.where(toe & (y > 0), 50.0, 0.0)
    leg = ((x**2 + (np.abs(y) - 100.0) ** 2) <= 50.0**2) & (z >= lift) & (z <= 900)
    torso = ((x / 110.0) ** 2 + (y / 170.0) ** 2 <= 1.0) & (z > 900) & (z <= 1425)
    neck = (x**2 + y**2 <= 55.0**2) & (z > 1425) & (z <= 1575)
    head = np.linalg.norm(g - [0.0, 0.0, 1650.0], axis=1) <= 100.0
    toe_voxel = toe & (x == 50.0) & (y == 100.0) & (z == 0.0)
    inside = leg | torso | neck | head | toe_voxel
    pts = g[inside]
    grid = make_grid((np.round(pts / VS).astype(np.int32), np.zeros(3), VS))
    c = grid.centers
    labels = np.full(len(c), TORSO, np.int32)
    labels[(c[:, 2] <= 450) & (c[:, 1] > 0)] = 8  # calves
    labels[(c[:, 2] <= 450) & (c[:, 1] < 0)] = 9
    labels[np.linalg.norm(c - [0.0, 0.0, 1650.0], axis=1) <= head_label_radius] = HEAD
    points, valid = np.full((23, 3), np.nan), np.zeros(23, bool)
    points[21] = [0.0, 100.0, lift.max() if toe else 0.0]  # centre of the last voxel
    points[22] = [0.0, -100.0, 0.0]
    valid[[21, 22]] = True
    return grid, SimpleNamespace(labels=labels, points=points, valid=valid)


def test_neck_base_where_the_body_below_the_neck_is_as_wide_as_the_head():
    grid, lab = _body()
    assert neck_base(grid, lab.labels) == pytest.approx(NECK_BASE, abs=0.5 * VS + 1e-6)
    # The head's labels reaching 40 mm farther down the neck move the neck cut, not the base.
    low, _ = _body(head_label_radius=140.0)
    cut = [height_measurement(g, la.labels, 0.0)[0] for g, la in ((grid, lab), (low, _))]
    width = [
        height_measurement(g, la.labels, 0.0, neck="width")[0] for g, la in ((grid, lab), (low, _))
    ]
    assert cut[0] - cut[1] > 25.0
    assert width[0] == pytest.approx(width[1])
    # No torso: no base (the cut is measured instead).
    only_head = np.where(lab.labels == TORSO, 8, lab.labels).astype(np.int32)
    assert neck_base(grid, only_head) is None
    assert height_measurement(grid, only_head, 0.0, neck="width")[0] == pytest.approx(
        height_measurement(grid, only_head, 0.0)[0]
    )


def test_height_sole_at_the_lower_foot_point_not_a_rolled_foots_toe():
    grid, lab = _body(toe=True)
    args = (grid, lab.labels, 0.0, lab.points, lab.valid)
    base = height_measurement(*args, neck="width")[0]
    # The right foot point stands on the floor (voxel centre 0): its sole is the lowest.
    assert height_measurement(*args, neck="width", sole="foot")[0] == pytest.approx(base)
    # Only the rolled left foot measured: the sole under it, 50 mm above the toe's, counts.
    valid = lab.valid.copy()
    valid[22] = False
    rolled = height_measurement(grid, lab.labels, 0.0, lab.points, valid, "width", "foot")[0]
    assert rolled == pytest.approx(base - 50.0)
    # A foot point up the shank is walked down its column of voxels to the sole.
    points = lab.points.copy()
    points[21, 2] = 300.0
    up = height_measurement(grid, lab.labels, 0.0, points, valid, "width", "foot")[0]
    assert up == pytest.approx(rolled)
    # One with no voxels under it far above the lowest voxel (more than an ankle's height,
    # 0.039 of the height) is not the stance foot's: the lowest voxel's bottom instead.
    points[21] = [250.0, 100.0, 300.0]
    high = height_measurement(grid, lab.labels, 0.0, points, valid, "width", "foot")[0]
    assert high == pytest.approx(base)
    # No foot points given: the lowest voxel's bottom.
    assert height_measurement(grid, lab.labels, 0.0, neck="width", sole="foot")[0] == (
        pytest.approx(base)
    )
