"""motion.bvh loads in an independent parser (the `bvh` package) and its forward kinematics,
computed here from the parsed offsets and channels alone, reproduces joints.csv within 1 mm."""

import bvh
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from voxmocap.body import POINT_NAMES, BodyModel, default_dimensions
from voxmocap.outputs import (
    RunWriter,
    body_model_from_json,
    read_body_model,
    read_joints,
    write_body_model,
    write_bvh,
)

# BVH end sites by their joint: the measurement point each one stands for.
END_SITE_POINTS = {
    "lower_arm_l": "fingertips_l",
    "lower_arm_r": "fingertips_r",
    "calf_l": "foot_l",
    "calf_r": "foot_r",
}
# BVH is y up: world = (x, -z, y) of BVH coordinates.
WORLD_FROM_BVH = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])


def _random_states(n, seed):
    rng = np.random.default_rng(seed)
    states = np.zeros((n, 23))
    for k in range(n):
        axis = rng.normal(size=3)
        states[k, :3] = rng.uniform([-2000, -2000, 800], [2000, 2000, 1100])
        states[k, 3:6] = axis / np.linalg.norm(axis)
        states[k, 6] = rng.uniform(-np.pi, np.pi)
        states[k, 7:] = rng.uniform(-0.8, 0.8, size=16)
        states[k, 7 + 14 : 7 + 16] = rng.uniform(0.0, 1.5, size=2)  # knees bend one way
    return states


def _bvh_fk(mocap, frame):
    """World positions (mm, BVH axes) of every joint and end site, from the parsed file."""
    values = [float(v) for v in mocap.frames[frame]]
    positions = {}
    cursor = [0]

    def visit(node, parent_R, parent_p, depth):
        kind = node.value[0]
        if kind in ("ROOT", "JOINT"):
            name = node.value[1]
            offset = np.array([float(v) for v in node["OFFSET"]])
            channels = node["CHANNELS"][1:]
            vals = values[cursor[0] : cursor[0] + len(channels)]
            cursor[0] += len(channels)
            pos = parent_p + parent_R @ offset
            R_local = np.eye(3)
            rot = [(c[0], v) for c, v in zip(channels, vals, strict=True) if c.endswith("rotation")]
            if rot:
                order = "".join(c for c, _ in rot)  # intrinsic, in channel order
                R_local = Rotation.from_euler(order, [v for _, v in rot], degrees=True).as_matrix()
            trans = {c[0]: v for c, v in zip(channels, vals, strict=True) if c.endswith("position")}
            if trans:
                pos = pos + np.array([trans["X"], trans["Y"], trans["Z"]])
            R = parent_R @ R_local
            positions[name] = pos
            for child in node.children:
                visit(child, R, pos, depth + 1)
        elif node.value[:2] == ["End", "Site"]:
            parent = node.parent.value[1]
            offset = np.array([float(v) for v in node["OFFSET"]])
            positions[END_SITE_POINTS.get(parent, parent + "_end")] = parent_p + parent_R @ offset

    for child in mocap.root.children:
        if child.value[0] == "ROOT":
            visit(child, np.eye(3), np.zeros(3), 0)
    return positions


@pytest.mark.parametrize("scale", [1.0, 0.1])
def test_bvh_forward_kinematics_reproduces_joints_csv(tmp_path, scale):
    model = BodyModel(default_dimensions(1680.0))
    states = _random_states(12, seed=int(scale * 10))
    states[5] = np.nan  # a lost frame: BVH holds the previous pose
    with RunWriter(tmp_path) as w:
        for k, s in enumerate(states):
            lost = not np.isfinite(s).all()
            w.write_frame(
                k,
                k * 0.1,
                "lost" if lost else "tracking",
                None if lost else s,
                None if lost else model.points(s),
            )
    write_bvh(tmp_path / "motion.bvh", model, states, 0.1, scale=scale)
    mocap = bvh.Bvh((tmp_path / "motion.bvh").read_text())
    assert mocap.nframes == 12
    assert mocap.frame_time == pytest.approx(0.1)
    _, names, joints = read_joints(tmp_path / "joints.csv")
    assert names == list(POINT_NAMES)
    for k in range(12):
        fk = _bvh_fk(mocap, k)
        assert set(POINT_NAMES) <= set(fk)
        expected = joints[4 if k == 5 else k]
        for i, name in enumerate(POINT_NAMES):
            world = WORLD_FROM_BVH @ fk[name] / scale
            err = np.linalg.norm(world - expected[i])
            assert err < 1.0, f"frame {k}, {name}: BVH is {err:.3f} mm from joints.csv"


def test_bvh_rejects_bad_input(tmp_path):
    model = BodyModel()
    with pytest.raises(ValueError, match=r"states: expected shape \(N, 23\)"):
        write_bvh(tmp_path / "m.bvh", model, np.zeros((3, 22)), 0.1)
    with pytest.raises(ValueError, match="no frame has a pose"):
        write_bvh(tmp_path / "m.bvh", model, np.full((3, 23), np.nan), 0.1)
    assert not (tmp_path / "m.bvh").exists()


def test_body_model_json_round_trip(tmp_path):
    dims = default_dimensions(1900.0)
    model = BodyModel(dims)
    history = [{"frame": 0, "change_mm": 120.0}, {"frame": 1, "change_mm": 2.0}]
    write_body_model(tmp_path / "body_model.json", model, orientation=1, history=history)
    doc = read_body_model(tmp_path / "body_model.json")
    assert doc["parts"] == dims
    assert doc["acquisition"] == history
    assert set(doc["reference_points"]) == set(POINT_NAMES)
    again = body_model_from_json(tmp_path / "body_model.json")
    s = _random_states(1, seed=9)[0]
    np.testing.assert_allclose(again.points(s), model.points(s), atol=1e-9)
    (tmp_path / "bad.json").write_text('{"format": "other"}')
    with pytest.raises(ValueError, match="not a voxmocap body_model.json"):
        read_body_model(tmp_path / "bad.json")
