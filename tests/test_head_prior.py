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
    for margin in (0.1, 0.0):
        cfg = default_config().replace(tracking={"head_top_margin_raised": margin})
        tracker = Tracker(default_rig(2), cfg)
        tracker.model = BodyModel(sm.dimensions)
        for state, want in ((down, shoulder), (raised, head if margin > 0 else shoulder)):
            p = tracker._frame_labeling(state)
            assert p.head_top_margin == (margin if state is raised else 0.0)
            found = _search(
                grid, pred, above_weight=p.head_prior_above, top_margin=p.head_top_margin
            )
            assert np.linalg.norm(found - np.asarray(want)) <= VS, (margin, found)
