"""The foot point below the ankle on a level foot (LabelingParams.foot_under_ankle)."""

from types import SimpleNamespace

import numpy as np

from voxmocap.labeling import _ANKLE_OVER_KNEE, LabelingParams, _feet_from_shanks

VS = 20.0
CALF, KNEE, FOOT = 9, 20, 22  # calf_r, knee_r, foot_r (Table 2)


def _leg(lean_deg: float, foot_tilt_deg: float, sideways: bool = False):
    """Voxel centres (20 mm grid) of a shank 60 mm thick from the knee to the ankle, leaning
    ``lean_deg`` forward (knee ahead of the ankle), and a foot box 260 x 100 x 80 mm under
    the ankle, its sole level (0) or turned with the shank by ``foot_tilt_deg`` about the
    ankle (then lifted off the grid's floor, which would cut it level). Returns (centres,
    knee, ankle)."""
    ankle = np.array([0.0, 0.0, 80.0 if foot_tilt_deg == 0 else 240.0])
    lean = np.deg2rad(lean_deg)
    tilt = [0.0, np.sin(lean), np.cos(lean)] if sideways else [np.sin(lean), 0.0, np.cos(lean)]
    knee = ankle + 440.0 * np.array(tilt)
    g = np.arange(-400.0, 1001.0, VS) + 0.5 * VS
    x, y, z = np.meshgrid(g, np.arange(-100.0, 101.0, VS) + 0.5 * VS, g[g > 0], indexing="ij")
    p = np.stack([x.ravel(), y.ravel(), z.ravel()], axis=1)
    a = (knee - ankle) / np.linalg.norm(knee - ankle)
    s = np.clip((p - ankle) @ a, 0.0, 440.0)
    shank = np.linalg.norm(p - ankle - np.outer(s, a), axis=1) <= 60.0
    t = np.deg2rad(foot_tilt_deg)
    R = np.array([[np.cos(t), 0.0, np.sin(t)], [0.0, 1.0, 0.0], [-np.sin(t), 0.0, np.cos(t)]])
    q = (p - ankle) @ R  # foot frame: R maps foot -> world
    box = (q[:, 0] >= -60) & (q[:, 0] <= 200) & (np.abs(q[:, 1]) <= 50) & (q[:, 2] >= -80)
    box &= q[:, 2] <= 0
    return p[shank | box], knee, ankle


def _measure(centres, knee, under_ankle):
    grid = SimpleNamespace(centers=centres, voxel_size=VS)
    labels = np.full(len(centres), CALF, dtype=np.int32)
    pts = np.zeros((23, 3))
    valid = np.zeros(23, bool)
    pts[KNEE], valid[[KNEE, FOOT, CALF]] = knee, True
    lengths, bend = {}, {}
    _feet_from_shanks(grid, labels, pts, valid, lengths, bend, under_ankle)
    return pts[FOOT], lengths["calf_r"]


def test_level_foot_is_measured_below_the_ankle():
    # Shank leaning 20 degrees over a level foot: the axis leaves the sole about
    # 80 tan(20) = 29 mm behind the point under the ankle.
    centres, knee, ankle = _leg(20.0, 0.0)
    old, _ = _measure(centres, knee, False)
    new, length = _measure(centres, knee, True)
    assert old[0] < ankle[0] - 15.0, old
    assert abs(new[0] - ankle[0]) < 12.0 and abs(new[1]) < 5.0, new
    # Height: half a voxel inside the sole, as the shank's exit.
    assert abs(new[2] - old[2]) < 1.0
    assert abs(length - np.linalg.norm(new - knee)) < 1e-9
    assert 0.1 < _ANKLE_OVER_KNEE < 0.2


def test_a_foot_turned_with_the_shank_keeps_the_axis_exit():
    # The same lean with the foot rigid on the shank (its sole tilted 20 degrees): the lowest
    # layer is a short patch, the foot point stays where the axis leaves the sole.
    centres, knee, _ = _leg(20.0, 20.0)
    old, _ = _measure(centres, knee, False)
    new, _ = _measure(centres, knee, True)
    assert np.allclose(new, old)


def test_a_shank_leaning_across_the_sole_is_not_moved_across_it():
    # The level test sees the sole's length, not its width: a shank leaning 15 degrees to the
    # side of a level foot keeps its axis exit (the move is along the sole's length only).
    centres, knee, _ = _leg(15.0, 0.0, sideways=True)
    old, _ = _measure(centres, knee, False)
    new, _ = _measure(centres, knee, True)
    assert old[1] < -5.0, old  # the axis leaves the sole beside the point under the ankle
    assert abs(new[1] - old[1]) < 3.0 and abs(new[0] - old[0]) < 3.0, (new, old)


def test_upright_shank_is_unchanged():
    centres, knee, ankle = _leg(0.0, 0.0)
    old, _ = _measure(centres, knee, False)
    new, _ = _measure(centres, knee, True)
    assert np.linalg.norm(new - old) < 2.0  # the voxels tilt the measured axis slightly
    assert abs(new[0] - ankle[0]) < 12.0


def test_the_tracker_turns_it_on():
    from voxmocap.synth import default_rig
    from voxmocap.tracker import Tracker

    # The acquisition's labeling (LabelingParams' default) keeps it off, tracking turns it on.
    assert LabelingParams().foot_under_ankle is False
    assert Tracker(default_rig(2))._labeling_params().foot_under_ankle is True
