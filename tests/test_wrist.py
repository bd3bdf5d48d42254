"""The wrists measured from the voxels (voxmocap.wrist): the fit, its fall-backs, the files a
run writes (and --resume), and evaluate scoring them."""

import json

import numpy as np
import pytest

from voxmocap.evaluate import WRIST_FRACTION, evaluate_run, format_report
from voxmocap.outputs import RunWriter, read_csv, read_joints
from voxmocap.wrist import WristParams, fit_wrist

VS = 25.0
LENGTH, RADIUS = 460.0, 35.0
LF = WRIST_FRACTION * LENGTH


def _unit(v):
    return np.asarray(v, float) / np.linalg.norm(v)


def _cylinder(a, b, radius, step=VS):
    """Voxel centres on a grid inside the capsule from a to b (what a carve keeps of it)."""
    lo = np.minimum(a, b) - radius - step
    hi = np.maximum(a, b) + radius + step
    g = np.stack(np.meshgrid(*(np.arange(lo[k], hi[k], step) for k in range(3)), indexing="ij"))
    p = g.reshape(3, -1).T
    ab = b - a
    t = np.clip((p - a) @ ab / (ab @ ab), 0, 1)
    return p[np.linalg.norm(p - (a + t[:, None] * ab), axis=1) <= radius]


def _arm(bend_deg, elbow=(0.0, 0.0, 1000.0)):
    """Voxels of a forearm hanging down (along -z) from the elbow and a hand bent forward by
    ``bend_deg`` at the wrist; the true wrist; and the fingertips of the straight one-segment
    lower arm fitted through all of them (the model's axis pulled toward the hand)."""
    elbow = np.asarray(elbow)
    down = np.array([0.0, 0.0, -1.0])
    wrist = elbow + LF * down
    b = np.radians(bend_deg)
    hand_dir = np.array([np.sin(b), 0.0, -np.cos(b)])
    tips = wrist + (LENGTH - LF) * hand_dir
    pts = np.concatenate([_cylinder(elbow, wrist, RADIUS), _cylinder(wrist, tips, 0.7 * RADIUS)])
    axis = _unit(pts.mean(axis=0) - elbow)
    return pts, wrist, elbow + LENGTH * axis


def test_fit_finds_the_bent_hands_wrist_where_the_rule_cannot():
    pts, wrist, model_tips = _arm(60.0)
    elbow = np.array([0.0, 0.0, 1000.0])
    rule = elbow + WRIST_FRACTION * (model_tips - elbow)
    assert np.linalg.norm(rule - wrist) > 30.0  # the straight model is pulled off the forearm
    fit = fit_wrist(elbow, model_tips, LENGTH, RADIUS, pts, VS)
    assert fit.source == 2 and fit.bend > 45.0
    assert np.linalg.norm(fit.point - wrist) < 6.0
    # the forearm's axis: the elbow flexion from (shoulder, elbow, wrist) follows it
    fore = _unit(fit.point - elbow)
    assert np.degrees(np.arccos(fore @ [0, 0, -1.0])) < 3.0


def test_fit_falls_back_to_the_model_on_a_straight_hand_and_a_thin_forearm():
    pts, wrist, tips = _arm(0.0)
    elbow = np.array([0.0, 0.0, 1000.0])
    rule = elbow + WRIST_FRACTION * (tips - elbow)
    fit = fit_wrist(elbow, tips, LENGTH, RADIUS, pts, VS)
    assert fit.source == 1 and fit.bend < 15.0
    np.testing.assert_allclose(fit.point, rule)
    # stray voxels beside the straight hand (another part's, labeled the lower arm's) measure
    # a bend of about 29°, but the chain explains hardly more voxels than the model: kept
    stray = np.concatenate([pts, _cylinder(wrist + [90.0, 0, -60], wrist + [90.0, 0, -100], 25)])
    assert fit_wrist(elbow, tips, LENGTH, RADIUS, stray, VS, WristParams(min_gain=0.0)).source == 2
    fit = fit_wrist(elbow, tips, LENGTH, RADIUS, stray, VS)
    assert fit.source == 1 and fit.bend > 20.0
    np.testing.assert_allclose(fit.point, rule)
    # a bent arm whose forearm the carve kept a tenth of: too thin to measure, the rule
    pts, wrist, tips = _arm(45.0)
    near = np.linalg.norm(pts - elbow, axis=1) < LF
    keep = ~near | (np.arange(len(pts)) % 10 == 0)
    fit = fit_wrist(elbow, tips, LENGTH, RADIUS, pts[keep], VS)
    assert fit.source == 0 and np.isnan(fit.bend)
    np.testing.assert_allclose(fit.point, elbow + WRIST_FRACTION * (tips - elbow))
    # the threshold is the key: with min_evidence 0 the thin forearm is measured
    fit = fit_wrist(elbow, tips, LENGTH, RADIUS, pts[keep], VS, WristParams(min_evidence=0.0))
    assert fit.source != 0
    # no voxels at all
    assert fit_wrist(elbow, tips, LENGTH, RADIUS, np.zeros((0, 3)), VS).source == 0


def test_run_writes_the_wrists_and_resumes_to_the_same_files(tmp_path):
    from voxmocap.config import default_config
    from voxmocap.evaluate import wrists_from_points
    from voxmocap.runner import run_sequence
    from voxmocap.synth import make_sequence

    seq = make_sequence(tmp_path / "walk", motion="walk", frames=8, size=(320, 240), noise="mild")
    cfg = default_config().replace(output={"plots": False, "overlay": False, "bvh": False})
    full = tmp_path / "full"
    run_sequence(seq, full, cfg, progress=False)
    table, names, wrists = read_joints(full / "wrists.csv")
    assert names == ["wrist_l", "wrist_r"] and list(table.frame) == list(range(8))
    header = (seq / "groundtruth" / "wrists.csv").read_text().split("\n")[0]
    assert (full / "wrists.csv").read_text().split("\n")[0] == header
    fit = read_csv(full / "wrist_fit.csv")
    assert fit.columns == ["source_l", "source_r", "bend_l_deg", "bend_r_deg"]
    sources = fit.values[:, :2]
    assert sources.shape == (8, 2) and set(sources.ravel()) <= {0.0, 1.0, 2.0}
    # a wrist on the model (not a measured bend) is the rule on the smoothed joints: the
    # filter's wrists carried to the smoothed pose in the lower arm's frame
    _, jn, joints = read_joints(full / "joints.csv")
    rule = wrists_from_points(joints, jn)
    on_model = sources < 2
    assert on_model.any()
    np.testing.assert_allclose(wrists[on_model], rule[on_model], atol=1e-3)
    assert (full / "wrists_filtered.csv").is_file()

    def stop_at_frame_5(result):
        if result.frame == 5:
            raise KeyboardInterrupt

    cut = tmp_path / "cut"
    with pytest.raises(KeyboardInterrupt):
        run_sequence(seq, cut, cfg, progress=False, on_frame=stop_at_frame_5)
    assert json.loads((cut / "run_state.json").read_text())["done"] == 6
    with open(cut / "wrists_filtered.csv", "a") as f:
        f.write("6,0.6,12.5")  # a half-written row, as a kill mid-write leaves
    run_sequence(seq, cut, cfg, progress=False, resume=True)
    for name in ("wrists_filtered.csv", "wrist_fit.csv"):
        assert (cut / name).read_text() == (full / name).read_text(), name
    np.testing.assert_allclose(read_joints(cut / "wrists.csv")[2], wrists, atol=1e-6)
    # without the smoother: the per-frame wrists are wrists.csv itself, the filter's poses'
    raw = cfg.replace(smooth={"enabled": False})
    run_sequence(seq, cut, raw, progress=False, overwrite=True)
    assert not (cut / "wrists_filtered.csv").exists()
    assert (cut / "wrists.csv").read_text() == (full / "wrists_filtered.csv").read_text()
    # [wrist] off: no wrist files, and an earlier run's are not left behind for evaluate
    off = cfg.replace(wrist={"enabled": False})
    run_sequence(seq, full, off, progress=False, overwrite=True)
    assert not any((full / n).exists() for n in ("wrists.csv", "wrist_fit.csv"))


def _arm_points(elbow_l, wrist_l, tips_l):
    """23 Table 2 points with the left arm's elbow, lower-arm centroid and fingertips set."""
    from voxmocap.body import POINT_NAMES

    rng = np.random.default_rng(3)
    pts = rng.normal(scale=400, size=(23, 3))
    pts[POINT_NAMES.index("shoulder_l")] = [0.0, 0.0, 1300.0]
    pts[POINT_NAMES.index("elbow_l")] = elbow_l
    pts[POINT_NAMES.index("fingertips_l")] = tips_l
    pts[POINT_NAMES.index("lower_arm_l")] = 0.5 * (elbow_l + tips_l)
    pts[POINT_NAMES.index("shoulder_r")] = [0.0, -300.0, 1300.0]
    pts[POINT_NAMES.index("elbow_r")] = [0.0, -300.0, 1000.0]
    pts[POINT_NAMES.index("fingertips_r")] = [0.0, -300.0, 540.0]
    pts[POINT_NAMES.index("lower_arm_r")] = [0.0, -300.0, 770.0]
    return pts


def test_evaluate_scores_the_runs_own_wrists_and_the_forearms_flexion(tmp_path):
    from voxmocap.body import POINT_NAMES

    elbow = np.array([0.0, 0.0, 1000.0])
    true_wrist = elbow + [0.0, 0.0, -LF]  # the forearm hangs straight down
    true_tips = true_wrist + (LENGTH - LF) * _unit([1.0, 0.0, -1.0])  # the hand bent 45°
    # the run: the elbow exact, its straight lower arm pulled toward the hand
    run_tips = elbow + LENGTH * _unit(0.5 * (true_wrist + true_tips) - elbow)
    n = 12
    gt = np.stack([_arm_points(elbow, true_wrist, true_tips)] * n)
    gt[:, POINT_NAMES.index("lower_arm_l")] = 0.5 * (elbow + true_wrist)  # on the forearm
    est = gt.copy()
    est[:, POINT_NAMES.index("fingertips_l")] = run_tips
    est[:, POINT_NAMES.index("lower_arm_l")] = 0.5 * (elbow + run_tips)
    seq = tmp_path / "seq"
    (seq / "groundtruth").mkdir(parents=True)
    head = "frame,time_s,"
    cols = ",".join(f"{p}_{a}" for p in POINT_NAMES for a in "xyz")
    rows = [f"{k},{k / 10}," + ",".join(f"{v:.6f}" for v in gt[k].ravel()) for k in range(n)]
    (seq / "groundtruth" / "joints.csv").write_text(head + cols + "\n" + "\n".join(rows) + "\n")
    gt_w = np.stack([true_wrist, gt[0, POINT_NAMES.index("elbow_r")] + [0, 0, -LF]])
    wcols = ",".join(f"wrist_{s}_{a}" for s in "lr" for a in "xyz")
    rows = [f"{k},{k / 10}," + ",".join(f"{v:.6f}" for v in gt_w.ravel()) for k in range(n)]
    (seq / "groundtruth" / "wrists.csv").write_text(head + wcols + "\n" + "\n".join(rows) + "\n")
    out = tmp_path / "out"
    with RunWriter(out) as w:
        for k in range(n):
            w.write_frame(k, k / 10, "acquiring" if k < 2 else "tracking", np.zeros(23), est[k])
    rule = evaluate_run(out, seq)
    assert rule["wrists"]["source"] == "rule" and rule["flexion_elbow_axis"] == "lower_arm"
    assert rule["wrists"]["per_joint"]["wrist_l"] > 30.0
    assert rule["flexion_from_joints"]["elbows"] > 5.0  # the left forearm ~22° off
    # the run's measured wrists: 5 mm off the true ones
    run_w = gt_w + [5.0, 0.0, 0.0]
    rows = [f"{k},{k / 10}," + ",".join(f"{v:.4f}" for v in run_w.ravel()) for k in range(n)]
    (out / "wrists.csv").write_text(head + wcols + "\n" + "\n".join(rows) + "\n")
    report = evaluate_run(out, seq)
    assert report["wrists"]["source"] == "run"
    assert report["wrists"]["mpjpe"] == pytest.approx(5.0, abs=1e-3)
    assert report["joints"]["groups"]["wrists"] == pytest.approx(5.0, abs=1e-3)
    assert report["flexion_elbow_axis"] == "forearm"
    # both wrists 5 mm across their forearms: atan(5 / 264) on each elbow
    expected = np.degrees(np.arctan(5.0 / LF))
    assert report["flexion_from_joints"]["elbows"] == pytest.approx(expected, abs=1e-3)
    assert "measured from the voxels" in format_report(report)
    # with true angles (state.csv) the elbows' flexion stays θ9 / θ10: no joints flexion
    state = "frame,time_s," + ",".join(f"s{i}" for i in range(23))
    rows = [f"{k},{k / 10}," + ",".join(["0"] * 23) for k in range(n)]
    (seq / "groundtruth" / "state.csv").write_text(state + "\n" + "\n".join(rows) + "\n")
    report = evaluate_run(out, seq)
    assert "flexion_from_joints" not in report and report["wrists"]["source"] == "run"


def test_the_streaming_tracker_gives_the_runs_wrists(tmp_path):
    # Tracker.wrists: what a live loop gets for a frame is what `voxmocap run` writes into
    # wrists.csv (without the smoother) for it; NaN-free on tracked frames, the rule on the
    # acquisition's frames (no labels), and a measured wrist differs from the rule
    from voxmocap import Tracker
    from voxmocap.body import PART_NAMES, POINT_NAMES
    from voxmocap.config import default_config
    from voxmocap.evaluate import wrists_from_points
    from voxmocap.runner import run_sequence
    from voxmocap.sequence import Sequence
    from voxmocap.synth import make_sequence

    path = make_sequence(tmp_path / "walk", motion="walk", frames=6, size=(320, 240), noise="mild")
    cfg = default_config().replace(
        output={"plots": False, "overlay": False, "bvh": False}, smooth={"enabled": False}
    )
    run_sequence(path, tmp_path / "out", cfg, progress=False)
    _, _, written = read_joints(tmp_path / "out" / "wrists.csv")
    seq = Sequence(path)
    tracker = Tracker(seq.cameras, cfg, volume=seq.volume)
    tracked = 0
    for i in range(seq.n_frames):
        r = tracker.process(seq.masks(i), frame=i)
        live = tracker.wrists(r)
        np.testing.assert_allclose(live, written[i], atol=1e-3)
        if r.status == "tracking":
            tracked += 1
            assert np.isfinite(live).all()
    assert tracked >= 2
    # with a hand bent in the frame's voxels, the tracker's wrist is the measured one
    elbow = r.joint("elbow_l")
    tips = r.joint("fingertips_l")
    length = float(tracker.model.dimensions_view["lower_arm_l"]["length"])
    down = (tips - elbow) / np.linalg.norm(tips - elbow)
    side = np.cross(down, [0.0, 0.0, 1.0])
    side = side / np.linalg.norm(side) if np.linalg.norm(side) > 0 else np.array([1.0, 0, 0])
    # the forearm 20° off the model's straight lower arm, the hand bent 70° the other way
    forearm = np.cos(np.radians(20)) * down - np.sin(np.radians(20)) * side
    wrist = elbow + WRIST_FRACTION * length * forearm
    hand_dir = np.cos(np.radians(50)) * down + np.sin(np.radians(50)) * side
    hand = wrist + (1 - WRIST_FRACTION) * length * hand_dir
    arm = np.vstack([_cylinder(elbow, wrist, 35.0), _cylinder(wrist, hand, 30.0)])
    keep = r.labels.labels != PART_NAMES.index("lower_arm_l")
    centers = np.vstack([r.voxels.centers[keep], arm])
    labels = np.concatenate(
        [r.labels.labels[keep], np.full(len(arm), PART_NAMES.index("lower_arm_l"))]
    )
    bent = type(r)(
        frame=r.frame,
        status=r.status,
        state=r.state,
        joints=r.joints,
        labels=type("L", (), {"labels": labels})(),
        voxels=type("V", (), {"centers": centers, "voxel_size": r.voxels.voxel_size})(),
    )
    measured = tracker.wrists(bent)[0]
    rule = wrists_from_points(r.joints[None], POINT_NAMES)[0][0]
    assert np.linalg.norm(rule - wrist) > 60.0, np.linalg.norm(rule - wrist)
    assert np.linalg.norm(measured - wrist) < 30.0, np.linalg.norm(measured - wrist)
