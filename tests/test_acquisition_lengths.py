"""Sec. 7.2 length measurements from voxels: limb ends, the Height node, whole limbs."""

from types import SimpleNamespace

import numpy as np
import pytest

import voxmocap.synth as synth
from voxmocap.acquisition import (
    AcquisitionParams,
    height_measurement,
    limb_end,
    limb_measurements,
)
from voxmocap.body import BodyModel
from voxmocap.labeling import HEAD, make_grid

VS = 25.0


def test_limb_end_of_a_bar_and_of_a_shank_with_a_foot():
    # A bar of voxel centres 0, 25, ..., 400 along z: its surface is at 412.5.
    z = np.arange(0.0, 401.0, VS)
    bar = np.column_stack([np.zeros_like(z), np.zeros_like(z), z])
    end = limb_end(bar, bar[3], [0.0, 0.0, 1.0], VS)
    np.testing.assert_allclose(end, [0.0, 0.0, 412.5])
    # Walking down a tilted shank with a foot at right angles: the end is where the shank's
    # line leaves the voxels, not the toe farthest along it.
    s = np.arange(0.0, 451.0, VS / 2)
    u = np.array([np.sin(0.3), 0.0, -np.cos(0.3)])
    shank = s[:, None] * u
    toe = shank[-1] + np.arange(VS, 226.0, VS)[:, None] * np.array([1.0, 0.0, 0.0])
    pts = np.vstack([shank, toe])
    end = limb_end(pts, [0.0, 0.0, 0.0], u, VS)
    along = float(end @ u)
    assert abs(along - (450.0 + 0.5 * VS)) < VS
    assert float(np.max(pts @ u)) > along + 40.0  # the farthest voxel would be the toe
    # A gap of more than two voxels ends the walk; one missing voxel does not.
    gap = bar[bar[:, 2] != 200]
    assert limb_end(gap, gap[0], [0, 0, 1.0], VS)[2] == pytest.approx(412.5)
    gap = bar[(bar[:, 2] < 200) | (bar[:, 2] > 240)]
    assert limb_end(gap, gap[0], [0, 0, 1.0], VS)[2] == pytest.approx(187.5)
    assert limb_end(bar, bar[0], [1.0, 0.0, 0.0], VS, 1.0) is not None
    assert limb_end(bar + [500.0, 0, 0], bar[0], [0, 0, 1.0], VS) is None


def _exact(subject="adult_male", frame=4):
    """Exact body voxels (centre inside the surface) of a walk frame with its true labels."""
    return _exact_motion("walk", frame, subject)


@pytest.mark.parametrize("subject", ["child", "adult_male", "tall_male"])
def test_whole_arm_and_bent_calf_from_exact_voxels(subject):
    # Walk frame 4 (seed 2): the left knee is bent about 60 degrees, the elbows 15-20.
    sm, mo, grid, labels = _exact(subject)
    d = sm.dimensions
    lab = SimpleNamespace(labels=labels, points=mo.points[4], valid=np.ones(23, bool))
    z = limb_measurements(grid, lab, BodyModel(d), np.deg2rad(30.0))
    arm = d["upper_arm_l"]["length"] + d["lower_arm_l"]["length"]
    for v in z["arm"]:
        assert v == pytest.approx(arm, abs=25.0)
    assert np.isfinite(z["calf"][0])  # the bent left knee
    # Knee (where the thigh's and the shank's slice lines meet) to the foot point (the last
    # voxel centre on the shank's axis, inside the foot): within 15 mm in tight clothing.
    # To the sole and from the thighs' principal axes the calves were 13-25 mm long.
    assert z["calf"][0] == pytest.approx(d["calf_l"]["length"], abs=15.0)
    assert np.isnan(z["calf"][1])  # a straight knee gives no calf length
    assert np.isnan(z["upper_arm"]).all() and np.isnan(z["lower_arm"]).all()
    # With the arm split asked for, the barely bent elbows still give none.
    z = limb_measurements(grid, lab, BodyModel(d), np.deg2rad(30.0), split_arms=True)
    assert np.isnan(z["upper_arm"]).all()


def _bent_leg(bend_deg, arm=0.0, hole=False, thigh=450.0, calf=500.0):
    """Voxels of a leg bent ``bend_deg`` at the knee (a round-ended thigh of radius 65 mm, a
    calf of radius 45 mm cut flat at the foot point) with their labels, and the labels'
    points (hip, the border 60 mm up the thigh as with a short model thigh, foot). ``arm``:
    a forearm against the back of the thigh takes that many mm of it (labeled lower arm)
    between 30 and 85 % of its length, as in the CMU jumps' start crouch; ``hole``: the
    calf's axis line is broken for four voxels low on the shank, the voxels around it kept.
    """
    b = np.deg2rad(bend_deg)
    knee = np.array([0.0, 0.0, 550.0])
    hip = knee + thigh * np.array([-np.sin(b / 2), 0.0, np.cos(b / 2)])
    foot = knee + calf * np.array([-np.sin(b / 2), 0.0, -np.cos(b / 2)])
    g = np.mgrid[-30:31, -10:11, -2:45].reshape(3, -1).T * VS

    def dist(a, c, cap=True):
        t = (g - a) @ (c - a) / ((c - a) @ (c - a))
        d = np.linalg.norm(g - (a + np.clip(t, 0.0, 1.0)[:, None] * (c - a)), axis=1)
        return d if cap else np.where(t > 1.0, np.inf, d)

    dt, dc = dist(hip, knee), dist(knee, foot, cap=False)
    inside = (dt <= 65.0) | (dc <= 45.0)
    pts, labels = g[inside], np.where(dt <= dc, 4, 8)[inside].astype(np.int32)
    if arm:
        u, n = (knee - hip) / thigh, -np.array([np.cos(b / 2), 0.0, np.sin(b / 2)])
        s, off = (pts - hip) @ u, (pts - hip) @ n
        labels[(labels == 4) & (s > 0.3 * thigh) & (s < 0.85 * thigh) & (off > 65.0 - arm)] = 6
    if hole:
        u = (foot - knee) / calf
        s = (pts - knee) @ u
        r = np.linalg.norm(pts - knee - np.outer(s, u), axis=1)
        keep = ~((s > 0.7 * calf) & (s < 0.7 * calf + 4 * VS) & (r < 1.2 * VS))
        pts, labels = pts[keep], labels[keep]
    idx = np.round(pts / VS).astype(np.int32)
    grid = make_grid((idx, np.zeros(3), VS))
    order = {tuple(i): k for k, i in enumerate(idx)}
    gidx = np.round(grid.centers / VS).astype(int)
    points, valid = np.zeros((23, 3)), np.zeros(23, bool)
    points[13], points[19], points[21] = hip, knee + 60.0 * (hip - knee) / thigh, foot
    valid[[13, 19, 21]] = True
    labels = np.array([labels[order[tuple(i)]] for i in gidx], np.int32)
    return grid, SimpleNamespace(labels=labels, points=points, valid=valid)


def _calf(grid, lab, **kw):
    return limb_measurements(grid, lab, None, np.deg2rad(30.0), **kw)["calf"][0]


def test_calf_of_a_crouch_with_a_forearm_against_the_thigh():
    # Knee bent 30 degrees, a forearm taking the back of the thigh: the thigh's line tilts and
    # the knee, where it meets the shank's, slides 60 mm up the shank (CMU jumps' start
    # crouch: calves 545-571 mm for 498). The 30-degree rule measures it, 40 does not.
    from voxmocap.acquisition import _leg_checks

    legs = _leg_checks(AcquisitionParams(knee_min_bend=np.deg2rad(40.0)))
    grid, lab = _bent_leg(30.0, arm=70.0)
    assert _calf(grid, lab, **_leg_checks(AcquisitionParams())) > 540.0
    assert np.isnan(_calf(grid, lab, **legs))
    # Bent 60 degrees the same forearm moves the knee little: measured, within 15 mm.
    grid, lab = _bent_leg(60.0, arm=70.0)
    assert _calf(grid, lab, **legs) == pytest.approx(500.0, abs=15.0)
    grid, lab = _bent_leg(60.0)
    assert _calf(grid, lab, **legs) == pytest.approx(500.0, abs=15.0)


def test_calf_whose_axis_leaves_its_voxels_early_is_not_measured():
    # The walk down the shank's axis stops at a break in it while the calf goes on around
    # it: the foot point is 150 mm short (CMU salsa: a calf of 391 mm for 498).
    grid, lab = _bent_leg(60.0, hole=True)
    assert _calf(grid, lab) < 400.0
    assert np.isnan(_calf(grid, lab, calf_overrun=AcquisitionParams().calf_overrun))
    grid, lab = _bent_leg(60.0)
    assert np.isfinite(_calf(grid, lab, calf_overrun=AcquisitionParams().calf_overrun))


def test_height_node_measurement_from_exact_voxels():
    # The neck cut (the head's border with the body) less the calibrated neck length is
    # torso + thigh + calf; the top of the head (hair) does not enter.
    for subject in ("small_female", "tall_male"):
        sm, mo, grid, labels = _exact(subject, frame=2)
        d = sm.dimensions
        truth = d["torso"]["length"] + d["thigh_l"]["length"] + d["calf_l"]["length"]
        # Head voxels: the true head above the true neck joint (the model's convention).
        lab = labels.copy()
        lab[lab == HEAD] = 0
        neck = mo.points[2][10]
        head = (labels == HEAD) & (grid.centers[:, 2] > neck[2] + 0.3 * sm.spec.head_height)
        lab[head] = HEAD
        h, height = height_measurement(grid, lab, AcquisitionParams().neck_fraction)
        assert height == pytest.approx(sm.spec.height, abs=40.0)
        assert h == pytest.approx(truth, abs=35.0)
    # No head touching the body: not measured.
    h, height = height_measurement(grid, np.zeros(len(grid), np.int32), 0.05)
    assert np.isnan(h) and np.isnan(height)


def _acquire_walking(subject: str, frames: int):
    """The Sec. 7 loop on exact body voxels of a walking preset until it is done or the
    frames run out: (subject model, last AcquisitionResult, last frame index)."""
    from voxmocap.acquisition import Acquirer

    sm = synth.SubjectModel(subject)
    mo = synth.make_motion("walk", sm, fps=10.0, frames=frames, seed=1)
    acq = Acquirer()
    for f in range(frames):
        centers, _ = synth.body_voxels(sm.primitives(mo, f), sm.surface.part)
        r = acq.process((np.round(centers / VS).astype(np.int32), np.zeros(3), VS))
        if r.done:
            break
    return sm, r, f


@pytest.mark.parametrize("subject", ["child", "adult_male"])
def test_acquired_lengths_of_a_walking_subject_from_exact_voxels(subject):
    # The whole Sec. 7 loop on exact body voxels: refinement stops within five frames and
    # the five lengths land within two voxels of the truth (one on average).
    sm, r, f = _acquire_walking(subject, 8)
    assert r.done and f <= 4
    d = sm.dimensions
    err = [r.lengths[k] - d[k if k == "torso" else f"{k}_l"]["length"] for k in r.lengths]
    assert max(abs(e) for e in err) <= 50.0, err
    assert np.mean(np.abs(err)) <= 25.0, err


def test_acquired_lengths_have_no_systematic_bias():
    # The whole Sec. 7 loop on exact voxels of the five presets walking: the signed errors
    # averaged over the subjects stay small for the torso and the calves and for the whole
    # leg, which sets the hips' and knees' height above the feet when tracking. With the
    # Table 3 proportions (the thigh 0.9 of the torso) and the calves measured to the sole
    # from the thighs' principal axes they were torso -22, calf +30, thigh + calf +36 mm.
    errors = []
    for subject in synth.SUBJECTS:
        sm, r, _ = _acquire_walking(subject, 6)
        assert r.done
        d = sm.dimensions
        truth = (d["torso"]["length"], d["thigh_l"]["length"], d["calf_l"]["length"])
        errors.append(
            [r.lengths[k] - t for k, t in zip(("torso", "thigh", "calf"), truth, strict=True)]
        )
    torso, thigh, calf = np.mean(errors, axis=0)
    assert abs(torso) <= 20.0 and abs(calf) <= 22.0, (torso, thigh, calf)
    assert abs(thigh + calf) <= 15.0, (torso, thigh, calf)


def test_paper_scheme_still_runs_without_accumulation():
    # accumulate=False: each frame's values go to the Table 3 nodes with sigma 200, the
    # height is the first frame's less the head voxels' length (the paper's scheme).
    from voxmocap.acquisition import Acquirer

    sm = synth.SubjectModel("adult_male")
    mo = synth.make_motion("walk", sm, fps=10.0, frames=6, seed=1)
    acq = Acquirer(AcquisitionParams(accumulate=False, height_head="measured", max_frames=6))
    for f in range(6):
        centers, _ = synth.body_voxels(sm.primitives(mo, f), sm.surface.part)
        r = acq.process((np.round(centers / VS).astype(np.int32), np.zeros(3), VS))
        if r.done:
            break
    assert r.done
    assert acq._measured == {}  # nothing accumulated
    assert all(300.0 < v < 700.0 for k, v in r.lengths.items() if k in ("torso", "calf"))


@pytest.mark.parametrize("subject", ["small_female", "adult_male"])
def test_whole_arm_with_the_tracking_labels(subject):
    # The tracking labels (label_voxels from the true pose) put the shoulders where each arm
    # meets the torso, which for an arm hanging against the body is half way down the upper
    # arm: the whole arm is measured from the model's shoulders at the labeled torso pose.
    from voxmocap.labeling import label_voxels

    sm, mo, grid, _ = _exact(subject)
    d = sm.dimensions
    model = BodyModel(d)
    lab = label_voxels(grid, model, mo.states[4])
    assert lab.ok
    z = limb_measurements(grid, lab, model, np.deg2rad(30.0))
    arm = d["upper_arm_l"]["length"] + d["lower_arm_l"]["length"]
    assert np.isfinite(z["arm"]).all()
    for v in z["arm"]:
        assert v == pytest.approx(arm, abs=25.0)


def _true_voxels(sm, mo, f):
    """Exact voxels (centre inside the surface) of frame ``f`` of motion ``mo``: their
    indices, the labeling grid and the true labels in grid order."""
    centers, part = synth.body_voxels(sm.primitives(mo, f), sm.surface.part)
    idx = np.round(centers / VS).astype(np.int32)
    grid = make_grid((idx, np.zeros(3), VS))
    # The grid's centres are the voxels' own: look the true labels up by index.
    order = {tuple(i): k for k, i in enumerate(idx)}
    gidx = np.round(grid.centers / VS).astype(int)
    labels = np.array([part[order[tuple(i)]] for i in gidx], np.int32)
    return idx, grid, labels


def _squat_voxels(sm, mo, f):
    """Exact voxels of squat frame ``f`` and their true labels (grid order)."""
    idx, _, labels = _true_voxels(sm, mo, f)
    return (idx, np.zeros(3), VS), labels


def _acquire_squatting(params, frames=40):
    """The Sec. 7 loop on exact voxels of a squat that starts deep (seed 3: 84 % of the
    way down), then ``standing_update`` with the true labels on the frames where the
    person stands straight (hips and knees within 12 degrees): (subject, acquirer, the
    lengths acquired, the frames given to standing_update)."""
    from voxmocap.acquisition import Acquirer

    sm = synth.SubjectModel("adult_male")
    mo = synth.make_motion("squat", sm, fps=10.0, frames=frames, seed=3)
    acq = Acquirer(params)
    acquired, standing = None, 0
    for f in range(frames):
        voxels, labels = _squat_voxels(sm, mo, f)
        if acquired is None:
            r = acq.process(voxels)
            if r.done:
                acquired = dict(r.lengths)
            continue
        legs = np.abs(mo.states[f][7 + np.array([10, 11, 14, 15])])
        if legs.max() < np.deg2rad(12.0):
            acq.standing_update(voxels, labels)
            standing += 1
    return sm, acq, acquired, standing


def test_a_crouched_start_is_seen_and_the_legs_come_right_once_standing():
    # Acquired in a deep squat, the Height node measured the crouched body: legs (thigh +
    # calf) 150-250 mm short and never corrected. With the crouch seen (the arms predict a
    # much taller body), the legs come from the arms through the proportions, and the first
    # standing frames' height settles the lengths.
    sm, _, off, _ = _acquire_squatting(AcquisitionParams(crouch_margin=0.0, standing_gain=0.0))
    d = sm.dimensions
    leg = d["thigh_l"]["length"] + d["calf_l"]["length"]
    assert off is not None and off["thigh"] + off["calf"] < leg - 100.0  # the failure
    sm, acq, acquired, standing = _acquire_squatting(AcquisitionParams())
    # On exact voxels the first fits' hips stay under crouch_hip: the acquisition's legs are
    # short (757 mm) and the standing frames' height, clearly above it, corrects them.
    assert acquired is not None
    assert standing >= 3 and not acq.refines_standing  # refined to convergence
    lengths = acq.network.lengths
    # With the true labels the standing Height node measures 1440 mm for 1516 (the true
    # head part meets the body elsewhere than the labeling's neck cut): legs -36, torso -27.
    assert lengths["thigh"] + lengths["calf"] == pytest.approx(leg, abs=45.0)
    assert lengths["torso"] == pytest.approx(d["torso"]["length"], abs=40.0)
    for k in ("thigh", "calf"):
        assert acq.dims[f"{k}_l"]["length"] == pytest.approx(lengths[k])
    assert lengths["thigh"] == pytest.approx(d["thigh_l"]["length"], abs=40.0)
    assert lengths["calf"] == pytest.approx(d["calf_l"]["length"], abs=40.0)


def test_pose_shortening_of_bent_knees_and_a_lean():
    # The Height node's pose correction (height_pose_max): how much lower the neck stands
    # above the lower foot than in the straight model. Knees bent 30 degrees with the
    # thighs vertical lift the feet by calf (1 - cos 30); only the lower foot counts.
    from voxmocap.acquisition import _pose_shortening
    from voxmocap.body import default_dimensions, make_state

    model = BodyModel(default_dimensions(1750.0))
    knee = np.deg2rad(30.0)
    straight = make_state(np.zeros(3), np.eye(3), np.zeros(16))
    assert _pose_shortening(model, straight) == pytest.approx(0.0, abs=1e-9)
    angles = np.zeros(16)
    angles[14:16] = knee
    p = np.asarray(model.points(straight))
    calf = float(np.linalg.norm(p[19] - p[21]))
    bent = make_state(np.zeros(3), np.eye(3), angles)
    assert _pose_shortening(model, bent) == pytest.approx(calf * (1 - np.cos(knee)), rel=1e-6)
    angles[15] = 0.0  # one leg straight: the neck stands as high above its foot as before
    one = make_state(np.zeros(3), np.eye(3), angles)
    assert _pose_shortening(model, one) == pytest.approx(0.0, abs=1e-6)


def test_pose_corrected_height_after_the_acquisition_lengthens_torso_and_legs_only():
    # Jumping jack seed 1 on exact voxels: legs apart, the neck stands 48-71 mm lower above
    # the feet than in the straight model, and the acquired torso and thighs came out about
    # 20 mm short. ``height_pose_final`` raises the Height node by each frame's shortening
    # once the lengths are acquired; the arms keep their acquired lengths exactly.
    from voxmocap.acquisition import Acquirer

    sm = synth.SubjectModel("adult_male")
    mo = synth.make_motion("jumping_jack", sm, fps=10.0, frames=16, seed=1)
    voxels = [_squat_voxels(sm, mo, f)[0] for f in range(16)]
    d = sm.dimensions

    def acquire(**kw):
        acq = Acquirer(AcquisitionParams(**kw))
        for v in voxels:
            if acq.process(v).done:
                return acq
        raise AssertionError("not acquired in 16 frames")

    off, on = acquire(height_pose_final=0.0), acquire(height_pose_final=100.0)
    short = np.nanmedian(np.asarray(on._shorts)[np.asarray(on._standing_heights())])
    assert short > 30.0  # the legs-apart pose is measurably shorter
    assert on.network.height == pytest.approx(off.network.height + short, abs=15.0)
    a, b = off.network.lengths, on.network.lengths
    for k in ("torso", "thigh"):
        true = d[k if k == "torso" else f"{k}_l"]["length"]
        assert a[k] < true - 12.0  # the failure
        assert abs(b[k] - true) < abs(a[k] - true) - 10.0
    for k in ("upper_arm", "lower_arm"):
        assert b[k] == a[k]
        assert on.dims[f"{k}_l"]["length"] == a[k]
    assert on.dims["thigh_l"]["length"] == pytest.approx(b["thigh"])
    assert on.history[-1].model.dimensions_view["torso"]["length"] == pytest.approx(b["torso"])
    # A frame whose pose shortens the body by more than height_pose_final is left out, not
    # taken uncorrected: with 60 mm the node is the median of the frames within it (the
    # frames' shortenings: 51, 51, 68, 72 mm).
    half = acquire(height_pose_final=60.0)
    shorts, heights = np.asarray(half._shorts), np.asarray(half._heights)
    within = np.isfinite(shorts)
    assert 0 < within.sum() < len(shorts) and np.all(shorts[within] <= 60.0)
    expected = np.median(heights[within] + shorts[within])
    assert half.network.height == pytest.approx(expected)
    # Only the thighs and calves with "legs"; the torso too is as acquired.
    legs = acquire(height_pose_final=100.0, height_pose_parts=("thigh", "calf"))
    assert legs.network.lengths["torso"] == a["torso"]
    assert legs.network.lengths["thigh"] > a["thigh"] + 10.0


def test_a_raised_elbow_does_not_decide_the_orientation():
    """``elbow_evidence_angle``: the bend evidence of Sec. 7.3 (knees backward, elbows
    forward) counts an elbow only while its upper arm hangs; a raised arm's elbow bends any
    way about the torso's forward axis (the colour jumping jack's seed 1 was decided
    mirrored by one raised elbow in its first refinement frame)."""
    from voxmocap.acquisition import Acquirer, AcquisitionParams
    from voxmocap.labeling import LIMBS

    def evidence(upper_arm, angle):
        acq = Acquirer(AcquisitionParams(elbow_evidence_angle=angle))
        acq._bend = 0.0
        points = np.zeros((23, 3))
        valid = np.zeros(23, bool)
        _, _, _, joint, middle, end = LIMBS[0]  # arm_l: shoulder, elbow, hand
        points[joint] = [0.0, 200.0, 1400.0]
        points[middle] = points[joint] + 300.0 * np.asarray(upper_arm, float)
        points[end] = points[middle] + [-250.0, 0.0, 0.0] + 150.0 * np.asarray(upper_arm)
        valid[[joint, middle, end]] = True
        acq._add_bend_evidence(points, valid, np.eye(3))
        return acq._bend

    hanging, raised = [0.0, 0.0, -1.0], [0.0, 0.6, 0.8]
    # the forearm bent backward (-x): evidence for the mirrored body, from a hanging arm ...
    assert evidence(hanging, np.pi) < -0.2
    assert evidence(hanging, np.deg2rad(45.0)) == pytest.approx(evidence(hanging, np.pi))
    # ... and from a raised one only when every elbow counts
    assert evidence(raised, np.pi) < -0.2
    assert evidence(raised, np.deg2rad(45.0)) == 0.0


def test_the_tracker_passes_the_elbow_evidence_angle(tmp_path):
    from voxmocap.config import default_config
    from voxmocap.sequence import Sequence
    from voxmocap.tracker import Tracker

    synth.make_sequence(tmp_path / "seq", motion="walk", frames=1, noise="none")
    cams = Sequence(tmp_path / "seq").cameras
    config = default_config().replace(
        acquisition={"elbow_evidence_angle": 180.0, "orientation_frames": 0, "knee_evidence": 0.0}
    )
    params = Tracker(cams, config)._acquisition_params()
    assert params.elbow_evidence_angle == pytest.approx(np.pi)
    assert params.orientation_frames == 0
    assert params.knee_evidence == 0.0
    default = Tracker(cams)._acquisition_params()
    assert default.elbow_evidence_angle == pytest.approx(np.deg2rad(45.0))
    assert default.orientation_frames == 3
    assert default.knee_evidence == pytest.approx(np.deg2rad(30.0))


def test_summed_fit_errors_decide_without_bend_evidence():
    """``orientation_frames``: with no usable bend evidence the refinement frames' summed fit
    errors decide once there are enough frames and they differ by ``orientation_margin``; a
    single frame's clear difference still needs the bend evidence to lean its way, and clear
    bend evidence against the sums still waits."""
    from voxmocap.acquisition import Acquirer, AcquisitionParams

    def decide(errors, sums, frames, bend=0.0, knees=0.0, **params):
        acq = Acquirer(AcquisitionParams(**params))
        acq._bend, acq._error_sums, acq._summed = bend, sums, (frames, 23 * frames)
        acq._knees = knees
        return acq._decide(errors, 23)

    one = {1: 1900.0, -1: 1200.0}  # -1 clearly better in this frame (37 %)
    sums = {1: 6800.0, -1: 4800.0}  # ... and over three frames (29 %)
    assert decide(one, sums, frames=2) is None  # too few frames
    assert decide(one, sums, frames=3) == -1
    assert decide(one, {1: 4800.0, -1: 6800.0}, frames=3) == 1  # the sums, not the frame
    assert decide(one, {1: 5000.0, -1: 4800.0}, frames=3) is None  # 4 %: not clear
    assert decide(one, sums, frames=3, orientation_frames=0) is None  # off: wait
    assert decide(one, sums, frames=3, bend=0.15) is None  # some evidence for +1
    assert decide(one, sums, frames=3, bend=-0.15) == -1  # the frame and the bend agree
    assert decide(one, sums, frames=3, bend=0.6) is None  # clear bend against the fit
    assert decide({1: 1300.0, -1: 1200.0}, sums, frames=9, bend=0.6) == 1  # bend decides
    # ``knee_evidence``: the two fits' knees come before the summed errors ...
    k = np.deg2rad(30.0)
    assert decide(one, sums, frames=3, knees=1.2 * k) == 1
    assert decide(one, sums, frames=1, knees=-1.2 * k) == -1
    assert decide(one, sums, frames=3, knees=0.8 * k) == -1  # not enough: the sums
    assert decide(one, sums, frames=3, knees=1.2 * k, knee_evidence=0.0) == -1  # off
    # ... and not before clear bend evidence
    assert decide({1: 1300.0, -1: 1200.0}, sums, frames=3, bend=-0.6, knees=2 * k) == -1


def _exact_motion(motion, frame, subject="adult_male", seed=2):
    """Exact voxels of ``motion``'s frame ``frame`` with their true labels."""
    sm = synth.SubjectModel(subject)
    mo = synth.make_motion(motion, sm, fps=10.0, frames=frame + 1, seed=seed)
    _, grid, labels = _true_voxels(sm, mo, frame)
    return sm, mo, grid, labels


def test_raised_arms_are_not_measured_from_the_torso_pose():
    # Jumping jack frame 0: both arms straight up. Measured from a torso fitted 80 mm high
    # (what the raised arms' voxels did to the fit on the studio jumping jack, seed 1) the
    # arms come out that much short; with arm_raised_angle a raised arm is not measured.
    sm, mo, grid, labels = _exact_motion("jumping_jack", 0)
    d = sm.dimensions
    arm = d["upper_arm_l"]["length"] + d["lower_arm_l"]["length"]
    model = BodyModel(d)
    state = np.array(mo.states[0], float)
    lab = SimpleNamespace(labels=labels, points=mo.points[0], valid=np.ones(23, bool))
    lab.state = state
    off = limb_measurements(grid, lab, model, np.deg2rad(30.0), arm_raised_angle=np.pi)
    for v in off["arm"]:
        assert v == pytest.approx(arm, abs=25.0)  # from the true torso pose: right
    lab.state = state + np.eye(23)[2] * 80.0
    off = limb_measurements(grid, lab, model, np.deg2rad(30.0), arm_raised_angle=np.pi)
    assert all(v < arm - 50.0 for v in off["arm"])
    raised = np.deg2rad(100.0)
    z = limb_measurements(grid, lab, model, np.deg2rad(30.0), arm_raised_angle=raised)
    assert np.isnan(z["arm"]).all()
    # Hanging arms (frame 4) are measured with the default.
    sm, mo, grid, labels = _exact_motion("jumping_jack", 4)
    lab = SimpleNamespace(labels=labels, points=mo.points[4], valid=np.ones(23, bool))
    lab.state = np.array(mo.states[4], float)
    z = limb_measurements(grid, lab, model, np.deg2rad(30.0), arm_raised_angle=raised)
    for v in z["arm"]:
        assert v == pytest.approx(arm, abs=25.0)


def test_an_arm_off_its_shoulder_is_not_measured():
    # Walk frame 4 labeled with a torso pose 120 mm behind the true one (the
    # turned torso of the studio jumping jack, seed 2, had shoulders 100-140 mm off the arms'
    # axes): the model's shoulders lie off the upper arms' voxel axes and the arms are
    # dropped; the true pose's are measured.
    sm, mo, grid, labels = _exact()
    d = sm.dimensions
    model = BodyModel(d)
    gap = AcquisitionParams().arm_shoulder_gap
    assert gap > 0
    lab = SimpleNamespace(labels=labels, points=mo.points[4], valid=np.ones(23, bool))
    lab.state = np.array(mo.states[4], float)
    z = limb_measurements(grid, lab, model, np.deg2rad(30.0), arm_shoulder_gap=gap)
    assert np.isfinite(z["arm"]).all()
    lab.state = lab.state - np.eye(23)[0] * 120.0  # the torso 120 mm behind
    z = limb_measurements(grid, lab, model, np.deg2rad(30.0), arm_shoulder_gap=gap)
    assert np.isnan(z["arm"]).all()
    z = limb_measurements(grid, lab, model, np.deg2rad(30.0))
    assert np.isfinite(z["arm"]).all()


def _walk_with_right_hand_run_on():
    """Walk frame 4 (exact voxels, true labels) with a column of voxels below the right hand
    labeled right lower arm: the grid, a Labels stand-in (no state), the true state."""
    sm, mo, grid, labels = _exact()
    idx = np.round(grid.centers / VS).astype(np.int32)
    tip = np.round(mo.points[4][18] / VS).astype(np.int32)  # the right fingertips' voxel
    extra = np.array([tip - [0, 0, k] for k in range(1, 4)], np.int32)
    extra = extra[~(extra[:, None, :] == idx[None]).all(axis=2).any(axis=1)]
    assert len(extra) >= 2
    idx = np.vstack([idx, extra])
    labels = np.append(labels, [7] * len(extra))
    lab_of = {tuple(i): int(v) for i, v in zip(idx, labels, strict=True)}
    grid = make_grid((idx, np.zeros(3), VS))
    gidx = np.round(grid.centers / VS).astype(int)
    labels = np.array([lab_of[tuple(i)] for i in gidx], np.int32)
    lab = SimpleNamespace(labels=labels, points=mo.points[4], valid=np.ones(23, bool))
    return sm.dimensions, grid, lab, np.array(mo.states[4], float)


def test_an_arm_whose_labels_run_on_by_the_thigh_gives_way_to_the_shorter_side():
    # Walk frame 4 (exact voxels, true labels) with a column of voxels below the right hand
    # labeled right lower arm, as the thigh's hull beside a hanging hand was on the CMU walk
    # (seed 3: 20-114 thigh voxels in a lower arm, the arm measured 90-260 mm long). The
    # walk's hand swings 240 mm clear of the thigh; labeled from a pose whose right thigh is
    # swung forward by the hand (the arms' pose the same) it runs on by the thigh.
    d, grid, lab, true_state = _walk_with_right_hand_run_on()
    arm = d["upper_arm_l"]["length"] + d["lower_arm_l"]["length"]
    model = BodyModel(d)
    by_thigh = true_state.copy()
    by_thigh[7 + np.array([11, 13])] = (0.7, 0.67)  # the right hip flexed and turned out
    shorter = AcquisitionParams().arm_side_shorter
    z = {}
    for name, state in (("true", true_state), ("by_thigh", by_thigh)):
        lab.state = state
        off = limb_measurements(grid, lab, model, np.deg2rad(30.0))
        on = limb_measurements(grid, lab, model, np.deg2rad(30.0), arm_side_shorter=shorter)
        z[name] = off, on
        assert off["arm"][0] == pytest.approx(arm, abs=25.0)
        assert off["arm"][1] > arm + 50.0  # run on past the hand (within side_tolerance)
        assert 0 < shorter < off["arm"][1] - off["arm"][0]
        assert on["calf"] == off["calf"]  # only the whole arms
    assert z["true"][0]["arm"] == z["by_thigh"][0]["arm"]  # the legs do not measure the arms
    assert z["true"][1]["arm"] == z["true"][0]["arm"]  # the long hand is far from the thighs
    off, on = z["by_thigh"]
    assert on["arm"] == (off["arm"][0], off["arm"][0])
    # Sides within it, and a side not measured, are left as they are.
    z = limb_measurements(grid, lab, model, np.deg2rad(30.0), arm_side_shorter=200.0)
    assert z["arm"] == off["arm"]
    lab.valid = np.ones(23, bool)
    lab.valid[15] = False  # the left elbow: the left arm is not measured
    z = limb_measurements(grid, lab, model, np.deg2rad(30.0), arm_side_shorter=shorter)
    assert np.isnan(z["arm"][0]) and z["arm"][1] == off["arm"][1]


def test_an_arm_run_on_by_the_thigh_far_over_the_model_is_not_measured():
    # The same run-on right hand, labeled by a model whose arms are 80 mm short (a refinement
    # frame after the first: the left arm measures 80 over it, the right 130 or more). With
    # the right thigh swung forward by the hand the right arm is dropped and the left kept;
    # from the true pose (the hand 240 mm clear of the thighs) both are measured.
    d, grid, lab, true_state = _walk_with_right_hand_run_on()
    arm = d["upper_arm_l"]["length"] + d["lower_arm_l"]["length"]
    short = {k: dict(v) for k, v in d.items()}
    for side in "lr":
        short[f"upper_arm_{side}"]["length"] -= 40.0
        short[f"lower_arm_{side}"]["length"] -= 40.0
    model = BodyModel(short)
    longer = AcquisitionParams().arm_thigh_longer
    assert 80.0 < longer < 130.0
    by_thigh = true_state.copy()
    by_thigh[7 + np.array([11, 13])] = (0.7, 0.67)  # the right hip flexed and turned out
    lab.state = by_thigh
    off = limb_measurements(grid, lab, model, np.deg2rad(30.0))
    assert off["arm"][0] == pytest.approx(arm, abs=25.0)
    assert off["arm"][1] > arm - 80.0 + longer
    on = limb_measurements(grid, lab, model, np.deg2rad(30.0), arm_thigh_longer=longer)
    assert on["arm"][0] == off["arm"][0] and np.isnan(on["arm"][1])
    assert on["calf"] == off["calf"]
    # after arm_side_shorter: the shorter side stands for both and is kept
    both = limb_measurements(
        grid, lab, model, np.deg2rad(30.0), arm_side_shorter=40.0, arm_thigh_longer=longer
    )
    assert both["arm"] == (off["arm"][0], off["arm"][0])
    # a model as long as the arms: within it
    z = limb_measurements(grid, lab, BodyModel(d), np.deg2rad(30.0), arm_thigh_longer=longer)
    assert np.isfinite(z["arm"]).all()
    lab.state = true_state
    z = limb_measurements(grid, lab, model, np.deg2rad(30.0), arm_thigh_longer=longer)
    assert np.isfinite(z["arm"]).all() and z["arm"][1] > arm - 80.0 + longer


def test_arm_measurement_keys_reach_the_acquirer():
    from voxmocap.config import default_config, load_config
    from voxmocap.tracker import Tracker

    assert default_config().acquisition.arm_shoulder_gap == AcquisitionParams().arm_shoulder_gap
    off = {"acquisition": {"arm_raised_angle": 180.0, "arm_shoulder_gap": 0.0}}
    cfg = load_config(overrides=off)
    p = Tracker._acquisition_params(SimpleNamespace(config=cfg, _labeling=None))
    assert p.arm_raised_angle == pytest.approx(np.pi)
    assert p.arm_shoulder_gap == 0.0
    assert default_config().acquisition.arm_side_shorter == AcquisitionParams().arm_side_shorter
    on = {"acquisition": {"arm_raised_angle": 100.0, "arm_min_sigma": 150.0}}
    p = Tracker._acquisition_params(
        SimpleNamespace(config=load_config(overrides=on), _labeling=None)
    )
    assert p.arm_raised_angle == pytest.approx(np.deg2rad(100.0))
    assert p.arm_min_sigma == 150.0
    off = {"acquisition": {"arm_side_shorter": 0.0}}
    p = Tracker._acquisition_params(
        SimpleNamespace(config=load_config(overrides=off), _labeling=None)
    )
    assert p.arm_side_shorter == 0.0
    assert default_config().acquisition.arm_thigh_longer == AcquisitionParams().arm_thigh_longer
    p = Tracker._acquisition_params(
        SimpleNamespace(
            config=load_config(overrides={"acquisition": {"arm_thigh_longer": 0.0}}),
            _labeling=None,
        )
    )
    assert p.arm_thigh_longer == 0.0


def test_arm_min_sigma_weighs_the_arm_measurements_against_the_proportions():
    # Three frames' arms 110 mm longer than the height's proportions predict (the CMU walk's
    # lower-arm labels that took in thigh voxels, seed 3): with the default floor the
    # network follows them; with arm_min_sigma the proportions keep most of their say.
    from voxmocap.acquisition import Acquirer

    def acquired(sigma):
        acq = Acquirer(AcquisitionParams(arm_min_sigma=sigma))
        acq.network.set_height(1250.0)
        expected = acq.network.expected()["arm"]
        used = acq._accumulate("arm", [expected + 105.0, expected + 110.0, expected + 115.0])
        assert used[1] == pytest.approx(max(25.0, sigma))
        lengths = acq.network.update(*acq._network_evidence(("height",))).lengths
        return lengths["upper_arm"] + lengths["lower_arm"] - expected

    follow, weighed = acquired(0.0), acquired(150.0)
    assert follow > 80.0
    assert weighed < 0.7 * follow
    # Other measurements keep their floor.
    acq = Acquirer(AcquisitionParams(arm_min_sigma=150.0))
    assert acq._accumulate("calf", [400.0, 401.0, 402.0])[1] == pytest.approx(25.0)


def test_calves_measured_tracking_after_an_acquisition_without_bent_knees():
    # A squat from standing: the acquisition sees straight knees only, so its calf comes
    # from the proportions; the tracked frames going down (true labels of exact voxels)
    # measure the calves (calf_frames), and the thigh and calf take the network's new
    # lengths while the arms and the torso keep theirs. (Here, knees bent 40-50 degrees,
    # the calves measured 517-521 mm for 498: the proportions had given 506.)
    from voxmocap.acquisition import Acquirer

    sm = synth.SubjectModel("adult_male")
    mo = synth.make_motion("squat", sm, fps=10.0, frames=30, seed=0)
    params = AcquisitionParams()
    assert params.calf_frames == 3
    acq = Acquirer(params)
    assert not acq.refines_calf
    f = 0
    while not acq.done:
        acq.process(_squat_voxels(sm, mo, f)[0])
        f += 1
    assert acq.refines_calf and not acq._measured.get("calf")
    before = {k: v["length"] for k, v in acq.dims.items()}
    lengths = None
    while lengths is None and f < 30:
        voxels, labels = _squat_voxels(sm, mo, f)
        lab = SimpleNamespace(labels=labels, points=mo.points[f], valid=np.ones(23, bool))
        lengths = acq.calf_update(voxels, lab)
        f += 1
    assert lengths is not None and not acq.refines_calf
    assert acq.calf_update(voxels, lab) is None  # done
    d = sm.dimensions
    assert lengths["calf"] == pytest.approx(d["calf_l"]["length"], abs=25.0)
    for k in ("calf_l", "calf_r", "thigh_l"):
        assert acq.dims[k]["length"] == pytest.approx(lengths[k[:-2]])
    for k in ("torso", "upper_arm_l", "lower_arm_r"):
        assert acq.dims[k]["length"] == pytest.approx(before[k])
    # Off (calf_frames 0): nothing to do after the same acquisition.
    acq = Acquirer(AcquisitionParams(calf_frames=0))
    f = 0
    while not acq.done:
        acq.process(_squat_voxels(sm, mo, f)[0])
        f += 1
    assert not acq.refines_calf


def test_weak_calf_is_a_knee_bent_less_than_calf_frame_bend():
    # The acquisition's calf from a knee whose axes meet at 30 degrees (the forearm's tilted
    # thigh line, 557 mm for 500) is weak: tracked frames with knees bent 40 replace it.
    from voxmocap.acquisition import _weak_calf

    params = AcquisitionParams()
    grid, lab = _bent_leg(30.0, arm=70.0)
    z = limb_measurements(grid, lab, None, params.split_min_bend)
    assert np.isfinite(z["calf"][0]) and _weak_calf(grid, lab, None, params, z)
    assert not _weak_calf(grid, lab, None, AcquisitionParams(calf_frames=0), z)
    grid, lab = _bent_leg(60.0, arm=70.0)
    z = limb_measurements(grid, lab, None, params.split_min_bend)
    assert np.isfinite(z["calf"][0]) and not _weak_calf(grid, lab, None, params, z)


def _acquire_short_height(params, sm, mo, short=50.0):
    """The Sec. 7 loop on exact voxels of ``mo`` until acquired, then the Height node set
    ``short`` mm lower and the lengths refined with it (as the acquisition's poses left the
    CMU walk's, seeds 4-5: 19-43 mm short): (acquirer, the next frame)."""
    from voxmocap.acquisition import Acquirer, _dims_with_lengths

    acq = Acquirer(params)
    f = 0
    while not acq.process(_squat_voxels(sm, mo, f)[0]).done:
        f += 1
    acq.network.set_height(acq.network.height - short)
    measured, sigmas = acq._network_evidence(("height",))
    for _ in range(15):
        if acq.network.update(measured, sigmas).converged:
            break
    acq.dims = _dims_with_lengths(acq.dims, acq.network.lengths)
    return acq, f + 1


def test_tracked_heights_raise_the_torso_and_legs_of_a_height_node_measured_short():
    # track_height_frames: the first tracking frames' heights, each raised by the tracked
    # pose's shortening (a walk's stride and bent knees), refine the torso and legs of an
    # acquisition whose Height node was short; the arms stay.
    from voxmocap.labeling import label_voxels

    sm = synth.SubjectModel("adult_male")
    mo = synth.make_motion("walk", sm, fps=10.0, frames=30, seed=2)
    d = sm.dimensions
    truth = d["torso"]["length"] + d["thigh_l"]["length"] + d["calf_l"]["length"]
    results = {}
    for n in (0, 6):
        acq, f0 = _acquire_short_height(AcquisitionParams(track_height_frames=n), sm, mo)
        before = dict(acq.network.lengths)
        assert before["torso"] + before["thigh"] + before["calf"] < truth - 15.0
        assert acq.refines_height == (n > 0)
        model = BodyModel(acq.dims)
        out = None
        for f in range(f0, f0 + 6):
            voxels, _ = _squat_voxels(sm, mo, f)
            lab = label_voxels(make_grid(voxels), model, mo.states[f])
            assert lab.ok
            out = acq.height_update(voxels, lab, model, mo.states[f]) or out
        assert not acq.refines_height
        results[n] = (before, out, dict(acq.network.lengths))
    before, out, after = results[0]
    assert out is None and after == before  # off: nothing changes
    before, out, after = results[6]
    assert out is not None and set(out) == {"torso", "thigh", "calf"}
    assert after["torso"] + after["thigh"] + after["calf"] == pytest.approx(truth, abs=25.0)
    for k in ("torso", "thigh"):
        assert after[k] > before[k] + 5.0
    assert after["calf"] > before["calf"]
    for k in ("upper_arm", "lower_arm"):
        assert after[k] == before[k]
    # Only a raise: the acquisition's poses under-correct (their fits of a short model
    # straighten); a tracked median below the node is left alone.
    acq, f0 = _acquire_short_height(AcquisitionParams(track_height_frames=6), sm, mo, -50.0)
    before = dict(acq.network.lengths)
    model = BodyModel(acq.dims)
    for f in range(f0, f0 + 6):
        voxels, _ = _squat_voxels(sm, mo, f)
        lab = label_voxels(make_grid(voxels), model, mo.states[f])
        assert acq.height_update(voxels, lab, model, mo.states[f]) is None
    assert not acq.refines_height and acq.network.lengths == before


def test_the_tracker_takes_the_tracked_heights_torso_and_legs_and_keeps_its_arms(tmp_path):
    # Tracker._refine_height (acquisition.track_height_frames): the torso and legs of the
    # refinement replace the tracked model's, whose arms (perhaps measured again while
    # tracking, _refine_arms) stay; the filter keeps its state.
    from voxmocap.config import default_config
    from voxmocap.labeling import label_voxels
    from voxmocap.sequence import Sequence
    from voxmocap.tracker import FrameResult, Tracker

    synth.make_sequence(tmp_path / "seq", motion="walk", frames=1, noise="none")
    cams = Sequence(tmp_path / "seq").cameras
    config = default_config().replace(acquisition={"track_height_frames": 4})
    tracker = Tracker(cams, config)
    params = tracker._acquisition_params()
    assert params.track_height_frames == 4 and params.track_height_gain == 15.0
    assert Tracker(cams)._acquisition_params().track_height_frames == 10
    sm = synth.SubjectModel("adult_male")
    mo = synth.make_motion("walk", sm, fps=10.0, frames=30, seed=2)
    acq, f0 = _acquire_short_height(params, sm, mo)
    dims = acq.dims
    for s in "lr":
        dims[f"upper_arm_{s}"]["length"] += 40.0  # the arms measured again while tracking
    tracker.model = BodyModel(dims)
    tracker._filter = tracker._new_filter(tracker.model)
    tracker._filter.reset(mo.states[f0])
    tracker._height_refiner = acq
    for f in range(f0, f0 + 4):
        voxels, _ = _squat_voxels(sm, mo, f)
        grid = make_grid(voxels)
        lab = label_voxels(grid, tracker.model, mo.states[f])
        tracker._refine_height(voxels, lab, FrameResult(f, "tracking", state=mo.states[f]))
    assert tracker._height_refiner is None
    new = tracker.model.dimensions
    for part in ("torso", "thigh_l", "thigh_r", "calf_l", "calf_r"):
        key = part.split("_")[0] if part != "torso" else "torso"
        assert new[part]["length"] == pytest.approx(acq.network.lengths[key])
    assert new["torso"]["length"] > dims["torso"]["length"] + 5.0
    for part in ("upper_arm_l", "upper_arm_r", "lower_arm_l"):
        assert new[part]["length"] == pytest.approx(dims[part]["length"])


@pytest.mark.parametrize("frames", [0, 1])
def test_a_crouched_start_uses_its_first_standing_frame(frames):
    # acquisition.crouch_standing_frames: acquired in a deep squat (seed 4, exact voxels, the
    # crouch seen), the legs are short until the standing height refines them; that waited
    # for 3 standing frames (0: standing_frames), 2 frames of short legs after the person
    # stood (squat seed 4: knees 56 and 82 mm off). With 1, the first standing frame's
    # height is used at once.
    from voxmocap.acquisition import Acquirer

    sm = synth.SubjectModel("adult_male")
    mo = synth.make_motion("squat", sm, fps=10.0, frames=16, seed=4)
    acq = Acquirer(AcquisitionParams(crouch_standing_frames=frames))
    steps, done = [], False
    for f in range(16):
        voxels, labels = _squat_voxels(sm, mo, f)
        if not done:
            done = acq.process(voxels).done
            continue
        legs = np.abs(mo.states[f][7 + np.array([10, 11, 14, 15])])
        if legs.max() < np.deg2rad(12.0):
            steps.append(acq.standing_update(voxels, labels) is not None)
    assert done and acq._crouched_start and len(steps) >= 3
    assert steps[:3] == ([True, True, True] if frames == 1 else [False, False, True])
