"""Voxel humans for the labeling unit tests, built without the body model or the studio.

A person is a set of solid shapes (elliptic-cylinder torso, ellipsoid head, capsule limbs)
rasterised at voxel centres. The shapes are close to the tracker's own (Sec. 5.2), which is
fine for geometry tests but is not independent evidence: the acceptance tests run on the
synthetic studio's sequences.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation


@dataclass
class Figure:
    indices: np.ndarray  # (M, 3) int32
    origin: np.ndarray  # (3,)
    voxel_size: float
    part: np.ndarray  # (M,) int true part per voxel (Fig. 17 numbering)
    head_center: np.ndarray
    joints: dict  # name -> (3,) world mm
    facing: np.ndarray  # unit forward direction of the person
    left: np.ndarray  # unit direction to the person's left
    dims: dict

    @property
    def centers(self) -> np.ndarray:
        return self.origin + self.indices * self.voxel_size


DIMS = {
    "head": {"length": 230.0, "radius": 95.0},
    "torso": {"length": 540.0, "width": 340.0, "depth": 220.0},
    "upper_arm": {"length": 300.0, "radius": 45.0},
    "lower_arm": {"length": 290.0, "radius": 38.0},
    "thigh": {"length": 430.0, "radius": 75.0},
    "calf": {"length": 430.0, "radius": 55.0},
}


def _capsule(p, a, b, r):
    ab = b - a
    t = np.clip((p - a) @ ab / (ab @ ab), 0.0, 1.0)
    return np.linalg.norm(p - (a + t[:, None] * ab), axis=1) <= r


def make_figure(
    position=(0.0, 0.0),
    yaw=0.0,
    arm_abduction=(35.0, 35.0),
    arm_forward=(0.0, 0.0),
    elbow=(20.0, 20.0),
    leg_spread=(8.0, 8.0),
    hip_flexion=(0.0, 0.0),
    knee=(5.0, 5.0),
    scale=1.0,
    lean=0.0,
    voxel_size=25.0,
    dims=None,
    seed=None,
) -> Figure:
    """A standing person (angles in degrees; left then right), feet near z = 0."""
    d = {k: {kk: vv * scale for kk, vv in v.items()} for k, v in (dims or DIMS).items()}
    R = Rotation.from_euler("zy", [yaw, lean], degrees=True).as_matrix()
    fwd, left, up = R[:, 0], R[:, 1], R[:, 2]
    leg_len = d["thigh"]["length"] + d["calf"]["length"]
    base = np.array([position[0], position[1], 0.0])
    hip_c = base + np.array([0, 0, leg_len + 10.0])
    L, W, D = d["torso"]["length"], d["torso"]["width"], d["torso"]["depth"]
    neck = hip_c + L * up
    torso_c = hip_c + 0.5 * L * up
    head_c = neck + 0.5 * d["head"]["length"] * up
    joints = {"neck": neck, "torso": torso_c, "head": head_c}
    shapes = []  # (part, inside-function)

    def torso_inside(p):
        q = (p - torso_c) @ R
        return (np.abs(q[:, 2]) <= L / 2) & (
            (q[:, 0] / (D / 2)) ** 2 + (q[:, 1] / (W / 2)) ** 2 <= 1
        )

    def head_inside(p):
        q = (p - head_c) @ R
        r, h = d["head"]["radius"], d["head"]["length"] / 2
        return (q[:, 0] / r) ** 2 + (q[:, 1] / r) ** 2 + (q[:, 2] / h) ** 2 <= 1

    shapes += [(0, torso_inside), (1, head_inside)]

    def limb(side, s, upper_part, lower_part, joint, ud, ld, up_len, lo_len, r1, r2, names):
        a = joint
        b = a + up_len * ud
        c = b + lo_len * ld
        joints[names[0]], joints[names[1]], joints[names[2]] = a, b, c
        shapes.append((upper_part, lambda p, a=a, b=b: _capsule(p, a, b, r1)))
        shapes.append(
            (lower_part, lambda p, b=b, c=c: _capsule(p, b + r2 * 0.5 * (c - b) / lo_len, c, r2))
        )

    for k, s in enumerate((1.0, -1.0)):  # left, right
        sh = neck - 0.1 * L * up + s * (W / 2 + d["upper_arm"]["radius"]) * left
        ab = np.deg2rad(arm_abduction[k])
        fw = np.deg2rad(arm_forward[k])
        ud = np.cos(ab) * (-up) + np.sin(ab) * s * left
        ud = np.cos(fw) * ud + np.sin(fw) * fwd
        ud /= np.linalg.norm(ud)
        bend = np.deg2rad(elbow[k])
        ld = np.cos(bend) * ud + np.sin(bend) * fwd
        ld /= np.linalg.norm(ld)
        names = ("shoulder_" + "lr"[k], "elbow_" + "lr"[k], "fingertips_" + "lr"[k])
        limb(k, s, 2 + k, 6 + k, sh, ud, ld, d["upper_arm"]["length"], d["lower_arm"]["length"],
             d["upper_arm"]["radius"], d["lower_arm"]["radius"], names)  # fmt: skip
        hip = hip_c + s * 0.25 * W * left
        sp, hf = np.deg2rad(leg_spread[k]), np.deg2rad(hip_flexion[k])
        td = np.cos(sp) * (-up) + np.sin(sp) * s * left
        td = np.cos(hf) * td + np.sin(hf) * fwd
        td /= np.linalg.norm(td)
        kb = np.deg2rad(knee[k])
        cd = np.cos(kb) * td - np.sin(kb) * fwd
        cd /= np.linalg.norm(cd)
        names = ("hip_" + "lr"[k], "knee_" + "lr"[k], "foot_" + "lr"[k])
        limb(k, s, 4 + k, 8 + k, hip, td, cd, d["thigh"]["length"], d["calf"]["length"],
             d["thigh"]["radius"], d["calf"]["radius"], names)  # fmt: skip

    lo = base - 1200.0
    lo[2] = -100.0
    n = np.ceil(np.array([2400.0, 2400.0, 2400.0]) / voxel_size).astype(int)
    origin = np.round(lo / voxel_size) * voxel_size
    gi = np.stack(np.meshgrid(*[np.arange(k) for k in n], indexing="ij"), -1).reshape(-1, 3)
    p = origin + gi * voxel_size
    # Cheap pre-filter: only points near the body.
    near = np.linalg.norm((p - torso_c)[:, :2], axis=1) < 1300 * scale
    gi, p = gi[near], p[near]
    part = np.full(len(p), -1)
    for k, inside in shapes:
        hit = inside(p) & (part < 0)
        part[hit] = k
    keep = part >= 0
    return Figure(
        indices=gi[keep].astype(np.int32),
        origin=origin,
        voxel_size=voxel_size,
        part=part[keep],
        head_center=head_c,
        joints=joints,
        facing=fwd,
        left=left,
        dims=d,
    )


def random_figure(rng: np.random.Generator, voxel_size=25.0) -> Figure:
    """A standing person in a random pose, position, heading and size."""
    return make_figure(
        position=rng.uniform(-800, 800, 2),
        yaw=rng.uniform(-180, 180),
        arm_abduction=rng.uniform(20, 100, 2),
        arm_forward=rng.uniform(-40, 60, 2),
        elbow=rng.uniform(0, 100, 2),
        leg_spread=rng.uniform(5, 25, 2),
        hip_flexion=rng.uniform(-20, 50, 2),
        knee=rng.uniform(0, 70, 2),
        scale=rng.uniform(0.75, 1.1),
        lean=rng.uniform(-15, 15),
        voxel_size=voxel_size,
    )
