import cv2
import numpy as np
import pytest

from voxmocap.plots import plot_joint_angles, plot_timings, plot_torso_trajectory


def _is_png(path, min_size=(200, 200)):
    img = cv2.imread(str(path))
    assert img is not None, f"{path} is not a readable image"
    assert img.shape[0] >= min_size[1] and img.shape[1] >= min_size[0]
    # not a blank canvas
    assert img.std() > 5
    return img


def test_plots_write_images(tmp_path):
    frames = np.arange(50)
    angles = np.degrees(np.sin(frames[:, None] * 0.2 + np.arange(16)))
    angles[10] = np.nan  # a lost frame
    _is_png(plot_joint_angles(frames, angles, tmp_path / "a.png", groundtruth=(frames, angles)))
    xyz = np.stack([np.cos(frames * 0.1) * 1000, np.sin(frames * 0.1) * 1000, frames * 0 + 900], 1)
    _is_png(plot_torso_trajectory(xyz, tmp_path / "t.png", groundtruth=xyz))
    _is_png(
        plot_timings({"carve": np.full(50, 4.0), "label": np.full(50, 2.0)}, tmp_path / "s.png")
    )
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.png", "s.png", "t.png"]


def test_plot_arguments_are_checked(tmp_path):
    with pytest.raises(ValueError, match=r"angles_deg: expected shape \(N, 16\)"):
        plot_joint_angles(np.arange(3), np.zeros((3, 15)), tmp_path / "a.png")
    with pytest.raises(ValueError, match=r"torso_xyz: expected shape \(N, 3\)"):
        plot_torso_trajectory(np.zeros((3, 2)), tmp_path / "t.png")
    with pytest.raises(ValueError, match="no stages"):
        plot_timings({}, tmp_path / "s.png")
