"""The C++ labeling passes (OccupancyGrid.label_by_chains, .measure_points, the padded head
search) against straightforward numpy references (tests/label_reference.py) and hand-built
cases with known answers."""

import numpy as np
import pytest

import label_reference as ref
import voxmocap.synth as synth
from voxmocap import BodyModel
from voxmocap._core import HeadSearchParams, OccupancyGrid
from voxmocap.body import PART_NAMES
from voxmocap.labeling import HEAD, LIMBS, UNLABELED, make_grid, measure_points


@pytest.fixture(scope="module")
def bodies():
    """Exact voxels of studio subjects in fast motions, with their true part labels."""
    out = []
    for subject, motion, frames in (("adult_male", "run", (2, 5)),
                                    ("small_female", "jumping_jack", (3,))):  # fmt: skip
        sm = synth.SubjectModel(subject)
        mo = synth.make_motion(motion, sm, fps=10.0, frames=8, seed=2)
        for f in frames:
            centers, part = synth.body_voxels(sm.primitives(mo, f), sm.surface.part)
            grid = make_grid((np.round(centers / 25.0).astype(np.int32), np.zeros(3), 25.0))
            out.append((grid, part.astype(np.int32), BodyModel(sm.dimensions), mo.states[f - 1]))
    return out


def _chain_parts(model, state, grid):
    """The nine part shapes of labeling._label_limbs_by_surface for a state."""
    P = np.asarray(model.points(state))
    R = np.asarray(model.part_poses(state))[0, :3, :3]
    dims = model.dimensions
    starts, ends, radii, lengths = [], [], [], []
    for _, upper, lower, joint, middle, end in LIMBS:
        for part, a, b in ((upper, joint, middle), (lower, middle, end)):
            starts.append(P[a])
            ends.append(P[b])
            r = max(dims[PART_NAMES[part]]["radius"], 0.5 * grid.voxel_size)
            radii.append((r + 20.0, r + 20.0) if part in (2, 3, 6, 7) else (r, r))
            lengths.append(float(np.linalg.norm(P[b] - P[a])))
    t, L = dims["torso"], dims["torso"]["length"]
    starts.append(P[0] + 0.5 * L * R[:, 2])
    ends.append(P[0] - 0.5 * L * R[:, 2])
    radii.append((0.5 * t["width"], 0.5 * t["depth"]))
    rounded = np.array([j % 2 == 1 for j in range(8)] + [False])
    widths = np.tile(R[:, 1], (9, 1))
    part_labels = [p for limb in LIMBS for p in (limb[1], limb[2])] + [0]
    return (np.array(starts), np.array(ends), widths, np.array(radii), rounded,
            np.array(lengths), part_labels)  # fmt: skip


@pytest.mark.parametrize("turn", [0.3, 1.2])
def test_label_by_chains_matches_numpy(bodies, turn):
    rng = np.random.default_rng(3)
    for grid, part, model, state in bodies:
        # A prediction off the true pose (limbs swung by up to `turn` rad) so the chains move.
        x = np.array(state, float)
        x[7:] += rng.uniform(-turn, turn, 16)
        args = _chain_parts(model, x, grid)
        want = np.where(part == HEAD, HEAD, UNLABELED).astype(np.int32)
        got = want.copy()
        s_ref, e_ref = ref.label_by_chains(grid, want, *args, 3, np.deg2rad(90.0), 3, 100.0, 150.0)
        s, e = grid.label_by_chains(got, HEAD, *args, UNLABELED, 3, np.cos(np.deg2rad(90.0)),
                                    3, 100.0, 150.0)  # fmt: skip
        np.testing.assert_array_equal(got, want)
        np.testing.assert_allclose(s, s_ref, rtol=0, atol=1e-9)
        np.testing.assert_allclose(e, e_ref, rtol=0, atol=1e-9)
        assert not np.allclose(e, args[1])  # the chains were re-aimed
        assert (got[part != HEAD] >= 0).mean() > 0.8  # most voxels near some part


def test_label_by_chains_holds_the_parts_of_its_mask(bodies):
    # hold_mask (LabelingParams.hold_lower_arms: parts 1 and 3): the lower arms keep their
    # predicted directions and move with their re-aimed elbows; the other parts re-aim.
    rng = np.random.default_rng(6)
    for grid, part, model, state in bodies:
        x = np.array(state, float)
        x[7:] += rng.uniform(-0.6, 0.6, 16)
        args = _chain_parts(model, x, grid)
        free = np.where(part == HEAD, HEAD, UNLABELED).astype(np.int32)
        held = free.copy()
        s0, e0 = grid.label_by_chains(free, HEAD, *args, UNLABELED, 3, 0.0, 3, 100.0, 150.0)
        s, e = grid.label_by_chains(held, HEAD, *args, UNLABELED, 3, 0.0, 3, 100.0, 150.0, 0b1010)
        d0 = args[1] - args[0]
        for q in (1, 3):
            np.testing.assert_allclose(e[q] - s[q], d0[q], rtol=0, atol=1e-6)
            np.testing.assert_allclose(s[q], e[q - 1], rtol=0, atol=1e-9)  # at the elbow
        moved = [q for q in (1, 3) if not np.allclose(e0[q] - s0[q], d0[q], atol=1.0)]
        assert moved  # without the mask the lower arms re-aim
        assert not np.allclose(e[[0, 2, 4, 5, 6, 7]], args[1][[0, 2, 4, 5, 6, 7]])


def test_label_by_chains_holds_only_a_part_turned_toward_the_other(bodies):
    # hold_toward (LabelingParams.hold_toward, tracking.arm_clasp_toward): in a pass, a lower
    # arm of the mask is held only when its re-aiming would bring its end nearer the other
    # held lower arm's end (as the chain moved it); else it re-aims as without the mask. One
    # pass: the assignment and the upper arms' re-aiming are those of the run without it.
    rng = np.random.default_rng(7)
    seen = set()
    for _ in range(4):
        for grid, part, model, state in bodies:
            x = np.array(state, float)
            x[7:] += rng.uniform(-0.6, 0.6, 16)
            args = _chain_parts(model, x, grid)
            free = np.where(part == HEAD, HEAD, UNLABELED).astype(np.int32)
            toward = free.copy()
            s0, e0 = grid.label_by_chains(free, HEAD, *args, UNLABELED, 1, 0.0, 3, 100.0, 150.0)
            s, e = grid.label_by_chains(toward, HEAD, *args, UNLABELED, 1, 0.0, 3, 100.0, 150.0,
                                        0b1010, True)  # fmt: skip
            d0 = args[1] - args[0]
            np.testing.assert_allclose(s, s0, rtol=0, atol=1e-9)
            kept = s + d0  # each part's end held in its predicted direction
            for q, o in ((1, 3), (3, 1)):
                if np.allclose(e0[q], kept[q], atol=1e-6):
                    continue  # the part did not re-aim
                held = np.linalg.norm(e0[q] - kept[o]) < np.linalg.norm(kept[q] - kept[o])
                want = kept[q] if held else e0[q]
                np.testing.assert_allclose(e[q], want, rtol=0, atol=1e-6)
                seen.add(held)
    assert seen == {True, False}  # both cases occurred


def _compare_points(grid, labels, neck, joints, knee):
    got = measure_points(grid, labels, neck, joints, 3, knee)
    want = ref.measure_points(grid, labels, neck, joints, 3, knee)
    np.testing.assert_array_equal(got[1], want[1])  # valid
    np.testing.assert_allclose(got[0], want[0], rtol=0, atol=1e-9)  # points (NaN alike)
    np.testing.assert_array_equal(got[2], want[2])  # counts
    assert got[3].keys() == want[3].keys() and got[4].keys() == want[4].keys()
    for a, b in ((got[3], want[3]), (got[4], want[4])):
        np.testing.assert_allclose([a[k] for k in a], [b[k] for k in a], rtol=0, atol=1e-9)
    return got


def test_measure_points_matches_numpy_on_bodies(bodies):
    rng = np.random.default_rng(4)
    for grid, part, model, state in bodies:
        joints = np.asarray(model.points(state))
        for noise in (0.0, 0.1):
            labels = part.copy()
            flip = rng.random(len(labels)) < noise  # labeling errors: parts inside others
            labels[flip] = rng.integers(-1, 10, flip.sum())
            for knee in (None, 0.7, 0.0):
                got = _compare_points(grid, labels, np.array([1.0, 2.0, 3.0]), None, knee)
                assert got[1][[0, 1, 10, 11, 13, 15, 19, 17, 21]].all()
            _compare_points(grid, labels, None, joints, 0.7)


def test_measure_points_matches_numpy_on_random_labels():
    rng = np.random.default_rng(5)
    idx = np.unique(rng.integers(0, 9, (400, 3)), axis=0).astype(np.int32)
    grid = OccupancyGrid(idx, [5.0, -3.0, 2.0], 20.0)
    for _ in range(20):
        labels = rng.integers(-3, 12, len(idx)).astype(np.int32)  # also non-part labels
        _compare_points(grid, labels, None, None, 0.5)


def test_measure_points_known_answer():
    # A one-voxel rod: torso x = 0..3, upper arm 4..7, lower arm 8..11 (10 mm voxels), and a
    # leg hanging from the torso's first voxel: thigh z = -1..-4, calf -5..-8.
    arm = np.array([[i, 0, 0] for i in range(12)])
    leg = np.array([[0, 0, -k] for k in range(1, 9)])
    idx = np.vstack([arm, leg]).astype(np.int32)
    labels = np.array([0] * 4 + [2] * 4 + [6] * 4 + [4] * 4 + [8] * 4, np.int32)
    grid = OccupancyGrid(idx, [0.0, 0.0, 0.0], 10.0)
    pts, valid, counts, lengths, bend = measure_points(grid, labels, None, None, 3, None)
    np.testing.assert_array_equal(counts, [4, 0, 4, 0, 4, 0, 4, 0, 4, 0])
    np.testing.assert_allclose(pts[0], [15, 0, 0])
    np.testing.assert_allclose(pts[11], [35, 0, 0])  # shoulder: voxels 3 and 4
    np.testing.assert_allclose(pts[15], [75, 0, 0])  # elbow: voxels 7 and 8
    np.testing.assert_allclose(pts[17], [110, 0, 0])  # the two farthest (100, 110) + 5 mm
    assert lengths["upper_arm_l"] == pytest.approx(40) and lengths["lower_arm_l"] == 35
    assert bend["arm_l"] == pytest.approx(0.0, abs=1e-7)
    # Hip: thigh voxel z=-1 with torso voxels (0,0,0) and (1,0,0) (diagonal 26-neighbour).
    np.testing.assert_allclose(pts[13], [10 / 3, 0, -10 / 3])
    np.testing.assert_allclose(pts[19], [0, 0, -45])
    np.testing.assert_allclose(pts[21], [0, 0, -80])  # calf's far end along its axis + 5 mm
    assert not valid[[1, 10, 12, 14, 16, 18, 20, 22]].any()
    assert np.isnan(lengths["upper_arm_r"]) and np.isnan(bend["leg_r"])


def test_chain_and_measure_bad_inputs(bodies):
    grid, part, model, state = bodies[0]
    args = _chain_parts(model, state, grid)
    good = np.full(len(grid), UNLABELED, np.int32)
    with pytest.raises(ValueError, match="labels: expected a writable"):
        grid.label_by_chains(good.astype(np.int64), HEAD, *args)
    ro = good.copy()
    ro.flags.writeable = False
    with pytest.raises(ValueError, match="read-only"):
        grid.label_by_chains(ro, HEAD, *args)
    with pytest.raises(ValueError, match="labels"):
        grid.label_by_chains(good[:-1].copy(), HEAD, *args)
    with pytest.raises(ValueError, match="labels"):
        grid.label_by_chains(np.full(2 * len(grid), -1, np.int32)[::2], HEAD, *args)
    s, e, w, r, rd, lengths, pl = args
    with pytest.raises(ValueError, match="2C \\+ 1 parts"):
        grid.label_by_chains(good, HEAD, s[:8], e[:8], w[:8], r[:8], rd[:8], lengths, pl[:8])
    with pytest.raises(ValueError, match="2C lengths"):
        grid.label_by_chains(good, HEAD, s, e, w, r, rd, lengths[:5], pl)
    with pytest.raises(ValueError, match="parts: expected starts"):
        grid.label_by_chains(good, HEAD, s, e[:4], w, r, rd, lengths, pl)
    with pytest.raises(ValueError, match="positive radii"):
        grid.label_by_chains(good, HEAD, s, e, w, -r, rd, lengths, pl)
    with pytest.raises(ValueError, match="iterations"):
        grid.label_by_chains(good, HEAD, *args, UNLABELED, -1)
    table = np.array([(*limb[1:], 1) for limb in LIMBS], np.int32)
    with pytest.raises(ValueError, match="labels: expected"):
        grid.measure_points(good[:5], table)
    with pytest.raises(ValueError, match="limbs: expected shape"):
        grid.measure_points(good, table[:, :5])
    bad = table.copy()
    bad[0, 0] = 12
    with pytest.raises(ValueError, match="limb parts in 2..9"):
        grid.measure_points(good, bad)
    with pytest.raises(ValueError, match="joints: expected shape"):
        grid.measure_points(good, table, np.zeros((5, 3)))
    with pytest.raises(ValueError, match="min_voxels"):
        grid.measure_points(good, table, None, 0)


def _head_scores_numpy(idx, surface, cand, radius, band, shell_w, min_depth):
    """Brute-force crust fraction x isotropy - shell fraction (labeling.hpp find_head) of
    candidate voxels `cand`, one radius, all in voxel units."""
    occ = {tuple(v) for v in idx}
    surf = {tuple(v) for v, s in zip(idx, surface, strict=True) if s}
    rng_ = np.arange(-12, 13)
    off = np.stack(np.meshgrid(rng_, rng_, rng_, indexing="ij"), -1).reshape(-1, 3)
    r = np.linalg.norm(off, axis=1)
    crust = off[(r >= max(radius - band, 0)) & (r <= radius + band)]
    shell = off[(r >= radius + band + 1e-6) & (r <= radius + band + shell_w)]
    ball = off[r <= radius]
    in_ball = {tuple(v) for v in ball}
    faces = np.vstack([np.eye(3, dtype=int), -np.eye(3, dtype=int)])
    rb = np.linalg.norm(ball, axis=1)
    expected = sum(
        any(tuple(b + f) not in in_ball for f in faces) and radius - band <= q <= radius + band
        for b, q in zip(ball, rb, strict=True)
    )
    scores = {}
    for v in cand:
        g = idx[v]
        if not all(tuple(g + s * f) in occ for f in faces for s in range(1, min_depth + 1)):
            continue
        hits = [d for d in crust if tuple(g + d) in surf]
        f = min(len(hits) / max(expected, 1), 1.0)
        u = np.array(hits, float) / np.linalg.norm(hits, axis=1)[:, None]
        iso = np.clip(3 * np.linalg.eigvalsh(u.T @ u / len(u))[0], 0, 1) if len(hits) else 0.0
        sh = np.mean([tuple(g + d) in occ for d in shell])
        scores[v] = f * iso - sh
    return scores


def test_head_search_scores_match_brute_force():
    # A ball on a box, the ball at the edge of the voxel set: the crust and shell probes leave
    # the grid's box (the padded probe volume must read them as empty).
    g = np.stack(np.meshgrid(*[np.arange(-8, 9)] * 3, indexing="ij"), -1).reshape(-1, 3)
    ball = g[np.linalg.norm(g - [0, 0, 4], axis=1) <= 3.6]
    box = g[(abs(g[:, 0]) <= 2) & (abs(g[:, 1]) <= 4) & (g[:, 2] <= 0) & (g[:, 2] >= -8)]
    idx = np.unique(np.vstack([ball, box]), axis=0).astype(np.int32)
    grid = OccupancyGrid(idx, [0.0, 0.0, 0.0], 25.0)
    hp = HeadSearchParams()
    hp.radii = [87.5]
    hp.band = 18.75
    hp.shell_width = 50.0
    hp.min_depth = 50.0
    hp.prefilter = 0.0  # every candidate gets its full score
    labels = np.full(len(idx), -1, np.int32)
    cands = grid.find_head_candidates(labels, -1, hp, len(idx), 0.0)
    want = _head_scores_numpy(idx, grid.surface, range(len(idx)), 3.5, 0.75, 2.0, 2)
    assert len(cands) == len(want) > 10
    for c in cands:
        assert c.score == pytest.approx(want[c.voxel], abs=1e-12)
    best = max(want, key=want.get)
    assert cands[0].voxel == best
    np.testing.assert_array_equal(idx[best], [0, 0, 4])


def test_sphere_border_counts_match_touching(bodies):
    grid, part, model, state = bodies[0]
    labels = np.where(part == 2, -3, -1).astype(np.int32)  # one arm left out (not selected)
    c = grid.centers[np.argmin(np.abs(grid.centers[:, 2] - grid.centers[:, 2].max() + 100))]
    d2 = np.einsum("ij,ij->i", grid.centers - c, grid.centers - c)
    radii = np.arange(50.0, 400.0, 12.5)
    got = grid.sphere_border_counts(labels, UNLABELED, d2, [r * r for r in radii])
    want = []
    for r in radii:
        trial = labels.copy()
        trial[(labels == UNLABELED) & (d2 <= r * r)] = HEAD
        want.append(grid.touching(trial, HEAD, UNLABELED).size)
    np.testing.assert_array_equal(got, want)
    assert len(set(want)) > 5
    with pytest.raises(ValueError, match="d2"):
        grid.sphere_border_counts(labels, UNLABELED, d2[:-1], [1.0])


@pytest.mark.parametrize("offset", [0.0, 60.0, 250.0])
def test_recenter_torso_matches_numpy(bodies, offset):
    from voxmocap._core import Template

    for grid, part, model, state in bodies:
        P = np.asarray(model.points(state))
        R = np.asarray(model.part_poses(state))[0, :3, :3]
        t = model.dimensions["torso"]
        L, r_w, r_d = t["length"], 0.5 * t["width"], 0.5 * t["depth"]
        up = R[:, 2]
        # Start from a torso template off the truth by `offset` along its axis (a chin-biased
        # neck), so that the placements move it and the shift bound can bind.
        t_true = grid.centers[part == 0].mean(axis=0)  # the state is the previous frame's
        neck = t_true + (R @ (R.T @ (P[10] - P[0]))) + offset * up
        labels = np.where(part == HEAD, HEAD, UNLABELED).astype(np.int32)
        labels[grid.inside(labels, UNLABELED, Template(neck, -up, R[:, 1], L, r_w, r_d))] = 0
        neck_offset = R @ (R.T @ (P[10] - P[0]))
        t_head = neck - neck_offset
        want = labels.copy()
        args = (t_head, up, R[:, 1], neck_offset, L, r_w, r_d, 0.6 * r_w, 0.15 * L, 3, 3)
        t_ref = ref.recenter_torso(grid, want, *args)
        t_got = grid.recenter_torso(labels, 0, UNLABELED, *args)
        np.testing.assert_array_equal(labels, want)
        np.testing.assert_allclose(t_got, t_ref, rtol=0, atol=1e-9)
        assert np.linalg.norm(t_got - t_head) > 1.0
    with pytest.raises(ValueError, match="labels: expected a writable"):
        grid.recenter_torso(labels.astype(float), 0, UNLABELED, *args)
    with pytest.raises(ValueError, match="up"):
        grid.recenter_torso(labels, 0, UNLABELED, t_head, np.zeros(3), *args[2:])


def test_label_sphere_matches_numpy(bodies):
    grid, part, model, state = bodies[0]
    centers = grid.centers
    for k, radius in ((10, 130.0), (2000, 60.0), (3000, 1e4)):
        labels = np.where(part == 4, -3, UNLABELED).astype(np.int32)  # a thigh not selected
        c = centers[k] + [3.0, -7.0, 1.0]
        ids, head_c, neck = grid.label_sphere(labels, UNLABELED, HEAD, c, radius)
        want = np.where(part == 4, -3, UNLABELED).astype(np.int32)
        d2 = np.einsum("ij,ij->i", centers - c, centers - c)
        ref_ids = np.flatnonzero((want == UNLABELED) & (d2 <= radius * radius))
        want[ref_ids] = HEAD
        np.testing.assert_array_equal(ids, ref_ids)
        np.testing.assert_array_equal(labels, want)
        np.testing.assert_allclose(head_c, centers[ref_ids].mean(axis=0), rtol=0, atol=1e-9)
        touching = grid.touching(want, HEAD, UNLABELED)
        if touching.size:
            np.testing.assert_allclose(neck, centers[touching].mean(axis=0), rtol=0, atol=1e-9)
        else:
            assert neck is None and radius > 5000  # the sphere took every selected voxel
    with pytest.raises(ValueError, match="label"):
        grid.label_sphere(labels, UNLABELED, UNLABELED, c, 10.0)
    with pytest.raises(ValueError, match="labels: expected a writable"):
        grid.label_sphere(labels[::2], UNLABELED, HEAD, c, 10.0)


def test_label_by_chains_fine_grid_in_parallel(bodies):
    # 12.5 mm voxels (each 25 mm voxel split in eight): > 20000 voxels, the parallel passes.
    import voxmocap

    grid, part, model, state = bodies[0]
    eight = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)])
    idx = (2 * np.asarray(grid.indices)[:, None, :] + eight).reshape(-1, 3).astype(np.int32)
    fine = OccupancyGrid(idx, [-6.25, -6.25, -6.25], 12.5)
    fine_part = np.repeat(part, 8)
    assert len(fine) > 20000
    args = _chain_parts(model, state, fine)
    threads = voxmocap.get_num_threads()
    try:
        voxmocap.set_num_threads(2)
        want = np.where(fine_part == HEAD, HEAD, UNLABELED).astype(np.int32)
        got = want.copy()
        s_ref, e_ref = ref.label_by_chains(fine, want, *args, 3, np.pi / 2, 3, 100.0, 150.0)
        s, e = fine.label_by_chains(got, HEAD, *args, UNLABELED, 3, np.cos(np.pi / 2), 3, 100.0,
                                    150.0)  # fmt: skip
    finally:
        voxmocap.set_num_threads(threads)
    np.testing.assert_array_equal(got, want)
    np.testing.assert_allclose(e, e_ref, rtol=0, atol=1e-9)


def test_label_by_chains_head_competes_for_the_hull_beside_a_raised_arm():
    # A jumping jack's arms raised beside the head, predicted from the frame before (lagging
    # the arms by 12 deg), with the visual hull between the left upper arm and the head added
    # (carving's ghost volume: beside both, above the shoulder). Without the head among the
    # parts the hull went to the upper arm and the re-aiming turned it toward the head
    # (measured: 150 of 192 hull voxels upper arm, its end 178 mm from the elbow); with the
    # head sphere competing with the upper arms 81 and 128 mm.
    sm = synth.SubjectModel("adult_male")
    mo = synth.make_motion("jumping_jack", sm, fps=10.0, frames=13, seed=2)
    P = mo.points[12]
    centers, part = synth.body_voxels(sm.primitives(mo, 12), sm.surface.part)
    idx = np.round(centers / 25.0).astype(np.int32)
    r_arm, r_head = sm.dimensions["upper_arm_l"]["radius"], sm.dimensions["head"]["radius"]
    lo, hi = np.floor((P[1] - 400) / 25), np.ceil((P[1] + 400) / 25)
    cells = np.stack(np.meshgrid(*map(np.arange, lo, hi + 1), indexing="ij"), -1).reshape(-1, 3)
    p = cells * 25.0
    shoulder, elbow = P[11], P[15]
    along = (p - shoulder) @ (elbow - shoulder) / np.sum((elbow - shoulder) ** 2)
    t = np.clip(along, 0, 1)
    d_arm = np.linalg.norm(p - (shoulder + t[:, None] * (elbow - shoulder)), axis=1)
    hull = ((d_arm > r_arm + 40) & (np.linalg.norm(p - P[1], axis=1) < r_head + 90)
            & (np.abs(p[:, 0] - P[1][0]) <= 50) & (p[:, 1] > P[1][1]) & (p[:, 2] > shoulder[2])
            & (along > 0) & (along < 1))  # fmt: skip
    body = set(map(tuple, idx))
    ghost = np.array([c for c in map(tuple, cells[hull].astype(np.int32)) if c not in body])
    grid = make_grid((np.vstack([idx, ghost]).astype(np.int32), np.zeros(3), 25.0))
    truth = np.concatenate([part, np.full(len(ghost), -5)])
    args = _chain_parts(BodyModel(sm.dimensions), mo.states[11], grid)
    got = {}
    for mask in (0, 0b0101):  # the upper arms: parts 0 and 2
        labels = np.where(truth == HEAD, HEAD, UNLABELED).astype(np.int32)
        _, e = grid.label_by_chains(labels, HEAD, *args, UNLABELED, 3, 0.0, 3, 100.0, 150.0, 0,
                                    False, mask, P[1], r_head + 25.0)  # fmt: skip
        got[mask] = (int(np.sum(labels[truth == -5] == 2)), float(np.linalg.norm(e[0] - elbow)),
                     int(np.sum((labels == 2) & (truth == 2))))  # fmt: skip
    (hull_off, end_off, arm_off), (hull_on, end_on, arm_on) = got[0], got[0b0101]
    assert len(ghost) > 150 and hull_off > 120 and end_off > 150, got  # the failure
    assert hull_on < 0.6 * hull_off and end_on < end_off - 40.0, got
    assert arm_on >= arm_off, got  # the arm's own voxels stay its own
    # without a mask the head's sphere changes nothing
    labels = np.where(truth == HEAD, HEAD, UNLABELED).astype(np.int32)
    plain = labels.copy()
    grid.label_by_chains(plain, HEAD, *args, UNLABELED, 3, 0.0, 3, 100.0, 150.0)
    grid.label_by_chains(labels, HEAD, *args, UNLABELED, 3, 0.0, 3, 100.0, 150.0, 0, False, 0,
                         P[1], r_head + 25.0)  # fmt: skip
    assert np.array_equal(labels, plain)
    # nor does a head the arms point away from (an arm hanging or swung in front of the chest)
    labels = np.where(truth == HEAD, HEAD, UNLABELED).astype(np.int32)
    below = 2.0 * shoulder - P[1]
    grid.label_by_chains(labels, HEAD, *args, UNLABELED, 3, 0.0, 3, 100.0, 150.0, 0, False,
                         0b0101, below, r_head + 25.0)  # fmt: skip
    assert np.array_equal(labels, plain)
