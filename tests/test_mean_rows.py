"""voxmocap._core.mean_rows: numpy's points.mean(axis=0), bit for bit (labeling's centroids)."""

import numpy as np
import pytest

from voxmocap._core import mean_rows


@pytest.mark.parametrize("n", [1, 2, 7, 1000, 4001])
def test_equals_numpy_bitwise(n):
    rng = np.random.default_rng(n)
    # Magnitudes far apart make the sum's rounding depend on the order of the additions: a
    # pairwise or reordered sum differs in the last bits for most columns at these sizes.
    p = rng.normal(size=(n, 3)) * np.array([1e-3, 1.0, 1e6]) + rng.normal(size=(n, 1)) * 1e4
    got = mean_rows(p)
    assert got.shape == (3,)
    assert np.array_equal(got, p.mean(axis=0))


def test_selected_rows_and_strided_input():
    rng = np.random.default_rng(5)
    centers = rng.uniform(-2000.0, 2000.0, size=(3000, 3))
    labels = rng.integers(0, 10, size=3000)
    sel = centers[labels == 4]
    assert np.array_equal(mean_rows(sel), sel.mean(axis=0))
    # numpy sums the columns of F-ordered or strided rows pairwise: refused, not a near miss
    for view in (np.asfortranarray(centers), centers[::3]):
        with pytest.raises(ValueError, match="C-contiguous"):
            mean_rows(view)


def test_signed_zeros_and_empty():
    z = np.array([[-0.0, -0.0, 1.0], [-0.0, -0.0, 2.0]])
    got, want = mean_rows(z), z.mean(axis=0)
    assert np.array_equal(got, want) and np.array_equal(np.signbit(got), np.signbit(want))
    assert np.all(np.isnan(mean_rows(np.empty((0, 3)))))


@pytest.mark.parametrize(
    "bad", [np.zeros((4, 2)), np.zeros(3), np.zeros((4, 3), np.float32), np.zeros((4, 3), int)]
)
def test_rejects_other_arrays(bad):
    with pytest.raises(ValueError, match=r"points: expected a C-contiguous \(N, 3\) float64"):
        mean_rows(bad)
