"""The head search's prior near a prediction (labeling.find_head): the one-sided distance
along the predicted torso axis and the highest-of-the-near-best rule (a prediction that lags
a jump sits between the head above it and shoulder crusts beside it)."""

import numpy as np
import pytest

from voxmocap.config import default_config
from voxmocap.labeling import find_head, make_grid

VS = 25.0
R_HEAD = 100.0  # mm, the balls' radius; crust at the same radius


def _balls(*centers_mm):
    """Voxel indices of separate solid balls of radius R_HEAD at the given centres (mm)."""
    n = int(R_HEAD / VS)
    g = np.stack(np.meshgrid(*[np.arange(-n, n + 1)] * 3, indexing="ij"), -1).reshape(-1, 3)
    ball = g[np.linalg.norm(g, axis=1) * VS <= R_HEAD]
    idx = np.vstack([ball + np.round(np.asarray(c) / VS).astype(int) for c in centers_mm])
    return make_grid((idx.astype(np.int32), np.zeros(3), VS))


def _search(grid, pred, up=(0.0, 0.0, 1.0), **kw):
    labels = np.full(len(grid), -1, np.int32)
    res, head_c, _, ids = find_head(
        grid,
        labels,
        R_HEAD,
        R_HEAD + 12.5,
        np.asarray(pred, float),
        350.0,
        18.75,
        0.5,
        np.asarray(up, float),
        **kw,
    )
    assert res.found and len(ids) > 0
    return np.asarray(res.center)


HEAD, SHOULDER, CHEST = (0.0, 0.0, 1700.0), (0.0, 200.0, 1450.0), (0.0, 0.0, 1200.0)


def test_a_head_above_a_lagging_prediction_beats_a_nearer_shoulder():
    grid = _balls(HEAD, SHOULDER)
    pred = (0.0, 0.0, 1450.0)  # 250 mm below the head, 200 mm beside the shoulder
    # All directions alike: the nearer shoulder wins (same crust score, smaller distance).
    assert np.linalg.norm(_search(grid, pred) - SHOULDER) <= VS
    # The head's distance is all along the torso axis, above the prediction: free.
    assert np.linalg.norm(_search(grid, pred, above_weight=0.0) - HEAD) <= VS
    # The same geometry with the torso upside down: the "head" ball is below the prediction
    # along the axis and pays its distance again.
    assert np.linalg.norm(_search(grid, pred, up=(0, 0, -1), above_weight=0.0) - SHOULDER) <= VS


def test_below_the_prediction_still_pays():
    pred = (0.0, 0.0, 1450.0)
    # The chest ball 250 mm below the prediction loses to the shoulder 200 mm beside it.
    grid = _balls(SHOULDER, CHEST)
    assert np.linalg.norm(_search(grid, pred, above_weight=0.0) - SHOULDER) <= VS
    # Moved 250 mm above the prediction instead, the same ball wins.
    grid = _balls(SHOULDER, HEAD)
    assert np.linalg.norm(_search(grid, pred, above_weight=0.0) - HEAD) <= VS


def test_top_margin_takes_the_highest_of_the_near_best():
    grid = _balls(HEAD, SHOULDER)
    pred = (0.0, 0.0, 1450.0)
    # With the symmetric prior the head scores 0.5 * (250² - 200²) / 350² = 0.092 less.
    assert np.linalg.norm(_search(grid, pred, top_margin=0.12) - HEAD) <= VS
    assert np.linalg.norm(_search(grid, pred, top_margin=0.05) - SHOULDER) <= VS


def test_tracker_passes_the_configured_head_prior():
    from voxmocap.synth import default_rig
    from voxmocap.tracker import Tracker

    cfg = default_config()
    assert cfg.tracking.head_prior_above == 0.0 and cfg.tracking.head_top_margin == 0.0
    t = Tracker(default_rig(2), cfg.replace(tracking={"head_top_margin": 0.1}))
    p = t._track_labeling
    assert p.head_prior_above == 0.0 and p.head_top_margin == 0.1
    # The acquisition keeps the symmetric prior.
    assert t._labeling.head_prior_above == 1.0 and t._labeling.head_top_margin == 0.0
    with pytest.raises(ValueError, match="head_prior_above"):
        default_config().replace(tracking={"head_prior_above": 2.0})


def test_with_an_arm_raised_the_tracker_takes_the_highest_of_the_near_best_heads():
    # tracking.head_top_margin_raised (0.1): with an upper arm raised beside the head, a
    # prediction lagging the jump sits between the head above it and the shoulder beside the
    # raised arm, whose crust scored best (jumping jack seeds 0 and 1: head 185-205 mm off).
    import voxmocap.synth as synth
    from voxmocap import BodyModel
    from voxmocap.synth import default_rig
    from voxmocap.tracker import Tracker

    sm = synth.SubjectModel("adult_male")
    motion = synth.make_motion("jumping_jack", sm, fps=10.0)
    down, raised = motion.states[0], motion.states[5]  # arms at the sides / overhead
    head, shoulder = (0.0, 150.0, 1700.0), (0.0, -120.0, 1450.0)
    grid = _balls(head, shoulder)
    pred = (0.0, 0.0, 1450.0)  # the head 250 mm above and 150 mm beside, the shoulder nearer
    for margin in (None, 0.1, 0.0):  # None: the default (0.1)
        cfg = default_config()
        if margin is None:
            margin = 0.1
        else:
            cfg = cfg.replace(tracking={"head_top_margin_raised": margin})
        tracker = Tracker(default_rig(2), cfg)
        tracker.model = BodyModel(sm.dimensions)
        for state, want in ((down, shoulder), (raised, head if margin > 0 else shoulder)):
            p = tracker._frame_labeling(state)
            assert p.head_top_margin == (margin if state is raised else 0.0)
            found = _search(
                grid, pred, above_weight=p.head_prior_above, top_margin=p.head_top_margin
            )
            assert np.linalg.norm(found - np.asarray(want)) <= VS, (margin, found)


def test_top_margin_passes_over_a_crust_on_a_predicted_forearm():
    # tracking.head_top_arm_distance: a hand raised over the head has a head-sized crust, the
    # highest of the near-best; one on a predicted forearm is not the head unless it scores best.
    head, hand = (0.0, 0.0, 1700.0), (0.0, 175.0, 1875.0)
    grid = _balls(head, hand)
    pred = (0.0, 0.0, 1650.0)  # the head 50 mm above; the hand 175 mm beside, free above
    forearm = np.array([[[0.0, 175.0, 1550.0], [0.0, 175.0, 1950.0]]])  # elbow, fingertips
    kw = dict(above_weight=0.0, top_margin=0.15, arm_segments=forearm)
    assert np.linalg.norm(_search(grid, pred, **kw) - np.asarray(hand)) <= VS  # off
    assert np.linalg.norm(_search(grid, pred, arm_distance=100.0, **kw) - np.asarray(head)) <= VS
    # A forearm 150 mm from the hand's centre leaves it alone.
    far = forearm + np.array([0.0, 150.0, 0.0])
    kw["arm_segments"] = far
    assert np.linalg.norm(_search(grid, pred, arm_distance=100.0, **kw) - np.asarray(hand)) <= VS
    # Without a margin the best (the head) is taken anyway.
    assert np.linalg.norm(_search(grid, pred, above_weight=0.0) - np.asarray(head)) <= VS


def test_tracker_passes_the_head_top_arm_distance():
    from voxmocap.synth import default_rig
    from voxmocap.tracker import Tracker

    assert default_config().tracking.head_top_arm_distance == 0.0
    cfg = default_config().replace(tracking={"head_top_arm_distance": 100.0})
    assert Tracker(default_rig(2), cfg)._track_labeling.head_top_arm_distance == 100.0
    assert Tracker(default_rig(2), cfg)._labeling.head_top_arm_distance == 0.0
    with pytest.raises(ValueError, match="head_top_arm_distance"):
        default_config().replace(tracking={"head_top_arm_distance": -1.0})


def test_top_margin_passes_over_a_crust_on_a_predicted_upper_arm():
    # tracking.head_top_upper_arm_distance: at the top of a jumping jack the crust on an upper
    # arm raised beside the head is as high as the head's; per segment limits (forearms 0).
    head, arm = (0.0, 0.0, 1700.0), (0.0, 250.0, 1750.0)
    grid = _balls(head, arm)
    pred = (0.0, 125.0, 1700.0)  # half way: both near-best, the arm's crust higher
    forearm = np.array([[0.0, 250.0, 1950.0], [0.0, 250.0, 2250.0]])  # elbow, fingertips
    upper = np.array([[0.0, 230.0, 1450.0], [0.0, 250.0, 1950.0]])  # shoulder, elbow
    segs = np.stack([forearm, upper])
    kw = dict(above_weight=0.0, top_margin=0.1, arm_segments=segs)
    assert np.linalg.norm(_search(grid, pred, **kw) - np.asarray(arm)) <= VS  # off
    found = _search(grid, pred, arm_distance=[0.0, 100.0], **kw)
    assert np.linalg.norm(found - np.asarray(head)) <= VS
    # The forearm's limit alone does not reach the arm's crust (200 mm from the elbow).
    assert np.linalg.norm(_search(grid, pred, arm_distance=[100.0, 0.0], **kw) - arm) <= VS
    # An upper arm 150 mm from the crust's centre leaves it alone.
    kw["arm_segments"] = segs + np.array([0.0, 150.0, 0.0])
    assert np.linalg.norm(_search(grid, pred, arm_distance=[0.0, 100.0], **kw) - arm) <= VS
    # The best is taken even on an upper arm: the prediction at the arm's crust.
    kw["arm_segments"] = segs
    found = _search(grid, (0.0, 250.0, 1750.0), arm_distance=[0.0, 100.0], **kw)
    assert np.linalg.norm(found - np.asarray(arm)) <= VS
    with pytest.raises(ValueError, match="arm_distance"):
        _search(grid, pred, arm_distance=[0.0, 100.0, 5.0], **kw)


def test_labeling_leaves_out_a_crust_on_the_predicted_raised_upper_arm():
    # label_voxels checks the candidates against the prediction's own upper arms: the exact
    # voxels of a jumping jack with the arms raised (frame 5) and a head-sized lump of hull
    # on the right upper arm, 60 mm above the head's centre (the carved hull's crust beside
    # the head at the jump's top); predicted at the true pose, highest of the near-best.
    import voxmocap.synth as synth
    from voxmocap import BodyModel
    from voxmocap.labeling import LabelingParams, label_voxels

    sm = synth.SubjectModel("adult_male")
    motion = synth.make_motion("jumping_jack", sm, fps=10.0)
    f = 5
    P = motion.points[f]
    centers, _ = synth.body_voxels(sm.primitives(motion, f), sm.surface.part)
    shoulder, elbow = P[12], P[16]
    t = (P[1][2] + 60.0 - shoulder[2]) / (elbow[2] - shoulder[2])
    assert 0.2 < t < 0.9  # on the upper arm itself
    lump = shoulder + t * (elbow - shoulder)
    balls = _balls(lump).centers
    idx = np.unique(np.round(np.vstack([centers, balls]) / VS).astype(np.int32), axis=0)
    grid = make_grid((idx, np.zeros(3), VS))
    model = BodyModel(sm.dimensions)
    heads = []
    for distance in (0.0, 100.0):
        p = LabelingParams(
            head_prior_above=0.0, head_top_margin=0.1, head_top_upper_arm_distance=distance
        )
        heads.append(label_voxels(grid, model, motion.states[f], p).points[1])
    assert np.linalg.norm(heads[0] - lump) < np.linalg.norm(heads[0] - P[1])  # off: the lump
    assert np.linalg.norm(heads[1] - P[1]) <= 40.0


def test_tracker_passes_the_head_top_upper_arm_distance():
    from voxmocap.synth import default_rig
    from voxmocap.tracker import Tracker

    assert default_config().tracking.head_top_upper_arm_distance == 100.0
    cfg = default_config().replace(tracking={"head_top_upper_arm_distance": 60.0})
    assert Tracker(default_rig(2), cfg)._track_labeling.head_top_upper_arm_distance == 60.0
    # The acquisition's labeling keeps the plain search.
    assert Tracker(default_rig(2), cfg)._labeling.head_top_upper_arm_distance == 0.0
    with pytest.raises(ValueError, match="head_top_upper_arm_distance"):
        default_config().replace(tracking={"head_top_upper_arm_distance": -1.0})
