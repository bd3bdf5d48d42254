"""BVH motion capture: reading, forward kinematics and retargeting onto a synthetic subject.

Reads any BVH hierarchy with per-joint channel orders. Retargeting keeps the clip's joint
rotations and puts them on the subject's own bone lengths: every subject segment takes the
world rotation of its BVH joint, corrected once by the rotation between the clip's rest-pose
bone and the subject's reference bone (so a rest pose that is not the reference T-pose still
maps correctly). The Y-up clip is turned z-up with the subject facing the clip's forward
(left hip to right hip gives the left axis). The root trajectory is scaled by the ratio of leg
lengths, and the feet are put on the floor frame by frame while jumps keep their height.
Three naming conventions are recognised: the two cgspeed conversions of the CMU database and
Poser-style names.
"""

from __future__ import annotations

import logging
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from .skeleton import Motion, lowest_z, pivots_world, pose_surface, rotation_between
from .subjects import (
    SEGMENT_PARENT,
    SEGMENTS,
    Skeleton,
    SubjectSpec,
    body_surface,
    reference_skeleton,
)

log = logging.getLogger(__name__)


@dataclass
class BvhJoint:
    name: str
    parent: int  # index into BvhClip.joints, -1 for the root
    offset: np.ndarray  # (3,) in file units, parent frame
    channels: list[str] = field(default_factory=list)
    end_offset: np.ndarray | None = None  # End Site offset, if any
    children: list[int] = field(default_factory=list)


@dataclass
class BvhClip:
    """A parsed BVH file: the hierarchy and the per-frame channel values.

    ``motion`` is (n_frames, n_channels) in file units and degrees, in the order of the
    joints' CHANNELS declarations.
    """

    joints: list[BvhJoint]
    frame_time: float
    motion: np.ndarray
    path: str = ""

    @property
    def n_frames(self) -> int:
        return self.motion.shape[0]

    @property
    def fps(self) -> float:
        return 1.0 / self.frame_time

    def index(self, name: str) -> int:
        for i, j in enumerate(self.joints):
            if j.name == name:
                return i
        raise KeyError(name)

    def names(self) -> list[str]:
        return [j.name for j in self.joints]


_VALID_CHANNELS = {"Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation"}


def read_bvh(path: str | Path) -> BvhClip:
    """Parse a BVH file.

    Raises
    ------
    ValueError
        Naming the file and the problem: malformed hierarchy, unknown channel, a frame with the
        wrong number of values, fewer frames than the header declares.
    """
    path = Path(path)
    text = path.read_text(errors="replace")
    where = f"BVH {path.name}"
    head, sep, body = text.partition("MOTION")
    if not sep:
        raise ValueError(f"{where}: no MOTION section")
    tokens = head.split()
    if not tokens or tokens[0] != "HIERARCHY":
        raise ValueError(f"{where}: does not start with HIERARCHY")
    joints: list[BvhJoint] = []
    stack: list[int] = []
    pos = 1

    def take(n=1):
        nonlocal pos
        if pos + n > len(tokens):
            raise ValueError(f"{where}: hierarchy ends unexpectedly")
        out = tokens[pos : pos + n]
        pos += n
        return out

    def floats(n, what):
        vals = take(n)
        try:
            return np.array([float(v) for v in vals])
        except ValueError:
            raise ValueError(f"{where}: bad {what} values {vals}") from None

    while pos < len(tokens):
        tok = take()[0]
        if tok in ("ROOT", "JOINT"):
            if tok == "ROOT" and joints:
                raise ValueError(f"{where}: more than one ROOT")
            name = take()[0]
            if take()[0] != "{":
                raise ValueError(f"{where}: expected '{{' after {tok} {name}")
            if take()[0] != "OFFSET":
                raise ValueError(f"{where}: expected OFFSET in joint {name}")
            off = floats(3, f"OFFSET of {name}")
            if take()[0] != "CHANNELS":
                raise ValueError(f"{where}: expected CHANNELS in joint {name}")
            try:
                n = int(take()[0])
            except ValueError:
                raise ValueError(f"{where}: bad channel count in joint {name}") from None
            chans = take(n)
            bad = [c for c in chans if c not in _VALID_CHANNELS]
            if bad:
                raise ValueError(f"{where}: joint {name} has unknown channels {bad}")
            parent = stack[-1] if stack else -1
            joints.append(BvhJoint(name, parent, off, chans))
            if parent >= 0:
                joints[parent].children.append(len(joints) - 1)
            stack.append(len(joints) - 1)
        elif tok == "End":
            take()  # "Site"
            if take()[0] != "{" or take()[0] != "OFFSET":
                raise ValueError(f"{where}: malformed End Site")
            off = floats(3, "End Site OFFSET")
            if take()[0] != "}":
                raise ValueError(f"{where}: malformed End Site")
            if not stack:
                raise ValueError(f"{where}: End Site outside a joint")
            joints[stack[-1]].end_offset = off
        elif tok == "}":
            if not stack:
                raise ValueError(f"{where}: unbalanced '}}'")
            stack.pop()
        else:
            raise ValueError(f"{where}: unexpected token {tok!r} in the hierarchy")
    if stack:
        raise ValueError(f"{where}: hierarchy not closed ({len(stack)} open joints)")
    if not joints:
        raise ValueError(f"{where}: no joints")

    lines = body.strip().splitlines()
    m = re.match(r"\s*Frames:\s*(\d+)", lines[0]) if lines else None
    m2 = re.match(r"\s*Frame Time:\s*([0-9.eE+-]+)", lines[1]) if len(lines) > 1 else None
    if not m or not m2:
        raise ValueError(f"{where}: MOTION needs 'Frames: N' and 'Frame Time: dt' lines")
    n_frames, frame_time = int(m.group(1)), float(m2.group(1))
    if frame_time <= 0:
        raise ValueError(f"{where}: Frame Time must be > 0, got {frame_time}")
    n_channels = sum(len(j.channels) for j in joints)
    rows = [ln for ln in lines[2:] if ln.strip()]
    if len(rows) < n_frames:
        raise ValueError(
            f"{where}: truncated motion: header declares {n_frames} frames, file has {len(rows)}"
        )
    motion = np.empty((n_frames, n_channels))
    for i, ln in enumerate(rows[:n_frames]):
        vals = ln.split()
        if len(vals) != n_channels:
            raise ValueError(
                f"{where}: frame {i} has {len(vals)} values, the hierarchy declares "
                f"{n_channels} channels"
            )
        try:
            motion[i] = [float(v) for v in vals]
        except ValueError:
            raise ValueError(f"{where}: frame {i} has a non-numeric value") from None
    if not np.isfinite(motion).all():
        raise ValueError(f"{where}: non-finite channel values")
    return BvhClip(joints, frame_time, motion, str(path))


def forward_kinematics(clip: BvhClip, frames: np.ndarray | None = None):
    """World rotations and positions of the BVH joints in the file's own frame and units.

    Rotation channels compose in their declared order (``Zrotation Xrotation Yrotation`` is
    R = Rz Rx Ry, intrinsic). ``frames`` selects frames (default all); ``frames=[]`` with
    ``rest=True`` semantics is provided by :func:`rest_positions`.

    Returns
    -------
    R : (F, J, 3, 3) world rotation of every joint
    p : (F, J, 3) world position of every joint (file units)
    """
    motion = clip.motion if frames is None else clip.motion[np.asarray(frames)]
    F, J = motion.shape[0], len(clip.joints)
    R = np.empty((F, J, 3, 3))
    p = np.empty((F, J, 3))
    col = 0
    for j, joint in enumerate(clip.joints):
        n = len(joint.channels)
        vals = motion[:, col : col + n]
        col += n
        local_t = np.broadcast_to(joint.offset, (F, 3)).copy()
        axes, angles = "", []
        for k, ch in enumerate(joint.channels):
            if ch.endswith("position"):
                local_t[:, "XYZ".index(ch[0])] += vals[:, k]
            else:
                axes += ch[0]
                angles.append(vals[:, k])
        if axes:
            local_R = Rotation.from_euler(axes, np.stack(angles, 1), degrees=True).as_matrix()
        else:
            local_R = np.broadcast_to(np.eye(3), (F, 3, 3))
        if joint.parent < 0:
            R[:, j] = local_R
            p[:, j] = local_t
        else:
            Rp = R[:, joint.parent]
            R[:, j] = Rp @ local_R
            p[:, j] = p[:, joint.parent] + np.einsum("fij,fj->fi", Rp, local_t)
    return R, p


def rest_positions(clip: BvhClip) -> np.ndarray:
    """(J, 3) joint positions of the rest pose (offsets only), file units."""
    p = np.zeros((len(clip.joints), 3))
    for j, joint in enumerate(clip.joints):
        p[j] = joint.offset + (p[joint.parent] if joint.parent >= 0 else 0.0)
    return p


# --- Naming conventions --------------------------------------------------------------------

# Per convention: subject segment -> (BVH joint giving its rotation, BVH joint or "<end>" its
# bone points to in the rest pose). The torso segments all use the spine's overall direction.
_LIMBS_CGSPEED_A = {
    "upper_arm": ("{L}Arm", "{L}ForeArm"), "lower_arm": ("{L}ForeArm", "{L}Hand"),
    "hand": ("{L}Hand", "<end>"), "thigh": ("{L}UpLeg", "{L}Leg"),
    "calf": ("{L}Leg", "{L}Foot"), "foot": ("{L}Foot", "{L}ToeBase"),
}  # fmt: skip
_LIMBS_CGSPEED_B = {
    "upper_arm": ("{L}Shoulder", "{L}Elbow"), "lower_arm": ("{L}Elbow", "{L}Wrist"),
    "hand": ("{L}Wrist", "<end>"), "thigh": ("{L}Hip", "{L}Knee"),
    "calf": ("{L}Knee", "{L}Ankle"), "foot": ("{L}Ankle", "{L}Toe"),
}  # fmt: skip
_LIMBS_POSER = {
    "upper_arm": ("{l}Shldr", "{l}ForeArm"), "lower_arm": ("{l}ForeArm", "{l}Hand"),
    "hand": ("{l}Hand", "<end>"), "thigh": ("{l}Thigh", "{l}Shin"),
    "calf": ("{l}Shin", "{l}Foot"), "foot": ("{l}Foot", "<end>"),
}  # fmt: skip
CONVENTIONS = {
    "cgspeed": (
        {"pelvis": "Hips", "abdomen": "LowerBack", "chest": "Spine1", "neck": "Neck",
         "head": "Head"}, _LIMBS_CGSPEED_A, {"L": ("Left", "Right")},
    ),
    "cgspeed_b": (
        {"pelvis": "Hips", "abdomen": "lowerback", "chest": "Chest2", "neck": "lowerneck",
         "head": "Head"}, _LIMBS_CGSPEED_B, {"L": ("Left", "Right")},
    ),
    "poser": (
        {"pelvis": "hip", "abdomen": "abdomen", "chest": "chest", "neck": "neck",
         "head": "head"}, _LIMBS_POSER, {"l": ("l", "r")},
    ),
}  # fmt: skip


def _convention_table(name: str) -> dict:
    """segment -> (rotation joint, bone target) for a convention."""
    spine, limbs, sides = CONVENTIONS[name]
    key, (left, right) = next(iter(sides.items()))
    table = {s: (j, None) for s, j in spine.items()}
    for limb, (a, b) in limbs.items():
        for side, prefix in (("l", left), ("r", right)):
            table[f"{limb}_{side}"] = (
                a.replace("{" + key + "}", prefix),
                b.replace("{" + key + "}", prefix),
            )
    return table


def detect_convention(clip: BvhClip) -> str:
    """The naming convention whose joints the clip has, or a ValueError listing what is missing."""
    names = set(clip.names())
    missing = {}
    for conv in CONVENTIONS:
        need = {j for j, b in _convention_table(conv).values()}
        need |= {b for j, b in _convention_table(conv).values() if b and b != "<end>"}
        miss = sorted(need - names)
        if not miss:
            return conv
        missing[conv] = miss
    detail = "; ".join(f"{c}: missing {', '.join(m[:6])}" for c, m in missing.items())
    raise ValueError(
        f"BVH {Path(clip.path).name}: unknown skeleton, joint names match no supported "
        f"convention ({detail})"
    )


# --- Retargeting -----------------------------------------------------------------------------


def _bone_end(clip: BvhClip, j: int, target: str | None, rest: np.ndarray) -> np.ndarray:
    """Rest position the bone of joint ``j`` points to: the named joint, or for "<end>" the
    farthest point of the joint's subtree (end sites included), e.g. the middle fingertip."""
    if target != "<end>":
        return rest[clip.index(target)]
    best, best_d = None, 0.0
    todo = [j]
    while todo:
        k = todo.pop()
        joint = clip.joints[k]
        cands = [rest[k]]
        if joint.end_offset is not None:
            cands.append(rest[k] + joint.end_offset)
        for c in cands:
            d = np.linalg.norm(c - rest[j])
            if d > best_d:
                best, best_d = c, d
        todo.extend(joint.children)
    if best is None:
        raise ValueError(f"BVH {Path(clip.path).name}: joint {clip.joints[j].name} has no bone end")
    return best


def _reference_direction(sk: Skeleton, seg: str, spec: SubjectSpec) -> np.ndarray:
    """Direction of a segment's bone in the subject's reference configuration."""
    side = 1.0 if seg.endswith("_l") else -1.0
    if seg.startswith(("upper_arm", "lower_arm", "hand")):
        return np.array([0.0, side, 0.0])
    if seg.startswith(("thigh", "calf")):
        return np.array([0.0, 0.0, -1.0])
    if seg.startswith("foot"):
        # Ankle to the toes: forward and down to the floor.
        an = sk.pivots[seg]
        toe = np.array([0.78 * spec.foot_length, 0.0, sk.floor_z - an[2] + 0.3 * spec.ankle_height])
        return toe / np.linalg.norm(toe)
    return np.array([0.0, 0.0, 1.0])


def _roll_like(C: np.ndarray, C_parent: np.ndarray, bone: np.ndarray) -> np.ndarray:
    """``C`` turned about ``bone`` so that its y axis (the segment's left) lies as near the
    parent's ``C_parent`` y axis as the bone allows: the same roll as the parent, the bone's
    direction unchanged ((3, 3) each, ``bone`` (3,))."""
    b = bone / np.linalg.norm(bone)
    y, y_parent = C[:, 1] - (C[:, 1] @ b) * b, C_parent[:, 1] - (C_parent[:, 1] @ b) * b
    if np.linalg.norm(y) < 1e-9 or np.linalg.norm(y_parent) < 1e-9:
        return C
    angle = np.arctan2(np.cross(y, y_parent) @ b, y @ y_parent)
    return Rotation.from_rotvec(angle * b).as_matrix() @ C


# A leading clip frame is a reference pose, not motion, when the body's shape changes from it
# to the next frame by this many times the clip's 99th-percentile frame-to-frame change.
LEADING_POSE_JUMP = 10.0


def leading_pose_frames(clip: BvhClip) -> int:
    """How many of the clip's first frames are a reference pose the recording jumps away
    from (0 or 1): the cgspeed conversion of CMU 01_01 starts with a T-pose from which the
    limbs move ~0.7 m in 1/120 s, 28 times the clip's 99th-percentile change (the other
    shared clips: at most 2.2 times, anywhere). The change is the largest displacement of a
    joint relative to the root between consecutive frames, so walking or jumping is not
    one."""
    if clip.n_frames < 3:
        return 0
    _, p = forward_kinematics(clip)
    rel = p - p[:, :1]
    step = np.linalg.norm(rel[1:] - rel[:-1], axis=-1).max(axis=-1)
    typical = np.percentile(step, 99)
    return int(step[0] > LEADING_POSE_JUMP * max(typical, 1e-12))


def retarget(
    clip: BvhClip,
    spec: SubjectSpec,
    fps: float = 10.0,
    frames: int | None = None,
    start: float = 0.0,
    center: bool = True,
    skip_reference_pose: bool = False,
) -> Motion:
    """The clip's motion on the subject's skeleton, resampled to ``fps``.

    Parameters
    ----------
    clip : a parsed BVH clip
    spec : the subject
    fps : capture rate in Hz (the paper: about 10 Hz)
    frames : number of output frames (default: the whole clip)
    start : clip time (s) of the first output frame
    center : move the trajectory's horizontal mid-range to the world origin
    skip_reference_pose : start after a leading reference pose (``leading_pose_frames``: the
        cgspeed CMU 01_01 clip's T-pose, which a real person does not leave in 1/120 s); off
        by default, as the studio tables were measured (bench/README.md, "Session 7 on main")

    Returns
    -------
    Motion with world segment rotations and the pelvis trajectory (mm).
    """
    if fps <= 0:
        raise ValueError(f"fps: must be > 0, got {fps}")
    conv = detect_convention(clip)
    table = _convention_table(conv)
    sk = reference_skeleton(spec)
    rest = rest_positions(clip)
    name = Path(clip.path).name

    # World axes of the clip: Y up; left from the right hip to the left hip (rest pose).
    hip_l, hip_r = clip.index(table["thigh_l"][0]), clip.index(table["thigh_r"][0])
    up = np.array([0.0, 1.0, 0.0])
    left = rest[hip_l] - rest[hip_r]
    left -= up * left.dot(up)
    if np.linalg.norm(left) < 1e-9:
        raise ValueError(f"BVH {name}: the rest pose has both hips at the same place")
    left /= np.linalg.norm(left)
    forward = np.cross(left, up)
    M = np.stack([forward, left, up])  # rows: world x, y, z in clip coordinates

    # Per segment: the clip joint and the rest-pose correction C (reference bone -> rest bone).
    spine_dir = M @ (rest[clip.index(table["neck"][0])] - rest[clip.index(table["pelvis"][0])])
    joint_of, C = [], []
    for seg in SEGMENTS:
        jname, target = table[seg]
        j = clip.index(jname)
        joint_of.append(j)
        if target is None:
            d_rest = spine_dir
        else:
            d_rest = M @ (_bone_end(clip, j, target, rest) - rest[j])
        if np.linalg.norm(d_rest) < 1e-9:
            raise ValueError(f"BVH {name}: joint {jname} has a zero-length bone")
        Cs = rotation_between(_reference_direction(sk, seg, spec), d_rest)
        if seg.startswith("foot"):
            # The foot's roll about its own bone is not in its direction: it follows the
            # calf's (CMU rest poses splay the legs 20 degrees; the smallest rotation of the
            # foot alone stood the walking feet 10-17 degrees on their outer edges).
            Cs = _roll_like(Cs, C[SEGMENTS.index(SEGMENT_PARENT[seg])], d_rest)
        C.append(Cs)
    C = np.array(C)

    # Output times, clamped to the clip.
    duration = (clip.n_frames - 1) * clip.frame_time
    if skip_reference_pose and start == 0.0 and leading_pose_frames(clip):
        log.info("BVH %s: its first frame is a reference pose, left out", name)
        start = clip.frame_time
    if start < 0 or start > duration:
        raise ValueError(f"start: must be within the clip (0..{duration:.2f} s), got {start}")
    n_out = int(np.floor((duration - start) * fps + 1e-9)) + 1 if frames is None else int(frames)
    if n_out < 1:
        raise ValueError(f"frames: must be >= 1, got {frames}")
    times = np.arange(n_out) / fps
    if start + times[-1] > duration + 1e-9:
        log.warning(
            "BVH %s: %d frames at %g Hz run past the clip's %.2f s; the last pose is held",
            name, n_out, fps, duration,
        )  # fmt: skip
    clip_t = np.minimum(start + times, duration)
    clip_times = np.arange(clip.n_frames) * clip.frame_time

    # Only the clip frames around the output times are needed.
    lo = np.clip(np.floor(clip_t / clip.frame_time).astype(int), 0, clip.n_frames - 1)
    needed = np.unique(np.concatenate([lo, np.minimum(lo + 1, clip.n_frames - 1)]))
    Rj, pj = forward_kinematics(clip, needed)

    S = len(SEGMENTS)
    rot = np.empty((n_out, S, 3, 3))
    for s in range(S):
        Rw = M @ Rj[:, joint_of[s]] @ M.T  # world rotation of the clip joint, z up
        slerp = Slerp(clip_times[needed], Rotation.from_matrix(Rw))
        rot[:, s] = slerp(clip_t).as_matrix() @ C[s]
    hip_mid = 0.5 * (pj[:, hip_l] + pj[:, hip_r]) @ M.T
    hip_mid = np.stack([np.interp(clip_t, clip_times[needed], hip_mid[:, k]) for k in range(3)], 1)

    # Scale: the subject's leg length over the clip's (rest pose, hip joint to ankle).
    an_l = clip.index(table["calf_l"][1])
    clip_leg = np.linalg.norm(rest[hip_l] - rest[clip.index(table["thigh_l"][1])]) + np.linalg.norm(
        rest[clip.index(table["thigh_l"][1])] - rest[an_l]
    )
    scale = (spec.thigh_length + spec.shin_length) / clip_leg
    root = hip_mid * scale

    # Feet on the floor: per frame, the subject's lowest surface point is put at the height
    # the clip's lowest foot joint has above the clip's floor (its 2nd percentile), so
    # standing frames touch the floor and jumps keep their height.
    foot_joints = [clip.index(table[f"foot_{s}"][0]) for s in "lr"]
    all_R, all_p = forward_kinematics(clip)
    clip_foot_z = (all_p[:, foot_joints] @ M.T)[..., 2].min(axis=1)
    clip_floor = np.percentile(clip_foot_z, 2)
    foot_z = (pj[:, foot_joints] @ M.T)[..., 2].min(axis=1)
    foot_z = np.interp(clip_t, clip_times[needed], foot_z)
    lift = np.maximum(0.0, (foot_z - clip_floor) * scale)
    del all_R, all_p
    piv = pivots_world(sk, root, rot)
    surface = body_surface(spec, sk)
    low = np.array([lowest_z(pose_surface(surface, sk, rot[f], piv[f])) for f in range(n_out)])
    root[:, 2] += lift - low
    if center:
        mid = 0.5 * (root[:, :2].min(axis=0) + root[:, :2].max(axis=0))
        root[:, :2] -= mid
    return Motion(times=times, root=root, rotations=rot, name=f"{name} ({conv})")
