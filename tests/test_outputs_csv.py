"""Per-frame CSV streams, atomic writes and resume truncation (no body model needed)."""

import numpy as np
import pytest

from voxmocap.outputs import (
    STATE_NAMES,
    RunWriter,
    atomic_write,
    read_csv,
    read_joint_angles,
    read_joints,
    read_poses,
    read_run_state,
    write_run_state,
)

POINTS = [f"p{i}" for i in range(23)]
ANGLES = [f"a{i}" for i in range(1, 17)]


def _frames(n, seed=0):
    rng = np.random.default_rng(seed)
    states = rng.normal(size=(n, 23))
    joints = rng.normal(scale=500.0, size=(n, 23, 3))
    return states, joints


def _write(out, states, joints, statuses, resume_frames=None, start=0):
    with RunWriter(out, POINTS, ANGLES, resume_frames=resume_frames) as w:
        for k in range(start, len(states)):
            lost = statuses[k] == "lost"
            w.write_frame(
                k, k * 0.1, statuses[k], None if lost else states[k], None if lost else joints[k]
            )


def test_round_trip_values_and_lost_frames(tmp_path):
    states, joints = _frames(5)
    statuses = ["acquiring", "tracking", "lost", "tracking", "tracking"]
    _write(tmp_path, states, joints, statuses)

    poses = read_poses(tmp_path / "poses.csv")
    assert poses.columns == list(STATE_NAMES)
    assert list(poses.status) == statuses
    np.testing.assert_array_equal(poses.frame, np.arange(5))
    np.testing.assert_allclose(poses.time_s, np.arange(5) * 0.1)
    ok = [0, 1, 3, 4]
    np.testing.assert_allclose(poses.values[ok], states[ok], atol=1e-9)
    assert np.isnan(poses.values[2]).all()

    angles = read_joint_angles(tmp_path / "joint_angles.csv")
    assert angles.columns[0] == "theta1_a1_deg" and angles.columns[-1] == "theta16_a16_deg"
    np.testing.assert_allclose(angles.values[ok], np.degrees(states[ok, 7:]), atol=1e-6)

    table, names, points = read_joints(tmp_path / "joints.csv")
    assert names == POINTS
    np.testing.assert_allclose(points[ok], joints[ok], atol=1e-4)
    assert np.isnan(points[2]).all()


def test_half_written_last_line_is_dropped(tmp_path):
    states, joints = _frames(3)
    _write(tmp_path, states, joints, ["tracking"] * 3)
    path = tmp_path / "joints.csv"
    text = path.read_text()
    path.write_text(text + "3,0.3,1.0,2.")  # a row cut off by a kill
    table, _, points = read_joints(path)
    assert len(table) == 3
    np.testing.assert_allclose(points, joints, atol=1e-4)


def test_malformed_line_names_file_and_line(tmp_path):
    path = tmp_path / "x.csv"
    path.write_text("frame,time_s,a,b\n0,0.0,1,2\n1,0.1,1\n2,0.2,1,2\n")
    with pytest.raises(ValueError, match=r"x.csv:3: expected 4 fields, got 3"):
        read_csv(path)
    path.write_text("frame,time_s,a\n0,0.0,abc\n")
    with pytest.raises(ValueError, match=r"x.csv:2: a field is not a number"):
        read_csv(path)
    path.write_text("time,a\n")
    with pytest.raises(ValueError, match="expected columns 'frame,time_s"):
        read_csv(path)


def test_resume_keeps_checkpointed_rows_and_continues(tmp_path):
    states, joints = _frames(6, seed=1)
    statuses = ["tracking"] * 6
    _write(tmp_path / "full", states, joints, statuses)
    # An interrupted run: 4 frames on disk, but the checkpoint only covers 3.
    _write(tmp_path / "cut", states[:4], joints[:4], statuses[:4])
    with RunWriter(tmp_path / "cut", POINTS, ANGLES, resume_frames=3) as w:
        for k in range(3, 6):
            w.write_frame(k, k * 0.1, "tracking", states[k], joints[k])
    for name in ("poses.csv", "joint_angles.csv", "joints.csv"):
        assert (tmp_path / "cut" / name).read_text() == (tmp_path / "full" / name).read_text()


def test_resume_refuses_inconsistent_files(tmp_path):
    states, joints = _frames(2)
    _write(tmp_path, states, joints, ["tracking"] * 2)
    with pytest.raises(ValueError, match="has 2 rows but the checkpoint needs 5"):
        RunWriter(tmp_path, POINTS, ANGLES, resume_frames=5)


def test_write_frame_checks_shapes_and_status(tmp_path):
    with RunWriter(tmp_path, POINTS, ANGLES) as w:
        with pytest.raises(ValueError, match=r"state: expected shape \(23,\), got \(22,\)"):
            w.write_frame(0, 0.0, "tracking", np.zeros(22), np.zeros((23, 3)))
        with pytest.raises(ValueError, match=r"joints: expected shape \(23, 3\)"):
            w.write_frame(0, 0.0, "tracking", np.zeros(23), np.zeros((23, 2)))
        with pytest.raises(ValueError, match="status: expected one of"):
            w.write_frame(0, 0.0, "ok", np.zeros(23), np.zeros((23, 3)))
    with pytest.raises(ValueError, match="angle_names: expected 16"):
        RunWriter(tmp_path / "b", POINTS, ANGLES[:3])


def test_atomic_write_replaces_and_leaves_no_temporaries(tmp_path):
    path = tmp_path / "a" / "f.json"
    atomic_write(path, "one")
    atomic_write(path, b"two")
    assert path.read_bytes() == b"two"
    assert sorted(p.name for p in path.parent.iterdir()) == ["f.json"]

    # A failed write keeps the old content and removes its temporary file.
    with pytest.raises(TypeError):
        atomic_write(path, 12345)  # not str/bytes
    assert path.read_bytes() == b"two"
    assert sorted(p.name for p in path.parent.iterdir()) == ["f.json"]


def test_run_state_round_trip(tmp_path):
    assert read_run_state(tmp_path) is None
    write_run_state(tmp_path, {"next_frame": 4, "P": np.eye(2), "x": np.float64(1.5)})
    assert read_run_state(tmp_path) == {"next_frame": 4, "P": [[1.0, 0.0], [0.0, 1.0]], "x": 1.5}
