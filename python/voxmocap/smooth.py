"""Offline smoothing of a tracked sequence: a Rauch-Tung-Striebel smoother over the EKF's records.

The streaming :class:`~voxmocap.tracker.Tracker` estimates each frame's pose from that frame and
the past only (Sec. 6.1). A recorded sequence can use the future too. For every tracked frame
the tracker keeps what its iterated EKF did (:class:`FilterRecord`: the prior the update started
from and the posterior, means and 22x22 error-state covariances). The prior of a frame is not
only the last posterior plus process noise: the tracker moves it (velocity extrapolation,
re-centring on the labeled torso) and replaces limbs the limb search found (their variance
widened); those moves help the labeling, they are not a motion model. So each frame's own
evidence is taken out of the filter in information form,

    J_k = P_k^-1 - P_prior,k^-1,    i_k = -P_prior,k^-1 (x_prior,k (-) x_k)

(the information of the frame's measured points, linearised at the filter's final iterate,
as a quadratic in the error state around the posterior x_k; the limb search's replaced angles
count as evidence, as the tracker meant them), and one linear Gaussian forward pass and an RTS
backward pass run over those with the smoother's own motion model: ``random_walk`` (the
paper's identity transition; with the filter's process noise it is the RTS smoother of the
filter itself) or ``constant_velocity`` (white acceleration noise, per frame). The filter's
process noise is wide on purpose (it must let the gate take a limb that moved fast); the
default noise is each segment's own: per parameter, the RMS of its filtered frame-to-frame
changes (the moment estimate of a random walk's increment) times ``scale`` (1.5: on seeds 0-3
of the nine accuracy motions the smoothed poses beat the filtered ones on every measure with
1.5 and 2, not with the filter's noise nor with constant velocity). The torso
rotation is handled in the filter's world-frame error coordinates, unwrapped along the segment
(the increments log(R_k R_{k-1}^T) summed), so a turn through pi is no discontinuity.

Two options, off by default (bench/README.md "Session 10: jjprec"): ``outlier`` down-weights a
limb's evidence in a frame that disagrees with the rest of its chain (a raised arm labeled
wrong; at 10 Hz a fast reach looks the same, so it costs the reach's hands), and the noise
``local_level`` takes the filter's jitter out of the data noise.

A chain is a segment of consecutive tracked frames, each predicted from the one before:
acquisition frames, lost frames, bad frames (a fit the tracker flagged) and a restart of the
filter (re-acquisition, a left/right swap) end it; each segment is smoothed on its own. The
smoothed joint angles are clipped to the model's limits and the points come from the model's
forward kinematics (Eq. 13), so every output agrees with the smoothed poses.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .body import (
    PART_NAMES,
    BodyModel,
    _matrix_from_rotvec,
    _rotvec_from_matrix,
    axis_angle_to_rotation,
    make_state,
)

__all__ = [
    "FILTER_LOG",
    "MODELS",
    "NOISE_SOURCES",
    "FilterLog",
    "FilterRecord",
    "SmoothParams",
    "read_filter_log",
    "record_model",
    "segments",
    "smooth_states",
]

MODELS = ("random_walk", "constant_velocity")
FILTER_LOG = "filter_states.bin"
_N_ERR = 22
_N_STATE = 23


@dataclass(frozen=True)
class FilterRecord:
    """What the EKF did in one tracked frame.

    Attributes
    ----------
    frame : frame number
    prior_from : the frame whose posterior was predicted into this frame's prior (-1: the
        filter was started afresh, e.g. by an acquisition)
    good : False when the tracker flagged the fit (FrameResult.reason)
    prior_state : (23,) Eq. (15), the mean the final update started from
    prior_covariance : (22, 22) its error-state covariance (mm, rad)
    state : (23,) the posterior (the frame's pose)
    covariance : (22, 22) the posterior's error-state covariance
    process_std : (22,) the filter's process noise per predict() (mm, rad)
    dimensions : the body model's part dimensions (mm) in that frame
    orientation : the model's Sec. 7.3 orientation (+1 for tracked frames)
    """

    frame: int
    prior_from: int
    good: bool
    prior_state: np.ndarray
    prior_covariance: np.ndarray
    state: np.ndarray
    covariance: np.ndarray
    process_std: np.ndarray
    dimensions: Mapping[str, Mapping[str, float]]
    orientation: int = 1


NOISE_SOURCES = ("data", "filter", "local_level")


@dataclass(frozen=True)
class SmoothParams:
    """Settings of :func:`smooth_states` (``[smooth]`` in the configuration).

    Attributes
    ----------
    model : "random_walk" or "constant_velocity"
    noise_from : where the process noise (per frame, per error-state parameter) comes from:
        "data", each segment's own filtered poses (the RMS of their frame-to-frame changes for
        the random walk, of the second differences for constant velocity; the moment estimate
        of the model's increment), "filter", the filter's process noise, or "local_level"
        (random walk only): "data" with the filter's own jitter taken out (:func:`_process_std`)
    scale : factor on that noise
    outlier : 0 (off) or the threshold k of the outlier test: a limb's evidence in a frame
        whose disagreement with the rest of the chain (the leave-one-out test of
        :func:`_outlier_weights`) is t > k^2 times the chain's median gets the weight
        (k^2 / t)^2
    outlier_passes : how many times the weights are computed again from the smoothed chain
    twist_hold : 0 (off) or an elbow flexion in degrees: from a frame to the next where an
        arm's elbow (smoothed without the hold) is bent less than this in both, its upper-arm
        twist (θ7 / θ8) gets ``twist_hold_factor`` times its process noise (:func:`_hold_q`)
    twist_hold_factor : that factor (0: the twist is not allowed to change at all)
    twist_hold_flexion : and only where the arm's shoulder flexion (θ5 / θ6) is within this
        many degrees of zero in both frames (90: anywhere)
    """

    model: str = "random_walk"
    noise_from: str = "data"
    scale: float = 1.5
    outlier: float = 0.0
    outlier_passes: int = 6
    twist_hold: float = 0.0
    twist_hold_factor: float = 0.1
    twist_hold_flexion: float = 90.0

    def __post_init__(self):
        if self.model not in MODELS:
            raise ValueError(f"model: expected one of {MODELS}, got {self.model!r}")
        if self.noise_from not in NOISE_SOURCES:
            raise ValueError(
                f"noise_from: expected one of {NOISE_SOURCES}, got {self.noise_from!r}"
            )
        if not (np.isfinite(self.scale) and self.scale > 0):
            raise ValueError(f"scale: expected a positive number, got {self.scale!r}")
        if self.noise_from == "local_level" and self.model != "random_walk":
            raise ValueError(
                f"noise_from: 'local_level' needs model 'random_walk', got {self.model!r}"
            )
        if not (np.isfinite(self.outlier) and self.outlier >= 0):
            raise ValueError(f"outlier: expected a number >= 0, got {self.outlier!r}")
        if int(self.outlier_passes) != self.outlier_passes or self.outlier_passes < 1:
            raise ValueError(
                f"outlier_passes: expected an integer >= 1, got {self.outlier_passes!r}"
            )
        if not (np.isfinite(self.twist_hold) and 0 <= self.twist_hold < 180):
            raise ValueError(f"twist_hold: expected degrees in [0, 180), got {self.twist_hold!r}")
        if not (np.isfinite(self.twist_hold_factor) and 0 <= self.twist_hold_factor <= 1):
            raise ValueError(
                f"twist_hold_factor: expected a number in [0, 1], got {self.twist_hold_factor!r}"
            )
        if not (np.isfinite(self.twist_hold_flexion) and 0 <= self.twist_hold_flexion <= 90):
            raise ValueError(
                f"twist_hold_flexion: expected degrees in [0, 90], got {self.twist_hold_flexion!r}"
            )


# -- segments -------------------------------------------------------------------------------


def segments(records: Sequence[FilterRecord | None]) -> list[list[int]]:
    """Indices of ``records`` (frame order) grouped into chains that are smoothed together.

    Record k continues the chain of record k-1 when both are good and k's prior was predicted
    from k-1's posterior; a bad record (``good`` False) or None is in no chain. Chains of one
    frame are returned too (smoothing leaves them as they are).
    """
    out: list[list[int]] = []
    prev: FilterRecord | None = None
    for k, rec in enumerate(records):
        if rec is None or not rec.good:
            prev = None
            continue
        if prev is not None and rec.prior_from == prev.frame and rec.prior_from >= 0:
            out[-1].append(k)
        else:
            out.append([k])
        prev = rec
    return out


# -- geometry -------------------------------------------------------------------------------


def _rotation(x: np.ndarray) -> np.ndarray:
    return axis_angle_to_rotation(x[3:6], x[6])


def _minus(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a (-) b in the filter's error state: translation, world-frame rotation log(R_a R_b^T),
    angles (ekf.hpp)."""
    d = np.empty(_N_ERR)
    d[:3] = a[:3] - b[:3]
    d[3:6] = _rotvec_from_matrix(_rotation(a) @ _rotation(b).T)
    d[6:] = a[7:] - b[7:]
    return d


def _sym(A: np.ndarray) -> np.ndarray:
    return 0.5 * (A + A.T)


def _inv(A: np.ndarray) -> np.ndarray:
    return _sym(np.linalg.inv(_sym(A)))


def _psd(A: np.ndarray) -> np.ndarray:
    """The nearest positive semi-definite matrix (negative eigenvalues of rounding set to 0)."""
    w, V = np.linalg.eigh(_sym(A))
    return (V * np.clip(w, 0.0, None)) @ V.T


def frame_evidence(
    rec: FilterRecord, previous: FilterRecord | None
) -> tuple[np.ndarray, np.ndarray]:
    """The frame's own evidence as information (J (22, 22), i (22,)) in the error state
    around its posterior: log-likelihood -1/2 d^T J d + i^T d.

    Without ``previous`` (the first frame of a chain) the whole posterior is kept: the prior
    came from frames outside the chain (the acquisition). An angle whose prior variance is not
    the predicted one (the previous posterior's plus the process noise) was replaced by the
    limb search from the voxels: that part of the prior is kept as evidence.
    """
    P = np.asarray(rec.covariance, dtype=float)
    Pinv = _inv(P)
    if previous is None:
        return Pinv, np.zeros(_N_ERR)
    Pp = _sym(np.asarray(rec.prior_covariance, dtype=float))
    predicted = np.diag(previous.covariance) + np.asarray(rec.process_std, dtype=float) ** 2
    kept = np.abs(np.diag(Pp) - predicted) <= 1e-6 * predicted
    prior_info = np.zeros((_N_ERR, _N_ERR))
    ix = np.ix_(kept, kept)
    prior_info[ix] = _inv(Pp[ix])
    d = _minus(np.asarray(rec.prior_state, float), np.asarray(rec.state, float))
    return _psd(Pinv - prior_info), -prior_info @ d


def record_model(rec: FilterRecord, cache: dict[tuple, BodyModel]) -> BodyModel:
    """The body model of a record's frame (one per distinct dimensions in ``cache``)."""
    key = (rec.orientation, *(float(rec.dimensions[p][k]) for p, k in _DIM_KEYS))
    model = cache.get(key)
    if model is None:
        model = cache[key] = BodyModel(rec.dimensions, rec.orientation)
    return model


# -- the smoother ---------------------------------------------------------------------------


def _process_std(
    chain: list[FilterRecord],
    ybar: np.ndarray,
    params: SmoothParams,
    inlier: np.ndarray | None = None,
) -> np.ndarray:
    """(22,) the smoother's process noise per frame before ``params.scale``; ``inlier`` (n, 22)
    bool: the frames' parameters a change may be taken from (default: all)."""
    filter_q = np.asarray(chain[0].process_std, dtype=float)
    order = 2 if params.model == "constant_velocity" else 1
    if params.noise_from == "filter" or len(ybar) <= order:
        return filter_q
    # The moment estimate of the model's increment from the segment's filtered poses; a
    # parameter that stayed still (a held joint) keeps 5 % of the filter's noise.
    d = np.diff(ybar, n=order, axis=0)
    if inlier is None:
        use = np.ones(d.shape, bool)
    else:
        use = np.logical_and.reduce([inlier[j : j + len(d)] for j in range(order + 1)])
    q2 = np.sum(d**2 * use, axis=0) / np.maximum(use.sum(axis=0), 1)
    if params.noise_from == "local_level" and len(d) >= 3:
        # A random walk seen through white jitter r (the local level model): the changes
        # have variance q^2 + 2 r^2 and lag-one covariance -r^2, so q^2 = Var + 2 Cov. A
        # held angle that jitters (a straight arm's twist) gets ~0, a swinging one (its
        # changes positively correlated) keeps the plain estimate (q^2 is capped at it).
        pair = use[1:] & use[:-1]
        cov = np.sum(d[1:] * d[:-1] * pair, axis=0) / np.maximum(pair.sum(axis=0), 1)
        q2 = np.clip(q2 + 2.0 * cov, 0.0, q2)
    return np.maximum(np.sqrt(q2), 0.05 * filter_q)


def _motion_model(q: np.ndarray, cv: bool) -> tuple[np.ndarray, np.ndarray]:
    """(F, Q): the smoother's transition and process noise for the per-frame noise q (22,),
    or (n, 22) per frame: then Q is (n, m, m), Q[k] the noise from frame k - 1 to frame k."""
    m = 2 * _N_ERR if cv else _N_ERR
    if np.ndim(q) == 2:
        F = _motion_model(q[0], cv)[0]
        return F, np.array([_motion_model(qk, cv)[1] for qk in q])
    Q = np.zeros((m, m))
    F = np.eye(m)
    if cv:
        # discrete white noise acceleration, one frame: x += v + a/2, v += a
        Qa = np.diag(q**2)
        Q[:_N_ERR, :_N_ERR] = Qa / 4
        Q[:_N_ERR, _N_ERR:] = Q[_N_ERR:, :_N_ERR] = Qa / 2
        Q[_N_ERR:, _N_ERR:] = Qa
        F[:_N_ERR, _N_ERR:] = np.eye(_N_ERR)
    else:
        Q[:] = np.diag(q**2)
    return F, Q


# Error-state indices of the upper-arm twists θ7, θ8, the elbows θ9, θ10 and the shoulder
# flexions θ5, θ6 (left, right each).
_TWISTS, _ELBOWS, _FLEXIONS = (12, 13), (14, 15), (10, 11)


def _hold_q(q: np.ndarray, arms: np.ndarray, params: SmoothParams) -> np.ndarray:
    """(n, 22) the per-frame process noise q (22,) with the upper-arm twists held.

    The twist of the upper arm about its own axis moves the forearm only through the elbow's
    bend: with the elbow straight it is unobservable (the paper leaves θ7, θ8 out of its
    precision figure for that reason) and the filter's twist wanders with the labeling's
    noise. ``arms`` (n, 4), radians: θ9, θ10, θ5, θ6 of each frame (the elbows, the shoulder
    flexions). From frame k - 1 to frame k, where an arm's elbow is below
    ``params.twist_hold`` degrees and its shoulder flexion within ``params.twist_hold_flexion``
    of zero in both, its twist keeps ``params.twist_hold_factor`` of its noise. At the
    shoulder's gimbal lock (θ5 / θ6 = ±90°, the arm pointing forward) the twist and the
    abduction turn the arm about the same axis and the filter carries the arm's roll in
    either (the squat's arms forward: abduction -50°, twist 40°): not held there.
    """
    qs = np.tile(q, (len(arms), 1))
    straight = np.abs(arms[:, :2]) < np.radians(params.twist_hold)
    if params.twist_hold_flexion < 90.0:
        straight &= np.abs(np.sin(arms[:, 2:])) < np.sin(np.radians(params.twist_hold_flexion))
    both = np.zeros_like(straight)
    both[1:] = straight[1:] & straight[:-1]
    for a, t in enumerate(_TWISTS):
        qs[both[:, a], t] *= params.twist_hold_factor
    return qs


# Error-state indices of the limbs whose evidence the outlier test weighs on its own (Table 1:
# θ1, θ2 neck; θ3, θ5, θ7, θ9 left arm; θ11, θ13, θ15 left leg; the torso is never down-weighted).
_BLOCKS = tuple(
    np.array([5 + t for t in thetas])
    for thetas in ((1, 2), (3, 5, 7, 9), (4, 6, 8, 10), (11, 13, 15), (12, 14, 16))
)
# Regularisation of an evidence without information in some direction (a straight arm's
# twist): 1 / (10 m)^2 on translations, 1 / (10 rad)^2 on rotations and angles.
_EPS = np.diag(np.r_[np.full(3, 1e-8), np.full(_N_ERR - 3, 1e-2)])
_OUTLIER_MIN_FRAMES = 5


def _linearisation(chain: list[FilterRecord]) -> np.ndarray:
    """(n, 22) the filtered trajectory, its rotation unwrapped along the chain."""
    ybar = np.empty((len(chain), _N_ERR))
    R_prev = None
    for k, rec in enumerate(chain):
        x = np.asarray(rec.state, dtype=float)
        R = _rotation(x)
        ybar[k, :3] = x[:3]
        ybar[k, 3:6] = (
            0.0 if R_prev is None else ybar[k - 1, 3:6] + _rotvec_from_matrix(R @ R_prev.T)
        )
        ybar[k, 6:] = x[7:]
        R_prev = R
    return ybar


def _rts(
    infos: list[np.ndarray],
    vecs: list[np.ndarray],
    F: np.ndarray,
    Q: np.ndarray,
    first: np.ndarray,
    covariances: bool = False,
) -> tuple[np.ndarray, np.ndarray | None]:
    """Information-form forward pass and RTS backward pass of a linear Gaussian chain.

    infos, vecs : per frame the evidence (22, 22) and its information vector (22,) on the
        first 22 state components; F, Q : (m, m) transition and process noise (Q (n, m, m):
        Q[k] from frame k - 1 to frame k); first : (m, m)
        the information of the first frame's prior (zeros but for a velocity's);
        covariances : also return the smoothed covariances (the outlier test's; the means
        do not need them).
    Returns the smoothed means (n, m) and, with ``covariances``, the smoothed covariances of
    the first 22 components (n, 22, 22), else None.
    """
    # pred_covs, pred_infos: each prediction's covariance and its inverse
    means, covs, pred_covs, pred_infos = [], [], [], []
    mean = cov = None
    m = len(F)
    for k, (info_y, vec_y) in enumerate(zip(infos, vecs, strict=True)):
        if k == 0:
            Lam = first.copy()
            eta = np.zeros(m)
            pred_cov = pred_info = None
        else:
            pred_cov = _sym(F @ cov @ F.T + (Q if Q.ndim == 2 else Q[k]))
            pred_info = _inv(pred_cov)
            Lam = pred_info.copy()
            eta = Lam @ (F @ mean)
        Lam[:_N_ERR, :_N_ERR] += info_y
        eta[:_N_ERR] += vec_y
        cov = _inv(Lam)
        mean = cov @ eta
        means.append(mean)
        covs.append(cov)
        pred_covs.append(pred_cov)
        pred_infos.append(pred_info)
    smoothed, smoothed_cov = [means[-1]], [covs[-1]]
    for k in range(len(infos) - 2, -1, -1):
        C = covs[k] @ F.T @ pred_infos[k + 1]
        smoothed.append(means[k] + C @ (smoothed[-1] - F @ means[k]))
        if covariances:
            smoothed_cov.append(covs[k] + C @ (smoothed_cov[-1] - pred_covs[k + 1]) @ C.T)
    ys = np.array(smoothed[::-1])
    if not covariances:
        return ys, None
    return ys, np.array(smoothed_cov[::-1])[:, :_N_ERR, :_N_ERR]


def _outlier_weights(
    ys: np.ndarray,
    Ps: np.ndarray,
    infos: list[np.ndarray],
    weighted: list[np.ndarray],
    yhat: np.ndarray,
    k: float,
) -> np.ndarray:
    """(n, len(_BLOCKS)) the weight of each limb's evidence in each frame.

    The leave-one-out test: the smoothed marginal of a frame (ys, Ps) without that frame's
    (weighted) evidence is what the other frames say; its difference from the frame's own
    evidence (mean ``yhat``, information ``infos``), in the Mahalanobis metric of the two
    covariances, per limb and per degree of freedom. The filter's evidence is overconfident
    by an unknown factor (its point noise is not the labeling's error), so each limb's value
    is taken relative to its median over the chain: t > k^2 times the median gets
    (k^2 / t)^2 (descending faster than Huber's k^2 / t, which left half of a 250 mm spike).
    """
    n = len(ys)
    tests = np.zeros((n, len(_BLOCKS)))
    for f in range(n):
        Ls = _inv(Ps[f])
        Lc = _psd(Ls - weighted[f]) + _EPS
        r = yhat[f] - np.linalg.solve(Lc, Ls @ ys[f, :_N_ERR] - weighted[f] @ yhat[f])
        S = _inv(Lc) + _inv(infos[f] + _EPS)
        for b, idx in enumerate(_BLOCKS):
            rb = r[idx]
            tests[f, b] = rb @ np.linalg.solve(S[np.ix_(idx, idx)], rb) / len(idx)
    median = np.median(tests, axis=0)
    t = tests / np.maximum(median, 1e-12)
    return np.minimum(1.0, k**2 / np.maximum(t, 1e-12)) ** 2


def _smooth_chain(chain: list[FilterRecord], params: SmoothParams) -> np.ndarray:
    """(n, 22) smoothed error-state corrections around each record's posterior."""
    n = len(chain)
    ybar = _linearisation(chain)
    evidence = [frame_evidence(rec, chain[k - 1] if k else None) for k, rec in enumerate(chain)]
    q = params.scale * _process_std(chain, ybar, params)

    cv = params.model == "constant_velocity"
    F, Q = _motion_model(q, cv)
    first = np.zeros_like(F)
    if cv:  # the first velocity: about as large as a frame's motion allows
        first[_N_ERR:, _N_ERR:] = np.diag(1.0 / np.asarray(chain[0].process_std) ** 2)

    infos = [J for J, _ in evidence]
    vecs = [J @ ybar[k] + i for k, (J, i) in enumerate(evidence)]
    outliers = params.outlier > 0 and n >= _OUTLIER_MIN_FRAMES
    ys, Ps = _rts(infos, vecs, F, Q, first, covariances=outliers)
    arms = None
    if params.twist_hold > 0:
        # Where the elbows are straight (smoothed: a wrong frame's bent elbow does not end the
        # hold), the twists' noise is taken down and the chain smoothed again.
        arms = ys[:, list(_ELBOWS) + list(_FLEXIONS)]
        _, Q = _motion_model(_hold_q(q, arms, params), cv)
        ys, Ps = _rts(infos, vecs, F, Q, first, covariances=outliers)
    if outliers:
        # Sec. 8.2's precision counts a frame whose limb the labeling got wrong (an arm
        # overhead taken for the head's side) as jitter, and MPJPE as error: such a limb's
        # evidence disagrees with both neighbours at once, so it is down-weighted (iteratively
        # reweighted least squares) and the chain bridges it. yhat: the evidence's own
        # estimate (its information may be zero in some direction).
        yhat = np.array(
            [ybar[k] + np.linalg.solve(J + _EPS, i) for k, (J, i) in enumerate(evidence)]
        )
        weighted = infos
        for _ in range(int(params.outlier_passes)):
            w = _outlier_weights(ys, Ps, infos, weighted, yhat, params.outlier)
            weighted, vecs = [], []
            for f, J in enumerate(infos):
                s = np.ones(_N_ERR)
                for b, idx in enumerate(_BLOCKS):
                    s[idx] = np.sqrt(w[f, b])
                Jw = J * np.outer(s, s)
                weighted.append(Jw)
                vecs.append(Jw @ yhat[f])
            # The noise again without the changes into and out of the down-weighted limbs:
            # their jumps inflated it, and a wide noise lets the chain follow them.
            inlier = np.ones((n, _N_ERR), bool)
            for b, idx in enumerate(_BLOCKS):
                inlier[:, idx] = (w[:, b] >= 1.0)[:, None]
            q = params.scale * _process_std(chain, ybar, params, inlier)
            _, Q = _motion_model(q if arms is None else _hold_q(q, arms, params), cv)
            ys, Ps = _rts(weighted, vecs, F, Q, first, covariances=True)
    return ys[:, :_N_ERR] - ybar


def smooth_states(
    records: Sequence[FilterRecord | None], params: SmoothParams | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Smooth every chain of ``records`` (:func:`segments`).

    Parameters
    ----------
    records : one per frame in frame order (None for a frame without a record)
    params : SmoothParams (default: its defaults)

    Returns
    -------
    states : (N, 23) Eq. (15): the smoothed pose of each frame in a chain of two or more, the
        record's own state elsewhere, NaN for None; angles within the model's limits
    smoothed : (N,) bool, which rows were smoothed
    """
    params = params or SmoothParams()
    states = np.full((len(records), _N_STATE), np.nan)
    done = np.zeros(len(records), bool)
    models: dict[tuple, BodyModel] = {}
    for k, rec in enumerate(records):
        if rec is not None:
            states[k] = rec.state
    for idx in segments(records):
        if len(idx) < 2:
            continue
        chain = [records[k] for k in idx]
        delta = _smooth_chain(chain, params)
        for k, rec, d in zip(idx, chain, delta, strict=True):
            x = np.asarray(rec.state, dtype=float)
            R = _matrix_from_rotvec(d[3:6]) @ _rotation(x)
            model = record_model(rec, models)
            angles = np.clip(x[7:] + d[6:], model.lower, model.upper)
            states[k] = make_state(x[:3] + d[:3], R, angles)
            done[k] = True
    return states, done


# -- the records of a run on disk (for --resume) ------------------------------------------------

_MAGIC = b"VOXMOCAP-FILTER-RECORDS-1\n"
_DIM_KEYS = [("torso", "length"), ("torso", "width"), ("torso", "depth")] + [
    (p, k) for p in PART_NAMES[1:] for k in ("length", "radius")
]
_TRI = np.triu_indices(_N_ERR)
_LAYOUT = (
    ("head", 5),  # present, frame, prior_from, good, orientation
    ("dims", len(_DIM_KEYS)),
    ("q", _N_ERR),
    ("prior_state", _N_STATE),
    ("prior_cov", len(_TRI[0])),
    ("state", _N_STATE),
    ("cov", len(_TRI[0])),
)
_RECORD_SIZE = sum(n for _, n in _LAYOUT)
_RECORD_BYTES = 8 * _RECORD_SIZE


def _full(tri: np.ndarray) -> np.ndarray:
    A = np.zeros((_N_ERR, _N_ERR))
    A[_TRI] = tri
    return A + np.triu(A, 1).T


def _pack(rec: FilterRecord | None, frame: int) -> bytes:
    v = np.zeros(_RECORD_SIZE)
    if rec is not None:
        parts = {
            "head": [1.0, rec.frame, rec.prior_from, float(rec.good), rec.orientation],
            "dims": [rec.dimensions[p][k] for p, k in _DIM_KEYS],
            "q": rec.process_std,
            "prior_state": rec.prior_state,
            "prior_cov": np.asarray(rec.prior_covariance)[_TRI],
            "state": rec.state,
            "cov": np.asarray(rec.covariance)[_TRI],
        }
        o = 0
        for name, n in _LAYOUT:
            v[o : o + n] = parts[name]
            o += n
    else:
        v[1] = frame
    return v.astype("<f8").tobytes()


def _unpack(buf: bytes) -> FilterRecord | None:
    v = np.frombuffer(buf, dtype="<f8")
    parts, o = {}, 0
    for name, n in _LAYOUT:
        parts[name] = v[o : o + n].copy()
        o += n
    head = parts["head"]
    if head[0] == 0:
        return None
    dims: dict[str, dict[str, float]] = {}
    for (p, k), value in zip(_DIM_KEYS, parts["dims"], strict=True):
        dims.setdefault(p, {})[k] = float(value)
    return FilterRecord(
        frame=int(head[1]),
        prior_from=int(head[2]),
        good=bool(head[3]),
        orientation=int(head[4]),
        dimensions=dims,
        process_std=parts["q"],
        prior_state=parts["prior_state"],
        prior_covariance=_full(parts["prior_cov"]),
        state=parts["state"],
        covariance=_full(parts["cov"]),
    )


class FilterLog:
    """The filter records of a run, one fixed-size binary record per processed frame
    (``OUT/filter_states.bin``, float64, 4.8 kB a frame), appended and flushed as the run goes
    (before its checkpoint), so ``--resume`` keeps the first ``resume_frames`` and the smoothed
    outputs of a resumed run are those of the uninterrupted one.

    Parameters
    ----------
    path : the file
    resume_frames : keep this many records of an existing file (None: start afresh)

    Raises
    ------
    ValueError
        Resuming a file that is not a record file or has fewer records than needed.
    """

    def __init__(self, path: str | Path, resume_frames: int | None = None):
        self.path = Path(path)
        if resume_frames is None or not self.path.exists():
            if resume_frames:
                raise ValueError(f"{self.path}: cannot resume, the filter records are missing")
            with self.path.open("wb") as f:
                f.write(_MAGIC)
        else:
            n = len(read_filter_log(self.path))
            if n < resume_frames:
                raise ValueError(
                    f"{self.path}: cannot resume, it has {n} records but the checkpoint needs "
                    f"{resume_frames}"
                )
            with self.path.open("r+b") as f:
                f.truncate(len(_MAGIC) + resume_frames * _RECORD_BYTES)
        self._f = self.path.open("ab")

    def append(self, record: FilterRecord | None, frame: int) -> None:
        """One frame's record (None for a frame the filter did not track)."""
        self._f.write(_pack(record, frame))
        self._f.flush()

    def close(self) -> None:
        if not self._f.closed:
            self._f.close()


def read_filter_log(path: str | Path) -> list[FilterRecord | None]:
    """The records of a :class:`FilterLog` file, in frame order (a torn last one dropped)."""
    data = Path(path).read_bytes()
    if not data.startswith(_MAGIC):
        raise ValueError(f"{path}: not a voxmocap filter record file")
    body = data[len(_MAGIC) :]
    n = len(body) // _RECORD_BYTES
    return [_unpack(body[k * _RECORD_BYTES : (k + 1) * _RECORD_BYTES]) for k in range(n)]


def params_from_config(config: Any) -> SmoothParams:
    """:class:`SmoothParams` from a run configuration's ``[smooth]`` section."""
    s = config.smooth
    return SmoothParams(
        model=s.model,
        noise_from=s.noise,
        scale=s.noise_scale,
        outlier=s.outlier,
        twist_hold=s.twist_hold,
        twist_hold_factor=s.twist_hold_factor,
        twist_hold_flexion=s.twist_hold_flexion,
    )
