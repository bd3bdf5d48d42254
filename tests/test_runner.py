"""The run plumbing on real sequence folders: outputs, exit codes, interruption and --resume.

These sequences have nobody in them (empty silhouettes), so every frame is lost: what is tested
is the orchestration around the tracker, which needs no body to be seen.
"""

import json

import cv2
import numpy as np
import pytest

from voxmocap import save_calibration
from voxmocap.cli import main
from voxmocap.outputs import read_poses
from voxmocap.runner import parse_frames, run_sequence
from voxmocap.synth import default_rig
from voxmocap.tracker import Tracker


def _empty_sequence(path, n=6, size=(160, 120)):
    cams = default_rig(3, size)
    path.mkdir(parents=True)
    save_calibration(path / "calibration.toml", cams)
    (path / "sequence.toml").write_text("fps = 5.0\n")
    for cam in cams:
        (path / "silhouettes" / cam.name).mkdir(parents=True)
        for k in range(n):
            cv2.imwrite(
                str(path / "silhouettes" / cam.name / f"{k:06d}.png"),
                np.zeros(size[::-1], np.uint8),
            )
    return path, cams


def test_parse_frames():
    assert parse_frames(None, 5) == range(5)
    assert parse_frames("1:3", 5) == range(1, 3)
    assert parse_frames("2:", 5) == range(2, 5)
    assert parse_frames(":-1", 5) == range(0, 4)
    for bad in ("3", "a:b", "1:2:3"):
        with pytest.raises(ValueError, match="--frames"):
            parse_frames(bad, 5)
    with pytest.raises(ValueError, match="no frame selected"):
        parse_frames("4:2", 5)


def test_tracker_input_checks_and_empty_frames(tmp_path):
    _, cams = _empty_sequence(tmp_path / "s", n=1)
    tracker = Tracker(cams)
    with pytest.raises(ValueError, match="expected 3 images"):
        tracker.process([np.zeros((120, 160), np.uint8)] * 2)
    with pytest.raises(ValueError, match="colour frames need background models"):
        tracker.process([np.zeros((120, 160, 3), np.uint8)] * 3)
    result = tracker.process([np.zeros((120, 160), np.uint8)] * 3)
    assert result.status == "lost" and result.state is None and result.n_voxels == 0
    assert "fewer than tracking.min_voxels" in result.reason
    assert result.frame == 0 and tracker.process([np.zeros((120, 160), np.uint8)] * 3).frame == 1
    assert set(result.timings_ms) == {"carve"}
    with pytest.raises(ValueError, match="no pose"):
        result.joint("knee_l")


def test_run_outputs_and_exit_codes(tmp_path, capsys):
    seq, _ = _empty_sequence(tmp_path / "seq")
    out = tmp_path / "out"
    # nobody is ever tracked: the run is done, but failed on its data
    assert main(["-q", "run", str(seq), "--out", str(out)]) == 1
    poses = read_poses(out / "poses.csv")
    assert list(poses.frame) == list(range(6)) and set(poses.status) == {"lost"}
    np.testing.assert_allclose(poses.time_s, np.arange(6) / 5.0)
    assert (out / "joint_angles.csv").is_file() and (out / "joints.csv").is_file()
    assert (out / "timings.csv").is_file()
    assert not (out / "motion.bvh").exists()  # no pose, nothing to animate
    assert (out / "plots" / "timings.png").is_file()
    # a second run into the same folder is refused without --overwrite / --resume
    assert main(["-q", "run", str(seq), "--out", str(out)]) == 2
    assert "--resume" in capsys.readouterr().err
    assert main(["-q", "run", str(seq), "--out", str(out), "--overwrite", "--frames", "2:4"]) == 1
    assert list(read_poses(out / "poses.csv").frame) == [2, 3]
    # bad usage
    assert main(["-q", "run", str(tmp_path / "nope"), "--out", str(out)]) == 2
    assert main(["-q", "run", str(seq), "--out", str(out), "--overwrite", "--frames", "x"]) == 2
    bad = tmp_path / "bad.toml"
    bad.write_text("[tracking]\nmin_voxel = 3\n")
    assert main(["-q", "run", str(seq), "--out", str(out), "--config", str(bad)]) == 2
    assert "min_voxel" in capsys.readouterr().err


def test_interrupted_run_resumes_to_the_same_outputs(tmp_path):
    seq, _ = _empty_sequence(tmp_path / "seq", n=8)
    full = tmp_path / "full"
    run_sequence(seq, full, progress=False)

    def stop_at_frame_4(result):
        if result.frame == 4:
            raise KeyboardInterrupt

    cut = tmp_path / "cut"
    with pytest.raises(KeyboardInterrupt):
        run_sequence(seq, cut, progress=False, on_frame=stop_at_frame_4)
    assert json.loads((cut / "run_state.json").read_text())["done"] == 5
    assert len(read_poses(cut / "poses.csv")) == 5  # every finished frame is on disk
    # a half-written row, as a kill during the next write would leave
    with open(cut / "poses.csv", "a") as f:
        f.write("5,1.0,lost,")
    summary = run_sequence(seq, cut, progress=False, resume=True)
    assert summary.resumed_from == 5 and summary.frames == 3
    for name in ("poses.csv", "joint_angles.csv", "joints.csv"):
        assert (cut / name).read_text() == (full / name).read_text()
    # resuming with another configuration is refused
    other = tmp_path / "other.toml"
    other.write_text("[carve]\nvoxel_size = 30.0\n")
    from voxmocap.config import load_config

    with pytest.raises(ValueError, match="different config"):
        run_sequence(seq, cut, load_config(other), progress=False, resume=True)


def test_resume_during_the_body_acquisition_continues_as_the_uninterrupted_run(tmp_path):
    from voxmocap.config import default_config
    from voxmocap.synth import make_sequence

    seq = make_sequence(tmp_path / "walk", motion="walk", frames=8, size=(320, 240), noise="mild")
    cfg = default_config().replace(output={"plots": False, "overlay": False, "bvh": False})
    full = tmp_path / "full"
    run_sequence(seq, full, cfg, progress=False)
    status = list(read_poses(full / "poses.csv").status)
    assert status[:2] == ["acquiring", "acquiring"] and "tracking" in status

    def stop_at_frame_1(result):
        if result.frame == 1:
            raise KeyboardInterrupt

    cut = tmp_path / "cut"
    with pytest.raises(KeyboardInterrupt):
        run_sequence(seq, cut, cfg, progress=False, on_frame=stop_at_frame_1)
    state = json.loads((cut / "run_state.json").read_text())
    assert state["done"] == 2 and state["replay"]["done"] == 0  # acquiring since frame 0
    run_sequence(seq, cut, cfg, progress=False, resume=True)
    for name in ("poses.csv", "joints.csv", "body_model.json"):
        assert (cut / name).read_text() == (full / name).read_text(), name
    assert json.loads((cut / "run_state.json").read_text())["replay"] is None


def test_output_voxels_writes_each_frames_voxels(tmp_path):
    from voxmocap.carving import load_voxels
    from voxmocap.config import default_config
    from voxmocap.synth import make_sequence

    seq = make_sequence(tmp_path / "walk", motion="walk", frames=2, size=(160, 120))
    out = tmp_path / "out"
    cfg = default_config().replace(
        output={"voxels": True, "plots": False, "overlay": False, "bvh": False}
    )
    run_sequence(seq, out, cfg, progress=False)
    files = sorted((out / "voxels").iterdir())
    assert [f.name for f in files] == ["000000.npz", "000001.npz"]  # no temporary left
    vox = load_voxels(files[1])
    assert len(vox) > 100 and vox.voxel_size == 25.0
    # the same voxels as carving that frame directly
    from voxmocap.sequence import Sequence

    s = Sequence(seq)
    direct = Tracker(s.cameras, volume=s.volume)._carver.carve(s.masks(1))
    np.testing.assert_allclose(np.sort(vox.centers, axis=0), np.sort(direct.centers, axis=0))
