"""The body module's rotation conversions give scipy's results (they replace
``Rotation.from_matrix(R).as_rotvec()`` and ``Rotation.from_rotvec(phi).as_matrix()`` in the
tracker's per-frame path for speed; the tracked poses must not change). With scipy 1.17.1 they
are equal bit for bit (measured); the tests allow a few ulps so that another scipy release,
which may order its arithmetic differently, does not fail them, and compare the rotations
themselves where a half turn leaves the sign of the rotation vector to rounding."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from voxmocap.body import (
    _matrix_from_rotvec,
    _rotvec_from_matrix,
    axis_angle_to_rotation,
    rotation_to_axis_angle,
)


def _same_matrix(a, b):
    return np.allclose(a, b, rtol=0.0, atol=1e-14)


def _same_rotvec(a, b):
    near_half_turn = np.linalg.norm(b) > np.pi - 1e-5
    if near_half_turn:  # phi and -phi' may both be right: compare the rotations
        return _same_matrix(
            Rotation.from_rotvec(a).as_matrix(), Rotation.from_rotvec(b).as_matrix()
        )
    return np.allclose(a, b, rtol=1e-14, atol=1e-15)


def _rotvecs(rng, n):
    u = rng.normal(size=(n, 3))
    u /= np.linalg.norm(u, axis=1)[:, None]
    return np.vstack(
        [
            rng.normal(size=(n, 3)),  # any angle, also beyond pi
            rng.normal(size=(n, 3)) * 1e-4,  # scipy's small-angle series
            u * 1e-3 * rng.uniform(0.999, 1.001, n)[:, None],  # either side of its switch
            u * (np.pi - rng.uniform(0.0, 1e-6, n))[:, None],  # near a half turn
            u * rng.uniform(0.0, np.pi, n)[:, None],
            np.eye(3)[rng.integers(0, 3, n)] * rng.uniform(-4, 4, n)[:, None],  # about an axis
            np.zeros((1, 3)),
            np.pi * np.eye(3),  # half turns: the quaternion's w is 0 (canonical sign)
        ]
    )


def test_matrix_from_rotvec_is_scipys():
    rng = np.random.default_rng(7)
    for v in _rotvecs(rng, 3000):
        assert _same_matrix(_matrix_from_rotvec(v), Rotation.from_rotvec(v).as_matrix()), v


def test_rotvec_from_matrix_is_scipys():
    rng = np.random.default_rng(8)
    V = _rotvecs(rng, 3000)
    mats = list(Rotation.from_rotvec(V).as_matrix())
    # products, as the tracker composes them (rounding leaves them orthonormal to ~1e-16)
    mats += list(mats[i] @ mats[-1 - i] for i in range(2000))
    mats += [np.eye(3), np.diag([-1.0, -1.0, 1.0]), np.diag([1.0, -1.0, -1.0])]
    for R in mats:
        assert _same_rotvec(_rotvec_from_matrix(R), Rotation.from_matrix(R).as_rotvec()), R


def test_not_quite_orthonormal_goes_to_scipy():
    # scipy orthogonalises these by SVD first; the copy must not take its own path
    R = Rotation.from_rotvec([0.3, -0.2, 0.9]).as_matrix()
    for eps in (1e-11, 1e-7, 1e-3):
        S = R + eps * np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
        assert _same_rotvec(_rotvec_from_matrix(S), Rotation.from_matrix(S).as_rotvec())


def test_public_conversions_round_trip_and_check_input():
    w, th = rotation_to_axis_angle(axis_angle_to_rotation([0.0, 0.6, 0.8], 2.0))
    np.testing.assert_allclose(w, [0.0, 0.6, 0.8], atol=1e-12)
    assert th == pytest.approx(2.0)
    with pytest.raises(ValueError, match="rotation matrix"):
        rotation_to_axis_angle(np.diag([1.0, 1.0, -1.0]))  # a reflection
    with pytest.raises(ValueError, match="rotation matrix"):
        rotation_to_axis_angle(2.0 * np.eye(3))
    with pytest.raises(ValueError, match="shape"):
        rotation_to_axis_angle(np.eye(2))
    with pytest.raises(ValueError, match="NaN"):
        axis_angle_to_rotation([np.nan, 0.0, 1.0], 0.5)
