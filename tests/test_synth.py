"""Synthetic studio: ray caster, subjects, BVH retargeting, procedural motions, sequences."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import cv2
import numpy as np
import pytest

import voxmocap
from voxmocap import _core
from voxmocap.synth import (
    MOTIONS,
    SUBJECTS,
    Renderer,
    SubjectModel,
    default_rig,
    get_subject,
    label_points,
    make_motion,
    make_sequence,
    read_bvh,
    retarget,
)
from voxmocap.synth.skeleton import SEGMENT_INDEX, motion_pivots, pose_points
from voxmocap.synth.subjects import POINT_NAMES

CLIPS = (
    "cmu_131_01_walk_startstop.bvh",
    "cmu_01_01_forward_jumps.bvh",
    "cmu_60_10_salsa_dance.bvh",
)


def _ellipsoid(c, r, R=None):
    row = np.zeros(_core.PRIMITIVE_COLS)
    row[1:4], row[4:7] = c, r
    row[9:18] = (np.eye(3) if R is None else np.asarray(R)).ravel()
    return row


def _cone(a, b, ra, rb):
    row = np.zeros(_core.PRIMITIVE_COLS)
    row[0], row[1:4], row[4:7], row[7:9] = 1, a, b, (ra, rb)
    return row


def _inside(rows, pts):
    """Independent membership test: an ellipsoid by its quadric, a round cone as the union of
    the balls interpolated between its end balls (which is its convex hull)."""
    out = np.zeros(len(pts), bool)
    for row in rows:
        if row[0] == 0:
            R = row[9:18].reshape(3, 3)
            q = (pts - row[1:4]) @ R / row[4:7]
            out |= np.einsum("ij,ij->i", q, q) <= 1.0
        else:
            s = np.linspace(0.0, 1.0, 200)[:, None]
            c = row[1:4] + s * (row[4:7] - row[1:4])
            r = row[7] + s[:, 0] * (row[8] - row[7])
            d = np.linalg.norm(pts[:, None, :] - c[None], axis=2) - r[None]
            out |= d.min(axis=1) <= 0.0
    return out


@pytest.fixture(scope="module")
def small_rig():
    return default_rig(4, (160, 120))


def test_ray_caster_agrees_with_membership(small_rig):
    rng = np.random.default_rng(1)
    Rz = cv2.Rodrigues(np.array([0.3, -0.5, 0.8]))[0]
    rows = np.array(
        [
            _ellipsoid([100, -50, 900], [150, 90, 300], Rz),
            _cone([-200, 100, 300], [150, 250, 1400], 120, 40),
            _cone([300, -300, 1000], [-100, -350, 1100], 30, 90),
        ]
    )
    renderer = Renderer(small_rig)
    masks = renderer.masks(rows)
    ids, depth, normals = renderer.hits(rows)
    for cam, mask, cid, cdepth in zip(small_rig, masks, ids, depth, strict=True):
        assert mask.dtype == np.uint8 and mask.shape == (120, 120 * 4 // 3)
        assert ((mask > 0) == (cid >= 0)).all()
        assert 0.005 < (mask > 0).mean() < 0.9
        # Sample pixels: along each ray, the independent membership test must find the body
        # exactly where the caster says it hits, and the hit point must be on the surface.
        # Samples on the silhouette and anywhere: along each ray (through the objects' bounding
        # sphere), the membership test must find the body exactly where the caster hits.
        vh, uh = np.nonzero(mask)
        k = rng.integers(0, len(uh), 12)
        v = np.concatenate([vh[k], rng.integers(0, 120, 12)])
        u = np.concatenate([uh[k], rng.integers(0, 160, 12)])
        n = cam.pixels_to_normalized(np.column_stack([u, v]).astype(float))
        d = np.column_stack([n, np.ones(len(n))]) @ np.asarray(cam.R)
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        o = np.asarray(cam.center).ravel()
        mid = np.linalg.norm(o - [0.0, 0.0, 850.0])
        for k in range(len(u)):
            hit = mask[v[k], u[k]] > 0
            seen = _inside(rows, o + np.linspace(mid - 1100, mid + 1100, 700)[:, None] * d[k])
            if seen.any() != hit:  # a grazing ray: look again with a finer step
                fine = np.linspace(mid - 1100, mid + 1100, 11000)[:, None] * d[k]
                assert _inside(rows, o + fine).any() == hit
            if hit:
                p = o + cdepth[v[k], u[k]] * d[k]
                _, dist = _core.nearest_primitive(rows, p[None])
                assert abs(dist[0]) < 0.5


def test_ray_caster_bad_input(small_rig):
    renderer = Renderer(small_rig[:1])
    good = _cone([0, 0, 0], [0, 0, 100], 10, 20)
    with pytest.raises(ValueError, match="primitives"):
        renderer.masks(np.zeros((2, 5)))
    with pytest.raises(ValueError, match="kind"):
        bad = good.copy()
        bad[0] = 3
        renderer.masks(bad[None])
    with pytest.raises(ValueError, match="rotation"):
        e = _ellipsoid([0, 0, 0], [1, 1, 1])
        e[9] = 2.0
        renderer.masks(e[None])
    with pytest.raises(ValueError, match="contains"):
        renderer.masks(_cone([0, 0, 0], [0, 0, 5], 10, 50)[None])
    with pytest.raises(ValueError, match="at most"):
        renderer.masks(np.tile(good, (65, 1)))
    with pytest.raises(ValueError, match="non-finite"):
        nan = good.copy()
        nan[2] = np.nan
        renderer.masks(nan[None])
    # Fortran-ordered and integer-free float input is accepted and gives the same result.
    rows = np.tile(good, (3, 1))
    rows[:, 1] += [0, 200, -200]
    a = renderer.masks(rows)[0]
    b = renderer.masks(np.asfortranarray(rows))[0]
    assert (a == b).all()
    assert renderer.masks(np.zeros((0, _core.PRIMITIVE_COLS)))[0].max() == 0
    # Non-contiguous rows (every other row of a larger array) and integer dtype are converted.
    wide = np.repeat(rows, 2, axis=0)[::2]
    assert not wide.flags.c_contiguous
    assert (renderer.masks(wide)[0] == a).all()
    with pytest.raises(ValueError, match="origins"):
        _core.occlusion(rows, np.zeros((4, 2)), np.zeros(3))
    with pytest.raises(ValueError, match="points"):
        _core.nearest_primitive(rows, np.zeros(3))


def test_occlusion_and_distance():
    ball = _ellipsoid([0, 0, 1000], [200, 200, 200])
    rows = ball[None]
    pts = np.array([[0, 0, 0], [50, -50, 0], [2000, 0, 0], [0, 0, 1500]], float)
    occ = _core.occlusion(rows, pts, np.array([0.0, 0.0, 3000.0]))
    assert occ.tolist() == [1, 1, 0, 0]  # under the ball, beside it, above it
    idx, dist = _core.nearest_primitive(rows, np.array([[0, 0, 1000], [0, 0, 1300.0]]))
    assert idx.tolist() == [0, 0] and dist[0] < 0 < dist[1]
    cone = _cone([0, 0, 0], [0, 0, 1000], 100, 50)[None]
    # Exact distances to a round cone: beside the middle, beyond the ends.
    q = np.array([[300, 0, 500], [0, 0, -40], [0, 0, 1100], [0, 0, 500]], float)
    _, d = _core.nearest_primitive(cone, q)
    slope = np.arcsin(50 / 1000)  # the tangent cone's half angle
    assert d[1] == pytest.approx(-60) and d[2] == pytest.approx(50)
    assert d[0] == pytest.approx((300 - 75) * np.cos(slope), rel=1e-3)
    assert d[3] < -70
    core = _core.StudioRenderer()
    assert core.render_masks(rows) == [] and core.num_cameras == 0
    with pytest.raises(ValueError, match="normalized"):
        core.add_camera(10, 10, np.eye(3), np.zeros(3), np.zeros((99, 2)))


def test_subjects_span_the_papers_people():
    heights = sorted(get_subject(s).height for s in SUBJECTS)
    assert np.allclose(heights, [1295, 1619, 1651, 1816, 1879], atol=1.0)
    # Proportions differ, not one body scaled: leg and head fractions of the height.
    legs = [
        (get_subject(s).thigh_length + get_subject(s).shin_length) / get_subject(s).height
        for s in SUBJECTS
    ]
    heads = [get_subject(s).head_height / get_subject(s).height for s in SUBJECTS]
    assert np.ptp(legs) > 0.01 and np.ptp(heads) > 0.02
    child = get_subject("child")
    assert child.head_height / child.height == max(heads)


@pytest.mark.parametrize("name", SUBJECTS)
def test_skeleton_is_the_tracker_model(name):
    subject = SubjectModel(name)
    model = voxmocap.BodyModel(subject.dimensions)
    assert np.allclose(model.reference_points(), subject.skeleton.points, atol=1e-9)
    # The surface is not the tracker's primitives: several pieces per part, round cones.
    part = subject.surface.part
    assert (part == 0).sum() >= 4 and (part == 1).sum() >= 2
    assert (subject.surface.rows[:, 0] == 1).sum() >= 10


def _check_points_in_masks(cams, masks, points, need=0.0):
    """Every point in front of a camera and inside its image is on the silhouette."""
    for cam, mask in zip(cams, masks, strict=True):
        uv = cam.project(points)
        ok = np.isfinite(uv).all(axis=1)
        ok &= (uv[:, 0] > 0) & (uv[:, 0] < cam.width - 1) & (uv[:, 1] > 0)
        ok &= uv[:, 1] < cam.height - 1
        px = np.rint(uv[ok]).astype(int)
        on = mask[px[:, 1], px[:, 0]] > 0
        bad = [POINT_NAMES[i] for i in np.flatnonzero(ok)[~on]]
        assert not bad, f"{cam.name}: points outside the silhouette: {bad}"


@pytest.mark.parametrize("motion", MOTIONS)
def test_ground_truth_points_inside_every_silhouette(motion):
    cams = default_rig()
    renderer = Renderer(cams)
    subject = SubjectModel("adult_female" if motion in ("walk", "reach") else "child")
    mot = make_motion(motion, subject, fps=4.0, frames=6)
    for f in range(mot.n_frames):
        masks = renderer.masks(subject.primitives(mot, f))
        _check_points_in_masks(cams, masks, mot.points[f])


def test_procedural_motion_is_the_state():
    subject = SubjectModel("tall_male")
    model = voxmocap.BodyModel(subject.dimensions)
    mot = make_motion("run", subject, fps=10.0, frames=12)
    assert mot.states.shape == (12, 23)
    for f in range(mot.n_frames):
        assert model.within_limits(mot.states[f])
        assert np.allclose(model.points(mot.states[f]), mot.points[f])
        assert np.allclose(
            pose_points(subject.skeleton, mot.rotations[f], mot.pivots[f]), mot.points[f]
        )
    # Running: the feet leave the floor sometimes, never go through it.
    lows = [np.min(_lowest(subject.primitives(mot, f))) for f in range(mot.n_frames)]
    assert min(lows) > -1e-6 and max(lows) > 20.0
    # The knees bend the right way: calves behind the thighs' line (knee flexion >= 0).
    assert (mot.states[:, 7 + 14 :] >= 0).all()
    walk = make_motion("walk", subject, fps=10.0, frames=30)
    low = [np.min(_lowest(subject.primitives(walk, f))) for f in range(walk.n_frames)]
    assert np.allclose(low, 0.0, atol=1e-6)  # walking: always a foot on the floor
    # Moves along a path around the volume's centre, forward (the torso's x axis).
    v = np.diff(walk.states[:, :2], axis=0)
    assert np.linalg.norm(v, axis=1).mean() > 50.0


def _lowest(rows):
    z = []
    for r in rows:
        if r[0] == 1:
            z.append(min(r[3] - r[7], r[6] - r[8]))
        else:
            R = r[9:18].reshape(3, 3)
            z.append(r[3] - np.sqrt(np.sum((R[2] * r[4:7]) ** 2)))
    return np.array(z)


def test_carve_contains_the_skeleton():
    carve = getattr(voxmocap, "carve", None)
    if carve is None:
        pytest.skip("voxmocap.carve not available in this build")
    cams = default_rig()
    renderer = Renderer(cams)
    subject = SubjectModel("adult_male")
    mot = make_motion("jumping_jack", subject, fps=5.0, frames=3)
    for f in range(mot.n_frames):
        masks = renderer.masks(subject.primitives(mot, f))
        vox = carve(masks, cams, voxel_size=25.0)
        centers = np.asarray(vox.centers)
        # Every skeleton point is within one voxel diagonal of a carved voxel centre.
        d = np.linalg.norm(centers[None] - mot.points[f][:, None], axis=2).min(axis=1)
        far = {n: round(float(x)) for n, x in zip(POINT_NAMES, d, strict=True) if x > 21.66}
        assert not far, far


def test_labels_match_the_parts():
    subject = SubjectModel("adult_male")
    mot = make_motion("squat", subject, fps=10.0, frames=2)
    from voxmocap.synth import body_voxels

    rows = subject.primitives(mot, 1)
    centers, parts = body_voxels(rows, subject.surface.part)
    assert len(centers) > 500 and set(np.unique(parts)) == set(range(10))
    assert np.allclose(np.round(centers / 25.0) * 25.0, centers)
    # The tracker's part centroids get their own part's label.
    lab = label_points(rows, subject.surface.part, mot.points[1][:10])
    assert (lab == np.arange(10)).all()


# --- BVH -------------------------------------------------------------------------------------

_BVH = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Chest
  {
    OFFSET 0 5 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 5 0
    }
  }
}
MOTION
Frames: 3
Frame Time: 0.1
0 10 0 0 0 0 0 0 0
0 10 1 5 0 0 0 0 0
0 10 2 10 0 0 0 0 0
"""


def test_bvh_reader_and_errors(tmp_path):
    good = tmp_path / "good.bvh"
    good.write_text(_BVH)
    clip = read_bvh(good)
    assert clip.n_frames == 3 and clip.names() == ["Hips", "Chest"]
    assert clip.fps == pytest.approx(10.0) and clip.motion.shape == (3, 9)
    cases = {
        "truncated": (_BVH.rsplit("\n", 2)[0] + "\n", "truncated motion"),
        "channels": (_BVH.replace("0 10 1 5 0 0 0 0 0", "0 10 1 5 0 0 0 0"), "frame 1 has 8"),
        "bad channel": (
            _BVH.replace("3 Zrotation Xrotation Yrotation", "3 Zrot X Y"),
            "unknown ch",
        ),
        "unclosed": (_BVH.replace("}\nMOTION", "MOTION"), "not closed"),
        "no motion": (_BVH.split("MOTION")[0], "no MOTION"),
    }
    for name, (text, msg) in cases.items():
        p = tmp_path / f"{name}.bvh"
        p.write_text(text)
        with pytest.raises(ValueError, match=msg) as err:
            read_bvh(p)
        assert p.name in str(err.value)
    # Parses, but the skeleton is unknown: a clear error naming the missing joints.
    with pytest.raises(ValueError, match="unknown skeleton.*LeftArm"):
        retarget(clip, get_subject("adult_male"))


# _BVH with a head on the chest: the clip's joint positions (forward_kinematics) have no end
# sites, so only with a joint beyond it does the chest's rotation change the body's shape.
_BVH_3 = _BVH.split("MOTION")[0].replace(
    "    End Site\n    {\n      OFFSET 0 5 0\n    }\n",
    "    JOINT Head\n    {\n      OFFSET 0 5 0\n      CHANNELS 3 Zrotation Xrotation Yrotation\n"
    "      End Site\n      {\n        OFFSET 0 2 0\n      }\n    }\n",
)


def _bvh_clip(tmp_path, chest_deg, root_x=None):
    """A three-joint clip at 120 Hz, one frame per entry of ``chest_deg`` (its Z rotation)."""
    root_x = np.zeros(len(chest_deg)) if root_x is None else root_x
    rows = "\n".join(
        f"{x:.3f} 10 0 0 0 0 {a:.3f} 0 0 0 0 0" for x, a in zip(root_x, chest_deg, strict=True)
    )
    text = _BVH_3 + f"MOTION\nFrames: {len(chest_deg)}\nFrame Time: 0.0083333\n{rows}\n"
    path = tmp_path / f"clip{len(list(tmp_path.iterdir()))}.bvh"
    path.write_text(text)
    return read_bvh(path)


def test_a_leading_reference_pose_is_found(tmp_path):
    from voxmocap.synth.bvh import leading_pose_frames

    smooth = np.linspace(0.0, 30.0, 200)  # 0.15 deg per frame
    assert leading_pose_frames(_bvh_clip(tmp_path, smooth)) == 0
    tpose = smooth.copy()
    tpose[0] = 90.0  # the chest leaps 90 deg into the recording
    assert leading_pose_frames(_bvh_clip(tmp_path, tpose)) == 1
    later = smooth.copy()
    later[100:] += 90.0  # a leap later in the clip is the clip's own
    assert leading_pose_frames(_bvh_clip(tmp_path, later)) == 0
    # the whole body moving (a jump, a walk) is not a change of shape
    assert (
        leading_pose_frames(_bvh_clip(tmp_path, smooth, root_x=np.r_[0.0, np.full(199, 50.0)])) == 0
    )


def test_the_jump_clips_leading_t_pose_is_left_out(shared_data, tmp_path):
    from voxmocap.synth.bvh import leading_pose_frames

    clips = {name: read_bvh(shared_data / "bvh" / name) for name in CLIPS}
    assert {n: leading_pose_frames(c) for n, c in clips.items()} == {
        "cmu_131_01_walk_startstop.bvh": 0,
        "cmu_01_01_forward_jumps.bvh": 1,
        "cmu_60_10_salsa_dance.bvh": 0,
    }
    clip, spec = clips["cmu_01_01_forward_jumps.bvh"], get_subject("adult_male")
    subject = SubjectModel(spec)
    auto = subject.points(retarget(clip, spec, fps=10.0, frames=3, skip_reference_pose=True))
    after = subject.points(retarget(clip, spec, fps=10.0, frames=3, start=clip.frame_time))
    np.testing.assert_allclose(auto, after, atol=1e-9)
    kept = subject.points(retarget(clip, spec, fps=10.0, frames=3))  # the default keeps it
    # the T-pose: the hands ~0.5-1 m from where the recording has them a tenth of a second on
    hands = [POINT_NAMES.index(f"fingertips_{s}") for s in "lr"]
    assert np.linalg.norm(kept[0, hands] - kept[1, hands], axis=1).min() > 400.0
    assert np.linalg.norm(auto[0, hands] - auto[1, hands], axis=1).max() < 150.0
    walk = clips["cmu_131_01_walk_startstop.bvh"]
    np.testing.assert_array_equal(
        subject.points(retarget(walk, spec, fps=10.0, frames=3, skip_reference_pose=True)),
        subject.points(retarget(walk, spec, fps=10.0, frames=3)),
    )
    # the studio passes the option on (voxmocap synth --skip-reference-pose)
    from voxmocap.outputs import read_joints

    hands_at = {}
    for skip in (False, True):
        seq = make_sequence(
            tmp_path / f"skip{skip}",
            motion=shared_data / "bvh" / "cmu_01_01_forward_jumps.bvh",
            frames=2,
            size=(80, 60),
            skip_reference_pose=skip,
        )
        hands_at[skip] = read_joints(seq / "groundtruth" / "joints.csv")[2][0, hands]
    assert np.linalg.norm(hands_at[True] - hands_at[False], axis=1).min() > 400.0


@pytest.mark.parametrize("clip_name", CLIPS)
def test_bvh_clips_retarget_onto_subject_bone_lengths(shared_data, clip_name):
    clip = read_bvh(shared_data / "bvh" / clip_name)
    assert clip.fps == pytest.approx(120.0, rel=1e-3)
    spec = get_subject("small_female")
    subject = SubjectModel(spec)
    mot = retarget(clip, spec, fps=10.0, frames=40)
    assert mot.n_frames == 40 and np.allclose(np.diff(mot.times), 0.1)
    pts = subject.points(mot)
    d = subject.dimensions
    idx = {n: i for i, n in enumerate(POINT_NAMES)}

    def dist(a, b):
        return np.linalg.norm(pts[:, idx[a]] - pts[:, idx[b]], axis=1)

    for side in "lr":
        assert np.allclose(
            dist(f"shoulder_{side}", f"elbow_{side}"), d[f"upper_arm_{side}"]["length"]
        )
        assert np.allclose(dist(f"hip_{side}", f"knee_{side}"), d[f"thigh_{side}"]["length"])
        # Lower arm and calf bend at the wrist and ankle: at most their straight length.
        assert (
            dist(f"elbow_{side}", f"fingertips_{side}") <= d[f"lower_arm_{side}"]["length"] + 1e-6
        ).all()
    # Rotations are proper and the feet are on (not through) the floor.
    R = mot.rotations
    assert np.allclose(R @ np.swapaxes(R, -1, -2), np.eye(3), atol=1e-9)
    lows = [np.min(_lowest(subject.primitives(mot, f))) for f in range(mot.n_frames)]
    assert np.min(lows) > -1.0 and np.median(lows) < 30.0
    # The torso bends with the clip's spine (the tracker's torso is rigid, the subject not).
    rel = np.einsum("fji,fjk->fik", R[:, SEGMENT_INDEX["pelvis"]], R[:, SEGMENT_INDEX["chest"]])
    bend = np.degrees(np.arccos(np.clip((np.trace(rel, axis1=1, axis2=2) - 1) / 2, -1, 1)))
    assert bend.max() > 3.0
    # Upright: the head is above the pelvis in every frame.
    assert (pts[:, idx["head"], 2] > pts[:, idx["torso"], 2] + 200).all()
    # Resampling: twice the rate, twice the frames over the same time.
    slow = retarget(clip, spec, fps=10.0, frames=40, center=False)
    fast = retarget(clip, spec, fps=20.0, frames=80, center=False)
    assert np.allclose(subject.points(fast)[::2], subject.points(slow), atol=1e-6)


def test_true_wrists_of_a_bvh_clip_are_the_hand_pivots_where_the_hand_bends(shared_data):
    # CMU 131_01 walks with the hands bent at the wrist: the fingertips leave the forearm's
    # line, the wrist stays forearm_length from the elbow and hand_length - 12 mm (the
    # fingertip point's inset) from the fingertips, at the hand segment's pivot.
    spec = get_subject("adult_male")
    subject = SubjectModel(spec)
    mot = retarget(read_bvh(shared_data / "bvh" / CLIPS[0]), spec, fps=10.0, frames=30)
    pts, wrists = subject.points(mot), subject.wrists(mot)
    assert wrists.shape == (30, 2, 3)
    piv = motion_pivots(subject.skeleton, mot)
    bends = []
    for k, side in enumerate("lr"):
        assert np.allclose(wrists[:, k], piv[:, SEGMENT_INDEX[f"hand_{side}"]])
        elbow = pts[:, POINT_NAMES.index(f"elbow_{side}")]
        tips = pts[:, POINT_NAMES.index(f"fingertips_{side}")]
        assert np.allclose(np.linalg.norm(wrists[:, k] - elbow, axis=1), spec.forearm_length)
        assert np.allclose(np.linalg.norm(tips - wrists[:, k], axis=1), spec.hand_length - 12.0)
        fore, hand = wrists[:, k] - elbow, tips - wrists[:, k]
        cos = np.sum(fore * hand, axis=1) / (
            np.linalg.norm(fore, axis=1) * np.linalg.norm(hand, axis=1)
        )
        bends.append(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))
    assert np.max(bends) > 20.0  # bent hands: the wrist is not on the elbow-fingertips line


@pytest.mark.parametrize("clip_name", CLIPS)
def test_bvh_sequence_points_inside_silhouettes(shared_data, clip_name):
    cams = default_rig()
    renderer = Renderer(cams)
    spec = get_subject("adult_male")
    subject = SubjectModel(spec)
    clip = read_bvh(shared_data / "bvh" / clip_name)
    mot = retarget(clip, spec, fps=1.0)
    pts = subject.points(mot)
    piv = motion_pivots(subject.skeleton, mot)
    assert piv.shape == (mot.n_frames, len(SEGMENT_INDEX), 3)
    for f in range(mot.n_frames):
        masks = renderer.masks(subject.primitives(mot, f))
        _check_points_in_masks(cams, masks, pts[f])


# --- Sequence folders ------------------------------------------------------------------------


def _files(root: Path) -> dict[str, bytes]:
    return {
        str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()
    }


def test_make_sequence_layout_and_ground_truth(tmp_path):
    out = make_sequence(
        tmp_path / "seq", motion="reach", subject="child", cameras=3, frames=3, labels=True,
        size=(160, 120), seed=4,
    )  # fmt: skip
    cams = voxmocap.load_calibration(out / "calibration.toml")
    assert [c.name for c in cams] == ["cam0", "cam1", "cam2"]
    truth = default_rig(3, (160, 120))
    for a, b in zip(cams, truth, strict=True):
        assert np.allclose(a.R, b.R, atol=1e-9) and np.allclose(a.t, b.t, atol=1e-6)
    for c in cams:
        files = sorted((out / "silhouettes" / c.name).glob("*.png"))
        assert [f.name for f in files] == ["000000.png", "000001.png", "000002.png"]
        assert cv2.imread(str(files[0]), cv2.IMREAD_UNCHANGED).shape == (120, 160)
    with open(out / "groundtruth" / "joints.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 3
    assert list(rows[0])[:5] == ["frame", "time_s", "torso_x", "torso_y", "torso_z"]
    body = json.loads((out / "groundtruth" / "body.json").read_text())
    assert body["height"] == pytest.approx(1295.0)
    model = voxmocap.BodyModel(body["parts"])
    with open(out / "groundtruth" / "state.csv") as fh:
        states = [[float(r[k]) for k in list(r)[2:]] for r in csv.DictReader(fh)]
    for row, state in zip(rows, states, strict=True):
        joints = np.array([float(row[k]) for k in list(row)[2:]]).reshape(23, 3)
        assert np.allclose(model.points(np.array(state)), joints, atol=1e-2)
    with open(out / "groundtruth" / "joint_angles.csv") as fh:
        assert len(list(csv.reader(fh))) == 4
    # The true wrists in their own file (joints.csv keeps the tracker's 23 points): the child's
    # hands are rigid with her forearms in a procedural motion, so each wrist lies on the
    # elbow-fingertips line, forearm_length from the elbow.
    assert len(list(rows[0])) == 2 + 3 * 23
    with open(out / "groundtruth" / "wrists.csv") as fh:
        wrist_rows = list(csv.DictReader(fh))
    assert list(wrist_rows[0]) == ["frame", "time_s"] + [
        f"wrist_{s}_{a}" for s in "lr" for a in "xyz"
    ]
    assert [r["frame"] for r in wrist_rows] == [r["frame"] for r in rows]
    assert [r["time_s"] for r in wrist_rows] == [r["time_s"] for r in rows]
    spec = get_subject("child")
    for row, wrow in zip(rows, wrist_rows, strict=True):
        joints = np.array([float(row[k]) for k in list(row)[2:]]).reshape(23, 3)
        wrists = np.array([float(wrow[k]) for k in list(wrow)[2:]]).reshape(2, 3)
        for k, side in enumerate("lr"):
            elbow = joints[POINT_NAMES.index(f"elbow_{side}")]
            tips = joints[POINT_NAMES.index(f"fingertips_{side}")]
            axis = (tips - elbow) / np.linalg.norm(tips - elbow)
            assert np.allclose(wrists[k], elbow + spec.forearm_length * axis, atol=5e-3)
    from voxmocap.sequence import Sequence

    seq = Sequence(out)
    assert seq.n_frames == 3 and seq.fps == 10.0 and seq.camera_names == ["cam0", "cam1", "cam2"]
    assert seq.volume.shape == (2, 3) and seq.groundtruth_dir == out / "groundtruth"
    assert all(m.shape == (120, 160) and m.max() == 255 for m in seq.masks(2))
    lab = np.load(out / "groundtruth" / "labels" / "000001.npz")
    assert lab["centers_mm"].shape[1] == 3 and len(lab["part"]) == len(lab["centers_mm"])
    assert lab["primitives"].shape[1] == _core.PRIMITIVE_COLS


def test_make_sequence_is_deterministic(tmp_path):
    kw = dict(motion="walk", cameras=2, frames=2, size=(96, 72), rgb=True, noise="strong")
    a = _files(make_sequence(tmp_path / "a", seed=7, **kw))
    b = _files(make_sequence(tmp_path / "b", seed=7, **kw))
    c = _files(make_sequence(tmp_path / "c", seed=8, **kw))
    assert a == b
    assert a.keys() == c.keys() and a != c
    assert "images/cam0/000001.png" in a and "background/cam1/000000.png" in a
    assert "groundtruth/calibration_true.toml" in a
    # Rewriting a synthetic folder replaces it (no stale frames); other folders are refused.
    make_sequence(tmp_path / "a", motion="walk", cameras=2, frames=1, size=(96, 72))
    assert not (tmp_path / "a" / "silhouettes" / "cam0" / "000001.png").exists()
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("keep")
    with pytest.raises(ValueError, match="not a synthetic sequence"):
        make_sequence(tmp_path / "mine", cameras=2, frames=1, size=(96, 72))


def test_noise_and_color_frames(tmp_path):
    clean = make_sequence(tmp_path / "clean", motion="turn", cameras=2, frames=2, size=(160, 120))
    noisy = make_sequence(
        tmp_path / "noisy", motion="turn", cameras=2, frames=2, size=(160, 120), noise="strong",
        rgb=True, seed=1,
    )  # fmt: skip
    m0 = cv2.imread(str(clean / "silhouettes/cam0/000001.png"), 0) > 0
    m1 = cv2.imread(str(noisy / "silhouettes/cam0/000001.png"), 0) > 0
    if m1.any():  # not a dropped frame
        iou = (m0 & m1).sum() / (m0 | m1).sum()
        assert 0.3 < iou < 1.0
    # The written calibration is a little wrong, the true one is kept.
    wrong = voxmocap.load_calibration(noisy / "calibration.toml")
    true = voxmocap.load_calibration(noisy / "groundtruth" / "calibration_true.toml")
    dt = np.linalg.norm(np.asarray(wrong[0].t) - np.asarray(true[0].t))
    assert 0.0 < dt < 100.0
    # Colour: the subject differs from the empty room where the silhouette is; the room
    # elsewhere is the same up to noise, flicker and the (darker) shadow.
    img = cv2.imread(str(noisy / "images/cam0/000001.png")).astype(float)
    bg = cv2.imread(str(noisy / "background/cam0/000000.png")).astype(float)
    diff = np.abs(img - bg).sum(axis=2)
    assert diff[m0].mean() > 5 * diff[~m0].mean()
    darker = (img.sum(axis=2) < 0.8 * bg.sum(axis=2)) & ~m0
    assert darker.any()  # a cast shadow


def test_synth_command(tmp_path, capsys):
    from voxmocap.cli import main

    rc = main(["-q", "synth", "--motion", "squat", "--subject", "tall_male", "--cameras", "2",
               "--frames", "2", "--size", "80", "60", "--out", str(tmp_path / "s")])  # fmt: skip
    assert rc == 0 and (tmp_path / "s" / "groundtruth" / "joints.csv").is_file()
    rc = main(["synth", "--motion", "moonwalk", "--out", str(tmp_path / "x")])
    assert rc == 2 and "moonwalk" not in capsys.readouterr().out
    rc = main(["synth", "--motion", str(tmp_path / "missing.bvh"), "--out", str(tmp_path / "x")])
    assert rc == 2


@pytest.mark.parametrize("motion", ["jumping_jack", "reach", "squat", "run"])
def test_the_arms_never_pass_through_the_head(motion):
    # The jumping jack once raised the arms to 140 degrees of abduction (90 is straight up):
    # the elbows went through the head, a pose no body takes and no labeling can split.
    from voxmocap.body import POINT_NAMES

    subject = SubjectModel("adult_male")
    mot = make_motion(motion, subject, fps=10.0)
    head = POINT_NAMES.index("head")
    r = subject.dimensions["head"]["radius"]
    for side in "lr":
        s, e, h = (POINT_NAMES.index(f"{p}_{side}") for p in ("shoulder", "elbow", "fingertips"))
        for a, b in ((s, e), (e, h)):
            pa, pb, c = mot.points[:, a], mot.points[:, b], mot.points[:, head]
            ab = pb - pa
            t = np.clip(np.sum((c - pa) * ab, 1) / np.sum(ab * ab, 1), 0.0, 1.0)
            d = np.linalg.norm(pa + t[:, None] * ab - c, axis=1)
            assert d.min() > r, (motion, side, int(np.argmin(d)), float(d.min()))


@pytest.mark.parametrize("clip_name", CLIPS[:2])
def test_bvh_rest_pose_feet_roll_with_the_calves(shared_data, clip_name):
    # These CMU rest poses splay the legs 20 degrees. In the clip's rest pose (every channel
    # zero) each foot must keep the calf's roll and turn only by the small angle between the
    # reference and rest foot bones: a correction of the foot alone left it rolled about 20
    # degrees against the calf, and the walking feet stood 10-17 degrees on their edges.
    from dataclasses import replace

    clip = read_bvh(shared_data / "bvh" / clip_name)
    rest = replace(clip, motion=np.zeros((2, clip.motion.shape[1])))
    mot = retarget(rest, get_subject("adult_male"), fps=10.0, frames=1)
    R = mot.rotations[0]
    for side in "lr":
        rel = R[SEGMENT_INDEX[f"calf_{side}"]].T @ R[SEGMENT_INDEX[f"foot_{side}"]]
        angle = np.degrees(np.arccos(np.clip((np.trace(rel) - 1) / 2, -1, 1)))
        assert angle < 8.0, (side, angle)
        # The point under the ankle stays under it along the calf (within a few mm).
        sole = rel @ np.array([0.0, 0.0, -66.0]) - np.array([0.0, 0.0, -66.0])
        assert abs(sole[1]) < 5.0, (side, sole)
