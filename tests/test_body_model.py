"""Twist body model (Sec. 5): reference configuration, sign conventions, Jacobians, errors."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import voxmocap
from voxmocap.body import (
    ANGLE_NAMES,
    PART_NAMES,
    POINT_NAMES,
    BodyModel,
    default_dimensions,
    make_state,
    random_angles,
)

DEG = np.pi / 180

# Deliberately left/right asymmetric so that an index mix-up shows.
DIMS = {
    "torso": {"length": 500.0, "width": 360.0, "depth": 200.0},
    "head": {"length": 240.0, "radius": 100.0},
    "upper_arm_l": {"length": 300.0, "radius": 45.0},
    "upper_arm_r": {"length": 310.0, "radius": 45.0},
    "thigh_l": {"length": 440.0, "radius": 75.0},
    "thigh_r": {"length": 450.0, "radius": 75.0},
    "lower_arm_l": {"length": 420.0, "radius": 35.0},
    "lower_arm_r": {"length": 400.0, "radius": 35.0},
    "calf_l": {"length": 500.0, "radius": 50.0},
    "calf_r": {"length": 480.0, "radius": 50.0},
}

# By hand: lambda0 = (100, 180, 250); neck [0,0,λz]; shoulders [0, ±λy, 0.9 λz];
# hips [0, ±0.5 λy, -λz]; limbs along ±y (arms) and -z (legs).
REFERENCE_TORSO_FRAME = {
    "torso": (0, 0, 0),
    "head": (0, 0, 370),
    "upper_arm_l": (0, 330, 225),
    "upper_arm_r": (0, -335, 225),
    "thigh_l": (0, 90, -470),
    "thigh_r": (0, -90, -475),
    "lower_arm_l": (0, 690, 225),
    "lower_arm_r": (0, -690, 225),
    "calf_l": (0, 90, -940),
    "calf_r": (0, -90, -940),
    "neck": (0, 0, 250),
    "shoulder_l": (0, 180, 225),
    "shoulder_r": (0, -180, 225),
    "hip_l": (0, 90, -250),
    "hip_r": (0, -90, -250),
    "elbow_l": (0, 480, 225),
    "elbow_r": (0, -490, 225),
    "fingertips_l": (0, 900, 225),
    "fingertips_r": (0, -890, 225),
    "knee_l": (0, 90, -690),
    "knee_r": (0, -90, -700),
    "foot_l": (0, 90, -1190),
    "foot_r": (0, -90, -1180),
}


@pytest.fixture(scope="module")
def model():
    return BodyModel(DIMS)


def pose(model, **angles_deg):
    a = np.zeros(len(ANGLE_NAMES))
    for name, v in angles_deg.items():
        a[ANGLE_NAMES.index(name)] = v * DEG
    return make_state([0, 0, 0], None, a)


def P(points, name):
    return points[POINT_NAMES.index(name)]


def random_state(model, rng, theta0=None):
    R = Rotation.random(random_state=rng)
    omega = R.as_rotvec()
    omega /= np.linalg.norm(omega)
    theta = rng.uniform(0, np.pi) if theta0 is None else theta0
    return make_state(rng.uniform(-2000, 2000, 3), (omega, theta), random_angles(model, rng))


def test_names_follow_the_design():
    assert PART_NAMES == (
        "torso", "head", "upper_arm_l", "upper_arm_r", "thigh_l", "thigh_r",
        "lower_arm_l", "lower_arm_r", "calf_l", "calf_r",
    )  # fmt: skip
    assert POINT_NAMES[:10] == PART_NAMES
    assert POINT_NAMES[10:] == (
        "neck", "shoulder_l", "shoulder_r", "hip_l", "hip_r", "elbow_l", "elbow_r",
        "fingertips_l", "fingertips_r", "knee_l", "knee_r", "foot_l", "foot_r",
    )  # fmt: skip
    assert len(ANGLE_NAMES) == 16
    assert voxmocap.BodyModel is BodyModel


def test_reference_configuration_by_hand(model):
    t0 = np.array([100.0, -50.0, 1000.0])
    pts = model.points(make_state(t0))
    for name, expected in REFERENCE_TORSO_FRAME.items():
        np.testing.assert_allclose(P(pts, name), t0 + np.array(expected), atol=1e-9, err_msg=name)
    joints = model.joint_positions()
    np.testing.assert_allclose(joints["hip_l"], [0, 90, -250])
    np.testing.assert_allclose(joints["knee_r"], [0, -90, -700])


def test_default_dimensions_are_a_plausible_adult():
    d = default_dimensions(1750)
    standing = sum(d[p]["length"] for p in ("torso", "head", "thigh_l", "calf_l"))
    assert standing == pytest.approx(1750)
    pts = BodyModel(d).points(make_state([0, 0, 0]))
    span = P(pts, "fingertips_l")[1] - P(pts, "fingertips_r")[1]
    assert 0.95 * 1750 < span < 1.1 * 1750
    assert default_dimensions(1600)["thigh_l"]["length"] < d["thigh_l"]["length"]


@pytest.mark.parametrize(
    "angle, a, b, direction",
    [
        ("knee_flexion_l", "knee_l", "foot_l", (-1, 0, 0)),  # calf backward
        ("knee_flexion_r", "knee_r", "foot_r", (-1, 0, 0)),
        ("hip_flexion_l", "hip_l", "knee_l", (1, 0, 0)),  # thigh forward
        ("hip_flexion_r", "hip_r", "knee_r", (1, 0, 0)),
        ("hip_abduction_l", "hip_l", "knee_l", (0, 1, 0)),  # leg outward
        ("hip_abduction_r", "hip_r", "knee_r", (0, -1, 0)),
        ("elbow_flexion_l", "elbow_l", "fingertips_l", (1, 0, 0)),  # forearm forward
        ("elbow_flexion_r", "elbow_r", "fingertips_r", (1, 0, 0)),
        ("shoulder_flexion_l", "shoulder_l", "elbow_l", (1, 0, 0)),
        ("shoulder_flexion_r", "shoulder_r", "elbow_r", (1, 0, 0)),
        ("shoulder_abduction_l", "shoulder_l", "elbow_l", (0, 0, 1)),  # arm raised
        ("shoulder_abduction_r", "shoulder_r", "elbow_r", (0, 0, 1)),
        ("neck_flexion", "neck", "head", (1, 0, 0)),
        ("neck_lateral", "neck", "head", (0, 1, 0)),
    ],
)
def test_positive_angles_are_anatomical_directions(model, angle, a, b, direction):
    pts = model.points(pose(model, **{angle: 90}))
    d = P(pts, b) - P(pts, a)
    np.testing.assert_allclose(d / np.linalg.norm(d), direction, atol=1e-12)


def test_arm_down_and_humeral_rotation(model):
    # Arm at the side (abduction -90), elbow bent 90: forearm forward; internal rotation +90
    # turns it towards the body's midline.
    for side, medial in (("l", -1), ("r", 1)):
        kw = {f"shoulder_abduction_{side}": -90, f"elbow_flexion_{side}": 90}
        pts = model.points(pose(model, **kw))
        d = P(pts, f"elbow_{side}") - P(pts, f"shoulder_{side}")
        np.testing.assert_allclose(d / np.linalg.norm(d), [0, 0, -1], atol=1e-12)
        f = P(pts, f"fingertips_{side}") - P(pts, f"elbow_{side}")
        np.testing.assert_allclose(f / np.linalg.norm(f), [1, 0, 0], atol=1e-12)
        kw[f"shoulder_rotation_{side}"] = 90
        pts = model.points(pose(model, **kw))
        f = P(pts, f"fingertips_{side}") - P(pts, f"elbow_{side}")
        np.testing.assert_allclose(f / np.linalg.norm(f), [0, medial, 0], atol=1e-12)


def test_limits_and_orientation_flip(model):
    knee = ANGLE_NAMES.index("knee_flexion_l")
    assert model.lower[knee] == 0 and model.upper[knee] == pytest.approx(150 * DEG)
    flipped = model.with_orientation(-1)
    assert flipped.orientation == -1
    assert flipped.lower[knee] == pytest.approx(-150 * DEG) and flipped.upper[knee] == 0
    abd = ANGLE_NAMES.index("shoulder_abduction_l")  # about x on a limb: unchanged
    assert flipped.lower[abd] == model.lower[abd] and flipped.upper[abd] == model.upper[abd]
    assert BodyModel(DIMS, orientation=-1).lower[knee] == pytest.approx(-150 * DEG)


def test_flipped_orientation_describes_the_same_body(model):
    # Sec. 7.3: the other orientation fits the same points with left and right exchanged, with
    # angles inside ITS limits: that is what makes the two fits comparable.
    rng = np.random.default_rng(1)
    sym = BodyModel(default_dimensions(1800))
    other = sym.with_orientation(-1)
    swap = [POINT_NAMES.index(n[:-1] + ("r" if n[-1] == "l" else "l")) if n[-2:] in ("_l", "_r")
            else i for i, n in enumerate(POINT_NAMES)]  # fmt: skip
    for _ in range(20):
        x = random_state(sym, rng)
        y = sym.flip_state(x)
        assert other.within_limits(y, tol=1e-12)
        np.testing.assert_allclose(other.points(y), sym.points(x)[swap], atol=1e-9)
        np.testing.assert_allclose(other.flip_state(y)[7:], x[7:], atol=1e-12)


def test_translation_moves_every_point_equally(model):
    rng = np.random.default_rng(2)
    x = random_state(model, rng)
    dt = np.array([123.0, -45.0, 678.0])
    y = x.copy()
    y[:3] += dt
    np.testing.assert_allclose(model.points(y) - model.points(x), np.tile(dt, (23, 1)), atol=1e-9)


def test_torso_rotation_rotates_every_point_about_t0(model):
    rng = np.random.default_rng(3)
    for _ in range(5):
        x = random_state(model, rng)
        R0 = Rotation.from_rotvec(x[6] * x[3:6]).as_matrix()
        Q = Rotation.random(random_state=rng).as_matrix()
        y = make_state(x[:3], Q @ R0, x[7:])
        p, q = model.points(x) - x[:3], model.points(y) - x[:3]
        np.testing.assert_allclose(q, p @ Q.T, atol=1e-8)


def fd_jacobian(model, x, h=1e-6):
    J = np.empty((69, 23))
    for k in range(23):
        e = np.zeros(23)
        e[k] = h
        J[:, k] = (model.points(x + e) - model.points(x - e)).ravel() / (2 * h)
    return J


def test_jacobian_matches_central_differences(model):
    rng = np.random.default_rng(4)
    specials = [0.0, 1e-9, 1e-5, 3e-3, 0.02, np.pi - 1e-3, np.pi - 1e-7, np.pi, np.pi + 1e-4]
    states = [random_state(model, rng, theta0=t) for t in specials]
    states += [random_state(model, rng) for _ in range(100)]
    # omega0 of Eq. (9) need not be unit; the Jacobian holds for any omega0.
    x = random_state(model, rng)
    x[3:6] *= 1.7
    states.append(x)
    for x in states:
        J = model.jacobian(x)
        assert J.shape == (69, 23)
        Jfd = fd_jacobian(model, x)
        err = np.abs(J - Jfd).max() / np.abs(Jfd).max()
        assert err < 1e-6, (x[6], err)


def test_jacobian_sparsity_follows_the_chains(model):
    x = random_state(model, np.random.default_rng(5))
    J = model.jacobian(x)
    foot_r = POINT_NAMES.index("foot_r")
    moving = {ANGLE_NAMES.index(n) for n in ("hip_flexion_r", "hip_abduction_r", "knee_flexion_r")}
    for a in range(16):
        block = J[3 * foot_r : 3 * foot_r + 3, 7 + a]
        assert (np.abs(block).max() > 1e-6) == (a in moving), ANGLE_NAMES[a]


def test_error_state_jacobian(model):
    # d points / d [t0, delta phi, theta] with R0 <- exp(delta phi) R0 (what the filter uses).
    rng = np.random.default_rng(6)
    x = random_state(model, rng)
    J = model.core.jacobian_error_state(x)
    R0 = Rotation.from_rotvec(x[6] * x[3:6])
    h = 1e-6
    for k in range(3):
        d = np.zeros(3)
        d[k] = h
        plus = make_state(x[:3], (Rotation.from_rotvec(d) * R0).as_matrix(), x[7:])
        minus = make_state(x[:3], (Rotation.from_rotvec(-d) * R0).as_matrix(), x[7:])
        col = (model.points(plus) - model.points(minus)).ravel() / (2 * h)
        np.testing.assert_allclose(J[:, 3 + k], col, atol=1e-5 * np.abs(col).max())
    np.testing.assert_allclose(J[:, 6:], model.jacobian(x)[:, 7:])


def test_exponential_is_continuous_through_pi_and_zero(model):
    rng = np.random.default_rng(7)
    x = random_state(model, rng, theta0=np.pi)
    for theta in (np.pi - 1e-9, np.pi + 1e-9):
        y = x.copy()
        y[6] = theta
        np.testing.assert_allclose(model.points(y), model.points(x), atol=1e-5)
    y = x.copy()
    y[6] = 1e-12
    z = x.copy()
    z[6] = 0.0
    np.testing.assert_allclose(model.points(y), model.points(z), atol=1e-8)


def test_part_poses_and_points_on_parts(model):
    rng = np.random.default_rng(8)
    x = random_state(model, rng)
    pts = model.points(x)
    T = model.part_poses(x)
    assert T.shape == (10, 4, 4)
    for k, part in enumerate(PART_NAMES):
        np.testing.assert_allclose(T[k, :3, :3] @ T[k, :3, :3].T, np.eye(3), atol=1e-12)
        np.testing.assert_allclose(T[k, :3, 3], P(pts, part), atol=1e-9)
    for part, end in (("calf_l", "foot_l"), ("lower_arm_r", "fingertips_r"), ("thigh_r", "knee_r")):
        k = PART_NAMES.index(part)
        half = DIMS[part]["length"] / 2
        got = model.points_on_part(k, [[0, 0, half], [0, 0, -half]], x)
        np.testing.assert_allclose(got[0], P(pts, end), atol=1e-9)
        assert model.points_on_part(part, np.zeros((0, 3)), x).shape == (0, 3)
    # Torso local frame is the torso frame: its local z is the body's up axis.
    np.testing.assert_allclose(
        model.points_on_part(0, [[0, 0, 250]], x)[0], P(pts, "neck"), atol=1e-9
    )


def test_bad_input_raises_value_error(model):
    x = make_state([0, 0, 1000])
    with pytest.raises(ValueError, match="state"):
        model.points(np.zeros(22))
    with pytest.raises(ValueError, match="state"):
        model.jacobian(np.zeros((23, 1)))
    bad = x.copy()
    bad[9] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        model.points(bad)
    with pytest.raises(ValueError, match="NaN"):
        model.core.points(bad)  # the C++ layer checks too
    with pytest.raises(ValueError, match="local_points"):
        model.points_on_part(1, np.zeros((4, 2)), x)
    with pytest.raises(ValueError, match="part_index"):
        model.points_on_part(10, np.zeros((1, 3)), x)
    with pytest.raises(ValueError, match="part_index"):
        model.points_on_part("tail", np.zeros((1, 3)), x)
    bad_sizes = (("calf_l", "length", 0.0), ("torso", "width", -1.0), ("head", "radius", np.nan))
    for part, key, value in bad_sizes:
        dims = {p: dict(v) for p, v in DIMS.items()}
        dims[part][key] = value
        with pytest.raises(ValueError, match=part):
            BodyModel(dims)
    with pytest.raises(ValueError, match="missing"):
        BodyModel({"torso": DIMS["torso"]})
    with pytest.raises(ValueError, match="orientation"):
        BodyModel(DIMS, orientation=0)
    with pytest.raises(ValueError, match="height"):
        default_dimensions(-5)
    with pytest.raises(ValueError, match="R0"):
        make_state([0, 0, 0], np.ones((3, 3)))


def test_arrays_of_other_layouts_are_accepted(model):
    rng = np.random.default_rng(9)
    x = random_state(model, rng)
    local = rng.normal(size=(5, 3))
    ref = model.points_on_part(3, local, x)
    np.testing.assert_allclose(model.points_on_part(3, np.asfortranarray(local), x), ref)
    np.testing.assert_allclose(model.points_on_part(3, local.astype(np.float32), x), ref, atol=1e-3)
    wide = np.zeros((5, 6))
    wide[:, ::2] = local
    np.testing.assert_allclose(model.points_on_part(3, wide[:, ::2], x), ref)
    np.testing.assert_allclose(model.points(list(x)), model.points(x))


def test_dimensions_view_is_the_models_own_dimensions_uncopied():
    model = BodyModel(default_dimensions())
    view = model.dimensions_view
    assert view == model.dimensions
    assert model.dimensions_view is view  # no copy per call (the per-frame stages read it)
    copied = model.dimensions
    copied["torso"]["length"] += 100.0  # the copy is the caller's to change
    assert (
        model.dimensions_view["torso"]["length"]
        == view["torso"]["length"]
        != copied["torso"]["length"]
    )
