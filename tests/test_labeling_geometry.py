"""C++ labeling geometry (voxmocap._core.OccupancyGrid) against brute-force numpy."""

import numpy as np
import pytest

from voxmocap._core import GrowParams, HeadSearchParams, OccupancyGrid, Template


def _grid(n=12):
    g = np.stack(np.meshgrid(*[np.arange(-n, n + 1)] * 3, indexing="ij"), -1).reshape(-1, 3)
    return g


def _ball_on_box():
    g = _grid()
    ball = g[np.linalg.norm(g - [0, 0, 7], axis=1) <= 4]
    box = g[(abs(g[:, 0]) <= 3) & (abs(g[:, 1]) <= 5) & (g[:, 2] <= 2) & (g[:, 2] >= -10)]
    return np.unique(np.vstack([ball, box]), axis=0).astype(np.int32)


def test_grid_surface_and_centers():
    idx = _ball_on_box()
    G = OccupancyGrid(idx, [10.0, 20.0, 30.0], 25.0)
    np.testing.assert_allclose(G.centers, [10, 20, 30] + idx * 25.0)
    occ = {tuple(v) for v in idx}
    faces = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]])
    ref = [any(tuple(v + f) not in occ for f in faces) for v in idx]
    np.testing.assert_array_equal(G.surface, ref)
    assert G.voxel_at(G.centers[17] + 5.0) == 17
    assert G.voxel_at([1e5, 0, 0]) == -1


def test_components_six_versus_26():
    idx = np.array([[0, 0, 0], [1, 0, 0], [2, 1, 0], [5, 5, 5], [5, 5, 6], [5, 6, 6]], np.int32)
    G = OccupancyGrid(idx, [0, 0, 0], 25.0)
    lab = np.full(len(G), -1, np.int32)
    comp26, sizes26 = G.components(lab, -1, 26)
    comp6, sizes6 = G.components(lab, -1, 6)
    assert list(sizes26) == [3, 3]
    assert list(sizes6) == [3, 2, 1]  # (2,1,0) only touches (1,0,0) along an edge
    assert comp6[2] != comp6[1] and comp26[2] == comp26[1]
    lab[:3] = 5
    comp, sizes = G.components(lab, 5, 26)
    assert list(sizes) == [3] and (comp[3:] == -1).all()
    with pytest.raises(ValueError, match="connectivity"):
        G.components(lab, 5, 8)


def test_touching_matches_brute_force():
    rng = np.random.default_rng(1)
    idx = _ball_on_box()
    G = OccupancyGrid(idx, [0, 0, 0], 25.0)
    pos = {tuple(v): i for i, v in enumerate(idx)}
    offs = [np.array(o) for o in np.ndindex(3, 3, 3) if o != (1, 1, 1)]
    # Equal shares, then a small label 2 (the kernel then walks round the smaller set).
    for p in ((1 / 3, 1 / 3, 1 / 3), (0.1, 0.85, 0.05)):
        lab = rng.choice(3, len(G), p=p).astype(np.int32)
        for a, b in ((1, 2), (2, 1)):
            got = G.touching(lab, a, b).tolist()
            ref = []
            for i, v in enumerate(idx):
                if lab[i] != a:
                    continue
                for o in offs:
                    j = pos.get(tuple(v + o - 1))
                    if j is not None and lab[j] == b:
                        ref.append(i)
                        break
            assert got == ref  # same voxels, ascending


def test_crust_searches_find_the_ball():
    idx = _ball_on_box()
    G = OccupancyGrid(idx, [0, 0, 0], 25.0)
    lab = np.full(len(G), -1, np.int32)
    r = G.find_crust_center(lab, -1, 75.0, 115.0)
    assert r.found and np.linalg.norm(np.asarray(r.center) - [0, 0, 175]) <= 25
    h = G.find_head(lab, -1, HeadSearchParams())
    assert h.found and np.linalg.norm(np.asarray(h.center) - [0, 0, 175]) <= 25
    assert h.radius in HeadSearchParams().radii
    # A local search far from the ball cannot reach it.
    loc = G.find_crust_center(lab, -1, 75.0, 115.0, [0.0, 0.0, -200.0], 60.0)
    assert np.linalg.norm(np.asarray(loc.center) - [0, 0, -200]) <= 60
    cands = G.find_head_candidates(lab, -1, HeadSearchParams(), 3, 150.0)
    assert 1 <= len(cands) <= 3
    c = np.array([x.center for x in cands])
    assert all(np.linalg.norm(c[i] - c[j]) >= 150 for i in range(len(c)) for j in range(i))
    with pytest.raises(ValueError, match="radii"):
        G.find_crust_center(lab, -1, 100.0, 50.0)


def test_fit_template_finds_a_tilted_cylinder_axis():
    g = _grid(16)
    axis = np.array([0.3, -0.2, -1.0])
    axis /= np.linalg.norm(axis)
    d = g @ axis
    perp = np.linalg.norm(g - np.outer(d, axis), axis=1)
    idx = g[(d >= 0) & (d <= 14) & (perp <= 3)].astype(np.int32)
    G = OccupancyGrid(idx, [0, 0, 0], 25.0)
    lab = np.full(len(G), -1, np.int32)
    start = Template([0.0, 0.0, 0.0], [0.0, 0.3, -1.0], [0.0, 1.0, 0.0], 300.0, 100.0)
    fit = G.fit_template(lab, -1, start, 50, 1e-4)
    assert fit.converged
    assert np.degrees(np.arccos(np.dot(fit.template.axis, axis))) < 3.0
    inside = G.inside(lab, -1, fit.template)
    assert inside.sum() == fit.members > 0


def test_grow_template_stops_at_the_box():
    # A 9 x 13 x 21 voxel box: grown from a small template at its top face.
    g = _grid(12)
    box = (abs(g[:, 0]) <= 4) & (abs(g[:, 1]) <= 6) & (g[:, 2] <= 10) & (g[:, 2] >= -10)
    idx = g[box].astype(np.int32)
    G = OccupancyGrid(idx, [0, 0, 0], 25.0)
    lab = np.full(len(G), -1, np.int32)
    small = Template([0.0, 0.0, 250.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0], 50.0, 25.0)
    p = GrowParams()
    p.step = 25.0
    grown = G.grow_template(lab, -1, small, p)
    t = grown.template
    assert abs(t.length - 500.0) <= 50.0
    assert abs(max(t.r_width, t.r_depth) - 150.0) <= 50.0
    assert abs(min(t.r_width, t.r_depth) - 100.0) <= 50.0
    assert abs(abs(np.dot(t.width_axis, [0, 1, 0])) - 1.0) < 0.1  # the wide side is y


def test_assign_mahalanobis_matches_numpy():
    rng = np.random.default_rng(2)
    idx = _ball_on_box()
    G = OccupancyGrid(idx, [0, 0, 0], 25.0)
    lab = np.full(len(G), -1, np.int32)
    lab[::7] = 3
    K = 4
    c = rng.normal(0, 150, (K, 3))
    R = np.stack([np.linalg.qr(rng.normal(size=(3, 3)))[0] for _ in range(K)])
    sig = rng.uniform(20, 120, (K, 3))
    got = G.assign_mahalanobis(lab, -1, c, R.reshape(K, 9), sig, 9.0)
    x = G.centers
    local = np.einsum("kji,mkj->mki", R, x[:, None, :] - c[None])
    d2 = ((local / sig[None]) ** 2).sum(axis=2)
    ref = np.where(d2.min(axis=1) <= 9.0, d2.argmin(axis=1), -1)
    ref[lab != -1] = -1
    np.testing.assert_array_equal(got, ref)
    with pytest.raises(ValueError, match="rotations"):
        G.assign_mahalanobis(lab, -1, c, R.reshape(K, 9)[:2], sig, 9.0)


def test_bad_inputs_raise_value_errors():
    with pytest.raises(ValueError, match=r"\(M, 3\)"):
        OccupancyGrid(np.zeros((4, 2), np.int32), [0, 0, 0], 25.0)
    with pytest.raises(ValueError, match="repeats"):
        OccupancyGrid(np.zeros((2, 3), np.int32), [0, 0, 0], 25.0)
    with pytest.raises(ValueError, match="voxel_size"):
        OccupancyGrid(np.zeros((1, 3), np.int32), [0, 0, 0], 0.0)
    with pytest.raises(ValueError, match="cells"):
        OccupancyGrid(np.array([[0, 0, 0], [5000, 5000, 5000]], np.int32), [0, 0, 0], 1.0)
    G = OccupancyGrid(_ball_on_box(), [0, 0, 0], 25.0)
    with pytest.raises(ValueError, match="labels"):
        G.components(np.zeros(3, np.int32), 0)
    with pytest.raises(ValueError, match="axis"):
        Template([0, 0, 0], [0, 0, 0], [0, 1, 0], 10.0, 5.0)
    # Fortran-ordered and int64 indices are accepted (converted), empty sets are fine.
    idx = np.asfortranarray(_ball_on_box().astype(np.int64))
    assert len(OccupancyGrid(idx, [0, 0, 0], 25.0)) == len(idx)
    empty = OccupancyGrid(np.zeros((0, 3), np.int32), [0, 0, 0], 25.0)
    assert len(empty) == 0
    assert not empty.find_head(np.zeros(0, np.int32), -1).found


def _surface_distance_numpy(p, start, end, width, r_w, r_d, rounded):
    """Brute-force reference of PartShape::distance."""
    seg = end - start
    length = np.linalg.norm(seg)
    z = seg / length
    w = width - (width @ z) * z
    w /= np.linalg.norm(w)
    x = np.cross(z, w)
    d = p - start
    s, u, v = d @ z, d @ w, d @ x
    if rounded and s > length:
        return np.linalg.norm(p - end) - r_w
    c, rho = np.hypot(u, v), np.hypot(u / r_w, v / r_d)
    d_cross = c * (1 - 1 / rho) if rho > 1e-12 else -min(r_w, r_d)
    d_along = max(-s, s - length)
    return np.hypot(d_along, d_cross) if d_along > 0 and d_cross > 0 else max(d_cross, d_along)


def test_assign_nearest_surface_matches_numpy():
    rng = np.random.default_rng(5)
    idx = np.unique(np.vstack([rng.integers(-10, 11, size=(600, 3)), [[0, 0, 0]]]), axis=0)
    G = OccupancyGrid(idx.astype(np.int32), [0.0, 0.0, 0.0], 25.0)
    starts = np.array([[0.0, 0.0, 150.0], [0.0, 60.0, 0.0], [-40.0, -80.0, -30.0]])
    ends = np.array([[0.0, 0.0, -150.0], [0.0, 200.0, -90.0], [-40.0, -80.0, -230.0]])
    widths = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.3, 1.0, 0.0]])
    radii = np.array([[90.0, 50.0], [30.0, 30.0], [45.0, 45.0]])
    rounded = np.array([False, True, True])
    lab = np.full(len(G), -1, np.int32)
    lab[::7] = 3  # not selected
    origin = int(np.flatnonzero(np.all(G.centers == 0.0, axis=1))[0])
    lab[origin] = -1
    part, best, second = G.assign_nearest_surface(
        lab, -1, starts, ends, widths, radii, rounded, 60.0
    )
    sel = lab == -1
    shapes = list(zip(starts, ends, widths, *radii.T, rounded, strict=True))
    ref = np.array([[_surface_distance_numpy(p, *q) for q in shapes] for p in G.centers])
    order = np.sort(ref, axis=1)
    np.testing.assert_allclose(best[sel], order[sel, 0], atol=1e-9)
    np.testing.assert_allclose(second[sel], order[sel, 1], atol=1e-9)
    expect = np.where(order[:, 0] <= 60.0, ref.argmin(axis=1), -1)
    np.testing.assert_array_equal(part[sel], expect[sel])
    assert np.all(part[~sel] == -1) and np.all(np.isinf(best[~sel]))
    assert (part == 0).any() and (part == 1).any() and (part == 2).any() and (part[sel] == -1).any()
    # Inside the middle of the torso-like cylinder: minus the smaller radius.
    assert best[origin] == pytest.approx(-50.0) and part[origin] == 0


def test_assign_nearest_surface_bad_inputs():
    G = OccupancyGrid(np.array([[0, 0, 0], [1, 0, 0]], np.int32), [0.0, 0.0, 0.0], 25.0)
    lab = np.full(2, -1, np.int32)
    s, e, w = np.zeros((2, 3)), np.ones((2, 3)), np.tile([0.0, 1.0, 0.0], (2, 1))
    r, ro = np.full((2, 2), 10.0), np.zeros(2, bool)
    with pytest.raises(ValueError, match="radii"):
        G.assign_nearest_surface(lab, -1, s, e, w, np.full((2, 3), 10.0), ro)
    with pytest.raises(ValueError, match="same K"):
        G.assign_nearest_surface(lab, -1, s, e[:1], w, r, ro)
    with pytest.raises(ValueError, match="rounded"):
        G.assign_nearest_surface(lab, -1, s, e, w, r, np.zeros(3, bool))
    with pytest.raises(ValueError, match="positive radii"):
        G.assign_nearest_surface(lab, -1, s, e, w, np.zeros((2, 2)), ro)
    with pytest.raises(ValueError, match="one entry per voxel"):
        G.assign_nearest_surface(np.full(3, -1, np.int32), -1, s, e, w, r, ro)
    # Fortran-ordered and non-contiguous inputs give the same answer as C-ordered ones.
    a = G.assign_nearest_surface(lab, -1, s, e, w, r, ro)
    b = G.assign_nearest_surface(lab, -1, np.asfortranarray(s), e, w, np.asfortranarray(r), ro)
    strided = np.zeros((2, 6))
    strided[:, ::2] = s
    c = G.assign_nearest_surface(lab, -1, strided[:, ::2], e, w, r, ro)
    for x, y in ((a, b), (a, c)):
        for u, v in zip(x, y, strict=True):
            np.testing.assert_array_equal(u, v)
    # No parts: nothing assigned.
    part, best, _ = G.assign_nearest_surface(
        lab, -1, np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 2)),
        np.zeros(0, bool),
    )  # fmt: skip
    assert np.all(part == -1) and np.all(np.isinf(best))
