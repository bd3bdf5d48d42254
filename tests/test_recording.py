"""OUT/recording.rrd (output.rerun / --rerun): what is in it, resume, and a missing rerun-sdk.

The recording of a short synthetic walk is read back and compared with what the tracker
returned for each frame (voxel centres, labels, the model's points) and with poses.csv.
"""

import subprocess
import sys
from collections import defaultdict

import cv2
import numpy as np
import pytest

from voxmocap import Camera, save_calibration
from voxmocap.body import PART_NAMES, POINT_NAMES
from voxmocap.cli import main
from voxmocap.config import default_config
from voxmocap.outputs import read_poses
from voxmocap.recording import (
    INSTALL_HINT,
    RECORDING_RRD,
    SKELETON,
    UNLABELED_CLASS,
    RerunUnavailable,
    import_rerun,
)
from voxmocap.runner import run_sequence
from voxmocap.sequence import Sequence
from voxmocap.synth import default_rig, make_sequence

N_FRAMES = 12
CONFIG = default_config().replace(output={"rerun": True, "plots": False, "overlay": False})


@pytest.fixture(scope="module")
def walk(tmp_path_factory):
    path = tmp_path_factory.mktemp("rec") / "seq"
    make_sequence(path, motion="walk", cameras=4, frames=N_FRAMES, size=(320, 240))
    return path


def _block_rerun(monkeypatch):
    monkeypatch.setitem(sys.modules, "rerun", None)  # `import rerun` now raises ImportError


def test_missing_rerun_sdk_is_a_clear_error_before_any_output(walk, tmp_path, monkeypatch, capsys):
    _block_rerun(monkeypatch)
    with pytest.raises(RerunUnavailable, match=r"pip install 'voxmocap\[viz\]'"):
        import_rerun()
    out = tmp_path / "out"
    with pytest.raises(RerunUnavailable, match="rerun-sdk"):
        run_sequence(walk, out, CONFIG, progress=False)
    assert not out.exists()  # nothing written, so a plain retry is not refused
    assert main(["-q", "run", str(walk), "--out", str(out), "--rerun"]) == 2
    err = capsys.readouterr().err
    assert INSTALL_HINT in err and "Traceback" not in err
    assert not out.exists()
    demo = tmp_path / "demo"
    assert main(["-q", "demo", "--out", str(demo), "--rerun"]) == 2
    assert INSTALL_HINT in capsys.readouterr().err
    assert not demo.exists()  # refused before the synthetic sequence is made
    # without the recording the same run needs no rerun-sdk
    off = CONFIG.replace(output={"rerun": False})
    summary = run_sequence(walk, out, off, frames="0:2", progress=False)
    assert summary.frames == 2 and not (out / RECORDING_RRD).exists()


def test_too_old_rerun_sdk_is_refused(monkeypatch):
    old = type(sys)("rerun")
    old.__version__ = "0.15.1"
    monkeypatch.setitem(sys.modules, "rerun", old)
    with pytest.raises(RerunUnavailable, match=r">= 0\.23, found 0\.15\.1.*pip install -U"):
        import_rerun()


def _verify(path):
    """`rerun rrd verify`: the file decodes (present in every rerun-sdk this supports)."""
    done = subprocess.run(
        [sys.executable, "-m", "rerun", "rrd", "verify", str(path)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert path.read_bytes()[:4] == b"RRF2"  # the rrd stream header


def _read(path):
    """{entity: {frame or None (static): {field: value}}} and the recording ids in ``path``."""
    rr = pytest.importorskip("rerun")
    reader = getattr(getattr(rr, "chunk", None), "RrdReader", None)
    if reader is None:
        pytest.skip(f"rerun-sdk {rr.__version__} has no rerun.chunk.RrdReader to read back with")
    rows = defaultdict(dict)
    for chunk in reader(path).stream():
        batch = chunk.to_record_batch()
        names = batch.schema.names
        fields = [n for n in names if ":" in n]
        frames = batch.column("frame").to_pylist() if "frame" in names else [None] * len(batch)
        for i, frame in enumerate(frames):
            row = rows[chunk.entity_path].setdefault(frame, {})
            for name in fields:
                value = batch.column(name)[i].as_py()
                if value is not None:
                    row[name.split(":", 1)[1]] = value
    ids = {s.recording_id for s in reader(path).recordings()}
    return rows, ids


def test_recording_of_a_synthetic_run(walk, tmp_path):
    pytest.importorskip("rerun")
    out = tmp_path / "out"
    results = []
    summary = run_sequence(walk, out, CONFIG, progress=False, on_frame=results.append)
    path = out / RECORDING_RRD
    assert path in summary.files
    assert not list(out.glob(".recording*"))  # the segment became recording.rrd
    _verify(path)
    rows, ids = _read(path)
    assert len(ids) == 1
    frames = list(range(N_FRAMES))
    for entity in ("/world/voxels", "/status", "/metrics/voxels"):
        assert sorted(rows[entity]) == frames, entity
    # static: the annotation context names the ten parts, one pinhole + pose per camera
    context = str(rows["/world"][None]["context"])
    for name in (*PART_NAMES, "unlabeled", "model", "fingertips_r"):
        assert f"'{name}'" in context
    cameras = Sequence(walk).cameras
    assert sorted(e for e in rows if e.startswith("/world/cameras/")) == sorted(
        f"/world/cameras/{cam.name}" for cam in cameras
    )
    for cam in cameras:
        static = rows[f"/world/cameras/{cam.name}"][None]
        # rerun stores 3x3 matrices column-major; x_cam = R x_world + t is child from parent
        np.testing.assert_allclose(static["mat3x3"][0], cam.R.flatten("F"), atol=1e-6)
        np.testing.assert_allclose(static["translation"][0], cam.t.ravel(), rtol=1e-6)
        np.testing.assert_allclose(static["image_from_camera"][0], cam.K.flatten("F"), rtol=1e-6)
        assert static["resolution"][0] == [cam.width, cam.height]
        assert static["relation"] == [2]  # TransformRelation.ChildFromParent
    assert any(np.abs(cam.R - cam.R.T).max() > 0.1 for cam in cameras)  # transposes would show
    poses = read_poses(out / "poses.csv")
    posed, seen = 0, set()
    for result, status in zip(results, poses.status, strict=True):
        f = result.frame
        voxels = rows["/world/voxels"][f]
        np.testing.assert_allclose(voxels["centers"], result.voxels.centers, atol=1e-3)
        want = np.full(result.n_voxels, UNLABELED_CLASS)
        if result.labels is not None:
            labels = np.asarray(result.labels.labels)
            want = np.where(labels >= 0, labels, UNLABELED_CLASS)  # -1 unlabeled, -3 ignored
            seen |= set(labels.tolist())
        np.testing.assert_array_equal(voxels["class_ids"], want)
        assert rows["/metrics/voxels"][f]["scalars"] == [result.n_voxels]
        [text] = rows["/status"][f]["text"]
        assert text.startswith(f"frame {f}: {status},")
        if result.joints is None:
            assert f not in rows["/world/model/skeleton"] or not rows["/world/model/skeleton"][f]
            continue
        posed += 1
        strips = np.asarray(rows["/world/model/skeleton"][f]["strips"])
        assert strips.shape == (len(SKELETON), 2, 3)
        for (a, b, _), strip in zip(SKELETON, strips, strict=True):
            np.testing.assert_allclose(strip[0], result.joint(a), atol=1e-2)
            np.testing.assert_allclose(strip[1], result.joint(b), atol=1e-2)
        points = rows["/world/model/points"][f]
        np.testing.assert_allclose(points["positions"], result.joints, atol=1e-2)
        assert points["keypoint_ids"] == list(range(len(POINT_NAMES)))
    assert posed >= N_FRAMES // 2  # the model comparison above ran, on most frames
    assert set(range(len(PART_NAMES))) <= seen  # and voxels of every part


def test_interrupted_run_resumes_into_one_recording(walk, tmp_path):
    pytest.importorskip("rerun")
    out = tmp_path / "out"

    def stop_at_frame_5(result):
        if result.frame == 5:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sequence(walk, out, CONFIG, progress=False, on_frame=stop_at_frame_5)
    _verify(out / RECORDING_RRD)  # an interrupted run still leaves a complete file
    first, ids = _read(out / RECORDING_RRD)
    assert sorted(first["/world/voxels"]) == list(range(6))
    size = (out / RECORDING_RRD).stat().st_size
    run_sequence(walk, out, CONFIG, progress=False, resume=True)
    _verify(out / RECORDING_RRD)
    rows, resumed_ids = _read(out / RECORDING_RRD)
    assert resumed_ids == ids  # one recording, continued
    assert sorted(rows["/world/voxels"]) == list(range(N_FRAMES))
    assert sorted(rows["/status"]) == list(range(N_FRAMES))
    assert (out / RECORDING_RRD).stat().st_size > 1.5 * size
    assert not list(out.glob(".recording*"))
    # resuming without the recording is another configuration, and says which key differs
    off = CONFIG.replace(output={"rerun": False})
    with pytest.raises(ValueError, match=r"different configuration \(output\.rerun\)"):
        run_sequence(walk, out, off, progress=False, resume=True)


def test_resume_salvages_the_segment_of_a_killed_run(walk, tmp_path, monkeypatch):
    pytest.importorskip("rerun")
    out = tmp_path / "out"
    # one chunk per logged row, so where the cut below falls does not depend on timing
    monkeypatch.setenv("RERUN_FLUSH_NUM_ROWS", "1")

    def stop_at_frame_7(result):
        if result.frame == 7:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sequence(walk, out, CONFIG, progress=False, on_frame=stop_at_frame_7)
    # what a kill leaves: no recording.rrd, a segment cut off mid-message (no footer)
    data = (out / RECORDING_RRD).read_bytes()
    (out / RECORDING_RRD).unlink()
    (out / f".{RECORDING_RRD}.part").write_bytes(data[: len(data) * 3 // 4])
    run_sequence(walk, out, CONFIG, progress=False, resume=True)
    _verify(out / RECORDING_RRD)
    rows, _ = _read(out / RECORDING_RRD)
    frames = sorted(rows["/world/voxels"])
    assert frames[-4:] == [8, 9, 10, 11]  # the resumed frames
    salvaged = frames[:-4]  # the readable start of the killed segment, in order
    assert salvaged == list(range(len(salvaged))) and 3 <= len(salvaged) < 8
    assert not list(out.glob(".recording*"))


def test_a_fresh_run_replaces_an_earlier_recording(walk, tmp_path):
    pytest.importorskip("rerun")
    out = tmp_path / "out"
    run_sequence(walk, out, CONFIG, frames="0:4", progress=False)
    assert (out / RECORDING_RRD).is_file()
    # --overwrite without the recording: the old run's recording does not linger
    off = CONFIG.replace(output={"rerun": False})
    run_sequence(walk, out, off, frames="0:3", overwrite=True, progress=False)
    assert not (out / RECORDING_RRD).exists()
    # the command line: --rerun on `voxmocap run`
    quick = tmp_path / "quick.toml"
    quick.write_text("[output]\nplots = false\noverlay = false\n")
    args = ["-q", "run", str(walk), "--out", str(out), "--config", str(quick)]
    code = main([*args, "--overwrite", "--rerun", "--frames", "2:5"])
    assert code == (0 if "tracking" in set(read_poses(out / "poses.csv").status) else 1)
    rows, _ = _read(out / RECORDING_RRD)
    assert sorted(rows["/world/voxels"]) == [2, 3, 4]


def test_lost_frames_clear_the_voxels_and_the_model(walk, tmp_path):
    pytest.importorskip("rerun")
    # the walk's first frames, then the same cameras seeing nobody
    seq = tmp_path / "gone"
    cams = default_rig(4, (320, 240))
    seq.mkdir()
    save_calibration(seq / "calibration.toml", cams)
    for cam in cams:
        folder = seq / "silhouettes" / cam.name
        folder.mkdir(parents=True)
        for k in range(N_FRAMES):
            mask = cv2.imread(str(walk / "silhouettes" / cam.name / f"{k:06d}.png"), 0)
            if k >= 9:
                mask[:] = 0
            cv2.imwrite(str(folder / f"{k:06d}.png"), mask)
    out = tmp_path / "out"
    run_sequence(seq, out, CONFIG, progress=False)
    rows, _ = _read(out / RECORDING_RRD)
    statuses = list(read_poses(out / "poses.csv").status)
    assert statuses[9:] == ["lost"] * 3
    for f in (9, 10, 11):
        [text] = rows["/status"][f]["text"]
        assert text.startswith(f"frame {f}: lost, 0 voxels (")  # with the reason
        assert rows["/status"][f]["level"] == ["WARN"]
        # the previous frame's voxels and model are cleared, not left standing
        assert rows["/world/voxels"][f]["is_recursive"] == [False]
        assert rows["/world/model"][f]["is_recursive"] == [True]
    assert "is_recursive" not in rows["/world/voxels"][8]


def test_a_failed_merge_keeps_both_parts_and_the_other_outputs(walk, tmp_path, caplog):
    pytest.importorskip("rerun")
    out = tmp_path / "out"

    def stop_at_frame_8(result):
        if result.frame == 8:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sequence(walk, out, CONFIG, progress=False, on_frame=stop_at_frame_8)
    damaged = b"not a recording" * 100
    (out / RECORDING_RRD).write_bytes(damaged)
    with caplog.at_level("WARNING", logger="voxmocap"):
        summary = run_sequence(walk, out, CONFIG, progress=False, resume=True)
    assert "could not merge" in caplog.text and "recording.from-000009.rrd" in caplog.text
    assert (out / RECORDING_RRD).read_bytes() == damaged  # left as it was
    assert out / RECORDING_RRD not in summary.files
    rows, _ = _read(out / "recording.from-000009.rrd")
    assert sorted(rows["/world/voxels"]) == [9, 10, 11]
    assert list(read_poses(out / "poses.csv").frame) == list(range(N_FRAMES))
    assert (out / "body_model.json").is_file()


def test_recording_writer_with_the_streaming_tracker(walk, tmp_path):
    pytest.importorskip("rerun")
    from voxmocap.recording import RecordingWriter
    from voxmocap.tracker import Tracker

    seq = Sequence(walk)
    tracker = Tracker(seq.cameras, volume=seq.volume)
    c = seq.cameras[0]
    named = Camera.opencv("left cam/2", c.size, c.K, c.dist.ravel(), c.R, c.t.ravel())
    with RecordingWriter(tmp_path, [*seq.cameras, named], name="walk") as recording:
        for frame in (0, 1):
            recording.add(frame, frame / 10.0, tracker.process(seq.masks(frame), frame=frame))
    assert recording.stream is None and recording.close() is None  # closed once
    rows, ids = _read(tmp_path / RECORDING_RRD)
    assert ids == {recording.recording_id}
    assert sorted(rows["/world/voxels"]) == [0, 1] and sorted(rows["/status"]) == [0, 1]
    assert "/world/cameras/left\\ cam\\/2" in rows  # the name escaped into one path part
