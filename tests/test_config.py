import subprocess
import sys

import pytest

from voxmocap.config import SCHEMA, Config, default_config, defaults_toml, load_config, tomllib


def test_every_key_has_a_default_and_a_doc():
    cfg = default_config()
    for section, (doc, keys) in SCHEMA.items():
        assert doc
        for key in keys:
            assert key.doc, f"{section}.{key.name} has no documentation"
            assert cfg[section][key.name] == key.default


def test_defaults_toml_is_a_valid_config_equal_to_the_defaults(tmp_path):
    text = defaults_toml()
    data = tomllib.loads(text)
    assert set(data) == set(SCHEMA)
    path = tmp_path / "defaults.toml"
    path.write_text(text)
    assert load_config(path) == default_config()
    # every key is preceded by its documentation comment
    comments = " ".join(line[2:] for line in text.splitlines() if line.startswith("# "))
    for _, keys in SCHEMA.values():
        for key in keys:
            assert key.doc in comments
            assert f"\n{key.name} = " in text


def test_user_file_merges_over_defaults(tmp_path):
    path = tmp_path / "user.toml"
    path.write_text("[carve]\nvoxel_size = 20\n[tracking]\nmax_bad_frames = 5\n")
    cfg = load_config(path)
    assert cfg.carve.voxel_size == 20.0 and isinstance(cfg.carve.voxel_size, float)
    assert cfg.tracking.max_bad_frames == 5
    # untouched keys keep their defaults
    assert cfg.filter.iterations == default_config().filter.iterations
    assert cfg["tracking"]["min_voxels"] == default_config().tracking.min_voxels


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            "[carve]\nvoxel_sise = 20.0\n",
            "carve] unknown key 'voxel_sise'.*did you mean 'voxel_size'",
        ),
        ("[carv]\nvoxel_size = 20.0\n", "unknown section \\[carv\\].*did you mean 'carve'"),
        ("[carve]\nvoxel_size = 'big'\n", "carve.voxel_size: expected a number, got str"),
        ("[carve]\nvoxel_size = -1.0\n", "carve.voxel_size: must be > 0"),
        ("[filter]\niterations = 2.5\n", "filter.iterations: expected an integer, got float"),
        ("[filter]\niterations = true\n", "filter.iterations: expected an integer, got bool"),
        ("[output]\nbvh = 1\n", "output.bvh: expected true or false, got int"),
        ("[output]\noverlay_format = 'avi'\n", "output.overlay_format: expected one of"),
        ("[carve]\nvolume = [1, 2, 3]\n", "carve.volume: must be empty or 6 numbers"),
        ("[carve]\nvolume = [0, 0, 0, -1, 1, 1]\n", "carve.volume: each minimum"),
        ("carve = 3\n", "\\[carve\\] must be a table"),
        ("[carve\n", "not valid TOML"),
    ],
)
def test_bad_files_name_the_key(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ValueError, match=message) as info:
        load_config(path)
    assert str(path) in str(info.value)


def test_missing_file():
    with pytest.raises(FileNotFoundError, match="nope.toml"):
        load_config("nope.toml")


def test_replace_and_overrides_are_checked():
    cfg = default_config().replace(filter={"iterations": 7})
    assert cfg.filter.iterations == 7
    assert default_config().filter.iterations != 7  # defaults untouched
    with pytest.raises(ValueError, match="filter.iterations: expected an integer"):
        cfg.replace(filter={"iterations": "7"})
    with pytest.raises(ValueError, match="unknown key 'nope'"):
        load_config(overrides={"filter": {"nope": 1}})
    assert Config({"carve": {"volume": [0, 0, 0, 1, 1, 1]}}).carve.volume == [0, 0, 0, 1, 1, 1]


def test_sections_are_read_only():
    cfg = default_config()
    with pytest.raises(TypeError):
        cfg.carve["voxel_size"] = 3.0
    with pytest.raises(AttributeError, match="no key 'nope'"):
        _ = cfg.carve.nope
    with pytest.raises(AttributeError, match="no section"):
        _ = cfg.nope


def test_cli_config_defaults_and_check(tmp_path):
    run = [sys.executable, "-m", "voxmocap", "config"]
    out = subprocess.run([*run, "--defaults"], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert tomllib.loads(out.stdout)["carve"]["voxel_size"] == 25.0
    bad = tmp_path / "bad.toml"
    bad.write_text("[carve]\nvoxel_sise = 1.0\n")
    out = subprocess.run([*run, "--check", str(bad)], capture_output=True, text=True)
    assert out.returncode == 2
    assert "voxel_sise" in out.stderr and "Traceback" not in out.stderr
    out = subprocess.run(
        [*run, "--check", str(tmp_path / "none.toml")], capture_output=True, text=True
    )
    assert out.returncode == 2 and "not found" in out.stderr
