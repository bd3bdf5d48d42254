"""Evaluation on constructed data whose answers are known."""

import json
import math

import numpy as np
import pytest

from voxmocap.cli import main
from voxmocap.evaluate import (
    angle_errors,
    body_size_errors,
    evaluate_run,
    format_report,
    joint_errors,
    precision,
)
from voxmocap.outputs import RunWriter

POINTS = [
    "torso", "head", "upper_arm_l", "upper_arm_r", "thigh_l", "thigh_r", "lower_arm_l",
    "lower_arm_r", "calf_l", "calf_r", "neck", "shoulder_l", "shoulder_r", "hip_l", "hip_r",
    "elbow_l", "elbow_r", "fingertips_l", "fingertips_r", "knee_l", "knee_r", "foot_l", "foot_r",
]  # fmt: skip
ANGLES = [f"a{i}" for i in range(1, 17)]


def _sg_by_polyfit(y, n=7, order=3):
    """Independent Savitzky-Golay: a least-squares polynomial per window (edges: the first and
    last full window evaluated at the edge samples, as scipy's mode='interp')."""
    N, w = len(y), 2 * n + 1
    out = np.empty(N)
    k = np.arange(w)
    for i in range(N):
        start = min(max(i - n, 0), N - w)
        coef = np.polyfit(k, y[start : start + w], order)
        out[i] = np.polyval(coef, i - start)
    return out


def test_precision_of_a_cubic_is_zero():
    t = np.linspace(-1, 1, 40)
    angles = np.stack([0.3 * t**3 - t**2 + 2 * t + 1] * 16, axis=1)
    result = precision(angles)
    assert result["frames"] == 40 and result["window"] == 15 and result["order"] == 3
    assert result["mean"] < 1e-9


def test_precision_matches_an_independent_least_squares_fit():
    rng = np.random.default_rng(3)
    t = np.arange(60) * 0.1
    angles = np.stack([np.sin(t * (1 + 0.1 * i)) for i in range(16)], axis=1)
    angles += rng.normal(scale=0.05, size=angles.shape)
    expected = np.stack(
        [np.abs(angles[:, i] - _sg_by_polyfit(angles[:, i])).mean() for i in range(16)]
    )
    result = precision(angles)
    np.testing.assert_allclose(list(result["per_angle"].values()), expected, rtol=1e-9)
    keep = [i for i in range(16) if i not in (6, 7)]
    assert math.isclose(result["mean_without"]["theta7,theta8"], expected[keep].mean())


def test_precision_uses_only_long_enough_valid_stretches():
    rng = np.random.default_rng(4)
    angles = rng.normal(size=(50, 16))
    valid = np.ones(50, bool)
    valid[20] = False  # splits into 20 and 29 frames
    valid[40] = False  # splits the second into 19 and 9: the 9 is too short
    result = precision(angles, valid)
    assert result["frames"] == 20 + 19
    both = [angles[:20], angles[21:40]]
    expected = np.concatenate(
        [np.abs(seg - np.stack([_sg_by_polyfit(seg[:, i]) for i in range(16)], 1)) for seg in both]
    ).mean(axis=0)
    np.testing.assert_allclose(list(result["per_angle"].values()), expected, rtol=1e-9)
    # nothing long enough
    assert math.isnan(precision(angles[:14])["mean"])
    with pytest.raises(ValueError, match="valid: expected shape"):
        precision(angles, valid[:3])


def test_joint_errors_known_offsets():
    rng = np.random.default_rng(5)
    gt = rng.normal(scale=400, size=(10, 23, 3))
    est = gt.copy()
    est[:, POINTS.index("elbow_l")] += [3.0, 4.0, 0.0]  # 5 mm
    est[:, POINTS.index("knee_r")] += [0.0, 0.0, 12.0]  # 12 mm
    est[3] = np.nan  # a frame without a pose is left out
    result = joint_errors(est, gt, POINTS)
    assert result["frames"] == 9
    assert math.isclose(result["per_joint"]["elbow_l"], 5.0)
    assert math.isclose(result["per_joint"]["knee_r"], 12.0)
    assert result["per_joint"]["head"] == 0.0
    assert math.isclose(result["mpjpe"], 17.0 / 23)
    assert math.isclose(result["groups"]["elbows"], 2.5)
    assert math.isclose(result["groups"]["knees"], 6.0)
    with pytest.raises(ValueError, match="expected equal shapes"):
        joint_errors(est[:, :5], gt, POINTS)


def test_angle_errors_wrap_and_flexion():
    gt = np.zeros((4, 16))
    est = np.zeros((4, 16))
    gt[:, 0] = np.pi - 0.01
    est[:, 0] = -np.pi + 0.01  # 0.02 rad apart across the ±π cut
    est[:, 8] = np.radians(4.0)  # θ9 left elbow
    est[:, 14] = np.radians(-6.0)  # θ15 left knee
    result = angle_errors(est, gt)
    assert math.isclose(result["per_angle"]["theta1"], math.degrees(0.02), rel_tol=1e-9)
    assert math.isclose(result["flexion"]["elbows"], 2.0)
    assert math.isclose(result["flexion"]["knees"], 3.0)


def test_body_size_errors():
    gt = {
        "torso": {"length": 600, "width": 350, "depth": 200},
        "head": {"length": 250, "radius": 100},
    }
    est = {
        "torso": {"length": 650, "width": 340, "depth": 200},
        "head": {"length": 240, "radius": 100},
    }
    result = body_size_errors(est, gt)
    assert result["per_part"]["torso"] == {"length": 50.0, "width": 10.0, "depth": 0.0}
    assert math.isclose(result["mean_length"], 30.0)
    assert math.isclose(result["mean"], 70.0 / 5)


# A crafted arm (left; the right mirrors it in y): elbow, fingertips 450 mm further along y and
# the true wrist 270 mm along and 30 mm below, a hand bent at the wrist.
_ELBOW, _TIPS, _WRIST = np.array([0.0, 300, 1000]), np.array([0.0, 750, 1000]), [0.0, 570, 970]


def _make_run(tmp_path, offset_mm=10.0, lost=(), noise_deg=0.0, wrists=False):
    """A run and a sequence whose ground truth differs from it by known amounts (``wrists``:
    with the crafted arms and ``groundtruth/wrists.csv``)."""
    rng = np.random.default_rng(6)
    n = 30
    t = np.arange(n) * 0.1
    gt_pts = rng.normal(scale=500, size=(n, 23, 3))
    if wrists:
        shift = np.arange(n)[:, None] * [20.0, 0.0, 0.0]  # the arms move from frame to frame
        mirror = np.array([1.0, -1.0, 1.0])
        for side, m in (("l", 1.0), ("r", mirror)):
            gt_pts[:, POINTS.index(f"elbow_{side}")] = _ELBOW * m + shift
            gt_pts[:, POINTS.index(f"fingertips_{side}")] = _TIPS * m + shift
    gt_state = np.zeros((n, 23))
    gt_state[:, 7:] = np.sin(t)[:, None] * np.linspace(0.2, 1.0, 16)
    seq = tmp_path / "seq"
    (seq / "groundtruth").mkdir(parents=True)
    header = "frame,time_s," + ",".join(f"{p}_{a}" for p in POINTS for a in "xyz")
    rows = [f"{k},{t[k]}," + ",".join(f"{v:.6f}" for v in gt_pts[k].ravel()) for k in range(n)]
    (seq / "groundtruth" / "joints.csv").write_text(header + "\n" + "\n".join(rows) + "\n")
    if wrists:
        w = np.stack([_WRIST + shift, _WRIST * mirror + shift], axis=1)
        header = "frame,time_s," + ",".join(f"wrist_{s}_{a}" for s in "lr" for a in "xyz")
        rows = [f"{k},{t[k]}," + ",".join(f"{v:.6f}" for v in w[k].ravel()) for k in range(n)]
        (seq / "groundtruth" / "wrists.csv").write_text(header + "\n" + "\n".join(rows) + "\n")
    header = "frame,time_s," + ",".join(
        ["t0_x", "t0_y", "t0_z", "omega0_x", "omega0_y", "omega0_z"]
        + [f"theta{i}" for i in range(17)]
    )
    rows = [f"{k},{t[k]}," + ",".join(f"{v:.9f}" for v in gt_state[k]) for k in range(n)]
    (seq / "groundtruth" / "state.csv").write_text(header + "\n" + "\n".join(rows) + "\n")
    (seq / "groundtruth" / "body.json").write_text(
        json.dumps({"height": 1750, "parts": {"thigh_l": {"length": 450, "radius": 70}}})
    )
    out = tmp_path / "out"
    est_state = gt_state.copy()
    est_state[:, 7 + 14] += np.radians(2.0)  # θ15 left knee off by 2°
    est_state[:, 7 + 8] += np.radians(noise_deg) * (-1.0) ** np.arange(n)  # θ9 jitters
    with RunWriter(out, POINTS, ANGLES) as w:
        for k in range(n):
            status = "acquiring" if k < 3 else "lost" if k in lost else "tracking"
            pts = gt_pts[k] + [offset_mm, 0, 0]
            if status == "lost":
                w.write_frame(k, t[k], status, None, None)
            else:
                w.write_frame(k, t[k], status, est_state[k], pts)
    (out / "body_model.json").write_text(
        json.dumps(
            {"format": "voxmocap.body_model", "parts": {"thigh_l": {"length": 470, "radius": 70}}}
        )
    )
    return out, seq


def test_evaluate_run_against_groundtruth(tmp_path):
    out, seq = _make_run(tmp_path, offset_mm=10.0, lost=(20,))
    report = evaluate_run(out, seq)
    fr = report["frames"]
    assert (fr["acquiring"], fr["tracking"], fr["lost"], fr["lost_after_acquisition"]) == (
        3,
        26,
        1,
        1,
    )
    assert report["joints"]["frames"] == 26
    assert math.isclose(report["joints"]["mpjpe"], 10.0, rel_tol=1e-6)
    assert math.isclose(report["angles"]["per_angle"]["theta15_a15"], 2.0, rel_tol=1e-5)
    assert math.isclose(report["angles"]["flexion"]["knees"], 1.0, rel_tol=1e-5)
    assert report["body"]["per_part"]["thigh_l"] == {"length": 20.0, "radius": 0.0}
    acc = report["acceptance"]
    assert acc["knees_mm"]["pass"] and not acc["lost_after_acquisition"]["pass"]
    assert "MPJPE" in format_report(report)


def test_wrists_on_the_lower_arm_axis_against_the_true_wrists(tmp_path):
    # The tracked wrist: 0.146 / (0.146 + 0.108) of the way from the elbow to the fingertips
    # (Drillis & Contini's forearm and hand). On the true arm that is 258.7 mm along, 11.3 mm
    # short of the true wrist and 30 mm above it (the floor); the run is off by 10 mm in x.
    out, seq = _make_run(tmp_path, offset_mm=10.0, lost=(20,), wrists=True)
    report = evaluate_run(out, seq)
    along = 0.146 / 0.254 * 450.0 - 270.0
    w = report["wrists"]
    assert w["fraction"] == pytest.approx(0.146 / 0.254)
    assert w["frames"] == 26  # tracked frames only, as the joints
    assert w["floor"] == pytest.approx(math.hypot(along, 30.0), rel=1e-6)
    assert w["per_joint"]["wrist_r"] == pytest.approx(math.hypot(10.0, along, 30.0), rel=1e-6)
    assert report["joints"]["groups"]["wrists"] == pytest.approx(w["mpjpe"])
    assert list(report["joints"]["groups"]) == ["elbows", "knees", "hands", "wrists", "feet"]
    assert report["joints"]["mpjpe"] == pytest.approx(10.0, rel=1e-6)  # the 23 points only
    # The acceptance names wrists: they replace the hands (still reported) as a criterion.
    acc = report["acceptance"]
    assert "wrists_mm" in acc and "hands_mm" not in acc and acc["wrists_mm"]["pass"]
    limbs = [k for k in acc if k.endswith("_mm")]
    assert limbs == ["elbows_mm", "knees_mm", "wrists_mm", "feet_mm"]
    text = format_report(report)
    assert "wrists (the lower arm's axis at 0.575" in text and "hands" in text
    # Without groundtruth/wrists.csv: no wrists group, no error, the hands stand in.
    (seq / "groundtruth" / "wrists.csv").unlink()
    report = evaluate_run(out, seq)
    assert "wrists" not in report and "wrists" not in report["joints"]["groups"]
    assert "hands_mm" in report["acceptance"] and "wrists_mm" not in report["acceptance"]
    assert "wrists" not in format_report(report)


def test_wrists_from_points_needs_the_elbows_and_fingertips():
    from voxmocap.evaluate import wrists_from_points

    pts = np.zeros((2, 23, 3))
    pts[:, POINTS.index("fingertips_l"), 1] = 100.0
    w = wrists_from_points(pts, POINTS, fraction=0.25)
    assert w.shape == (2, 2, 3) and w[0, 0] == pytest.approx([0.0, 25.0, 0.0])
    with pytest.raises(ValueError, match="elbow_r"):
        wrists_from_points(pts[:, :16], POINTS[:16])


def test_truth_precision_and_jitter_separate_motion_from_tracking_noise(tmp_path):
    out, seq = _make_run(tmp_path / "a")
    report = evaluate_run(out, seq)
    # tracked = truth + a constant: the same precision as the truth's, no jitter
    assert report["precision_truth"]["frames"] == report["precision"]["frames"] == 27
    assert report["precision"]["mean"] == pytest.approx(report["precision_truth"]["mean"])
    assert report["precision_truth"]["mean"] > 0.0  # a sine is not a cubic over 15 frames
    assert report["jitter"]["mean"] == pytest.approx(0.0, abs=1e-6)
    noisy = evaluate_run(*_make_run(tmp_path / "b", noise_deg=1.0))
    jitter = noisy["jitter"]["per_angle"]
    assert jitter["theta9_a9"] > 0.5 and jitter["theta10_a10"] == pytest.approx(0.0, abs=1e-6)
    assert noisy["precision_truth"]["mean"] == pytest.approx(report["precision_truth"]["mean"])
    assert "jitter" in format_report(noisy)


def test_evaluate_cli_exit_codes(tmp_path, capsys):
    out, seq = _make_run(tmp_path, offset_mm=50.0)  # 50 mm > 40 mm acceptance
    assert main(["evaluate", str(out), str(seq)]) == 0
    assert "FAIL  elbows_mm" in capsys.readouterr().out
    assert json.loads((out / "evaluation.json").read_text())["joints"]["mpjpe"] == pytest.approx(
        50.0
    )
    assert main(["evaluate", str(out), str(seq), "--check"]) == 1
    assert main(["evaluate", str(out), str(tmp_path / "nope")]) == 2
    assert "not found" in capsys.readouterr().err
    # a run without ground truth: precision only
    assert main(["evaluate", str(out), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert "joints" not in report and report["precision"]["frames"] == 27


def _bent_state(knee_deg, elbow_deg):
    from voxmocap.body import ANGLE_NAMES, make_state

    angles = np.zeros(16)
    for side in "lr":
        angles[ANGLE_NAMES.index(f"knee_flexion_{side}")] = np.radians(knee_deg)
        angles[ANGLE_NAMES.index(f"elbow_flexion_{side}")] = np.radians(elbow_deg)
        angles[ANGLE_NAMES.index(f"shoulder_abduction_{side}")] = np.radians(40)
    return make_state([0.0, 0.0, 1000.0], ([0.3, 0.2, 0.9], 0.7), angles)


def test_flexion_from_points_is_the_hinge_angle_of_the_model_and_the_synthetic_truth():
    from voxmocap import BodyModel
    from voxmocap.body import ANGLE_NAMES, POINT_NAMES
    from voxmocap.evaluate import flexion_from_points
    from voxmocap.synth.motions import make_motion
    from voxmocap.synth.studio import SubjectModel

    model = BodyModel()
    state = _bent_state(40, 60)
    fl = flexion_from_points(model.points(state)[None], POINT_NAMES)
    theta = np.degrees(np.abs(state[7:]))
    knees = [ANGLE_NAMES.index(f"knee_flexion_{s}") for s in "lr"]
    elbows = [ANGLE_NAMES.index(f"elbow_flexion_{s}") for s in "lr"]
    assert fl["knees"][0] == pytest.approx(theta[knees], abs=1e-6)
    assert fl["elbows"][0] == pytest.approx(theta[elbows], abs=1e-6)
    assert fl["knees"][0].min() > 30  # a bent knee, not the straight reference
    subject = SubjectModel("adult_male")
    run = make_motion("run", subject, frames=20)
    fl = flexion_from_points(subject.points(run), POINT_NAMES)
    theta = np.degrees(np.abs(run.states[:, 7:]))
    assert np.abs(fl["knees"] - theta[:, knees]).max() < 1e-6
    assert np.abs(fl["elbows"] - theta[:, elbows]).max() < 1e-6
    assert fl["knees"].max() > 60
    with pytest.raises(ValueError, match="points"):
        flexion_from_points(np.zeros((3, 23)), POINT_NAMES)


def test_evaluate_run_measures_flexion_from_joints_without_true_angles(tmp_path):
    out, seq = _make_run(tmp_path)
    (seq / "groundtruth" / "state.csv").unlink()
    from voxmocap import BodyModel
    from voxmocap.body import ANGLE_NAMES

    model = BodyModel()
    knee_r = 7 + ANGLE_NAMES.index("knee_flexion_r")
    est_state = _bent_state(30, 50)
    est_state[7 + ANGLE_NAMES.index("elbow_flexion_l")] += np.radians(4.0)
    gt_pts, est_pts = [], model.points(est_state)
    for k in range(30):  # the true right knee jitters ±5° about the tracked 30°
        gt_state = _bent_state(30, 50)
        gt_state[knee_r] += np.radians(5.0) * (-1) ** k
        gt_pts.append(model.points(gt_state))
    header = "frame,time_s," + ",".join(f"{p}_{a}" for p in POINTS for a in "xyz")
    rows = [f"{k},{k / 10}," + ",".join(f"{v:.6f}" for v in gt_pts[k].ravel()) for k in range(30)]
    (seq / "groundtruth" / "joints.csv").write_text(header + "\n" + "\n".join(rows) + "\n")
    with RunWriter(out, POINTS, ANGLES) as w:  # starts the files afresh
        for k in range(30):
            w.write_frame(k, k / 10, "acquiring" if k < 3 else "tracking", est_state, est_pts)
    report = evaluate_run(out, seq)
    assert "angles" not in report
    assert report["flexion_from_joints"]["elbows"] == pytest.approx(2.0, abs=1e-3)  # (4 + 0) / 2
    assert report["flexion_from_joints"]["knees"] == pytest.approx(2.5, abs=1e-3)  # (0 + 5) / 2
    assert report["acceptance"]["elbows_flexion_deg"]["pass"]
    # the tracked angles are constant (zero deviation from a cubic), the true ones are not
    assert report["precision_flexion"]["tracked"] == pytest.approx(0.0, abs=1e-6)
    assert report["precision_flexion"]["truth"] > 0.5
    assert "flexion error from the joints" in format_report(report)
