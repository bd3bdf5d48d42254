"""The Sec. 7.2 body-length network against an independently built joint Gaussian."""

import numpy as np
import pytest

from voxmocap.bayes import (
    ANTHROPOMETRIC_PROPORTIONS,
    LENGTH_PARTS,
    TABLE3_PROPORTIONS,
    BodyLengthNetwork,
    BodyLengthParams,
    LinearGaussianNetwork,
)

# Independent construction: each node written out by hand as mean + L @ e with the 14 noise
# terms e ~ N(0, diag(s^2)) of Table 3, in this order.
NOISE = ["T", "Th", "C", "UA", "LA", "Thm", "Thm0", "Cm", "Cm0", "UAm", "UAm0", "LAm", "LAm0", "H"]
SIG = np.array([300, 100, 100, 100, 100, 200, 100, 200, 100, 200, 100, 200, 100, 100], float)


# The default weights on Torso: Drillis & Contini's proportions of height (Winter, Fig. 4.1:
# hip 0.530, knee 0.285, upper arm 0.186, forearm + hand 0.254) over the torso's, 1 - 0.16
# (head with neck) - 0.530 = 0.31. Table 3 has 0.9, 1.0, 0.55, 0.75.
W = {
    "thigh": 0.245 / 0.31,
    "calf": 0.285 / 0.31,
    "upper_arm": 0.186 / 0.31,
    "lower_arm": 0.254 / 0.31,
}


def _hand_joint():
    """Joint mean and covariance of Fig. 13 from hand-expanded linear expressions."""
    e = {k: np.eye(len(NOISE))[i] for i, k in enumerate(NOISE)}
    T = (500.0, e["T"])
    Th = (W["thigh"] * 500, W["thigh"] * e["T"] + e["Th"])
    C = (W["calf"] * 500, W["calf"] * e["T"] + e["C"])
    UA = (W["upper_arm"] * 500, W["upper_arm"] * e["T"] + e["UA"])
    LA = (W["lower_arm"] * 500, W["lower_arm"] * e["T"] + e["LA"])
    nodes = {"Torso": T, "Thigh": Th, "Calf": C, "UpperArm": UA, "LowerArm": LA}
    for latent, m, p in [("Thigh", "Thm", "Thm0"), ("Calf", "Cm", "Cm0"),
                         ("UpperArm", "UAm", "UAm0"), ("LowerArm", "LAm", "LAm0")]:  # fmt: skip
        mu, row = nodes[latent]
        nodes[m] = (mu, row + e[m])
        nodes[p] = (mu, row + e[p])
    nodes["Height"] = (T[0] + Th[0] + C[0], T[1] + Th[1] + C[1] + e["H"])
    names = list(nodes)
    mean = np.array([nodes[n][0] for n in names])
    L = np.array([nodes[n][1] for n in names])
    return names, mean, L @ np.diag(SIG**2) @ L.T


def _information_posterior(names, mean, cov, evidence):
    """Posterior of the hidden nodes via the precision matrix (a different route)."""
    Lam = np.linalg.inv(cov)
    o = [names.index(k) for k in evidence]
    h = [i for i in range(len(names)) if i not in o]
    x_o = np.array(list(evidence.values()), float)
    Lhh = Lam[np.ix_(h, h)]
    post_cov = np.linalg.inv(Lhh)
    post_mean = mean[h] - post_cov @ Lam[np.ix_(h, o)] @ (x_o - mean[o])
    return [names[i] for i in h], post_mean, post_cov


def test_joint_matches_hand_built_gaussian():
    bn = BodyLengthNetwork()
    names, mean, cov = _hand_joint()
    mu, sigma = bn.network.joint()
    order = [bn.network.names.index(n) for n in names]
    np.testing.assert_allclose(mu[order], mean, rtol=1e-12)
    np.testing.assert_allclose(sigma[np.ix_(order, order)], cov, rtol=1e-10, atol=1e-6)


@pytest.mark.parametrize(
    "evidence",
    [
        {"Thm": 380.0, "Cm": 520.0, "UAm": 250.0, "LAm": 330.0, "Height": 1450.0},
        {"Thm": 300.0, "Height": 1200.0, "Thm0": 350.0, "Cm0": 410.0},
        {"Height": 1600.0},
        {"Thm": 400.0, "Cm": 400.0, "UAm": 300.0, "LAm": 300.0, "Thm0": 420.0, "Cm0": 430.0,
         "UAm0": 280.0, "LAm0": 260.0, "Height": 1500.0},
    ],
)  # fmt: skip
def test_posterior_matches_precision_form(evidence):
    net = BodyLengthNetwork().network
    names, mean, cov = _hand_joint()
    ref_names, ref_mean, ref_cov = _information_posterior(names, mean, cov, evidence)
    got_names, got_mean, got_cov = net.posterior(evidence)
    order = [got_names.index(n) for n in ref_names]
    np.testing.assert_allclose(got_mean[order], ref_mean, rtol=1e-9, atol=1e-7)
    np.testing.assert_allclose(got_cov[np.ix_(order, order)], ref_cov, rtol=1e-8, atol=1e-6)


def test_posterior_moves_toward_evidence_and_height_couples_parts():
    net = BodyLengthNetwork().network
    names, mean, _ = net.posterior({"Height": 1800.0})
    # Prior mean of Torso + Thigh + Calf is 1400; a taller person lengthens all three.
    for node, prior in (("Torso", 500), ("Thigh", 500 * W["thigh"]), ("Calf", 500 * W["calf"])):
        assert mean[names.index(node)] > prior
    total = sum(mean[names.index(n)] for n in ("Torso", "Thigh", "Calf"))
    assert 1400 < total < 1800


def test_default_proportions_are_anthropometric():
    # The weights on Torso are a published table's in the model's terms, not Table 3's.
    assert BodyLengthParams().proportions == pytest.approx(W)
    assert ANTHROPOMETRIC_PROPORTIONS == pytest.approx(W)
    assert TABLE3_PROPORTIONS == {"thigh": 0.9, "calf": 1.0, "upper_arm": 0.55, "lower_arm": 0.75}
    # Height and the calf alone: the thigh takes 0.79 of the torso's share, not Table 3's 0.9
    # (which made the torso short and the thigh long, the hips high when tracking).
    evidence = {"Height": 1500.0, "Cm": 490.0}
    for props, want in ((None, W["thigh"]), (TABLE3_PROPORTIONS, 0.9)):
        net = BodyLengthNetwork(BodyLengthParams(proportions=props) if props else None).network
        names, mean, _ = net.posterior(evidence)
        ratio = mean[names.index("Thigh")] / mean[names.index("Torso")]
        assert ratio == pytest.approx(want, abs=0.03)


def test_generic_network_small_example():
    # X ~ N(1, 2^2), Y | X ~ N(3 + 2X, 1): E[X | Y=9] by hand = 1 + 8/17 * (9 - 5).
    net = LinearGaussianNetwork()
    net.add_node("X", sigma=2.0, alpha=1.0)
    net.add_node("Y", ["X"], [2.0], sigma=1.0, alpha=3.0)
    names, mean, cov = net.posterior({"Y": 9.0})
    assert names == ("X",)
    assert mean[0] == pytest.approx(1 + 8 / 17 * 4)
    assert cov[0, 0] == pytest.approx(4 - 64 / 17)


def test_network_rejects_bad_input():
    net = LinearGaussianNetwork()
    net.add_node("X", sigma=1.0)
    with pytest.raises(ValueError, match="first"):
        net.add_node("Y", ["Z"], [1.0])
    with pytest.raises(ValueError, match="weights"):
        net.add_node("Y", ["X"], [1.0, 2.0])
    with pytest.raises(ValueError, match="sigma"):
        net.add_node("Y", ["X"], [1.0], sigma=0.0)
    with pytest.raises(ValueError, match="unknown"):
        net.posterior({"Q": 1.0})
    bn = BodyLengthNetwork()
    with pytest.raises(ValueError, match="unknown parts"):
        bn.update({"forearm": 10.0})
    with pytest.raises(ValueError, match="height"):
        bn.set_height(-5.0)
    with pytest.raises(ValueError, match="proportions"):
        BodyLengthParams(proportions={"thigh": 0.9})


def test_refinement_converges_within_five_frames():
    # Noisy measurements of a fixed person, as labeling would give them frame by frame.
    rng = np.random.default_rng(3)
    truth = {"thigh": 430.0, "calf": 440.0, "upper_arm": 300.0, "lower_arm": 270.0}
    bn = BodyLengthNetwork()
    bn.set_height(1420.0)
    frames = 0
    while not bn.converged and frames < 20:
        z = {k: (v + rng.normal(0, 5), v + rng.normal(0, 5)) for k, v in truth.items()}
        est = bn.update(z)
        frames += 1
    assert bn.converged
    assert frames <= 5
    assert est.change < 3.0
    assert set(est.lengths) == set(LENGTH_PARTS)
    # The first step cannot be "converged": there is nothing to compare with.
    assert not bn.history[0].converged and bn.history[0].change == float("inf")


def test_past_nodes_damp_frame_to_frame_changes():
    # Observing a past node at its own posterior mean leaves the estimate where it is (the
    # fixed point of the refinement); a new, different measurement then moves the estimate
    # less than it would without the past nodes: they carry the earlier frames' evidence.
    z1 = {"thigh": 520.0, "calf": 380.0, "upper_arm": 320.0, "lower_arm": 250.0}
    z2 = {"thigh": 400.0, "calf": 380.0, "upper_arm": 320.0, "lower_arm": 250.0}
    bn = BodyLengthNetwork()
    bn.set_height(1450.0)
    first = bn.update(z1).lengths["thigh"]
    again = bn.update(z1)
    assert again.lengths["thigh"] == pytest.approx(first, abs=1e-9)
    assert again.converged
    with_memory = bn.update(z2).lengths["thigh"]
    fresh = BodyLengthNetwork()
    fresh.set_height(1450.0)
    without_memory = fresh.update(z2).lengths["thigh"]
    assert without_memory < with_memory < first


def test_height_rule_when_not_standing():
    bn = BodyLengthNetwork()
    # Sitting: the measured height is far below the measured torso + thigh + calf.
    assert bn.set_height(900.0, measured_sum=1400.0) == 1400.0
    assert bn.set_height(1380.0, measured_sum=1400.0) == 1380.0  # within the slack
    custom = BodyLengthNetwork(BodyLengthParams(height_slack=10.0))
    assert custom.set_height(1380.0, measured_sum=1400.0) == 1400.0


def test_missing_measurements_are_left_out():
    bn = BodyLengthNetwork()
    bn.set_height(1450.0)
    est = bn.update({"thigh": (np.nan, 450.0), "calf": None})
    assert np.isfinite(list(est.lengths.values())).all()
    names, mean, _ = bn.network.posterior({"Thm": 450.0, "Height": 1450.0})
    assert est.lengths["thigh"] == pytest.approx(mean[names.index("Thigh")])


def test_whole_limb_nodes_and_step_sigmas():
    # Armm = UpperArm + LowerArm + e (sigma limb_sigma): the posterior against the joint
    # Gaussian built by hand from Fig. 13 plus that node, by the precision route.
    names, mean, cov = _hand_joint()
    w = np.zeros(len(names))
    w[names.index("UpperArm")] = w[names.index("LowerArm")] = 1.0
    s = BodyLengthParams().limb_sigma
    names = [*names, "Armm"]
    mean = np.append(mean, w @ mean[: len(w)])
    row = cov @ w
    cov = np.block([[cov, row[:, None]], [row[None, :], np.array([[w @ row + s**2]])]])
    evidence = {"Armm": 780.0, "Height": 1520.0, "Cm": 500.0}
    ref_names, ref_mean, _ = _information_posterior(names, mean, cov, evidence)
    got_names, got_mean, _ = BodyLengthNetwork().network.posterior(evidence)
    for n, v in zip(ref_names, ref_mean, strict=True):
        assert got_mean[got_names.index(n)] == pytest.approx(v, rel=1e-9)
    # update(): "arm" feeds Armm; a step sigma replaces the node's sigma for that step.
    bn = BodyLengthNetwork()
    bn.set_height(1520.0)
    est = bn.update({"arm": (770.0, 790.0), "calf": 500.0})
    assert est.lengths["upper_arm"] + est.lengths["lower_arm"] == pytest.approx(
        ref_mean[ref_names.index("UpperArm")] + ref_mean[ref_names.index("LowerArm")], rel=1e-9
    )
    tight, loose = BodyLengthNetwork(), BodyLengthNetwork()
    for b in (tight, loose):
        b.set_height(1520.0)
    arm_t = tight.update({"arm": 900.0}, {"arm": 10.0}).lengths
    arm_l = loose.update({"arm": 900.0}, {"arm": 400.0}).lengths
    total = lambda x: x["upper_arm"] + x["lower_arm"]  # noqa: E731
    assert abs(total(arm_t) - 900.0) < 20.0 < abs(total(arm_l) - 900.0)
    with pytest.raises(ValueError, match="sigmas"):
        bn.update({"arm": 700.0}, {"arm": 0.0})
    with pytest.raises(ValueError, match="unknown"):
        bn.update({"arm": 700.0}, {"forearm": 10.0})
    assert set(bn.expected()) == {*LENGTH_PARTS, "arm", "leg"}


def test_height_given_the_arms_and_a_cleared_height():
    # The Height node's expectation from the arms alone follows the proportions: a body
    # whose arm is 1.42 torsos (the default proportions) of 550 mm predicts torso + thigh +
    # calf near 2.71 torsos, shrunk toward the prior by the network's part variances.
    bn = BodyLengthNetwork()
    p = ANTHROPOMETRIC_PROPORTIONS
    arm = (p["upper_arm"] + p["lower_arm"]) * 550.0
    h = bn.height_given({"arm": arm}, {"arm": 25.0})
    tall = bn.height_given({"arm": arm + 100.0}, {"arm": 25.0})
    assert (1.0 + p["thigh"] + p["calf"]) * 500.0 < h < (1.0 + p["thigh"] + p["calf"]) * 560.0
    assert tall > h + 100.0
    assert bn.height_given({"arm": None}) is None
    assert bn.lengths is None and bn.height is None  # a question, not an update
    # A cleared height is left out of the update, as if never set.
    fresh = BodyLengthNetwork()
    bn.set_height(1200.0)
    bn.clear_height()
    z = {"arm": arm, "calf": 500.0}
    assert bn.update(z).lengths == pytest.approx(fresh.update(z).lengths)
