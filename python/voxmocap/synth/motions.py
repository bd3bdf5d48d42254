"""Procedural motions written in the tracker's own state (Eq. 15), so ground truth has angles.

Each motion is a smooth function of time giving the torso pose (t0, R0) and the sixteen joint
angles θ1..θ16 (Table 1, anatomical signs of ``voxmocap.body``: positive = flexion, abduction).
The subject's skeleton is the tracker's model with the subject's true dimensions, so the body
surface, the measurement points and ``state.csv`` agree exactly. The torso height is chosen per
frame so that the lowest point of the body surface touches the floor (plus the flight height
of runs and jumps).
"""

from __future__ import annotations

import csv
from collections.abc import Callable

import numpy as np
from scipy.spatial.transform import Rotation

from .skeleton import Motion, lowest_z, pose_surface
from .subjects import SEGMENT_PART, SEGMENTS

DURATIONS_S = {
    "walk": 10.0,
    "run": 6.0,
    "squat": 6.0,
    "jumping_jack": 6.0,
    "turn": 6.0,
    "reach": 8.0,
}
MOTIONS: tuple[str, ...] = tuple(DURATIONS_S)

# θ indices (0-based into θ1..θ16, Table 1).
NECK_FLEX, NECK_LAT = 0, 1
SH_ABD = (2, 3)  # left, right
SH_FLEX = (4, 5)
SH_ROT = (6, 7)
ELBOW = (8, 9)
HIP_FLEX = (10, 11)
HIP_ABD = (12, 13)
KNEE = (14, 15)

_D = np.radians


class _Pose:
    """One frame of a procedural motion: torso position on the floor plan, heading, pitch and
    roll of the torso, the 16 angles (rad) and how far above the floor the body floats."""

    def __init__(self):
        self.xy = np.zeros(2)
        self.yaw = 0.0
        self.pitch = 0.0  # forward lean (rad)
        self.roll = 0.0
        self.theta = np.zeros(16)
        self.lift = 0.0  # mm above the floor (flight phase)


def _arms_down(p: _Pose, abd_deg: float = -78.0):
    p.theta[SH_ABD[0]] = p.theta[SH_ABD[1]] = _D(abd_deg)


def _walk_like(t, period, hip_amp, knee_amp, arm_amp, elbow, lean, radius, speed, bounce):
    p = _Pose()
    # Walking around a circle about the volume's centre (Fig. 21: around the room).
    arc = speed * t
    ang = arc / radius
    p.xy = radius * np.array([np.sin(ang), -np.cos(ang)])
    p.yaw = ang  # tangent of the circle: start walking along +x
    p.pitch = _D(lean)
    phase = 2.0 * np.pi * t / period
    for side, off in ((0, 0.0), (1, np.pi)):
        ph = phase + off
        p.theta[HIP_FLEX[side]] = _D(5.0) + _D(hip_amp) * np.sin(ph)
        # Knee flexes in swing (after toe off), nearly straight at heel strike.
        swing = np.maximum(0.0, np.sin(ph + 1.1)) ** 1.5
        p.theta[KNEE[side]] = _D(6.0) + _D(knee_amp) * swing
        # Arms swing opposite to the leg on the same side.
        p.theta[SH_FLEX[side]] = _D(arm_amp) * np.sin(ph + np.pi)
        p.theta[ELBOW[side]] = _D(elbow) + _D(0.4 * elbow) * (1 + np.sin(ph + np.pi)) / 2
        p.theta[HIP_ABD[side]] = _D(2.0)
    _arms_down(p)
    p.theta[NECK_FLEX] = _D(6.0)
    p.lift = bounce * max(0.0, np.cos(2.0 * phase)) if bounce else 0.0
    return p


def _walk(t):
    return _walk_like(t, 1.1, 22.0, 55.0, 20.0, 15.0, 3.0, 1200.0, 850.0, 0.0)


def _run(t):
    return _walk_like(t, 0.72, 38.0, 95.0, 40.0, 80.0, 9.0, 1400.0, 2200.0, 70.0)


def _squat(t):
    p = _Pose()
    s = 0.5 * (1.0 - np.cos(2.0 * np.pi * t / 3.0))  # 0 standing .. 1 deep, every 3 s
    hip, lean = 95.0 * s, 35.0 * s
    p.pitch = _D(lean)
    for side in (0, 1):
        p.theta[HIP_FLEX[side]] = _D(hip)
        # Keep the calf near vertical (the foot is rigid with the calf in the model).
        p.theta[KNEE[side]] = _D(max(0.0, hip + lean - 12.0 * s))
        p.theta[HIP_ABD[side]] = _D(8.0 * s)
        p.theta[SH_ABD[side]] = _D(-10.0)
        p.theta[SH_FLEX[side]] = _D(85.0 * s - 10.0 * (1 - s) + 0.0)
        p.theta[ELBOW[side]] = _D(10.0)
    # Arms come forward as the person goes down: from hanging to horizontal in front.
    for side in (0, 1):
        p.theta[SH_ABD[side]] = _D(-75.0 * (1 - s))
        p.theta[SH_FLEX[side]] = _D(90.0 * s)
    p.theta[NECK_FLEX] = _D(-20.0 * s)
    return p


def _jumping_jack(t):
    p = _Pose()
    period = 1.2
    s = 0.5 * (1.0 - np.cos(2.0 * np.pi * t / period))  # 0 closed .. 1 open
    for side in (0, 1):
        # Arms from near the sides to overhead, 5 degrees past vertical (abduction 90 is
        # straight up): the hands end above the head, 230 mm apart, the elbows clearing it.
        # The earlier 140 degrees crossed the arms through the head, a pose no body can take
        # and whose carved hull no labeling can split.
        p.theta[SH_ABD[side]] = _D(-75.0 + 170.0 * s)
        p.theta[SH_FLEX[side]] = _D(5.0)
        p.theta[ELBOW[side]] = _D(12.0)
        p.theta[HIP_ABD[side]] = _D(3.0 + 22.0 * s)
        p.theta[HIP_FLEX[side]] = _D(3.0)
        p.theta[KNEE[side]] = _D(6.0 + 10.0 * np.sin(np.pi * s))
    p.lift = 90.0 * abs(np.sin(2.0 * np.pi * t / period))
    return p


def _turn(t):
    p = _Pose()
    p.yaw = 2.0 * np.pi * t / 6.0  # a full turn in place in 6 s
    phase = 2.0 * np.pi * t / 1.0
    for side, off in ((0, 0.0), (1, np.pi)):
        lift = max(0.0, np.sin(phase + off))
        p.theta[HIP_FLEX[side]] = _D(4.0 + 18.0 * lift)
        p.theta[KNEE[side]] = _D(5.0 + 30.0 * lift)
        p.theta[HIP_ABD[side]] = _D(4.0)
        p.theta[SH_ABD[side]] = _D(-55.0)
        p.theta[ELBOW[side]] = _D(25.0)
        p.theta[SH_ROT[side]] = _D(10.0)
    p.theta[NECK_LAT] = _D(8.0 * np.sin(phase / 3.0))
    return p


def _reach(t):
    p = _Pose()
    p.xy = np.array([300.0, -200.0])
    p.yaw = _D(30.0)
    cycle = (t % 4.0) / 4.0
    a = np.sin(np.pi * min(1.0, 2.0 * cycle)) ** 2  # right-arm reach in the first half
    b = np.sin(np.pi * max(0.0, 2.0 * cycle - 1.0)) ** 2  # left-arm reach in the second
    p.theta[SH_ABD[1]] = _D(-75.0 + 100.0 * a)
    p.theta[SH_FLEX[1]] = _D(110.0 * a)
    p.theta[ELBOW[1]] = _D(60.0 * (1 - a) + 5.0)
    p.theta[SH_ROT[1]] = _D(-20.0 * a)
    p.theta[SH_ABD[0]] = _D(-75.0 + 95.0 * b)
    p.theta[SH_FLEX[0]] = _D(-20.0 * b + 5.0)
    p.theta[ELBOW[0]] = _D(20.0 + 40.0 * (1 - b))
    p.roll = _D(6.0 * (b - a))
    p.pitch = _D(10.0 * a)
    for side in (0, 1):
        p.theta[KNEE[side]] = _D(8.0 + 12.0 * (a + b))
        p.theta[HIP_FLEX[side]] = _D(6.0 + 8.0 * (a + b))
        p.theta[HIP_ABD[side]] = _D(6.0)
    p.theta[NECK_FLEX] = _D(-15.0 * a)
    p.theta[NECK_LAT] = _D(10.0 * (a - b))
    return p


_GENERATORS: dict[str, Callable[[float], _Pose]] = {
    "walk": _walk,
    "run": _run,
    "squat": _squat,
    "jumping_jack": _jumping_jack,
    "turn": _turn,
    "reach": _reach,
}


def _part_deltas(model, state: np.ndarray, ref_inv: np.ndarray) -> np.ndarray:
    """(10, 4, 4) rigid motion of each tracker part from the reference configuration."""
    return model.part_poses(state) @ ref_inv


def make_motion(name: str, subject, fps: float = 10.0, frames: int | None = None, seed: int = 0):
    """Sample procedural motion ``name`` (one of ``MOTIONS``) for ``subject`` at ``fps``.

    Parameters
    ----------
    name : motion name
    subject : ``voxmocap.synth.studio.SubjectModel``
    fps : capture rate (Hz)
    frames : number of frames (default: the motion's duration times fps)
    seed : phase offset of the motion (deterministic)

    Returns
    -------
    Motion with ``states`` (F, 23), ``points`` (F, 23, 3) from ``BodyModel.points``.
    """
    from ..body import BodyModel, make_state

    if name not in _GENERATORS:
        raise ValueError(f"motion: unknown procedural motion {name!r}; expected one of {MOTIONS}")
    if fps <= 0:
        raise ValueError(f"fps: must be > 0, got {fps}")
    n = int(round(DURATIONS_S[name] * fps)) if frames is None else int(frames)
    if n < 1:
        raise ValueError(f"frames: must be >= 1, got {frames}")
    model = BodyModel(subject.dimensions)
    ref_state = make_state(np.zeros(3), np.eye(3), np.zeros(16))
    ref_inv = np.linalg.inv(model.part_poses(ref_state))
    sk = subject.skeleton
    seg_part = np.array([SEGMENT_PART[s] for s in SEGMENTS])
    ref_piv = np.array([sk.pivots[s] for s in SEGMENTS])
    lo, hi = np.asarray(model.lower), np.asarray(model.upper)

    times = np.arange(n) / fps
    offset = 0.37 * (seed % 7)  # a seed starts the motion at another phase
    states = np.empty((n, 23))
    rotations = np.empty((n, len(SEGMENTS), 3, 3))
    pivots = np.empty((n, len(SEGMENTS), 3))
    points = np.empty((n, 23, 3))
    for f, t in enumerate(times):
        p = _GENERATORS[name](t + offset)
        theta = np.clip(p.theta, lo + 1e-9, hi - 1e-9)
        R0 = Rotation.from_euler("ZYX", [p.yaw, p.pitch, p.roll]).as_matrix()
        state = make_state(np.array([p.xy[0], p.xy[1], 0.0]), R0, theta)
        D = _part_deltas(model, state, ref_inv)[seg_part]
        rot = D[:, :3, :3]
        piv = np.einsum("sij,sj->si", rot, ref_piv) + D[:, :3, 3]
        # Torso height: the lowest point of the surface on the floor (plus flight).
        rows = pose_surface(subject.surface, sk, rot, piv)
        dz = p.lift - lowest_z(rows)
        state[2] += dz
        piv[:, 2] += dz
        states[f], rotations[f], pivots[f] = state, rot, piv
        points[f] = model.points(state)
    motion = Motion(
        times=times,
        root=pivots[:, 0].copy(),
        rotations=rotations,
        states=states,
        pivots=pivots,
        points=points,
        name=name,
    )
    return motion


def write_state_csv(path, motion: Motion) -> None:
    """groundtruth/state.csv: frame, time_s and the 23 state parameters (Eq. 15)."""
    from ..body import STATE_NAMES

    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["frame", "time_s", *STATE_NAMES])
        for f in range(motion.n_frames):
            w.writerow([f, f"{motion.times[f]:.6f}"] + [f"{v:.9g}" for v in motion.states[f]])


def write_angles_csv(path, motion: Motion) -> None:
    """groundtruth/joint_angles.csv: frame, time_s, θ1..θ16 in degrees (anatomical names)."""
    from ..body import ANGLE_NAMES

    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["frame", "time_s", *ANGLE_NAMES])
        for f in range(motion.n_frames):
            deg = np.degrees(motion.states[f, 7:])
            w.writerow([f, f"{motion.times[f]:.6f}"] + [f"{v:.6f}" for v in deg])
