"""Voxel labeling for tracking (Sec. 6.2, Fig. 8).

For every new frame the predicted model pose labels the voxels by body part, and the 23
measurement points of Table 2 are computed from the labeled voxels:

1. head: spherical-crust search near the predicted head (Fig. 6), head voxels inside the
   larger sphere, head centre recomputed from them, neck = mean of head voxels that touch a
   non-head voxel;
2. torso: the person's torso template with its base at the neck, its axis through the
   centroid of the non-head voxels, re-centred until it stops moving (Fig. 7);
3. limbs: the predicted limbs are moved with the new torso so that the predicted shoulder and
   hip angles are kept (the step that survives large displacements); each arm and leg chain
   is re-aimed at its voxels (upper part first, then the lower part from the new elbow or
   knee) and every non-head voxel goes to the nearest predicted part surface (the torso
   cylinder or a limb segment with its radius; ``limb_assignment="mahalanobis"`` keeps the
   paper's assignment by Mahalanobis distance with upper parts fitted inside their limbs);
4. measurements: part centroids (the torso's the centroid of its axis, the head half way from
   the neck to the vertex: ``LabelingParams.axis_centroids``), neck, shoulders and hips where
   each limb meets the torso, elbows and knees (a clearly bent knee where the thigh and calf
   axes meet), fingertips (the voxels farthest from the elbow), feet, each with a validity
   flag.

The geometry runs in C++ (``voxmocap._core.OccupancyGrid``); this module orders the steps.
Units: mm, world frame z up. Part indices follow Fig. 17 (0 torso, 1 head, 2/3 upper arm L/R,
4/5 thigh L/R, 6/7 lower arm L/R, 8/9 calf L/R); -1 is unlabeled.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ._core import HeadSearchParams, OccupancyGrid, Template, mean_rows
from .body import PART_NAMES, _matrix_from_rotvec, _rotvec_from_matrix

__all__ = [
    "LIMBS",
    "Labels",
    "LabelingParams",
    "axis_centroid",
    "label_voxels",
    "make_grid",
    "measure_points",
    "state_with_torso_pose",
]

TORSO, HEAD = 0, 1
UNLABELED = -1
# (name, upper part, lower part, joint point, middle point, end point) in Table 2 indices.
LIMBS = (
    ("arm_l", 2, 6, 11, 15, 17),
    ("arm_r", 3, 7, 12, 16, 18),
    ("leg_l", 4, 8, 13, 19, 21),
    ("leg_r", 5, 9, 14, 20, 22),
)
NECK = 10
N_POINTS = 23
# The forearms as (elbow, fingertips) and upper arms as (shoulder, elbow) point pairs (the
# head search's arm checks).
_FOREARMS = np.array([[limb[4], limb[5]] for limb in LIMBS[:2]])
_UPPER_ARMS = np.array([[limb[3], limb[4]] for limb in LIMBS[:2]])
_PART_NAMES = PART_NAMES  # Fig. 17 order
# Temporary labels for the four limbs before upper/lower are told apart.
_LIMB_LABEL0 = 100
# LIMBS for the C++ measurements: (upper, lower, joint, middle, end, is an arm).
_LIMB_TABLE = np.array([(*limb[1:], limb[0].startswith("arm")) for limb in LIMBS], np.int32)


@dataclass(frozen=True)
class LabelingParams:
    """Tunable parameters of the Sec. 6.2 labeling (mm unless noted).

    head_search_radius : how far from the predicted head centre the crust centre may be.
    crust_band : half-thickness of the crust around the head's smaller radius.
    crust_margin : added to the head sphere's radius (the larger head dimension), so that
        voxel centres of a head of the model's size fall inside it (quantisation).
    torso_max_iter, fit_tol : Fig. 7 iterations and the axis change (rad) that counts as
        "stopped moving".
    twist_from_voxels : re-estimate the torso's rotation about its axis from the spread of its
        voxels (width vs depth) when that spread is clearly elongated (eigenvalue ratio above
        twist_min_ratio) and within twist_max_change (rad) of the prediction; the prediction
        is kept otherwise. Off by default: with the shoulders and hips measured from the
        voxels the filter follows the twist better without it (CMU salsa, true dimensions:
        mean point error 87 -> 74 mm).
    limb_sigma_scale : Mahalanobis sigma of a predicted limb part = scale * (radius, radius,
        length / 2), across / along the part. limb_max_d2 : voxels farther than this squared
        distance from every limb part stay unlabeled.
    torso_competes, torso_sigma_scale : the torso (sigmas = scale * its half depth, half
        width, half length) is one of the Mahalanobis candidates; voxels nearest to it are
        torso.
    torso_from_centroid : place the torso frame at the centroid of its voxels rather than
        below the neck found from the head (which is biased toward the chin).
    torso_recenter_iter, torso_core : re-placements of the torso template at its centroid,
        computed from the voxels within torso_core * half width of the torso's mid-plane,
        moved along the axis at most torso_max_shift * length from below the head's neck.
    lower_start : limb voxels outside the fitted upper part are the lower part only beyond
        this fraction of the upper part's length from the joint; nearer, they are torso.
    near_radius_scale : near the joint, voxels within this many template radii of the upper
        part's axis stay upper part (loose clothing).
    upper_end : limb voxels beside the fitted upper part (up to this fraction of its length;
        the visual hull is fatter than the limb) are upper part, not lower.
    min_part_voxels : fewer voxels than this make a part (and its points) invalid.
    limb_assignment : "surface" (default): every non-head voxel goes to the nearest predicted
        part surface (torso cylinder, limb segments with their radii) after the limb chains
        are re-aimed at their voxels (``_label_limbs_by_surface``); "mahalanobis": the
        paper's Mahalanobis distance to the moved part centroids, then the upper-part
        template fits (the parameters above).
    chain_iter, chain_max_turn : re-aiming passes of each chain and the largest turn (rad)
        of a part per pass.
    surface_max_distance : voxels farther than this (mm) outside every part stay unlabeled.
    head_prior_weight : the head crust search near the prediction prefers candidates near it
        (score minus weight * (distance / head_search_radius)²).
    head_prior_above : the part of that distance along the predicted torso axis above the
        predicted head counts this many times. In a jump the prediction lags the head by
        100-300 mm up or down, and the crusts that score like a head near a low prediction
        are below the head (shoulders beside a raised arm, the chest between the arms), so
        a head above the prediction need not pay for the lag (the tracker uses 0,
        ``tracking.head_prior_above``; 1: all directions alike, as the acquisition uses).
    head_top_margin : of the candidates within this of the best prior score, the highest
        along the predicted torso axis is the head (the head tops the torso; 0: the best;
        the tracker uses ``tracking.head_top_margin``, off by default: it also takes a crust
        over the head and raised hands).
    head_top_arm_distance : with ``head_top_margin``, a candidate whose centre lies within
        this (mm) of a predicted forearm (the segment elbow to fingertips) is not taken as
        the highest unless it is also the best: a hand raised over the head has a head-sized
        crust. 0: off; the tracker uses
        ``tracking.head_top_arm_distance``.
    head_top_upper_arm_distance : the same check against the predicted upper arms (shoulder
        to elbow): at the top of a jumping jack the crust on the upper arm raised beside the
        head is as high as the head's and scores near it (jumping jack seed 1 frame 38 with
        the arms measured from the tracked pose: that crust 7-45 mm from the predicted upper
        arm, the head's 135-180 mm). 0: off; the tracker uses
        ``tracking.head_top_upper_arm_distance`` (100 mm).
    joints_from_border : measure shoulders and hips as the centroids of the voxels where
        each limb meets the torso (Sec. 7.1) rather than the fitted torso's joints.
    limb_radius_add : (arms, legs) mm added to the limb radii in the surface competition.
    thigh_radius_add : mm added to the thigh radii when the lower arms' voxels are checked
        against the thighs after the competition: a lower-arm voxel nearer to a thigh's
        surface so widened than to its own (widened by ``limb_radius_add[0]``) is thigh. The
        arms' extra radius is for the torso (hands held against it); against a thigh it gave
        the forearm hanging beside it the thigh's hull (CMU walk: 30-160 thigh voxels in a
        lower arm, the hand measured 150-250 mm low). 0: off.
    hold_lower_arms : the surface assignment's re-aiming passes leave both lower arms in
        their predicted directions (moved with their re-aimed elbows): clasped hands' voxels
        merge, and a forearm re-aimed at the centroid of its voxels turned 80-130 mm toward
        the other hand (CMU salsa frames 4-16, even from the true pose). The tracker sets it
        in frames whose prediction has the hands together (``tracking.arm_clasp_distance``).
    arm_head_margin : when >= 0 (mm), the head competes with the upper arms in the surface
        assignment (every re-aiming pass and the final one) as the sphere of the head's smaller
        dimension plus this around the head crust's centre: while an upper arm points to the
        head's side of its shoulder (raised beside the head), a voxel of it outside its
        surface and nearer that sphere's surface than the arm's is left unlabeled. With
        an arm raised beside the head the visual hull fills between them (carving's ghost
        volume, 45-90 voxels beyond the head sphere), and as upper arm it pulled the arm's
        re-aiming toward the head (jumping jack seed 3: elbows measured 150-240 mm off in
        frames 30, 44, 54). The tracker sets it from ``tracking.arm_head_margin`` (25); the
        acquisition's labeling keeps it off (negative).
    hold_toward : with ``hold_lower_arms``, a lower arm is held in a re-aiming pass only when
        the re-aiming would bring its fingertips nearer the other (held) lower arm's: the one
        the merged hull of the clasped hands drags; the other re-aims as usual
        (``tracking.arm_clasp_toward``). Holding both, the left forearm held where the
        prediction had it took 20-38 torso voxels (CMU salsa frames 4-16), and the right one
        stayed with the left hand as the hands parted (frame 17).
    fixed_margin : torso voxels whose nearest limb surface is this much (mm) farther than
        the torso's skip the later re-aiming passes.
    knee_min_sin : knees bent by more than asin(this) are measured where the thigh and calf
        axes meet (``measure_points``); None: always the border voxels' centroid.
    axis_centroids : measure the torso point as the centroid of its axis (each voxel-thick
        slice across the fitted torso axis counts once, ``axis_centroid``) rather than of
        its voxels, move the neck along the axis with it, and put the head point half way
        from the neck to the vertex (the model's head, Sec. 5.2): the model's parts have
        uniform cross-sections, the real chest and shoulders are wider than the waist, and
        the head sphere reaches into the neck only to its cut (carved studio frames, true
        state, ``bench/point_bias.py``: torso +16, head +38, neck +15 mm high; with the
        axes +3, +9, +3 mm).
    foot_from_shank : measure each foot where the calf's shank axis (the line through two
        slices of the calf, ``_shank_line``) leaves the voxels, less half a voxel (as the
        acquisition measures the calf, ``limb_end``), instead of the calf voxels farthest
        along the axis from the knee through the calf's nearer half: a foot at right angles
        to a calf kicked back tilted that axis (studio run, true state: feet 90-130 mm off
        at 80-100 degrees of knee flexion, the flexion fitted 5-6 degrees short).
    foot_under_ankle : with ``foot_from_shank``, a foot whose sole is level (the calf part's
        lowest voxel layer long along the floor) is measured straight below the ankle, not
        where the leaning shank's axis leaves the sole (``_foot_under_ankle``). The tracker
        sets it from ``tracking.foot_under_ankle`` (on); the acquisition's labeling keeps it
        off.
    thigh_from_joints : the thigh's point (its centroid in Table 2) is the midpoint of the
        measured hip and knee when both are valid: the thigh tapers from hip to knee and the
        hull at the crotch and buttocks joins it, so its voxels' centroid sat 36 mm (true
        pose) to 70 mm (tracking) above the model's and held the legs up.
    lower_arm_axis : the lower arm's point (its centroid in Table 2) is the centroid of its
        axis from the elbow to the fingertips (``axis_centroid``: each voxel-thick slice
        counts once) when both are valid: the forearm is thicker at the elbow and the hull
        joins it there, so its voxels' centroid sat 40-50 mm from the model's, toward the
        elbow, and with the model's straight forearm the fit bent the elbow 4-6 degrees too
        far (studio walk/run/turn, true state and body; with the axis 2-4). The tracker
        sets it from ``tracking.lower_arm_axis`` (on); the acquisition's labeling keeps it off.
    shoulder_from_arm : measure each shoulder at the proximal end of its upper arm's voxels
        (the 2nd percentile along the principal axis of its voxels, oriented to the elbow)
        rather than the centroid of its border with the torso: an arm hanging against the
        body touches the torso down the whole upper arm, and the border's centroid sat
        55-70 mm low and 25 mm inward (studio walk/run, true state; 17 mm off from the arm).
        The tracker sets it from ``tracking.shoulder_from_arm`` (off).
    vertex_neck_length : when > 0 (mm), the neck is placed this far below the top of the head
        (``_head_vertex``, along the predicted torso axis) instead of at the head voxels'
        border with the rest, and the torso voxels above the neck are left out of the torso
        point: with the arms raised the hull fills between them and the head, the border rose
        to the shoulders and the torso took the hull (jumping jack, true pose: torso 60-120 mm
        high). The tracker sets it in frames with an arm raised (``tracking.neck_from_vertex``)
        to the head's top-to-neck distance its labeling measured with the arms down. 0: off.
    """

    head_search_radius: float = 350.0
    head_prior_weight: float = 0.5
    head_prior_above: float = 1.0
    head_top_margin: float = 0.0
    head_top_arm_distance: float = 0.0
    head_top_upper_arm_distance: float = 0.0
    joints_from_border: bool = True
    fixed_margin: float = 100.0
    knee_min_sin: float | None = 0.7
    axis_centroids: bool = True
    foot_from_shank: bool = True
    foot_under_ankle: bool = False
    thigh_from_joints: bool = True
    lower_arm_axis: bool = False
    shoulder_from_arm: bool = False
    vertex_neck_length: float = 0.0
    crust_band: float = 18.75
    crust_margin: float = 12.5
    torso_max_iter: int = 30
    limb_max_iter: int = 20
    fit_tol: float = 1e-3
    template_margin: float = 0.0
    twist_from_voxels: bool = False
    twist_min_ratio: float = 1.6
    twist_max_change: float = np.deg2rad(60.0)
    limb_sigma_scale: tuple[float, float] = (1.5, 1.0)
    limb_max_d2: float = 36.0
    torso_competes: bool = True
    torso_from_centroid: bool = True
    torso_recenter_iter: int = 3
    torso_core: float = 0.6
    torso_max_shift: float = 0.15
    lower_start: float = 0.5
    upper_end: float = 0.95
    near_radius_scale: float = 2.0
    torso_sigma_scale: float = 1.0
    min_part_voxels: int = 3
    limb_assignment: str = "surface"
    chain_iter: int = 3
    chain_max_turn: float = np.deg2rad(90.0)
    surface_max_distance: float = 150.0
    limb_radius_add: tuple[float, float] = (20.0, 0.0)
    thigh_radius_add: float = 20.0
    hold_lower_arms: bool = False
    hold_toward: bool = False
    arm_head_margin: float = -1.0


@dataclass
class Labels:
    """Result of labeling one frame.

    labels : (M,) int32 part index per voxel (Fig. 17 numbering), -1 unlabeled.
    points : (23, 3) float64, mm, world: the Table 2 measurement points (NaN where invalid).
    valid : (23,) bool.
    counts : (10,) int, voxels per part.
    lengths : dict part name -> measured length (mm, NaN when not measured) of the limb parts,
        upper part from the joint to the elbow/knee, lower part from there to the end.
    bend : dict limb name -> angle (rad) between the upper and lower part, NaN if unknown.
    status : "ok", or why labeling could not run ("no_voxels", "no_head", "no_torso").
    torso_rotation, torso_center : the torso pose found from the voxels (R_world_torso, t).
    state : the predicted state with that torso pose (limbs kept at the predicted angles).
    head_score : score of the best crust (OccupancyGrid.find_head).
    chains : (8, 2, 3) float64, mm, world, or None: the limb parts (upper and lower part of
        each of LIMBS in order) as the surface assignment re-aimed them at their voxels,
        (start, end) each; None with ``limb_assignment="mahalanobis"`` or before the limbs.
    """

    labels: np.ndarray
    points: np.ndarray
    valid: np.ndarray
    counts: np.ndarray
    lengths: dict[str, float] = field(default_factory=dict)
    bend: dict[str, float] = field(default_factory=dict)
    status: str = "ok"
    torso_rotation: np.ndarray | None = None
    torso_center: np.ndarray | None = None
    state: np.ndarray | None = None
    head_score: float = 0.0
    chains: np.ndarray | None = None

    @property
    def ok(self) -> bool:
        return self.status == "ok"


def make_grid(voxels) -> OccupancyGrid:
    """An ``OccupancyGrid`` from a VoxelSet-like object or (indices, origin, voxel_size)."""
    if isinstance(voxels, OccupancyGrid):
        return voxels
    if isinstance(voxels, tuple) and len(voxels) == 3:
        indices, origin, voxel_size = voxels
    else:
        try:
            indices, origin, voxel_size = voxels.indices, voxels.origin, voxels.voxel_size
        except AttributeError as exc:
            raise TypeError(
                "voxels: expected a VoxelSet (indices, origin, voxel_size), an OccupancyGrid "
                f"or an (indices, origin, voxel_size) tuple, got {type(voxels).__name__}"
            ) from exc
    indices = np.asarray(indices)
    if indices.ndim != 2 or indices.shape[1] != 3:
        raise ValueError(f"voxels.indices: expected shape (M, 3), got {indices.shape}")
    if indices.size and not np.issubdtype(indices.dtype, np.integer):
        raise ValueError(f"voxels.indices: expected integers, got {indices.dtype}")
    origin = np.asarray(origin, dtype=float).reshape(-1)
    if origin.shape != (3,):
        raise ValueError(f"voxels.origin: expected shape (3,), got {origin.shape}")
    return OccupancyGrid(np.ascontiguousarray(indices, dtype=np.int32), origin, float(voxel_size))


def _empty_labels(m: int, status: str) -> Labels:
    return Labels(
        labels=np.full(m, UNLABELED, np.int32),
        points=np.full((N_POINTS, 3), np.nan),
        valid=np.zeros(N_POINTS, bool),
        counts=np.zeros(10, int),
        lengths={n: float("nan") for n in _PART_NAMES[2:]},
        bend={limb[0]: float("nan") for limb in LIMBS},
        status=status,
    )


def _head_radii(dims: dict) -> tuple[float, float]:
    head = dims["head"]
    a, b = 0.5 * float(head["length"]), float(head["radius"])
    return min(a, b), max(a, b)


def find_head(
    grid: OccupancyGrid,
    labels: np.ndarray,
    crust_radius: float,
    outer: float,
    center=None,
    search_radius: float = np.inf,
    band: float = 18.75,
    prior_weight: float = 0.0,
    up=None,
    above_weight: float = 1.0,
    top_margin: float = 0.0,
    arm_segments=None,
    arm_distance: float = 0.0,
):
    """Fig. 6: crust search, head voxels, recomputed centre and neck.

    The crust (radius ``crust_radius`` ± ``band``) is scored as in ``OccupancyGrid.find_head``
    (normalised crust fraction, all-round coverage, empty outer shell); the voxels inside the
    sphere of the head's larger dimension (``outer``) are the head. Writes HEAD into
    ``labels``. With a prediction ``center`` and ``prior_weight`` > 0 the candidate crusts
    score less by prior_weight * (distance / search_radius)²; with the predicted torso axis
    ``up`` (3,) the part of the distance along it above the prediction counts
    ``above_weight`` times (``LabelingParams.head_prior_above``), and of the candidates
    within ``top_margin`` of the best the highest along ``up`` is taken, leaving out those
    (but the best) within ``arm_distance`` (mm; a scalar or one per segment, (K,), 0: that
    segment unused) of one of ``arm_segments`` (K, 2, 3) mm, the predicted forearms and
    upper arms (``LabelingParams.head_top_arm_distance``, ``head_top_upper_arm_distance``).
    Returns (search result, head centre (3,) or None, neck (3,) or None, ids).
    """
    arm_limits = None
    if arm_segments is not None:
        arm_segments = np.asarray(arm_segments, float).reshape(-1, 2, 3)
        arm_limits = np.asarray(arm_distance, float).reshape(-1)
        if arm_limits.size == 1:
            arm_limits = np.full(len(arm_segments), float(arm_limits[0]))
        if arm_limits.shape != (len(arm_segments),):
            raise ValueError(
                f"arm_distance: expected a scalar or {len(arm_segments)} values (one per "
                f"arm segment), got shape {np.shape(arm_distance)}"
            )
        used = arm_limits > 0.0
        arm_segments, arm_limits = arm_segments[used], arm_limits[used]
        if not used.any():
            arm_segments = arm_limits = None
    hp = HeadSearchParams()
    hp.radii = [float(crust_radius)]
    hp.band = float(band)
    hp.shell_width = 2.0 * grid.voxel_size
    hp.min_depth = min(hp.min_depth, 0.6 * crust_radius)
    if center is not None and np.isfinite(search_radius) and prior_weight > 0.0:
        # Near the prediction, the best crust less a distance prior: a chest framed by the
        # arms scores like a head 200-300 mm from the predicted one (CMU walk, 3 of 60
        # frames, the torso then followed it), while the real head is within ~150 mm.
        cands = grid.find_head_candidates(
            labels, UNLABELED, hp, 4, 150.0, np.asarray(center, float), search_radius
        )

        up_k = None if up is None or above_weight == 1.0 else np.asarray(up, float)

        def prior_score(c):
            d = np.asarray(c.center) - center
            d2 = float(d @ d)
            if up_k is not None:
                h = float(d @ up_k)
                if h > 0.0:  # above the predicted head along the torso axis
                    d2 -= (1.0 - above_weight) * h * h
            return c.score - prior_weight * d2 / (search_radius * search_radius)

        if not cands:
            res = grid.find_head(labels, UNLABELED, hp)
        else:
            scores = [prior_score(c) for c in cands]
            res = cands[int(np.argmax(scores))]
            if up is not None and top_margin > 0.0:
                # The head tops the torso: of the crusts within top_margin of the best, the
                # highest along the predicted torso axis.
                u = np.asarray(up, float)
                best = max(scores)
                near = [c for c, sc in zip(cands, scores, strict=True) if sc >= best - top_margin]
                if arm_limits is not None:
                    # A raised hand's crust is head-sized and above the head, a raised upper
                    # arm's as high as the head: not the highest unless it scored best too.
                    near = [
                        c
                        for c in near
                        if c is res or not _near_segments(c.center, arm_segments, arm_limits)
                    ]
                res = max(near, key=lambda c: float(np.asarray(c.center) @ u))
    else:
        res = grid.find_head(labels, UNLABELED, hp, center, search_radius)
    if center is not None and not res.found:
        res = grid.find_head(labels, UNLABELED, hp)  # nothing near the prediction: search all
    if not res.found:
        return res, None, None, np.zeros(0, np.int64)
    # Head voxels inside the larger sphere, their centre, and the neck where they touch the
    # rest (one C++ pass).
    ids, head_c, neck = grid.label_sphere(labels, UNLABELED, HEAD, np.asarray(res.center), outer)
    return res, head_c, neck, ids.astype(np.int64)


def _near_segments(p, segments: np.ndarray, limits: np.ndarray) -> bool:
    """Whether point ``p`` (3,) mm lies within ``limits[k]`` (K,) of ``segments[k]`` (K, 2, 3)
    for some k."""
    q = np.asarray(p, float).reshape(1, 3)
    return any(
        _segment_distance(q, a, b)[0] <= lim for (a, b), lim in zip(segments, limits, strict=True)
    )


def _head_vertex(grid, labels, center, up, radius):
    """The top of the head (mm, world): the head voxel farthest along the predicted torso axis
    ``up`` among those within ``radius`` (the head's smaller radius) plus half a voxel of the
    axis line through the crust centre ``center``, plus half a voxel; None without any."""
    vs = grid.voxel_size
    head = grid.centers[labels == HEAD]
    up = _unit(up)
    rel = head - np.asarray(center, float)
    along = rel @ up
    radial2 = np.einsum("ij,ij->i", rel, rel) - along * along
    near = radial2 <= (radius + 0.5 * vs) ** 2
    if not near.any():
        return None
    return np.asarray(center, float) + (float(along[near].max()) + 0.5 * vs) * up


def state_with_torso_pose(state: np.ndarray, t0: np.ndarray, R0: np.ndarray) -> np.ndarray:
    """``state`` (23,) with the torso pose replaced (Eq. 15: t0, unit omega0, theta0)."""
    out = np.array(state, dtype=float, copy=True)
    rotvec = _rotvec_from_matrix(R0)  # = Rotation.from_matrix(R0).as_rotvec(), bitwise
    theta = float(np.linalg.norm(rotvec))
    out[0:3] = t0
    out[3:6] = rotvec / theta if theta > 1e-12 else (0.0, 0.0, 1.0)
    out[6] = theta
    return out


def _cross(a, b) -> np.ndarray:
    """a x b of two 3-vectors (np.cross's own arithmetic, without its per-call overhead:
    about 0.2 ms a call, a tenth of the labeling's Python time)."""
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


def _align(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Smallest rotation taking unit vector a onto unit vector b."""
    v = _cross(a, b)
    s, c = np.linalg.norm(v), float(np.dot(a, b))
    if s < 1e-12:
        if c > 0:
            return np.eye(3)
        # Opposite: turn half way round any axis perpendicular to a.
        p = _cross(a, [1.0, 0.0, 0.0])
        if np.linalg.norm(p) < 1e-6:
            p = _cross(a, [0.0, 1.0, 0.0])
        return _matrix_from_rotvec(np.pi * p / np.linalg.norm(p))
    return _matrix_from_rotvec(v / s * np.arctan2(s, c))  # = scipy's, bitwise


def _twist_from_voxels(
    grid, labels, R_new: np.ndarray, tmpl: Template, params: LabelingParams
) -> np.ndarray:
    """Turn R_new about its z axis so its y axis follows the torso's widest spread."""
    ids = np.flatnonzero(grid.inside(labels, TORSO, tmpl))
    if ids.size < 10:
        return R_new
    z = R_new[:, 2]
    d = grid.centers[ids] - mean_rows(grid.centers[ids])
    d -= np.outer(d @ z, z)
    u, w = R_new[:, 1], R_new[:, 0]
    q = np.stack([d @ u, d @ w], axis=1)
    evals, evecs = np.linalg.eigh(q.T @ q / len(q))
    if evals[0] <= 0 or evals[1] / evals[0] < params.twist_min_ratio**2:
        return R_new
    e = evecs[:, 1] if evecs[0, 1] >= 0 else -evecs[:, 1]  # nearer to the predicted y axis
    angle = -np.arctan2(e[1], e[0])  # rotate y (u) onto e; w = x is the other in-plane axis
    if abs(angle) > params.twist_max_change:
        return R_new
    return _matrix_from_rotvec(z * angle) @ R_new


def label_voxels(voxels, model, predicted_state, params: LabelingParams | None = None) -> Labels:
    """Label the voxels of a new frame by body part from the predicted pose (Sec. 6.2).

    Parameters
    ----------
    voxels : VoxelSet, OccupancyGrid or (indices (M,3) int, origin (3,) mm, voxel_size mm)
    model : BodyModel with the person's dimensions (``.dimensions``, ``.points``,
        ``.part_poses``).
    predicted_state : (23,) float64, the filter's prediction (Eq. 15).
    params : LabelingParams

    Returns
    -------
    Labels
    """
    params = params or LabelingParams()
    grid = make_grid(voxels)
    x_pred = np.asarray(predicted_state, dtype=float).reshape(-1)
    if x_pred.shape != (23,) or not np.all(np.isfinite(x_pred)):
        raise ValueError(f"predicted_state: expected 23 finite values, got shape {x_pred.shape}")
    m = len(grid)
    if m == 0:
        return _empty_labels(0, "no_voxels")
    dims = _dimensions_of(model)
    vs = grid.voxel_size
    labels = np.full(m, UNLABELED, np.int32)
    P_pred = np.asarray(model.points(x_pred))
    poses_pred = np.asarray(model.part_poses(x_pred))

    # 1. Head (Fig. 6), searched near the predicted head centre.
    inner, outer = _head_radii(dims)
    res, head_c, neck, _ = find_head(
        grid,
        labels,
        inner,
        outer + params.crust_margin,
        P_pred[HEAD],
        params.head_search_radius,
        max(params.crust_band, 0.5 * (outer - inner) if outer - inner < 2 * vs else 0.0),
        params.head_prior_weight,
        poses_pred[TORSO][:3, 2],
        params.head_prior_above,
        params.head_top_margin,
        np.concatenate([P_pred[_FOREARMS], P_pred[_UPPER_ARMS]]),
        [params.head_top_arm_distance] * 2 + [params.head_top_upper_arm_distance] * 2,
    )
    if head_c is None:
        return _empty_labels(m, "no_head")
    if params.vertex_neck_length > 0.0:
        # Arms raised: the hull fills between them and the head, and the head's border with
        # the rest rises to the shoulders (jumping jack, true pose: 130 mm above the neck,
        # the torso 60-120 mm high); the top of the head stays where it is.
        top = _head_vertex(grid, labels, res.center, poses_pred[TORSO][:3, 2], inner)
        if top is not None:
            neck = top - params.vertex_neck_length * poses_pred[TORSO][:3, 2]
    if neck is None:
        # The head touches nothing: put the neck where the prediction has it relative to the head.
        neck = head_c + (P_pred[NECK] - P_pred[HEAD])

    # 2. Torso (Fig. 7): the person's torso, circular cross-section of the larger radius.
    torso = dims["torso"]
    L, r_w, r_d = float(torso["length"]), 0.5 * float(torso["width"]), 0.5 * float(torso["depth"])
    rest = labels == UNLABELED
    if not rest.any():
        return _finish(grid, labels, model, x_pred, neck, None, None, params, "no_torso", res)
    axis0 = mean_rows(grid.centers[rest]) - neck
    if np.linalg.norm(axis0) < 1e-6:
        axis0 = P_pred[TORSO] - P_pred[NECK]
    R_pred = poses_pred[TORSO][:3, :3]
    start = Template(neck, _unit(axis0), R_pred[:, 1], L, max(r_w, r_d) + params.template_margin)
    fit = grid.fit_template(labels, UNLABELED, start, params.torso_max_iter, params.fit_tol)
    if fit.members < params.min_part_voxels:
        return _finish(grid, labels, model, x_pred, neck, None, None, params, "no_torso", res)
    up_new = -np.asarray(fit.template.axis)
    up_pred = _unit(P_pred[NECK] - P_pred[TORSO])
    # The torso frame's z need not be the neck direction exactly: align the predicted
    # neck direction with the fitted axis, keep everything else of the predicted rotation.
    R_new = _align(up_pred, up_new) @ R_pred
    neck_local = R_pred.T @ (P_pred[NECK] - P_pred[TORSO])
    elliptic = Template(
        neck,
        -up_new,
        R_new[:, 1],
        L,
        r_w + params.template_margin,
        r_d + params.template_margin,
    )
    labels[grid.inside(labels, UNLABELED, elliptic)] = TORSO
    if params.twist_from_voxels:
        R_new = _twist_from_voxels(grid, labels, R_new, elliptic, params)
    t_new = t_head = neck - R_new @ neck_local
    if params.torso_from_centroid:
        # The head-voxel border sits at the chin, above the model's neck joint (carved walks:
        # 55 mm), and the whole torso followed it; the centroid of the torso voxels is the
        # torso frame's origin (Table 2: the torso point is its centroid) to within ~10 mm.
        # The template truncated at the biased neck shifts its centroid by about half the
        # bias, so re-place it at the neck its centroid implies a few times (halving it).
        # The placements run in C++ (OccupancyGrid.recenter_torso): the core across the
        # width (arms against the body fall inside the template at its top and pulled the
        # centroid up, carved walks: 40-60 mm), moved along the axis by at most
        # torso_max_shift * L from below the head's neck (hull excess at the crotch pulled
        # the centroid down the legs, demo walk: 170 mm).
        mg = params.template_margin
        t_new = np.asarray(
            grid.recenter_torso(
                labels, TORSO, UNLABELED, t_head, up_new, R_new[:, 1], R_new @ neck_local, L,
                r_w + mg, r_d + mg, params.torso_core * r_w, params.torso_max_shift * L,
                params.torso_recenter_iter, params.min_part_voxels,
            )
        )  # fmt: skip
    x_new = state_with_torso_pose(x_pred, t_new, R_new)

    # 3. Limbs: predicted limbs moved with the new torso (predicted joint angles kept).
    poses = np.asarray(model.part_poses(x_new))
    P_new = np.asarray(model.points(x_new))
    if params.limb_assignment == "surface":
        head = None
        if params.arm_head_margin >= 0.0:
            head = (np.asarray(res.center, float), inner + params.arm_head_margin)
        chains = _label_limbs_by_surface(grid, labels, dims, P_new, t_new, R_new, params, head)
        if params.torso_from_centroid:
            neck = P_new[NECK]
        out = _finish(grid, labels, model, x_new, neck, R_new, t_new, params, "ok", res, P_new)
        out.chains = chains
        return out
    limb_parts = [p for limb in LIMBS for p in (limb[1], limb[2])]
    centers = poses[limb_parts, :3, 3]
    rotations = poses[limb_parts, :3, :3].reshape(len(limb_parts), 9)
    s_across, s_along = params.limb_sigma_scale
    sigmas = np.array(
        [
            [
                s_across * max(float(dims[_PART_NAMES[p]]["radius"]), vs),
                s_across * max(float(dims[_PART_NAMES[p]]["radius"]), vs),
                s_along * 0.5 * float(dims[_PART_NAMES[p]]["length"]),
            ]
            for p in limb_parts
        ]
    )
    if params.torso_competes:
        # The visual hull around the torso is wider than the torso template: without the
        # torso among the candidates those voxels went to the nearest limb, and through the
        # "rest of the limb" rule to the calves and lower arms (carved studio walks, true
        # pose: 1400 torso voxels labeled calf in 7 frames).
        centers = np.vstack([centers, poses[TORSO][:3, 3]])
        rotations = np.vstack([rotations, poses[TORSO][:3, :3].reshape(1, 9)])
        sigmas = np.vstack([sigmas, params.torso_sigma_scale * np.array([r_d, r_w, 0.5 * L])])
    nearest = grid.assign_mahalanobis(
        labels, UNLABELED, centers, rotations, sigmas, params.limb_max_d2
    )
    to_torso = nearest == len(limb_parts)
    labels[to_torso] = TORSO
    assigned = (nearest >= 0) & ~to_torso
    labels[assigned] = _LIMB_LABEL0 + nearest[assigned] // 2

    # Upper arms / thighs fitted inside their limb, anchored at the shoulder / hip.
    for k, (_, upper, lower, joint, _, _) in enumerate(LIMBS):
        sel = _LIMB_LABEL0 + k
        limb_ids = labels == sel
        if limb_ids.sum() == 0:
            continue
        part_dims = dims[_PART_NAMES[upper]]
        tmpl = Template(
            P_new[joint],
            poses[upper][:3, 2],
            poses[upper][:3, 0],
            float(part_dims["length"]),
            float(part_dims["radius"]) + params.template_margin,
        )
        fit_u = grid.fit_template(labels, sel, tmpl, params.limb_max_iter, params.fit_tol)
        t = fit_u.template
        labels[grid.inside(labels, sel, t)] = upper
        # The rest of the limb is the lower part only beyond the middle of the upper part:
        # nearer the joint it is the hull excess around the hip or shoulder (torso), which
        # as "calf" put the knee at the hip (carved walks: knees 350 mm off); beside the upper
        # part it is the upper part's hull excess (as "calf" it put the knee mid-thigh).
        rest_ids = np.flatnonzero(labels == sel)
        s_along = (grid.centers[rest_ids] - np.asarray(t.anchor)) @ np.asarray(t.axis)
        rel = grid.centers[rest_ids] - np.asarray(t.anchor)
        radial = np.linalg.norm(rel - np.outer(s_along, np.asarray(t.axis)), axis=1)
        # ... unless it is still within a few radii of the upper part's axis (loose clothing).
        near = (s_along < params.lower_start * t.length) & (
            radial > params.near_radius_scale * t.r_width
        )
        beside = ~near & (s_along < params.upper_end * t.length)
        labels[rest_ids[near]] = TORSO
        labels[rest_ids[beside]] = upper
        labels[rest_ids[~near & ~beside]] = lower
    if params.torso_from_centroid:
        # The neck the torso implies: the head border's neck is at the chin (70 mm off).
        neck = P_new[NECK]
    return _finish(grid, labels, model, x_new, neck, R_new, t_new, params, "ok", res, P_new)


def _label_limbs_by_surface(grid, labels, dims, P_new, t_new, R_new, params, head=None) -> None:
    """Limb voxels by the nearest predicted part surface, the arm and leg chains re-aimed at
    their voxels first.

    Every voxel that is not head competes between the torso (the fitted elliptic cylinder)
    and the eight limb parts, each a cylinder around its predicted segment (joint to joint,
    flat where it meets its parent, rounded at the hands and feet):
    the part whose surface is nearest wins (the studio's ground truth is this rule on the true
    pose). Before the final assignment each chain is re-aimed like Fig. 7 does for one part:
    the upper part's axis through the centroid of its voxels (anchored at the shoulder/hip),
    then the lower part's from the new elbow/knee through the centroid of its voxels
    (``chain_iter`` times, each turn at most ``chain_max_turn``), so that a forearm that
    swung since the prediction is found where it is rather than taken by the torso.
    With ``head`` (centre (3,) mm, radius mm) the head sphere competes with the upper arms
    (``LabelingParams.arm_head_margin``): the voxels it wins from them stay unlabeled.
    Writes part indices into ``labels`` in place; returns the re-aimed limb parts, (8, 2, 3)
    mm (start, end of each, in LIMBS order, upper part first).
    """
    torso = dims["torso"]
    L = float(torso["length"])
    r_w, r_d = 0.5 * float(torso["width"]), 0.5 * float(torso["depth"])
    z = R_new[:, 2]
    n_limb = 2 * len(LIMBS)
    starts = np.empty((n_limb + 1, 3))
    ends = np.empty((n_limb + 1, 3))
    widths = np.empty((n_limb + 1, 3))
    radii = np.empty((n_limb + 1, 2))
    rounded = np.zeros(n_limb + 1, bool)
    lengths = np.empty(n_limb)
    for k, (_, upper, lower, joint, middle, end) in enumerate(LIMBS):
        for j, (part, a, b) in enumerate(((upper, joint, middle), (lower, middle, end))):
            q = 2 * k + j
            starts[q], ends[q] = P_new[a], P_new[b]
            r = max(float(dims[_PART_NAMES[part]]["radius"]), 0.5 * grid.voxel_size)
            radii[q] = (r, r)
            rounded[q] = j == 1  # hands and feet: voxels around the tip are the limb's
            lengths[q] = float(np.linalg.norm(P_new[b] - P_new[a]))
    widths[:] = R_new[:, 1]
    # Arms a little fatter than the model: the torso's elliptic cylinder is wider at the
    # waist than a real torso and took the hands and forearms held against it (CMU salsa,
    # exact voxels: 30 % of the forearms; +20 mm: 88 -> 90.6 % of all voxels right).
    radii[:4] += params.limb_radius_add[0]
    radii[4:n_limb] += params.limb_radius_add[1]
    starts[n_limb], ends[n_limb] = t_new + 0.5 * L * z, t_new - 0.5 * L * z
    radii[n_limb] = (r_w, r_d)
    rounded[n_limb] = False
    limb_parts = [p for limb in LIMBS for p in (limb[1], limb[2])] + [TORSO]
    # The passes run in C++ (OccupancyGrid.label_by_chains; the numpy formulation it follows
    # is tests/label_reference.py): each is a sweep over all voxels.
    aimed_starts, aimed_ends = grid.label_by_chains(
        labels,
        HEAD,
        starts,
        ends,
        widths,
        radii,
        rounded,
        lengths,
        limb_parts,
        UNLABELED,
        params.chain_iter,
        float(np.cos(params.chain_max_turn)),
        params.min_part_voxels,
        params.fixed_margin,
        params.surface_max_distance,
        # the lower arms: parts 1 and 3 of the chains (arm_l, arm_r upper part first)
        0b1010 if params.hold_lower_arms else 0,
        params.hold_toward,
        # the upper arms: parts 0 and 2 of the chains
        0b0101 if head is not None else 0,
        head[0] if head is not None else np.zeros(3),
        head[1] if head is not None else 0.0,
    )
    if params.thigh_radius_add > 0:
        _thigh_voxels_from_lower_arms(
            grid, labels, np.asarray(aimed_starts), np.asarray(aimed_ends), radii,
            radii[4:n_limb:2, 0] + params.thigh_radius_add - params.limb_radius_add[1],
        )  # fmt: skip
    return np.stack([aimed_starts[:n_limb], aimed_ends[:n_limb]], axis=1)


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(N,) distance of the points ``p`` (N, 3) from the segment a-b (mm)."""
    ab = b - a
    t = np.clip((p - a) @ ab / max(float(ab @ ab), 1e-9), 0.0, 1.0)
    return np.linalg.norm(p - (a + t[:, None] * ab), axis=1)


def _thigh_voxels_from_lower_arms(grid, labels, starts, ends, radii, thigh_radii) -> None:
    """Lower-arm voxels nearer to a thigh's surface (its re-aimed segment, ``thigh_radii``)
    than to their own lower arm's (rounded at the hand) become that thigh's, in place.
    Rows of ``starts``/``ends``/``radii`` follow ``_label_limbs_by_surface`` (limb k's upper
    part 2k, lower part 2k + 1)."""
    centers = grid.centers
    thighs = [(2 * k, LIMBS[k][1]) for k in (2, 3)]  # (chain row, part label)
    for k in (0, 1):
        row, part = 2 * k + 1, LIMBS[k][2]
        ids = np.flatnonzero(labels == part)
        if ids.size == 0:
            continue
        p = centers[ids]
        # beyond the hand the distance to the end cap (the labeling's rounded end)
        own = _segment_distance(p, starts[row], ends[row]) - radii[row, 0]
        best, to = own, np.full(ids.size, part)
        for (q, thigh), r in zip(thighs, thigh_radii, strict=True):
            dist = _segment_distance(p, starts[q], ends[q]) - r
            nearer = dist < best
            best, to = np.where(nearer, dist, best), np.where(nearer, thigh, to)
        labels[ids] = to


def _finish(grid, labels, model, x_new, neck, R_new, t_new, params, status, res, P_new=None):
    # Shoulders and hips where each limb meets the torso (Sec. 7.1), not the joints of the
    # fitted torso: those carry the predicted twist about the torso axis, which the voxels
    # hardly show (torso cross-section 1.3-1.4 : 1 in the hull), and with a 20 mm sigma they
    # held the filter to it (turn: shoulders 166 mm off; with the border joints 27 mm).
    joints = None if params.joints_from_border else P_new
    pts, valid, counts, lengths, bend = measure_points(
        grid, labels, neck, joints, params.min_part_voxels, params.knee_min_sin
    )
    if params.foot_from_shank:
        _feet_from_shanks(grid, labels, pts, valid, lengths, bend, params.foot_under_ankle)
    if params.thigh_from_joints:
        for _, upper, _, joint, middle, _ in LIMBS[2:]:
            if valid[upper] and valid[joint] and valid[middle]:
                pts[upper] = 0.5 * (pts[joint] + pts[middle])
    if params.lower_arm_axis:
        _lower_arm_axis_points(grid, labels, pts, valid)
    if params.shoulder_from_arm:
        _shoulders_from_arms(grid, labels, pts, valid)
    if params.axis_centroids and R_new is not None:
        r_head = _head_radii(_dimensions_of(model))[0]
        pts, neck = _axis_points(grid, labels, pts, valid, neck, R_new, t_new, r_head, params)
        if valid[NECK]:
            pts[NECK] = neck
    return Labels(
        labels=labels,
        points=pts,
        valid=valid,
        counts=counts,
        lengths=lengths,
        bend=bend,
        status=status,
        torso_rotation=R_new,
        torso_center=t_new,
        state=x_new if status == "ok" else None,
        head_score=float(res.score),
    )


def _lower_arm_axis_points(grid, labels, pts, valid) -> None:
    """Each lower arm's point at the centroid of its axis from the elbow to the fingertips
    (``LabelingParams.lower_arm_axis``; one voxel per slice suffices: a forearm is one to
    three voxels thick). In place."""
    centers, vs = grid.centers, grid.voxel_size
    for _, _, lower, _, middle, end in LIMBS[:2]:
        if not (valid[lower] and valid[middle] and valid[end]):
            continue
        axis = pts[end] - pts[middle]
        if np.linalg.norm(axis) < vs:
            continue
        pts[lower] = axis_centroid(centers[labels == lower], axis, vs, 1)


def _shoulders_from_arms(grid, labels, pts, valid, min_voxels=6) -> None:
    """Each shoulder at the proximal end of its upper arm's voxels along their principal axis
    (``LabelingParams.shoulder_from_arm``; the 2nd percentile, not the extreme voxel, against
    stray hull voxels). In place."""
    centers = grid.centers
    for _, upper, _, joint, middle, _ in LIMBS[:2]:
        if not (valid[joint] and valid[middle]):
            continue
        arm = centers[labels == upper]
        if len(arm) < min_voxels:
            continue
        c = mean_rows(arm)
        _, v = np.linalg.eigh(np.cov((arm - c).T))
        d = v[:, -1] if v[:, -1] @ (pts[middle] - c) >= 0 else -v[:, -1]
        pts[joint] = c + float(np.percentile((arm - c) @ d, 2.0)) * d


def _feet_from_shanks(grid, labels, pts, valid, lengths, bend, under_ankle=False) -> None:
    """The foot points where each calf's shank axis leaves its voxels, half a voxel inside
    (``LabelingParams.foot_from_shank``), or below the ankle on a flat foot
    (``under_ankle``, ``_foot_under_ankle``); the calf lengths and leg bends to match. In
    place."""
    centers, vs = grid.centers, grid.voxel_size
    for name, _, lower, joint, middle, end in LIMBS[2:]:
        if not (valid[middle] and valid[end]):
            continue
        calf = centers[labels == lower]
        line = _shank_line(calf, None, lower, pts[middle])
        if line is None:
            continue
        exit_ = limb_end(centers, line[0], line[1], vs)
        if exit_ is None:
            continue
        # The centre of the last voxel on the axis: like every measurement point the foot is
        # inside the silhouettes (the studio's 12 mm above the sole).
        pts[end] = exit_ - 0.5 * vs * line[1]
        if under_ankle:
            pts[end] = _foot_under_ankle(calf, pts[end], line[1], pts[middle], vs)
        lower_dir = pts[end] - pts[middle]
        lengths[_PART_NAMES[lower]] = float(np.linalg.norm(lower_dir))
        if valid[joint]:
            c = _unit(pts[middle] - pts[joint]) @ _unit(lower_dir)
            bend[name] = float(np.arccos(np.clip(c, -1.0, 1.0)))


# Ankle height over knee height, 0.039 H / 0.285 H (Drillis & Contini as tabulated in Winter,
# "Biomechanics and Motor Control of Human Movement", Fig. 4.1; bayes.py uses the same table).
_ANKLE_OVER_KNEE = 0.039 / 0.285
# A shank leaning more than this over a level foot is not a stance (kneeling, a fall).
_MAX_LEAN = np.deg2rad(40.0)


def _foot_under_ankle(calf, foot, axis, knee, vs, min_span=0.3, max_lean=_MAX_LEAN):
    """The foot point below the ankle when the foot's sole is level, else ``foot``.

    The model's calf ends at the sole under the ankle (rigid with the foot, Sec. 5.2); the
    shank's axis meets the sole there only when the foot is at right angles to it. A leaning
    shank over a level foot (stance: the ankle flexed) leaves the sole h·tan(lean) behind or
    beside the point under the ankle (h: the ankle's height). The sole is taken as level when
    the calf part's lowest layer of voxels spans at least ``min_span`` of the calf's length
    along the floor (a foot is about 0.5 of it; one tilted 20 degrees puts a patch of a few
    voxels in its lowest layer) and the axis's exit is in that layer's reach (two voxels); the
    ankle is on the axis at the anthropometric height above the foot point (``foot``, half a
    voxel inside the sole), and the point moves level, along the sole's length, to below it.

    Parameters
    ----------
    calf : (N, 3) mm, the calf part's voxel centres (the foot is labelled calf)
    foot : (3,) mm, the foot point where the shank's axis leaves the voxels
    axis : (3,) unit, the shank's axis from the knee toward the foot
    knee : (3,) mm, the measured knee
    vs : voxel size, mm

    Returns
    -------
    (3,) mm
    """
    cos_lean = -float(axis[2])
    if len(calf) < 2 or cos_lean < np.cos(max_lean):
        return foot
    z0 = float(calf[:, 2].min())
    if foot[2] > z0 + 2.0 * vs:
        return foot  # the sole is not where the axis leaves the voxels
    length = float(np.linalg.norm(foot - knee))
    low = calf[calf[:, 2] <= z0 + 0.5 * vs, :2]
    low = low[np.linalg.norm(low - foot[:2], axis=1) <= 0.6 * length]
    if len(low) < 2:
        return foot
    c = low - low.mean(axis=0)
    _, v = np.linalg.eigh(c.T @ c)
    along = v[:, -1]  # the sole's length on the floor
    if np.ptp(c @ along) + vs < min_span * length:
        return foot
    # h: the ankle above the foot point (the calf runs knee to sole: calf + inset = knee height).
    # Straight below the ankle is h/cos(lean) up the axis and h down; only the part of that
    # move along the sole's length is taken: the level test sees the sole's length, not its
    # width (a foot rolled across it keeps one voxel layer).
    h = _ANKLE_OVER_KNEE * (length + 0.5 * vs) - 0.5 * vs
    move = -(h / cos_lean) * np.asarray(axis, float)[:2]
    out = np.array(foot, dtype=float)
    out[:2] += (move @ along) * along
    return out


def _axis_points(grid, labels, pts, valid, neck, R_new, t_new, r_head, params):
    """The torso, neck and head points from the axes of the torso and head voxels
    (``LabelingParams.axis_centroids``). Returns (points, neck)."""
    centers, vs = grid.centers, grid.voxel_size
    z = R_new[:, 2]
    if valid[TORSO]:
        torso = centers[labels == TORSO]
        if params.vertex_neck_length > 0.0 and neck is not None:
            # Hull between raised arms and the head is labeled torso above the neck.
            below = (torso - neck) @ z <= 0.5 * vs
            if below.sum() >= params.min_part_voxels:
                torso = torso[below]
        c = axis_centroid(torso, z, vs, params.min_part_voxels)
        if params.torso_from_centroid and neck is not None:
            # The neck is the torso's top centre (Sec. 5.2), placed from the torso's voxel
            # centroid: it moves with the axis centroid along the axis.
            neck = np.asarray(neck, float) + ((c - t_new) @ z) * z
        pts[TORSO] = c
    if valid[HEAD] and neck is not None:
        # The model's head runs from the neck to the vertex, its centroid half way; the head
        # sphere's voxels reach from the vertex down into the neck only to the sphere's cut
        # (their centroid sat 38 mm high, carved studio frames).
        head = centers[labels == HEAD]
        a = _unit(mean_rows(head) - neck)
        # Only the voxels within the head's radius of its axis: hands raised beside the head
        # fall inside the head sphere (jumping jack: the vertex at the hands).
        rel = head - neck
        radial = rel - np.outer(rel @ a, a)
        near = np.einsum("ij,ij->i", radial, radial) <= (r_head + 0.5 * vs) ** 2
        if near.sum() >= params.min_part_voxels:
            head = head[near]
        c = axis_centroid(head, a, vs, params.min_part_voxels)
        top = float(np.max((head - neck) @ a)) + 0.5 * vs
        pts[HEAD] = c + (0.5 * top - (c - neck) @ a) * a
    return pts, neck


def limb_end(centers, start, axis, vs, radius=None):
    """Where the line from ``start`` along ``axis`` leaves the voxels (mm, world).

    The calf's length runs from the knee to the sole under the ankle along its axis: the
    exit of the axis line from the body, not the voxel farthest along it (a foot at right
    angles sticks out beyond the sole along a tilted shank). Voxel centres within ``radius``
    (default one voxel) of the line are walked outward from ``start`` while consecutive ones
    are at most two voxels apart (a single missing voxel is bridged); the last one is on
    average half a voxel inside the surface (a voxel is full when most of it is inside,
    Sec. 4), so half a voxel is added.

    Returns
    -------
    (3,) mm, or None when no voxel lies on the line beyond ``start``.
    """
    axis = _unit(axis)
    d = np.asarray(centers, float) - np.asarray(start, float)
    s = d @ axis
    rho2 = np.einsum("ij,ij->i", d, d) - s * s
    r = vs if radius is None else radius
    s = np.sort(s[(rho2 <= r * r) & (s > -vs)])
    if s.size == 0:
        return None
    gaps = np.flatnonzero(np.diff(s) > 2.0 * vs)
    last = s[gaps[0]] if gaps.size else s[-1]
    return np.asarray(start, float) + axis * (max(float(last), 0.0) + 0.5 * vs)


def _shank_line(centers, labels, lower, middle, min_voxels=6, near=(0.1, 0.3), mid=(0.4, 0.6)):
    """Axis of a lower arm or calf, pointing away from the elbow/knee ``middle``: the line
    through the centroids of two slices of the part, at 10-30 % and 40-60 % of its extent
    from the joint. The hand or the foot at right angles tilts the axis of the whole part,
    the hull around the knee mixes thigh voxels into its first tenth, and the principal
    axis of a slice of wide trousers is ill-defined (it was 70-90 degrees off).

    ``near``, ``mid`` : the two slices (fractions of the extent from ``middle``); the thigh's
    line (``_thigh_line``) uses other ones. ``labels`` None: ``centers`` are the part's own."""
    pts = centers if labels is None else centers[labels == lower]
    if len(pts) < min_voxels:
        return None
    axis = _unit(mean_rows(pts) - middle)
    d = (pts - middle) @ axis
    if d.max() <= 0:
        return None
    a = pts[(d >= near[0] * d.max()) & (d <= near[1] * d.max())]
    b = pts[(d >= mid[0] * d.max()) & (d <= mid[1] * d.max())]
    if len(a) < 2 or len(b) < 2:
        return None
    c0, c1 = mean_rows(a), mean_rows(b)
    return c0, _unit(c1 - c0)


def _dimensions_of(model) -> dict:
    """The model's part dimensions, read only (``BodyModel.dimensions_view``: no copy)."""
    view = getattr(model, "dimensions_view", None)
    return view if view is not None else model.dimensions


def _unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    n = np.linalg.norm(v)
    return v / n if n > 1e-12 else np.array([0.0, 0.0, -1.0])


def axis_centroid(points, axis, slice_width: float, min_voxels: int = 3) -> np.ndarray:
    """Centroid of a part's axis: the mean of the centroids of its slices across ``axis``.

    Each slice (``slice_width`` thick, mm) with at least ``min_voxels`` points counts once,
    whatever its area, so a part that tapers or widens along its axis has its centroid in the
    middle of its extent, as the model's parts of uniform cross-section (Sec. 5.2) do.

    Parameters
    ----------
    points : (N, 3) float64, mm, the part's voxel centres
    axis : (3,) the part's axis (need not be unit)
    slice_width : mm (the voxel size)
    min_voxels : sparser slices are left out (stray voxels); none left: the plain centroid

    Returns
    -------
    (3,) float64, mm
    """
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    if points.shape[0] == 0:
        raise ValueError("points: expected at least one point, got shape (0, 3)")
    if not slice_width > 0:
        raise ValueError(f"slice_width: expected a positive width (mm), got {slice_width}")
    a = _unit(axis)
    k = np.floor(points @ a / slice_width).astype(np.int64)
    # Slices by offset from the lowest (empty ones have no voxels and are left out below): the
    # same sums in the same order as np.unique's slots, without its sort.
    slot = k - k.min()
    n = np.bincount(slot)
    keep = n >= max(int(min_voxels), 1)
    if not keep.any():
        return points.mean(axis=0)
    sums = np.stack(
        [np.bincount(slot, weights=points[:, c], minlength=n.size) for c in range(3)], 1
    )
    return (sums[keep] / n[keep, None]).mean(axis=0)


def measure_points(grid, labels, neck, joints=None, min_voxels: int = 3, knee_min_sin=None):
    """The 23 measurement points of Table 2 from labeled voxels.

    Parameters
    ----------
    grid : OccupancyGrid
    labels : (M,) int part labels
    neck : (3,) mm or None
    joints : (23, 3) or None; rows 11-14 (shoulders, hips) are taken from it when given (the
        anchors of the limb templates); otherwise they are the centroids of the voxels where
        the torso and each limb meet (Sec. 7.1).
    min_voxels : parts with fewer voxels are invalid.
    knee_min_sin : None, or knees bent by more than asin(knee_min_sin) are measured where the
        thigh and calf axes meet rather than at the centroid of their border voxels.

    Returns
    -------
    points (23, 3), valid (23,) bool, counts (10,), lengths dict, bend dict
    """
    labels = np.ascontiguousarray(labels, dtype=np.int32)
    if labels.size == 0:
        pts, valid = np.full((N_POINTS, 3), np.nan), np.zeros(N_POINTS, bool)
        counts = np.zeros(10)
        lengths_mm, bend_cos = np.full(10, np.nan), np.full(len(LIMBS), np.nan)
    else:
        # One C++ pass per step over the voxels (OccupancyGrid.measure_points; the numpy
        # formulation it follows is tests/label_reference.py).
        pts, valid, counts, lengths_mm, bend_cos = grid.measure_points(
            labels,
            _LIMB_TABLE,
            None if joints is None else np.asarray(joints, dtype=float),
            int(min_voxels),
            np.nan if knee_min_sin is None else float(knee_min_sin),
        )
    if neck is not None and valid[HEAD]:
        pts[NECK], valid[NECK] = neck, True
    lengths: dict[str, float] = {}
    bend: dict[str, float] = {}
    for k, (name, upper, lower, *_) in enumerate(LIMBS):
        lengths[_PART_NAMES[upper]] = float(lengths_mm[upper])
        lengths[_PART_NAMES[lower]] = float(lengths_mm[lower])
        c = bend_cos[k]
        bend[name] = float(np.arccos(np.clip(c, -1.0, 1.0))) if np.isfinite(c) else float("nan")
    return pts, valid, counts, lengths, bend
