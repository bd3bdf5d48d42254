"""Bayesian network for body-part lengths (Sec. 7.2, Fig. 13, Table 3).

A linear-Gaussian network: every node ``Y`` with parents ``Z`` has
``p(Y | Z = z) = N(alpha + beta^T z, sigma^2)`` (Eq. 22). Such a network is one joint
Gaussian, so inference is exact: build the joint mean and covariance and condition it on
the observed nodes (Schur complement, Cholesky solves). No sampling, no message passing.

Fig. 13 / Table 3::

    Torso ~ N(500, 300^2)                      (the only root)
    Thigh    | Torso ~ N(0.9 Torso, 100^2)     Thm | Thigh ~ N(Thigh, 200^2), Thm0 (sigma 100)
    Calf     | Torso ~ N(1.0 Torso, 100^2)     Cm  | Calf  ~ N(Calf, 200^2),  Cm0  (sigma 100)
    UpperArm | Torso ~ N(0.55 Torso, 100^2)    UAm ..., UAm0
    LowerArm | Torso ~ N(0.75 Torso, 100^2)    LAm ..., LAm0

(the weights 0.9, 1.0, 0.55, 0.75 are Table 3's; by default the network uses anthropometric
proportions in the body model's terms instead, ``ANTHROPOMETRIC_PROPORTIONS``: 0.790, 0.919,
0.600, 0.819)
    Height | Torso, Thigh, Calf ~ N(Torso + Thigh + Calf, 100^2)

``Thm`` etc. are the current frame's measurements (mean of left and right), ``Thm0`` etc. the
"past measurement" nodes, each set to the previous frame's posterior mean of its parent, and
``Height`` the person's height minus the head, measured in the first frame. All lengths in mm.

Two leaf nodes beyond Fig. 13 measure whole limbs, which the voxels show in every frame,
straight or bent (the split between upper and lower arm needs a bent elbow, the extent of the
arm does not)::

    Armm | UpperArm, LowerArm ~ N(UpperArm + LowerArm, sigma_limb^2)
    Legm | Thigh, Calf ~ N(Thigh + Calf, sigma_limb^2)

``update`` may also replace the standard deviation of the measurement nodes for one step
(``sigmas``): a caller that passes the mean of several frames' measurements passes its
standard error.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import cho_factor, cho_solve

__all__ = [
    "LENGTH_PARTS",
    "ANTHROPOMETRIC_PROPORTIONS",
    "TABLE3_PROPORTIONS",
    "BodyLengthEstimate",
    "BodyLengthNetwork",
    "BodyLengthParams",
    "LinearGaussianNetwork",
]

# The latent length nodes of Fig. 13, in the order estimates are reported.
LENGTH_PARTS = ("torso", "thigh", "calf", "upper_arm", "lower_arm")
# Limb part -> (latent node, current-measurement node, past-measurement node).
_LIMB_NODES = {
    "thigh": ("Thigh", "Thm", "Thm0"),
    "calf": ("Calf", "Cm", "Cm0"),
    "upper_arm": ("UpperArm", "UAm", "UAm0"),
    "lower_arm": ("LowerArm", "LAm", "LAm0"),
}
# Whole-limb measurement -> (node, the two latent parts it sums).
_SUM_NODES = {"leg": ("Legm", ("Thigh", "Calf")), "arm": ("Armm", ("UpperArm", "LowerArm"))}

# Table 3's weights on Torso: proportions of the paper's body model.
TABLE3_PROPORTIONS = {"thigh": 0.9, "calf": 1.0, "upper_arm": 0.55, "lower_arm": 0.75}

# Heights above the floor and segment lengths as fractions of standing height H, Drillis &
# Contini (1966) as tabulated in Winter, "Biomechanics and Motor Control of Human Movement",
# Fig. 4.1: hip joint (greater trochanter) 0.530, knee 0.285; upper arm 0.186, forearm
# 0.146, hand 0.108. The table has no neck base; the head with the neck is 0.16 H as in the
# body model's default_dimensions.
_HIP, _KNEE, _HEAD_WITH_NECK = 0.530, 0.285, 0.16
_UPPER_ARM, _FOREARM, _HAND = 0.186, 0.146, 0.108
_TORSO = 1.0 - _HEAD_WITH_NECK - _HIP

# The same proportions in the body model's terms (Sec. 5.2; voxmocap.body): the torso from the
# hips' level to the neck base, the thigh hip to knee, the calf knee to the foot point (at the
# sole), the lower arm elbow to fingertips. The torso and the thigh are not measured (the
# labels fit the model's torso, Sec. 7.2, and the thigh hangs from it), so the Thigh weight
# splits Height - Calf between them, and the Calf weight is the calf while the knees have not
# been seen bent (a squat's first frames). Table 3's weights made every studio subject's torso
# 5-33 mm short and thigh 16-32 mm long with exact measurements, the calf of an unbent start
# 30 mm long; the studio's subjects, from other tables, have 0.77-0.84 and 0.86-0.94.
ANTHROPOMETRIC_PROPORTIONS = {
    "thigh": (_HIP - _KNEE) / _TORSO,
    "calf": _KNEE / _TORSO,
    "upper_arm": _UPPER_ARM / _TORSO,
    "lower_arm": (_FOREARM + _HAND) / _TORSO,
}


@dataclass
class _Node:
    name: str
    parents: tuple[str, ...]
    beta: np.ndarray
    alpha: float
    sigma: float


class LinearGaussianNetwork:
    """A linear-Gaussian Bayesian network with exact inference (Eq. 22).

    Nodes must be added parents first. ``joint()`` gives the joint Gaussian of all nodes;
    ``posterior(evidence)`` conditions it on observed node values.
    """

    def __init__(self) -> None:
        self._nodes: list[_Node] = []
        self._index: dict[str, int] = {}
        self._joint: tuple[np.ndarray, np.ndarray] | None = None

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(n.name for n in self._nodes)

    def add_node(
        self,
        name: str,
        parents: Sequence[str] = (),
        beta: Sequence[float] = (),
        sigma: float = 1.0,
        alpha: float = 0.0,
    ) -> None:
        """Add ``name`` with ``p(name | parents) = N(alpha + beta . parents, sigma^2)``."""
        if name in self._index:
            raise ValueError(f"node {name!r} already exists")
        parents = tuple(parents)
        beta = np.asarray(beta, dtype=float).reshape(-1)
        if beta.shape != (len(parents),):
            raise ValueError(
                f"beta for {name!r}: expected {len(parents)} weights, got shape {beta.shape}"
            )
        missing = [p for p in parents if p not in self._index]
        if missing:
            raise ValueError(f"parents of {name!r} must be added first: {missing}")
        if not sigma > 0:
            raise ValueError(f"sigma for {name!r} must be > 0, got {sigma}")
        self._index[name] = len(self._nodes)
        self._nodes.append(_Node(name, parents, beta, float(alpha), float(sigma)))
        self._joint = None

    def joint(self) -> tuple[np.ndarray, np.ndarray]:
        """Joint mean (n,) and covariance (n, n) of all nodes, in ``names`` order.

        With ``x = alpha + B x + e``, ``e ~ N(0, diag(sigma^2))`` and B strictly lower
        triangular (topological order): ``x = A (alpha + e)`` with ``A = (I - B)^-1``.
        """
        if self._joint is None:
            n = len(self._nodes)
            B = np.zeros((n, n))
            alpha = np.empty(n)
            var = np.empty(n)
            for i, node in enumerate(self._nodes):
                for p, b in zip(node.parents, node.beta, strict=True):
                    B[i, self._index[p]] = b
                alpha[i] = node.alpha
                var[i] = node.sigma**2
            A = np.linalg.solve(np.eye(n) - B, np.eye(n))
            mean = A @ alpha
            cov = (A * var) @ A.T
            self._joint = (mean, 0.5 * (cov + cov.T))
        return self._joint

    def posterior(
        self, evidence: Mapping[str, float]
    ) -> tuple[tuple[str, ...], np.ndarray, np.ndarray]:
        """Condition on ``evidence`` (node -> observed value).

        Returns
        -------
        names : tuple of str
            The unobserved nodes, in network order.
        mean : (k,) float64
        cov : (k, k) float64
        """
        unknown = [name for name in evidence if name not in self._index]
        if unknown:
            raise ValueError(f"evidence names unknown nodes: {unknown}")
        mean, cov = self.joint()
        obs = np.array([self._index[k] for k in evidence], dtype=int)
        values = np.array([float(v) for v in evidence.values()])
        if not np.all(np.isfinite(values)):
            raise ValueError(f"evidence must be finite, got {dict(evidence)}")
        hidden = np.array([i for i in range(len(self._nodes)) if i not in set(obs)], dtype=int)
        names = tuple(self._nodes[i].name for i in hidden)
        if obs.size == 0:
            return names, mean[hidden], cov[np.ix_(hidden, hidden)]
        # Gaussian conditioning: mu_h + S_ho S_oo^-1 (x_o - mu_o), S_hh - S_ho S_oo^-1 S_oh.
        S_oo = cho_factor(cov[np.ix_(obs, obs)])
        S_ho = cov[np.ix_(hidden, obs)]
        post_mean = mean[hidden] + S_ho @ cho_solve(S_oo, values - mean[obs])
        post_cov = cov[np.ix_(hidden, hidden)] - S_ho @ cho_solve(S_oo, S_ho.T)
        return names, post_mean, 0.5 * (post_cov + post_cov.T)


@dataclass(frozen=True)
class BodyLengthParams:
    """Parameters of the Fig. 13 network (defaults: Table 3 but the proportions). Lengths in mm.

    ``proportions`` are the weights beta of Thigh, Calf, UpperArm and LowerArm on Torso:
    by default ``ANTHROPOMETRIC_PROPORTIONS``, a published table's in the body model's
    definitions (``TABLE3_PROPORTIONS`` are the paper's, for its model).
    ``height_slack`` is how much shorter than the sum of the measured torso, thigh and calf
    the measured height must be before that sum is taken as the height (the person is not
    standing up, Sec. 7.2). ``tolerance``: refinement stops when the sum of the absolute
    changes of the five lengths falls below it (Sec. 8.1: 3 mm). ``limb_sigma``: standard
    deviation of the whole-limb measurements (``Legm``, ``Armm``), set a priori to two
    voxels: their ends (sole, fingertips) are voxel extents, their start the model's joint.
    """

    torso_mean: float = 500.0
    torso_sigma: float = 300.0
    proportions: Mapping[str, float] = field(
        default_factory=lambda: dict(ANTHROPOMETRIC_PROPORTIONS)
    )
    part_sigma: float = 100.0
    measurement_sigma: float = 200.0
    past_sigma: float = 100.0
    height_sigma: float = 100.0
    height_slack: float = 100.0
    tolerance: float = 3.0
    limb_sigma: float = 50.0

    def __post_init__(self) -> None:
        missing = set(_LIMB_NODES) - set(self.proportions)
        if missing:
            raise ValueError(f"proportions: missing {sorted(missing)}")
        for name in (
            "torso_sigma",
            "part_sigma",
            "measurement_sigma",
            "past_sigma",
            "height_sigma",
            "limb_sigma",
        ):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")


@dataclass(frozen=True)
class BodyLengthEstimate:
    """Result of one refinement step.

    lengths, sigmas : dict part -> mm (posterior mean and standard deviation), for
        ``LENGTH_PARTS``.
    change : sum of |length changes| since the previous step (mm); inf on the first step.
    converged : ``change < tolerance``.
    """

    lengths: dict[str, float]
    sigmas: dict[str, float]
    change: float
    converged: bool
    height_used: float | None


def build_body_length_network(
    params: BodyLengthParams, sigmas: Mapping[str, float] | None = None
) -> LinearGaussianNetwork:
    """The network of Fig. 13 with the parameters ``params``, plus the whole-limb nodes.

    sigmas : measurement key ("thigh", ..., "arm", "leg") -> standard deviation (mm) of its
        current-measurement node, replacing ``measurement_sigma`` / ``limb_sigma``.
    """
    sigmas = sigmas or {}
    net = LinearGaussianNetwork()
    net.add_node("Torso", sigma=params.torso_sigma, alpha=params.torso_mean)
    for part, (latent, _, _) in _LIMB_NODES.items():
        net.add_node(latent, ["Torso"], [params.proportions[part]], params.part_sigma)
    for part, (latent, current, past) in _LIMB_NODES.items():
        net.add_node(current, [latent], [1.0], sigmas.get(part, params.measurement_sigma))
        net.add_node(past, [latent], [1.0], params.past_sigma)
    net.add_node("Height", ["Torso", "Thigh", "Calf"], [1.0, 1.0, 1.0], params.height_sigma)
    for limb, (node, parts) in _SUM_NODES.items():
        net.add_node(node, list(parts), [1.0, 1.0], sigmas.get(limb, params.limb_sigma))
    return net


class BodyLengthNetwork:
    """Refinement of body-part lengths over the first frames (Sec. 7.2, Fig. 12).

    Call ``set_height`` once (first frame), then ``update`` once per frame with that
    frame's length measurements until ``converged``.

    Examples
    --------
    >>> bn = BodyLengthNetwork()
    >>> bn.set_height(1500.0)
    1500.0
    >>> est = bn.update({"thigh": 420, "calf": 430, "upper_arm": 300, "lower_arm": 260})
    """

    def __init__(self, params: BodyLengthParams | None = None) -> None:
        self.params = params or BodyLengthParams()
        self.network = build_body_length_network(self.params)
        self.reset()

    def reset(self) -> None:
        """Forget the height and all past measurements."""
        self.height: float | None = None
        self.lengths: dict[str, float] | None = None
        self.history: list[BodyLengthEstimate] = []

    @property
    def converged(self) -> bool:
        return bool(self.history) and self.history[-1].converged

    def set_height(self, height: float, measured_sum: float | None = None) -> float:
        """Set the Height node: the person's height minus the head length (mm).

        measured_sum : the measured torso + thigh + calf lengths of the first frame. If the
            height is more than ``height_slack`` below it, the person is not standing up and
            the sum is taken as the height (Sec. 7.2). Returns the height used.
        """
        height = float(height)
        if not np.isfinite(height) or height <= 0:
            raise ValueError(f"height must be a positive length in mm, got {height}")
        if measured_sum is not None and height < float(measured_sum) - self.params.height_slack:
            height = float(measured_sum)
        self.height = height
        return height

    def clear_height(self) -> None:
        """Leave the Height node out of the next updates (a crouched person's height is not
        torso + thigh + calf); ``set_height`` puts it back."""
        self.height = None

    def height_given(
        self,
        measured: Mapping[str, float | Sequence[float] | None],
        sigmas: Mapping[str, float] | None = None,
    ) -> float | None:
        """The Height node's expectation (mm) given only the measurements ``measured`` (as in
        ``update``; no Height, no past measurements): what the proportions predict from,
        say, the arms. None when nothing is measured."""
        evidence = self._measurement_evidence(measured)
        if not evidence:
            return None
        network = build_body_length_network(self.params, sigmas) if sigmas else self.network
        names, mean, _ = network.posterior(evidence)
        return float(mean[names.index("Height")])

    def _measurement_evidence(self, measured: Mapping) -> dict[str, float]:
        """Current-measurement node -> value for the finite entries of ``measured``."""
        evidence: dict[str, float] = {}
        for limb, (node, _) in _SUM_NODES.items():
            value = _mean_of_sides(measured.get(limb))
            if value is not None:
                evidence[node] = value
        for part, (_, current, _) in _LIMB_NODES.items():
            value = _mean_of_sides(measured.get(part))
            if value is not None:
                evidence[current] = value
        return evidence

    def expected(self) -> dict[str, float]:
        """The current length estimates (mm), or before the first update the network's
        expectation given the height alone (the prior if no height is set). Includes the
        whole limbs "arm" and "leg" (sums of their parts)."""
        if self.lengths is not None:
            out = dict(self.lengths)
        else:
            evidence = {} if self.height is None else {"Height": self.height}
            names, mean, _ = self.network.posterior(evidence)
            node_of = {"torso": "Torso", **{p: v[0] for p, v in _LIMB_NODES.items()}}
            out = {p: float(mean[names.index(node_of[p])]) for p in LENGTH_PARTS}
        out["arm"] = out["upper_arm"] + out["lower_arm"]
        out["leg"] = out["thigh"] + out["calf"]
        return out

    def update(
        self,
        measured: Mapping[str, float | Sequence[float] | None],
        sigmas: Mapping[str, float] | None = None,
    ) -> BodyLengthEstimate:
        """One refinement step with the current frame's measured limb lengths.

        Parameters
        ----------
        measured : mapping part -> length (mm) for ``thigh, calf, upper_arm, lower_arm``,
            and optionally whole limbs ``arm`` (upper + lower arm) and ``leg`` (thigh +
            calf). A value may be a (left, right) pair (averaged, Sec. 7.2: one node per
            symmetric pair) or None / NaN for a part that was not measured this frame.
            Unknown names raise ValueError.
        sigmas : mapping of the same names -> standard deviation (mm) of that measurement
            node for this step (default: ``measurement_sigma``, ``limb_sigma``).
        """
        keys = set(_LIMB_NODES) | set(_SUM_NODES)
        unknown = (set(measured) | set(sigmas or {})) - keys
        if unknown:
            raise ValueError(f"measured: unknown parts {sorted(unknown)}, expected {sorted(keys)}")
        for k, v in (sigmas or {}).items():
            if not float(v) > 0:
                raise ValueError(f"sigmas[{k!r}] must be > 0, got {v}")
        evidence = self._measurement_evidence(measured)
        for part, (_, _, past) in _LIMB_NODES.items():
            if self.lengths is not None:
                # Past-measurement node: the previous posterior mean of its parent (weight 1).
                evidence[past] = self.lengths[part]
        if self.height is not None:
            evidence["Height"] = self.height
        network = self.network
        if sigmas:
            network = build_body_length_network(self.params, sigmas)
        names, mean, cov = network.posterior(evidence)
        node_of = {"torso": "Torso", **{p: v[0] for p, v in _LIMB_NODES.items()}}
        idx = {p: names.index(node_of[p]) for p in LENGTH_PARTS}
        lengths = {p: float(mean[i]) for p, i in idx.items()}
        sigmas = {p: float(np.sqrt(cov[i, i])) for p, i in idx.items()}
        if self.lengths is None:
            change = float("inf")
        else:
            change = float(sum(abs(lengths[p] - self.lengths[p]) for p in LENGTH_PARTS))
        est = BodyLengthEstimate(
            lengths, sigmas, change, change < self.params.tolerance, self.height
        )
        self.lengths = lengths
        self.history.append(est)
        return est


def _mean_of_sides(value: float | Sequence[float] | None) -> float | None:
    """Average of the measured sides that are finite; None if there is none."""
    if value is None:
        return None
    arr = np.atleast_1d(np.asarray(value, dtype=float))
    arr = arr[np.isfinite(arr)]
    if arr.size == 0:
        return None
    return float(arr.mean())
