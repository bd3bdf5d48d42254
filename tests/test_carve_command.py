"""voxmocap demo / voxmocap carve and the Sequence reader."""

import shutil

import cv2
import numpy as np
import pytest

from voxmocap import load_voxels
from voxmocap.cli import main
from voxmocap.sequence import Sequence


@pytest.fixture(scope="module")
def demo_dir(tmp_path_factory):
    """A one-frame sequence of the built-in articulated person (voxmocap.scene), carved once."""
    from voxmocap import scene
    from voxmocap.camera import save_calibration

    out = tmp_path_factory.mktemp("demo")
    cams = scene.camera_ring(4, radius=2400.0, height=2100.0, target=(0, 0, 950))
    seq = out / "sequence"
    save_calibration(seq / "calibration.toml", cams)
    masks = scene.render_silhouettes(
        scene.person(phase=0.0, position=(0.0, 0.0), heading=0.2), cams
    )
    for cam, mask in zip(cams, masks, strict=True):
        path = seq / "silhouettes" / cam.name / "000000.png"
        path.parent.mkdir(parents=True, exist_ok=True)
        cv2.imwrite(str(path), mask)
    assert main(["carve", str(seq), "--out", str(out), "--ply"]) == 0
    return out


def test_carve_writes_voxels_of_the_person(demo_dir):
    vox = load_voxels(demo_dir / "voxels" / "000000.npz")
    assert len(vox) > 1000
    lo, hi = vox.bounds()
    assert 1500 < hi[2] - lo[2] < 1900  # a 1.75 m person
    assert (demo_dir / "voxels" / "000000.ply").read_bytes().startswith(b"ply\n")
    assert (demo_dir / "sequence" / "calibration.toml").is_file()


def test_carve_command_reproduces_the_demo(demo_dir, tmp_path):
    out = tmp_path / "out"
    assert main(["carve", str(demo_dir / "sequence"), "--out", str(out), "--ply"]) == 0
    a = load_voxels(out / "voxels" / "000000.npz")
    b = load_voxels(demo_dir / "voxels" / "000000.npz")
    assert np.array_equal(a.indices, b.indices) and np.allclose(a.origin, b.origin)
    assert (out / "voxels" / "000000.ply").is_file()
    # with a volume of interest and a frame selection
    out2 = tmp_path / "out2"
    vol = ["-1000", "-1000", "0", "1000", "1000", "2000"]
    assert main(["carve", str(demo_dir / "sequence"), "--out", str(out2), "--volume", *vol,
                 "--frames", "0:1"]) == 0  # fmt: skip
    c = load_voxels(out2 / "voxels" / "000000.npz")
    assert abs(len(c) - len(a)) < 0.02 * len(a)


def test_carve_command_errors(demo_dir, tmp_path, capsys):
    assert main(["carve", str(tmp_path / "nope"), "--out", str(tmp_path / "o")]) == 2
    assert "not found" in capsys.readouterr().err
    seq = tmp_path / "seq"
    shutil.copytree(demo_dir / "sequence", seq)
    mask = seq / "silhouettes" / "cam1" / "000000.png"
    cv2.imwrite(str(mask), np.zeros((10, 10), np.uint8))
    assert main(["carve", str(seq), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "cam1" in err and "000000" in err and "10x10" in err
    mask.unlink()
    with pytest.raises(ValueError, match=r"camera 'cam1' has no silhouette for frame 000000"):
        Sequence(seq)


def test_sequence_reader(demo_dir, tmp_path):
    seq = Sequence(demo_dir / "sequence")
    assert seq.camera_names == ["cam0", "cam1", "cam2", "cam3"]
    assert seq.n_frames == 1 and seq.frames == [0] and seq.groundtruth_dir is None
    masks = seq.masks(0)
    assert [m.shape for m in masks] == [(480, 640)] * 4 and masks[0].dtype == np.uint8
    with pytest.raises(ValueError, match="frame 000007"):
        seq.masks(7)
    other = tmp_path / "s"
    shutil.copytree(demo_dir / "sequence", other)
    (other / "sequence.toml").write_text(
        "fps = 25\nframes = [0, 0]\n[volume]\nmin = [-1000, -1000, 0]\nmax = [1000, 1000, 2200]\n"
    )
    s = Sequence(other)
    assert s.fps == 25.0 and np.allclose(s.volume, [[-1000, -1000, 0], [1000, 1000, 2200]])
    (other / "sequence.toml").write_text("volume = [[0, 0, 0], [0, 1, 1]]\n")
    with pytest.raises(ValueError, match="volume"):
        Sequence(other)
    with pytest.raises(FileNotFoundError):
        Sequence(tmp_path / "missing")
