"""Limb search against the voxels of a posed studio subject (exact body voxels, 25 mm)."""

import numpy as np
import pytest

import voxmocap.synth as synth
from voxmocap import BodyModel
from voxmocap.limb_search import (
    LIMB_ANGLES,
    LimbSearchParams,
    VoxelEvidence,
    limb_score,
    search_limb,
)


@pytest.fixture(scope="module")
def posed():
    sm = synth.SubjectModel("adult_male")
    motion = synth.make_motion("turn", sm, fps=10.0)
    f = 3
    centers, _ = synth.body_voxels(sm.primitives(motion, f), sm.surface.part)
    idx = np.round(centers / 25.0).astype(np.int64)  # body voxel centres: multiples of 25 mm
    model = BodyModel(sm.dimensions)
    return VoxelEvidence(idx, np.zeros(3), 25.0), model, motion.states[f], motion.points[f]


@pytest.mark.parametrize("limb", sorted(LIMB_ANGLES))
def test_a_limb_put_in_the_wrong_place_is_found_again(posed, limb):
    evidence, model, truth, points = posed
    _, _, _, middle, end, up, lo = LIMB_ANGLES[limb]
    idx = 7 + np.array(up + lo)
    wrong = truth.copy()
    # the limb swung far from where it is: arms down at the side turned in, legs forward
    wrong[idx] = np.clip(truth[idx] + np.deg2rad(60.0), model.lower[idx - 7], model.upper[idx - 7])
    before = np.linalg.norm(model.points(wrong)[[middle, end]] - points[[middle, end]], axis=1)
    assert before.max() > 150.0
    found, score, start = search_limb(evidence, model, wrong, limb)
    after = np.linalg.norm(model.points(found)[[middle, end]] - points[[middle, end]], axis=1)
    assert score > start
    assert after.max() < 80.0, (before, after)
    # everything but the limb's own angles is kept
    keep = np.setdiff1d(np.arange(23), idx)
    np.testing.assert_array_equal(found[keep], wrong[keep])
    # the true pose scores at least about as well as what the search found
    assert limb_score(evidence, model, truth, limb) > score - 40.0


def test_the_true_limb_is_kept(posed):
    evidence, model, truth, points = posed
    for limb in LIMB_ANGLES:
        found, score, start = search_limb(evidence, model, truth, limb)
        _, _, _, middle, end, _, _ = LIMB_ANGLES[limb]
        moved = np.linalg.norm(model.points(found)[[middle, end]] - points[[middle, end]], axis=1)
        assert moved.max() < 80.0, (limb, moved)


def test_the_evidence_takes_the_voxel_sets_origin(posed):
    # origin is the centre of voxel (0, 0, 0), as for VoxelSet and the labeling's grid
    from types import SimpleNamespace

    from voxmocap.labeling import make_grid

    evidence, model, truth, _ = posed
    idx = np.round((evidence.centers - evidence.origin) / 25.0).astype(np.int32)
    voxels = SimpleNamespace(indices=idx, origin=np.array([-812.5, 40.0, 12.5]), voxel_size=25.0)
    np.testing.assert_allclose(VoxelEvidence.of(voxels).centers, make_grid(voxels).centers)


def test_bad_input():
    with pytest.raises(ValueError, match="no voxels"):
        VoxelEvidence(np.zeros((0, 3), int), np.zeros(3), 25.0)
    ev = VoxelEvidence(np.zeros((1, 3), int), np.zeros(3), 25.0)
    model = BodyModel()
    with pytest.raises(ValueError, match="limb"):
        search_limb(ev, model, np.r_[np.zeros(3), 0, 0, 1, np.zeros(17)], "tail")


def test_the_search_is_the_same_on_one_thread_and_on_two(posed):
    import voxmocap

    evidence, model, truth, _ = posed
    wrong = truth.copy()
    wrong[7 + 2] += 1.0  # left shoulder abduction off by a radian
    before = voxmocap.get_num_threads()
    try:
        voxmocap.set_num_threads(1)
        one = search_limb(evidence, model, wrong, "arm_l")
        voxmocap.set_num_threads(2)
        two = search_limb(evidence, model, wrong, "arm_l")
    finally:
        voxmocap.set_num_threads(before)
    np.testing.assert_array_equal(one[0], two[0])
    assert one[1:] == two[1:]


def _shell_gains(posed, thickness: float, margins: tuple[float, float]) -> dict:
    """Per arm and ``torso_margin``: how much a hanging arm's score gains when the voxels get
    a hull shell ``thickness`` mm thick around the torso's ellipse (the truth's torso)."""
    from voxmocap.limb_search import LimbSearchParams

    evidence, model, truth, _ = posed
    pose = np.asarray(model.part_poses(truth))[0]
    torso = model.dimensions["torso"]
    hd, hw, hl = (0.5 * float(torso[k]) for k in ("depth", "width", "length"))
    lo = np.floor((pose[:3, 3] - 400.0) / 25.0)
    grid = lo + np.stack(np.meshgrid(*[np.arange(33)] * 3, indexing="ij"), -1).reshape(-1, 3)
    local = (grid * 25.0 - pose[:3, 3]) @ pose[:3, :3]
    e_in = (local[:, 0] / hd) ** 2 + (local[:, 1] / hw) ** 2
    e_out = (local[:, 0] / (hd + thickness)) ** 2 + (local[:, 1] / (hw + thickness)) ** 2
    shell = grid[(e_in > 1.0) & (e_out <= 1.0) & (np.abs(local[:, 2]) <= hl)].astype(np.int64)
    have = np.round(evidence.centers / 25.0).astype(np.int64)
    fat = VoxelEvidence(np.unique(np.vstack([have, shell]), axis=0), np.zeros(3), 25.0)
    gains = {}
    for limb in ("arm_l", "arm_r"):
        _, _, _, _, _, up, lo_a = LIMB_ANGLES[limb]
        hanging = truth.copy()
        hanging[7 + np.array(up + lo_a)] = np.deg2rad([-90.0, 0.0, 0.0, 0.0])
        gains[limb] = {}
        for margin in margins:
            p = LimbSearchParams(torso_margin=margin)
            gains[limb][margin] = limb_score(fat, model, hanging, limb, p) - limb_score(
                evidence, model, hanging, limb, p
            )
    return gains


def test_the_hull_shell_around_the_torso_is_no_evidence_for_a_limb(posed):
    # Carving leaves about a voxel of hull around the torso; an arm hanging straight along
    # it "explained" that shell and outscored the true bent arm (studio run, learned body).
    for limb, gain in _shell_gains(posed, 20.0, (0.0, 1.0)).items():
        # (the shell also fills axis samples that were empty: that part of the gain stays)
        assert gain[1.0] < gain[0.0] - 40.0, (limb, gain)


def test_a_thicker_hull_shell_is_left_to_the_torso_with_a_wider_margin(posed):
    # tracking.arm_search_torso_margin: the CMU clips' hull lies up to two voxels outside the
    # torso's ellipse (chest, back); a forearm laid across it, not the true one in front,
    # covered it. With a margin of two voxel edges the outer voxel of the shell is the
    # torso's too.
    for limb, gain in _shell_gains(posed, 45.0, (1.0, 2.0)).items():
        assert gain[2.0] < gain[1.0] - 25.0, (limb, gain)  # measured: 38 voxels less


def test_a_candidate_that_explains_the_voxels_better_wins(posed):
    # The tracker passes the limb fitted to its gated-out measurements as a candidate.
    evidence, model, truth, points = posed
    _, _, _, middle, end, up, lo = LIMB_ANGLES["arm_l"]
    idx = 7 + np.array(up + lo)
    wrong = truth.copy()
    wrong[idx] = np.clip(truth[idx] + np.deg2rad(60.0), model.lower[idx - 7], model.upper[idx - 7])
    cheap = dict(grid=2, keep=1)  # a search too coarse to find the arm by itself
    from voxmocap.limb_search import LimbSearchParams

    p = LimbSearchParams(**cheap)
    alone, s_alone, _ = search_limb(evidence, model, wrong, "arm_l", p)
    right = wrong.copy()
    right[idx] = truth[idx]
    found, score, start = search_limb(evidence, model, wrong, "arm_l", p, candidates=[right])
    np.testing.assert_array_equal(found, right)
    assert score == pytest.approx(limb_score(evidence, model, right, "arm_l", p))
    assert score > s_alone
    moved = right.copy()
    moved[0] += 10.0  # the torso moved: other voxels, other obstacles
    with pytest.raises(ValueError, match="candidates"):
        search_limb(evidence, model, wrong, "arm_l", p, candidates=[moved])


def _reference_score(args):
    """limb_score from the arguments of ``_core.search_limb``, brute force in numpy: every
    pool voxel against both axes, every axis sample against every obstacle."""
    (model, x, (joint, middle, end), _, _, radii, near, lo, corner, vs, pool, torso, half,
     head, head_r, others, empty_w, torso_w) = args[:18]  # fmt: skip
    torso_empty = args[23] if len(args) > 23 else 0.0
    hand_empty = args[24] if len(args) > 24 else 1.0
    P = model.points(x)
    J, M, E = P[joint], P[middle], P[end]

    def dist2(q, a, b):
        ab = b - a
        t = np.clip((q - a) @ ab / (ab @ ab), 0.0, 1.0) if ab @ ab > 1e-9 else 0.0 * q[:, 0]
        return ((q - (a + t[:, None] * ab)) ** 2).sum(1)

    step = 0.5 * vs
    reach = radii + 0.5 * vs
    covered = (dist2(pool, J, M) <= reach[0] ** 2) | (dist2(pool, M, E) <= reach[1] ** 2)

    def axis(a, b, start, by_torso, hand=1.0):
        L = np.linalg.norm(b - a)
        n = max(int(L / step), 1)
        s0 = min(start / max(L, 1e-9), 1.0)
        t = np.ones(1) if n == 1 else s0 + (1.0 - s0) * np.arange(n) / (n - 1)
        p = a + t[:, None] * (b - a)
        cell = np.floor((p - corner) / vs).astype(int) - lo
        ok = np.all((cell >= 0) & (cell < near.shape), axis=1)
        value = np.zeros(n, np.uint8)
        value[ok] = near[tuple(cell[ok].T)]
        loc = (p - torso[:3, 3]) @ torso[:3, :3]
        inside = ((loc[:, 0] / half[0]) ** 2 + (loc[:, 1] / half[1]) ** 2 <= 1.0) & (
            np.abs(loc[:, 2]) <= half[2]
        )
        inside |= ((p - head) ** 2).sum(1) <= 0.64 * head_r**2
        for o in others:
            inside |= dist2(p, o[:3], o[3:6]) <= 0.64 * o[6] ** 2
        per = (L / step) / n
        w = np.where(t >= 1.0 - 0.4, hand, 1.0)  # the hand: C++ kHandFraction
        empty = (w * (value == 0)).sum() + by_torso * (w * (value == 2)).sum()
        return empty * per, inside.sum() * per

    w = np.pi * radii**2 * step / vs**3
    (e_up, o_up) = axis(J, M, radii[0], 0.0)
    (e_lo, o_lo) = axis(M, E, 0.0, torso_empty, hand_empty)
    score = covered.sum() - empty_w * (e_up * w[0] + e_lo * w[1])
    return score - torso_w * (o_up * w[0] + o_lo * w[1]), int(covered.sum())


@pytest.fixture
def core_calls(monkeypatch):
    """The argument tuples of every ``_core.search_limb`` call the test makes (each call still
    runs)."""
    import voxmocap.limb_search as ls

    calls = []
    core = ls._core.search_limb
    monkeypatch.setattr(ls._core, "search_limb", lambda *a: calls.append(a) or core(*a))
    return calls


def test_the_score_agrees_with_brute_force(posed, core_calls):
    # The C++ scorer visits only the pool cells near the limb and the obstacles near each
    # part: the same score as testing everything, over configurations all over the joint range.

    evidence, model, truth, _ = posed
    captured = core_calls
    rng = np.random.default_rng(7)
    n_covering = 0
    for limb, (*_, up, lo) in LIMB_ANGLES.items():
        idx = 7 + np.array(up + lo)
        for _ in range(25):
            x = truth.copy()
            x[idx] = rng.uniform(model.lower[idx - 7], model.upper[idx - 7])
            got = limb_score(evidence, model, x, limb)
            want, covered = _reference_score(captured[-1])
            assert got == pytest.approx(want, abs=1e-9), (limb, x[idx])
            n_covering += covered > 20
    assert n_covering > 50  # configurations that do explain voxels, not just empty space


def test_a_non_finite_pool_is_refused(posed, monkeypatch):
    import voxmocap.limb_search as ls

    evidence, model, truth, _ = posed
    core = ls._core.search_limb

    def poisoned(*a):
        a = list(a)
        a[10] = np.array(a[10], copy=True)
        a[10][0, 1] = np.nan
        return core(*a)

    monkeypatch.setattr(ls._core, "search_limb", poisoned)
    with pytest.raises(ValueError, match="pool"):
        search_limb(evidence, model, truth, "arm_l")


def _reference_pool(evidence, model, x, limb, skip=(), limb_grow=0.0, extend=0.0):
    """The voxels the limb may explain, every voxel tested against every part (but the parts
    ``skip``; the other limbs' radii grown by ``limb_grow`` mm; the torso reaching ``extend``
    mm below its bottom)."""
    from voxmocap.body import PART_NAMES

    upper, _, joint, *_ = LIMB_ANGLES[limb]
    dims = model.dimensions
    P, poses = model.points(x), np.asarray(model.part_poses(x))

    def dist(p, a, b):
        ab = b - a
        t = np.clip((p - a) @ ab / max(float(ab @ ab), 1e-9), 0.0, 1.0)
        return np.linalg.norm(p - (a + t[:, None] * ab), axis=1)

    reach = sum(float(dims[PART_NAMES[k]]["length"]) for k in LIMB_ANGLES[limb][:2])
    c = evidence.centers
    c = c[
        np.linalg.norm(c - P[joint], axis=1) <= reach + 2 * float(dims[PART_NAMES[upper]]["radius"])
    ]
    t = dims["torso"]
    local = (c - poses[0][:3, 3]) @ poses[0][:3, :3]
    grow = LimbSearchParams().torso_margin * evidence.voxel_size  # the hull's shell is torso
    a, b = 0.5 * t["depth"] + grow, 0.5 * t["width"] + grow
    taken = (local[:, 0] / a) ** 2 + (local[:, 1] / b) ** 2 <= 1
    taken &= (local[:, 2] <= 0.5 * t["length"]) & (local[:, 2] >= -0.5 * t["length"] - extend)
    head = max(float(dims["head"]["radius"]), 0.5 * float(dims["head"]["length"]))
    taken |= np.linalg.norm(c - P[1], axis=1) <= head
    for name, (up, low, j, m, e, *_) in LIMB_ANGLES.items():
        if name != limb:
            for part, a, b in ((up, j, m), (low, m, e)):
                if part not in skip:
                    r = float(dims[PART_NAMES[part]]["radius"]) + limb_grow
                    taken |= dist(c, P[a], P[b]) <= r
    return c[~taken]


def test_the_pool_is_every_voxel_the_other_parts_do_not_hold(posed, core_calls):
    # The pool is built from box-filtered voxels: the same voxels as testing them all.

    evidence, model, truth, _ = posed
    captured = core_calls
    rng = np.random.default_rng(11)
    for limb in LIMB_ANGLES:
        for _ in range(5):
            x = truth.copy()
            x[7:] = rng.uniform(model.lower, model.upper)  # every limb somewhere else
            limb_score(evidence, model, x, limb)
            want = _reference_pool(evidence, model, x, limb)
            assert len(want) > 0
            np.testing.assert_array_equal(captured[-1][10], want)


def test_the_pool_with_crossing_forearms_and_a_limb_margin(posed, core_calls):
    # forearms_cross: the other forearm neither holds voxels nor blocks; limb_margin: the
    # other limbs hold the voxels of their hull excess too (brute force, as above).
    from voxmocap.body import PART_NAMES

    evidence, model, truth, _ = posed
    dims = model.dimensions
    rng = np.random.default_rng(5)
    p = LimbSearchParams(forearms_cross=True, limb_margin=1.0)
    n_freed = 0
    for limb in ("arm_l", "arm_r"):
        other_fore = 7 if limb == "arm_l" else 6
        for _ in range(5):
            x = truth.copy()
            x[7:] = rng.uniform(model.lower, model.upper)
            default = (limb_score(evidence, model, x, limb), captured_pool(core_calls))[1]
            limb_score(evidence, model, x, limb, p)
            got = captured_pool(core_calls)
            others = core_calls[-1][15]
            # the other forearm is no obstacle, every other part is (radius unchanged)
            P = model.points(x)
            fore = LIMB_ANGLES["arm_l" if limb == "arm_r" else "arm_r"]
            assert not any(np.allclose(o[:6], np.r_[P[fore[3]], P[fore[4]]]) for o in others)
            assert len(others) == 5
            want = _reference_pool(evidence, model, x, limb, skip=(other_fore,), limb_grow=25.0)
            np.testing.assert_array_equal(got, want)
            r = float(dims[PART_NAMES[other_fore]]["radius"])
            n_freed += len(got) > 0 and r > 0 and len(default) != len(got)
    assert n_freed > 0  # the options changed the pool in some configurations


def test_the_torso_reaches_below_its_bottom_with_torso_extend(posed, core_calls):
    # torso_extend: the voxels within the torso's ellipse down to that far below its bottom
    # (the hull's crotch) are the torso's, in the pool and in the penalty (brute force).
    evidence, model, truth, _ = posed
    rng = np.random.default_rng(7)
    ext = 150.0
    p = LimbSearchParams(torso_extend=ext)
    L = float(model.dimensions["torso"]["length"])
    pose = np.asarray(model.part_poses(truth))[0]
    n_fewer = 0
    for limb in ("arm_l", "arm_r"):
        for k in range(5):
            x = truth.copy()
            if k:
                x[7:] = rng.uniform(model.lower, model.upper)
            limb_score(evidence, model, x, limb)
            default = captured_pool(core_calls)
            limb_score(evidence, model, x, limb, p)
            got = captured_pool(core_calls)
            np.testing.assert_array_equal(
                got, _reference_pool(evidence, model, x, limb, extend=ext)
            )
            n_fewer += len(got) < len(default)
            # the penalty's torso: lengthened by ext, its top where it was
            torso, half = core_calls[-1][11], core_calls[-1][12]
            assert half[2] == pytest.approx(0.5 * (L + ext))
            top = torso[:3, 3] + half[2] * torso[:3, 2]
            np.testing.assert_allclose(top, pose[:3, 3] + 0.5 * L * pose[:3, 2], atol=1e-9)
    assert n_fewer > 0  # the hips' and thighs' tops lie there: some voxels left the pool


def captured_pool(calls):
    return np.array(calls[-1][10], copy=True)


def test_keep_start_searches_under_the_upper_part_it_starts_from(posed):
    # The upper arm right, the forearm swung 90 degrees away: on a coarse grid the straight-arm
    # stage keeps other directions and the forearm is not found; searched under the start's
    # upper direction too, it is (and the elbow stays).
    evidence, model, truth, points = posed
    for limb in ("arm_l", "arm_r"):
        _, _, _, middle, end, _, lo = LIMB_ANGLES[limb]
        idx = 7 + np.array(lo)
        wrong = truth.copy()
        wrong[idx] = np.clip(
            truth[idx] + np.deg2rad(90.0), model.lower[idx - 7], model.upper[idx - 7]
        )
        assert np.linalg.norm(model.points(wrong)[end] - points[end]) > 300.0
        rows = [middle, end]
        plain, _, _ = search_limb(evidence, model, wrong, limb, LimbSearchParams(grid=7))
        found, score, start = search_limb(
            evidence, model, wrong, limb, LimbSearchParams(grid=7, keep_start=True)
        )
        err = np.linalg.norm(model.points(found)[rows] - points[rows], axis=1)
        err_plain = np.linalg.norm(model.points(plain)[rows] - points[rows], axis=1)
        assert score > start
        assert err.max() < 40.0, (limb, err)
        assert err_plain.max() > 300.0, (limb, err_plain)  # what keep_start adds


def _chest_scene(hand_kept: float = 0.55):
    """Voxels of a body whose right forearm points forward and up from an elbow held just in
    front of the torso, its distal part (the thin hand) carved away; the torso with a hull
    shell one voxel thick (inside tracking.arm_search_torso_margin's zone). Returns (evidence,
    model, the arm's true state, a function from the right arm's angles to a state)."""
    from voxmocap.body import POINT_NAMES, make_state

    model = BodyModel()

    def state(arm_r):
        angles = np.zeros(16)
        angles[[2, 3]] = -np.pi / 2
        angles[[3, 5, 7, 9]] = arm_r
        return make_state(np.array([0.0, 0.0, 1000.0]), np.eye(3), angles)

    truth = state([-np.pi / 2, 0.35, 0.0, 1.9])
    P = model.points(truth)
    idx = np.stack(
        np.meshgrid(np.arange(-30, 31), np.arange(-30, 31), np.arange(10, 70), indexing="ij"), -1
    ).reshape(-1, 3)
    c = idx * 25.0

    def near(a, b, r):
        ab = b - a
        t = np.clip((c - a) @ ab / (ab @ ab), 0.0, 1.0)
        return np.linalg.norm(c - (a + t[:, None] * ab), axis=1) <= r

    torso = model.dimensions["torso"]
    local = c - np.array([0.0, 0.0, 1000.0])
    a, b = 0.5 * torso["depth"] + 25.0, 0.5 * torso["width"] + 25.0
    body = ((local[:, 0] / a) ** 2 + (local[:, 1] / b) ** 2 <= 1.0) & (
        np.abs(local[:, 2]) <= 0.5 * torso["length"]
    )
    body |= np.linalg.norm(c - P[1], axis=1) <= 100.0
    n = POINT_NAMES.index
    for s in "lr":
        body |= near(P[n(f"shoulder_{s}")], P[n(f"elbow_{s}")], 45.0)
    body |= near(P[n("elbow_l")], P[n("fingertips_l")], 35.0)
    elbow, tip = P[n("elbow_r")], P[n("fingertips_r")]
    body |= near(elbow, elbow + hand_kept * (tip - elbow), 35.0)
    return VoxelEvidence(idx[body], np.zeros(3), 25.0), model, truth, state


def test_near_torso_only_marks_the_cells_next_to_torso_voxels_alone():
    # brute force: a cell is 2 when the voxels of its 3x3x3 neighbourhood are all inside the
    # torso's ellipse, 1 when any is outside, 0 without voxels
    evidence, model, truth, _ = _chest_scene()
    pose = np.asarray(model.part_poses(truth))[0]
    torso = model.dimensions["torso"]
    a, b, h = 0.5 * torso["depth"] + 25.0, 0.5 * torso["width"] + 25.0, 0.5 * torso["length"]
    got = evidence.near_torso_only(pose, a, b, h)
    local = (evidence.centers - pose[:3, 3]) @ pose[:3, :3]
    inside = ((local[:, 0] / a) ** 2 + (local[:, 1] / b) ** 2 <= 1.0) & (np.abs(local[:, 2]) <= h)
    n_in, n_out = np.zeros(got.shape, int), np.zeros(got.shape, int)
    for ijk, ins in zip(evidence.indices - evidence.lo, inside, strict=True):
        box = tuple(slice(k - 1, k + 2) for k in ijk)
        (n_in if ins else n_out)[box] += 1
    want = np.where(n_out > 0, 1, np.where(n_in > 0, 2, 0))
    np.testing.assert_array_equal(got, want)
    assert (got == 2).sum() > 100 and (got == 1).sum() > 100


def test_a_forearm_laid_along_the_chest_hull_loses_to_the_true_one_with_torso_empty():
    # tracking.arm_search_torso_empty: CMU walk frames 28-30, the true forearm raised in front
    # (its hand carved away) against one laid across the chest's hull, which covered voxels no
    # other part did with no empty axis sample and won; its samples there count as empty now.
    evidence, model, truth, state = _chest_scene()
    from voxmocap.body import POINT_NAMES

    tip = POINT_NAMES.index("fingertips_r")
    wrong = state([-np.pi / 2, 0.35, 0.98, 2.34])  # the hand across the chest, 360 mm off
    assert np.linalg.norm(model.points(wrong)[tip] - model.points(truth)[tip]) > 300.0
    base = dict(torso_shrink=0.6, keep_start=True, forearms_cross=True, limb_margin=1.0)
    off, on = LimbSearchParams(**base), LimbSearchParams(**base, torso_empty=0.5)
    assert limb_score(evidence, model, wrong, "arm_r", off) > limb_score(
        evidence, model, truth, "arm_r", off
    )
    assert (
        limb_score(evidence, model, wrong, "arm_r", on)
        < limb_score(evidence, model, truth, "arm_r", on) - 30.0
    )
    # the true forearm's own score does not change: none of its samples lie by the torso only
    assert limb_score(evidence, model, truth, "arm_r", on) == limb_score(
        evidence, model, truth, "arm_r", off
    )
    for params, right in ((off, False), (on, True)):
        found, _, _ = search_limb(evidence, model, wrong, "arm_r", params)
        err = np.linalg.norm(model.points(found)[tip] - model.points(truth)[tip])
        assert (err < 80.0) == right, (params.torso_empty, err)


def test_the_score_with_torso_empty_agrees_with_brute_force(core_calls):
    # the lower part's samples in cells of value 2 count torso_empty as empty, the upper
    # part's not at all (near_torso_only's grid passed to the C++ scorer)
    evidence, model, truth, _ = _chest_scene()
    p = LimbSearchParams(torso_empty=0.5)
    n_by_torso = _agrees_with_brute_force(
        core_calls, evidence, model, truth, p, LimbSearchParams(), seed=3, arg=(23, 0.5)
    )
    assert n_by_torso > 5  # configurations with samples by the torso only


def _agrees_with_brute_force(core_calls, evidence, model, truth, p, baseline, seed, arg):
    """Score 80 random forearm configurations with ``p``: each equals the reference scorer's
    on the C++ call's arguments (``arg``: index and value that must reach it); returns how
    many differ from the ``baseline`` parameters' score."""
    rng = np.random.default_rng(seed)
    idx = 7 + np.array(LIMB_ANGLES["arm_r"][5] + LIMB_ANGLES["arm_r"][6])
    n_changed = 0
    for _ in range(80):
        x = truth.copy()
        x[idx] = rng.uniform(model.lower[idx - 7], model.upper[idx - 7])
        got = limb_score(evidence, model, x, "arm_r", p)
        assert core_calls[-1][arg[0]] == arg[1]
        want, _ = _reference_score(core_calls[-1])
        assert got == pytest.approx(want, abs=1e-9)
        n_changed += got != limb_score(evidence, model, x, "arm_r", baseline)
    return n_changed


def test_torso_empty_must_not_be_negative():
    evidence, model, truth, _ = _chest_scene()
    with pytest.raises(ValueError, match="torso_empty"):
        limb_score(evidence, model, truth, "arm_r", LimbSearchParams(torso_empty=-1.0))


def test_a_forearm_whose_hand_the_carving_lost_is_found_with_hand_empty():
    # tracking.arm_search_hand_empty: CMU walk frames 28-29, the true forearm raised in front
    # with more of its thin hand carved away (55 % of the lower arm kept here) scores above
    # the one across the chest, but the search finds another wrong arm 400 mm off: the true
    # one's empty hand axis costs it too much. With the hand's empty samples at half weight
    # the search finds the true arm.
    evidence, model, truth, state = _chest_scene(hand_kept=0.45)
    from voxmocap.body import POINT_NAMES

    tip = POINT_NAMES.index("fingertips_r")
    wrong = state([-np.pi / 2, 0.35, 0.98, 2.34])
    base = dict(
        torso_shrink=0.6, keep_start=True, forearms_cross=True, limb_margin=1.0, torso_empty=0.5
    )
    off, on = LimbSearchParams(**base), LimbSearchParams(**base, hand_empty=0.5)
    for params, right in ((off, False), (on, True)):
        found, _, _ = search_limb(evidence, model, wrong, "arm_r", params)
        err = np.linalg.norm(model.points(found)[tip] - model.points(truth)[tip])
        assert (err < 80.0) == right, (params.hand_empty, err)
    # only empty hand samples are discounted: the true arm whose hand the carving kept
    # scores the same
    kept = _chest_scene(hand_kept=1.0)[0]
    assert limb_score(kept, model, truth, "arm_r", on) == limb_score(kept, model, truth, "arm_r")
    assert limb_score(evidence, model, truth, "arm_r", on) > limb_score(
        evidence, model, truth, "arm_r", off
    )


def test_the_score_with_hand_empty_agrees_with_brute_force(core_calls):
    # the lower part's samples in its last 0.4 count hand_empty times as empty (torso_empty
    # and hand_empty together for a sample by the torso), the upper part's fully
    evidence, model, truth, _ = _chest_scene(hand_kept=0.45)
    p = LimbSearchParams(torso_empty=0.5, hand_empty=0.3)
    base = LimbSearchParams(torso_empty=0.5)
    n_changed = _agrees_with_brute_force(
        core_calls, evidence, model, truth, p, base, seed=5, arg=(24, 0.3)
    )
    assert n_changed > 20  # configurations with empty samples on the hand


def test_hand_empty_must_not_be_negative():
    evidence, model, truth, _ = _chest_scene()
    with pytest.raises(ValueError, match="hand_empty"):
        limb_score(evidence, model, truth, "arm_r", LimbSearchParams(hand_empty=-0.5))
