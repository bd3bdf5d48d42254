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
    lab = rng.integers(0, 3, len(G)).astype(np.int32)
    got = set(G.touching(lab, 1, 2).tolist())
    pos = {tuple(v): i for i, v in enumerate(idx)}
    offs = [np.array(o) for o in np.ndindex(3, 3, 3) if o != (1, 1, 1)]
    ref = set()
    for i, v in enumerate(idx):
        if lab[i] != 1:
            continue
        for o in offs:
            j = pos.get(tuple(v + o - 1))
            if j is not None and lab[j] == 2:
                ref.add(i)
                break
    assert got == ref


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
