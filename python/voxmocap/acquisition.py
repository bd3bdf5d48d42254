"""Automatic body-model acquisition (Sec. 7, Fig. 9).

``localize`` is the first-frame procedure of Sec. 7.1: head search over the whole volume,
torso fitted with an average template, shrunk and grown until it takes in empty voxels
(Fig. 10), limbs as the four largest remaining connected regions, shoulders and hips at their
borders with the torso, upper arms and thighs grown from there, lower arms and calves the
rest. It measures the person's body-part sizes and height.

``Acquirer`` runs the whole acquisition inside the tracking loop: first-frame localisation
(retried on later frames while the data do not allow it), initial pose by fitting the model
with the ``PoseFilter``, the Sec. 7.3 orientation decision (both left/right assignments are
fitted; the clearly better one is kept, otherwise the decision waits for a later frame), and
the Bayesian-network refinement of the limb lengths (Sec. 7.2) until the sum of the length
changes falls below 3 mm.

The network's measurements come from the voxels, not from the labels' part borders (which
sit where the model's own upper-arm and thigh templates end, so they repeat the model):
``limb_measurements`` (whole arms to where the fingertips end, calves of bent knees from the
knee where the part axes meet to the foot point, the last voxel on the shank's axis) and
``height_measurement`` (the Height node from the head's border with the body). Each node
carries the median of all the frames' values so far with its standard error.

Units: mm, radians, world frame z up.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np

from ._core import GrowParams, HeadSearchParams, Template
from .bayes import BodyLengthNetwork, BodyLengthParams
from .body import HIP_FLEXION, KNEE_FLEXION, PART_NAMES, POINT_NAMES
from .labeling import (
    HEAD,
    LIMBS,
    TORSO,
    UNLABELED,
    LabelingParams,
    _segment_distance,
    _shank_line,
    label_voxels,
    limb_end,
    make_grid,
    measure_points,
)

__all__ = [
    "AcquisitionParams",
    "AcquisitionResult",
    "Acquirer",
    "InitialEstimate",
    "height_measurement",
    "limb_end",
    "limb_measurements",
    "localize",
]

log = logging.getLogger(__name__)

# The leg points (thighs, calves, knees, feet) a crouched first frame's fit leaves out.
_LEG_POINTS = np.array([n.startswith(("thigh", "calf", "knee", "foot")) for n in POINT_NAMES])

# ``acquisition.height_pose_parts`` -> the lengths ``height_pose_final`` refines.
HEIGHT_POSE_PARTS = {
    "legs": ("thigh", "calf"),
    "torso_legs": ("torso", "thigh", "calf"),
    "torso_thigh": ("torso", "thigh"),
    "all": ("torso", "thigh", "calf", "upper_arm", "lower_arm"),
}

_IGNORED = -3  # voxels of other blobs, left out of the acquisition
_PART = PART_NAMES  # Fig. 17 order
# arm_side_shorter: the longer arm's fingertips within this many voxel edges of a thigh's
# surface (the model's, at the labeled pose) ran on into the thigh's hull
_TIP_BY_THIGH = 3.0
# arm_thigh_longer: fingertips within this many voxel edges of a thigh's surface
_TIP_NEAR_THIGH = 5.0


@dataclass(frozen=True)
class AcquisitionParams:
    """Parameters of Sec. 7 (mm unless noted).

    head_radii : head radii people have (the range of head sizes of Sec. 7.1).
    max_head_radius : the largest head sphere (half the largest head dimension people have).
    head_candidates : best crust positions tried; the one from which a torso fits best wins.
    average_torso : (length, radius) of the average torso template (Fig. 11c).
    small_torso : (length, radius) it is shrunk to before growing (Fig. 10b).
    upright_weight : weight of the torso's downward direction (from the candidate's neck) in
        the choice between head candidates.
    max_empty_fraction : growing stops when a step's new cells are emptier than this.
    torso_max_length, torso_max_radius : bounds of the torso growth, fractions of the
        measured height (anthropometric torso: length ~0.31, half width ~0.10 of height).
    min_limb_voxels : smaller connected regions are not limbs.
    average_arm, average_leg, small_limb : (length, radius) templates for the upper limbs.
    several_people_ratio : a second blob at least this fraction of the largest means the
        volume holds more than one person.
    min_bend : a limb bent less than this (rad) has no visible elbow/knee: its upper/lower
        split is not used as a length measurement (first frame, without ``accumulate``).
    split_min_bend : the same for ``limb_measurements`` (the elbow or knee where the part
        axes meet): below 30 degrees the meeting point slid 50-70 mm along the limb on the
        carved studio walks.
    knee_min_bend : the same for the legs (the calf node). At 30-40 degrees between the
        axes the knee slid up to 95 mm along the shank: in the CMU jumps' start crouch
        (knees bent 24 degrees) a forearm against the thigh takes some of its voxels and tilts
        its line, and the 30-degree rule then kept just those frames (calves 10-24 % long).
        40 fixes those (seeds 0-3 from the clip's real start: knees 51.5 -> 38.8 mm) but
        leaves the calves of other motions to the proportions more often (turn seed 3:
        knees 24.4 -> 38.8 mm), hence 30 and ``calf_frames``.
    calf_frames, calf_frame_bend : when the acquisition's calves came only from knees whose
        axes were less than ``calf_frame_bend`` from parallel (or it measured none), the
        calves of the first tracked frames with knees bent that much (``calf_update``, the
        tracking labels) replace them once there are ``calf_frames`` values (both sides
        count), and the thigh and the calf are refined with them; 0: off. CMU jumps from
        its real start (knees bent 24 degrees in the acquisition, a forearm against the
        thigh tilting its line: calves 545-571 mm for 498): seeds 0-3 knees 51.5 -> 35.7 mm.
    calf_overrun : a calf whose labeled voxels reach farther than this (mm) beyond its foot
        point along the shank's axis is not measured: the axis left the calf through its
        side, so the foot point is short (CMU salsa: 83 mm short, a calf of 391 against
        498); correct foot points had at most 30 mm. 0: no check.
    limbs_by_model : label the first frame's limbs with the average model (below) always,
        not only when the components do not give four separate limbs: on carved studio walks
        the component split, when it succeeded, gave worse labels (tall_male: 57 % against
        89 % correct, 258 against 37 mm per point).
    model_iterations, min_height : when the limbs are not separate regions, the limbs are
        labeled with an average model of the measured height (refitted this many times),
        for blobs at least ``min_height`` tall.
    height_head : how the Sec. 7.2 Height node (height minus head) is measured: "neck_cut"
        (``height_measurement``: the height of the head's border with the body less
        ``neck_fraction`` of the height, in every refinement frame, their median), or the
        first frame's height less the head length of an average person of that height
        ("average") or of the head voxels ("measured"). With "measured" the node was 30-64 mm
        long on the carved studio walks (hair and hull on the top of the head, the head voxels
        stopping at the chin), and the thighs took it.
    height_from_head : the first frame's height is measured to the top of the head voxels
        when other voxels reach more than two voxels above them (raised arms), not to the top
        of all the voxels (``_standing_height``).
    neck_fraction : length of the neck between the model's neck joint and the head's border
        with the body, as a fraction of the height. 0.0475 is calibrated by
        ``bench/calibrate_acquisition.py`` on nine scaled variants of the presets in the other
        clothing, turning in place (sd 0.007 over 54 frames): not the subjects or the motion
        that ``bench/acquisition_sweep.py`` evaluates.
    height_neck : where ``height_measurement`` puts the top of the Height node: "cut" (the
        head's labelled border with the body less ``neck_fraction`` of the height) or
        "width" (``neck_base``: where the cross-section below the neck first reaches the
        head's, the shoulders; no calibrated constant). Over the studio's 54 baseline
        sequences (acquisition and first tracking frames) the cut stood 38-97 mm above the
        true neck per sequence (the raised arms of the jumping jack: 140-160), the width's
        base 3 mm above it (median; sd 8.5 mm).
    height_sole : the bottom of the Height node: "lowest" (the lowest voxel) or "foot" (the
        sole under the lower of the labels' measured foot points): a walk's rolled stance foot
        puts the lowest voxel 26-53 mm under its foot point. With both ("width", "foot") a
        frame's measurement against the true neck above the lower foot: per sequence 19.3 ->
        10.6 mm (mean absolute, sd 24.6 -> 17.5), the acquired Height node 12.2 -> 9.6 mm
        (reach 28 -> 6, turn 11 -> 6, walk 9 -> 6; CMU jumps 7 -> 14), but the tracking
        got worse where the network's anthropometric proportions (calf 0.919 of the torso,
        this subject's 0.88) then shorten the thigh and torso (reach knees 17.7 -> 23.7 mm)
        and on the run and the CMU jumps (the acquisition frames' foot points of a model
        still being learned: the run's seed 0 acquired its thigh 27 mm short, 15.6 -> 28.5
        mm): seeds 0-3 MPJPE walk 17.6 -> 17.9, run 17.7 -> 23.4, jumping jack 23.6 -> 25.4,
        CMU jumps 23.4 -> 26.0, turn 24.9 -> 21.9. Both off by default (bench/README.md,
        "Session 12: height").
    orientation_margin : (mm per valid point, fraction): one orientation wins when its fit
        error is lower by more than both.
    bend_evidence : accumulated knee/elbow bend evidence that decides the orientation.
    elbow_evidence_angle : an elbow counts toward that evidence only while its upper arm is
        within this angle (rad) of the torso's downward axis: a raised arm's elbow bends in
        any direction about the torso's forward axis (studio jumping jack from colour, seed
        1: one raised elbow decided the mirrored body on the first refinement frame); pi:
        every elbow.
    orientation_frames : with no usable bend evidence (below a fifth of ``bend_evidence``:
        straight knees, raised arms), the fit errors summed over the refinement frames decide
        once there are at least this many and they differ by ``orientation_margin`` (per
        point: the summed points), instead of waiting for ``max_frames`` (studio jumping
        jack, seed 5, arms raised: frame 4 instead of 15). Not the first frame's errors:
        its labels come from the template growing (seed 5: they favoured the mirrored body,
        3508 against 4677). 0: wait for ``max_frames``.
    knee_evidence : with no usable bend evidence, the knees of the two fitted hypotheses
        decide first: the wrong one's knee limits (Sec. 7.3) hold its knees straight while
        the right one's bend (studio jumping jack, knees bent 5-20 deg: the wrong one's at
        0-5 deg). The summed difference of the two hypotheses' knee flexions (both knees,
        every refinement frame; rad) decides once it exceeds this. It is checked before
        the fit errors: those favoured the mirrored body while the arms were raised (colour
        jumping jack, seed 2: 1062 against 2192). 0: off.
    crouch_start_hip : a first frame fitted with a hip flexed at least this much (rad, in
        either hypothesis' fit) is a crouch, whose leg labels the standing template of Sec.
        7.1 gets wrong (studio squat seeds 4-5: calf labels on the thighs, knee points behind
        the hips, feet at the knees, so the legs bend forward and only the mirrored body's
        limits can follow them). Both hypotheses are fitted again without the leg points and
        a clear difference of those upper-body fits (``orientation_margin``) decides Sec. 7.3
        on the first frame (else as without). Not below ~60 deg: fired on every first frame
        of the nine studio motions (seeds 0-7), the upper body decided 50, two wrongly
        (jumping jack seed 5, CMU walk seed 0). 0: off.
    length_gate : a length measurement farther than this (mm) from what the person's
        height and the network's proportions lead one to expect is a labeling failure (a
        hand labeled as torso, a knee found on the other leg), not evidence; it is left out.
        Wider than the proportions' own error: Table 3's arms (1.3 x torso) were 130 mm short
        for the tall preset (1.46; the default anthropometric ones are 1.42); 150 mm rejected
        its good measurements.
    arm_shoulder_gap : an arm whose model shoulder (at the labeled torso pose) lies farther
        than this (mm) from the axis of its upper arm's voxels is not measured: the torso
        pose is wrong (studio jumping jack seed 2: turned, shoulders 100-140 mm off the
        axes, the arms measured 60-110 mm long; acquired +78 -> -16 mm). Right poses: up to
        70 mm. At 75 the run's seed 3 lost a bad frame (91 mm, arm -83 mm) that had offset
        its other frames' long ones (acquired +15 -> +34 mm, run MPJPE 20.8 -> 21.6 mm over
        seeds 0-3). 0: off.
    arm_raised_angle : an arm more than this (rad) from the torso's downward axis is not
        measured (its shoulder at a fitted torso pose is not to be trusted: studio jumping
        jack seed 1, arms raised, torsos fitted 60-100 mm high and the arms 25-107 mm short).
        Off (pi) by default: at 100 degrees seed 1 was acquired right (-68 -> -1 mm) but its
        tracking broke in frames 15-18 (MPJPE 37.7 -> 48.1 mm).
    arm_side_shorter : when a frame's two whole-arm measurements differ by more than this
        (mm) and the longer one's fingertips lie within three voxels of a thigh's surface,
        the shorter one is both sides' (``side_tolerance`` then drops neither): a lower arm's
        labels that take in the thigh's hull beside a hanging hand (CMU walk seed 3: 20-114
        thigh voxels, fingertips 150-300 mm low) only lengthen the arm, and a long model
        labels more of them the next frame (seed 3 acquired +104 mm long; with 40: +3).
        Without the thigh condition the reach and the salsa, whose sides differ by as much
        with a raised or bent arm ending 400-950 mm from the thighs, were acquired worse.
        0: off.
    first_forearm_unlabeled : the first frame's (``_localize_by_model``'s) lower-arm point
        is not fitted when neither its elbow nor its fingertips were measured and at least
        this many voxels within the arm's length of its shoulder stayed unlabeled: the
        average model, started arms down, did not reach the forearm, and its labels are
        voxels beside the model's forearm (CMU jumps seed 3's T-pose: 90 unlabeled, the right
        forearm's labels on the thigh; fitted to them the arm bent into the thigh, the first
        refinement frame labeled it there and measured it 129 mm long, acquired +110 mm;
        without the point the arm hangs straight, as it does from the next frame on:
        acquired -15 mm). Without the unlabeled condition it also dropped the right point of
        a forearm hanging by the thigh whose elbow was not found (CMU jumps from its real
        start, seed 2: 3 unlabeled; 25.4 -> 41.8 mm). 0: off.
    arm_thigh_longer : in a refinement frame (the model's arms measured, not the first
        frame's average), an arm whose fingertips lie within five voxels of a thigh's surface
        and that measures more than this (mm) over the model's whole arm is not measured:
        both forearms' labels can run into the thighs alike, where ``arm_side_shorter`` sees
        no side to prefer (colour CMU walk seed 3: frames 2-7 both 70-150 mm over the model,
        acquired +125 mm; silhouette seed 5 +96 mm; with 100: -26 and +17). Applied after
        ``arm_side_shorter``. 0: off.
    arm_min_sigma : floor (mm) of the accumulated whole-arm measurement's standard deviation
        in the network (above ``min_length_sigma``): the arms' errors are systematic, the
        model's shoulder at an acquisition frame's labeled pose (torsos 20-50 mm high on most
        motions, hanging arms measured that much long) and lower-arm labels that take in
        the thigh beside the hand (CMU walk seed 3: +80..+190 mm every frame), which the
        frames' median does not remove; the proportions from the Height node predict the
        studio subjects' arms within 3-19 mm. Off: at 150 mm the acquired arms' mean error
        over 36 studio sequences fell from 23.8 to 15.1 mm, but the jumping jack and the
        run tracked worse (a few frames' failures, MPJPE 33.0 -> 38.3, 21.6 -> 24.7 mm).
        0: ``min_length_sigma``.
    accumulate : the network's current-measurement nodes carry the median of all the
        frames' accepted measurements so far (both sides), with its standard error, instead
        of this frame's value with the fixed sigma of Table 3. Measurements that are not
        copies of the model scatter by one or two voxels from frame to frame; with the
        Table 3 scheme the estimate then keeps moving by several mm a frame and never meets
        the 3 mm stopping rule, and one bad frame moves it far.
    frame_length_sigma, min_length_sigma : the scatter of one frame's measurement assumed
        until three are available (then it is estimated from them, 1.4826 MAD), and the
        floor of the standard error (mm): one voxel, which averaging cannot remove (the
        voxel geometry's systematic errors).
    min_spread : floor of the estimated scatter (mm), so that three equal values do not
        make a standard error of zero.
    max_frames : give up refining after this many frames (the model is used as it is).
    crouch_margin : a frame's Height measurement more than this (mm) below what the measured
        arms predict through the network's proportions (``BodyLengthNetwork.height_given``)
        is of a crouched body (a squat's start): it is left out, and while no frame has been
        measured standing the network has no Height node and no leg measurements (those of
        a crouch are made with the crouched height's short legs: calves 200-250 mm short on
        the studio squat); the legs come from the arms through the proportions, and the
        height of the first standing frames during tracking corrects them
        (``standing_update``). 0 turns the check off. Arms predict the Height node within
        about 60 mm for the studio's subjects (4 % of it); a deep squat is 200-350 mm short.
    crouch_hip : ... and with a hip of the pose fitted flexed at least this much (rad).
    height_pose_max : a refinement frame's Height measurement is corrected by how much the
        pose the labels come from shortens the body (``_pose_shortening``: neck above the
        lower foot against the straight model) when that is at most this (mm; a larger one
        is a crouch, whose fit is not to be trusted); 0: no correction.
    height_pose_final : the same correction (at most this, mm) applied once the lengths are
        acquired, not in the refinement frames: their Height measurements, each corrected by
        its frame's fitted pose, set the Height node again and the network's steps with the
        acquisition's measurements refine the parts ``height_pose_parts`` (the others, the
        arms, keep their acquired lengths). The refinement frames' labels, and with them the
        arms they measure, are those of the uncorrected model; 0: off.
    height_pose_parts : see ``height_pose_final``.
    track_height_frames : after an acquisition not seen crouched, the first this many
        tracking frames measure the Height node again (``height_measurement`` of the tracking
        labels, each raised by the tracked pose's shortening, ``_pose_shortening``, frames
        shortened more than ``height_pose_final`` left out), and their median, when it is
        more than ``track_height_gain`` (mm) above the acquisition's Height node, refines the
        parts ``height_pose_parts`` (``height_update``). The acquisition's own correction
        (``height_pose_final``) comes from its frames' poses, fitted with the loose
        acquisition filter to the labels of a model still short, which straighten to reach
        the voxels: CMU walk seeds 4-5, shortenings of 16-31 mm for a true 54 mm, Height
        nodes 19 and 43 mm short, torsos and thighs 9-22 mm short (the arms, acquired -7 and
        +17 mm, were not what pulled them down: the network moves the torso ~3 mm per 20 mm
        of arm); the tracked poses lower the neck 43-44 mm. Only a raise: moved down
        (studio run seeds 0-1, jumping jack seed 2, reach seed 3) the node came nearer the
        truth but the tracking got worse (15.7 -> 16.8, 21.2 -> 25.3, 19.9 -> 22.5, 14.6 ->
        17.3 mm). 0: off.
    track_height_gain : see ``track_height_frames``.
    standing_frames : frames measured standing, during tracking, before their Height
        (the median) is used after a crouched acquisition.
    standing_gain : after an acquisition not seen crouched, the standing frames' Height
        (their median, as above) is used only if it is more than this (mm) above the
        acquisition's Height node (a half-crouched start, below ``crouch_margin``); 0: not
        at all.
    rising_angle, rising_gain : after an acquisition that saw a crouch, until the first
        standing frame: a tracked frame with hips and knees flexed at most ``rising_angle``
        (rad) gives a provisional Height, its measurement raised by how much the fitted pose
        lowers the neck above the feet (``rising_update``); one more than ``rising_gain``
        (mm) above the model's torso + thigh + calf lengthens them at once (studio squat
        seed 4: legs 95 mm short in the 5 frames of rising before the person stood
        straight). 0: off.
    crouch_sizes : when the lengths are refined after such a start (``standing_update``,
        ``rising_update``) and the first frame's widths and radii were an average body's of
        its crouched height, they become those of the average body as tall as the new
        lengths (``_resized``).
    crouch_standing_frames : after an acquisition that saw a crouch, this many standing
        frames (not ``standing_frames``) before their Height is used; 0: ``standing_frames``.
    """

    head_radii: tuple[float, ...] = (70.0, 82.5, 95.0, 107.5, 120.0)
    head_candidates: int = 6
    max_head_radius: float = 150.0
    average_torso: tuple[float, float] = (550.0, 150.0)
    small_torso: tuple[float, float] = (150.0, 50.0)
    upright_weight: float = 0.2
    max_empty_fraction: float = 0.3
    torso_max_length: float = 0.33
    torso_max_radius: float = 0.11
    min_voxels: int = 100
    min_limb_voxels: int = 8
    average_arm: tuple[float, float] = (300.0, 50.0)
    average_leg: tuple[float, float] = (450.0, 75.0)
    small_limb: tuple[float, float] = (50.0, 25.0)
    several_people_ratio: float = 0.3
    min_bend: float = np.deg2rad(20.0)
    split_min_bend: float = np.deg2rad(30.0)
    knee_min_bend: float = np.deg2rad(30.0)
    calf_overrun: float = 50.0
    calf_frames: int = 3
    calf_frame_bend: float = np.deg2rad(40.0)
    orientation_margin: tuple[float, float] = (5.0, 0.15)
    bend_evidence: float = 0.5
    elbow_evidence_angle: float = np.deg2rad(45.0)
    orientation_frames: int = 3
    knee_evidence: float = np.deg2rad(30.0)
    crouch_start_hip: float = np.deg2rad(60.0)
    length_gate: float = 250.0
    arm_shoulder_gap: float = 100.0
    arm_raised_angle: float = np.pi
    arm_side_shorter: float = 40.0
    first_forearm_unlabeled: int = 20
    arm_thigh_longer: float = 100.0
    arm_min_sigma: float = 0.0
    accumulate: bool = True
    frame_length_sigma: float = 50.0
    min_length_sigma: float = 25.0
    min_spread: float = 5.0
    max_frames: int = 15
    crouch_margin: float = 150.0
    crouch_hip: float = np.deg2rad(60.0)
    height_pose_max: float = 0.0
    height_pose_final: float = 100.0
    height_pose_parts: tuple[str, ...] = ("torso", "thigh", "calf")
    standing_frames: int = 3
    standing_gain: float = 40.0
    rising_angle: float = 0.6
    rising_gain: float = 20.0
    crouch_sizes: bool = True
    crouch_standing_frames: int = 1
    track_height_frames: int = 10
    track_height_gain: float = 15.0
    model_iterations: int = 3
    limbs_by_model: bool = True
    min_height: float = 1000.0
    height_head: str = "neck_cut"
    height_from_head: bool = True
    neck_fraction: float = 0.0475
    height_neck: str = "cut"
    height_sole: str = "lowest"
    fit_updates: int = 4
    bayes: BodyLengthParams = field(default_factory=BodyLengthParams)
    labeling: LabelingParams = field(default_factory=LabelingParams)


@dataclass
class InitialEstimate:
    """First-frame localisation (Sec. 7.1).

    status : "ok" or the reason it failed ("no_voxels", "several_people", "no_head",
        "no_torso", "limbs_missing", "limbs_ambiguous", "partly_outside").
    labels : (M,) int32 part per voxel (-1 unlabeled, -3 other blobs).
    points, valid : (23, 3) mm and (23,) bool measurement points.
    dimensions : dict part -> sizes (mm), the BodyModel format, or None.
    lengths : measured limb-part lengths (mm, NaN when the limb is too straight to split).
    limbs : the network's measurements from this frame (``limb_measurements``).
    height : standing height measured from the voxels (mm).
    torso_rotation (3, 3), torso_center (3,) : torso frame found (y = width axis, sign
        arbitrary: Sec. 7.3 decides it).
    sized_by_height : the torso's width and depth and the limbs' radii are an average
        body's of ``height`` (``_localize_by_model``), not measured.
    """

    status: str
    labels: np.ndarray
    points: np.ndarray | None = None
    valid: np.ndarray | None = None
    dimensions: dict | None = None
    lengths: dict = field(default_factory=dict)
    height: float = float("nan")
    limbs: dict = field(default_factory=dict)
    weak_calf: bool = False
    head_center: np.ndarray | None = None
    neck: np.ndarray | None = None
    torso_rotation: np.ndarray | None = None
    torso_center: np.ndarray | None = None
    message: str = ""
    sized_by_height: bool = False

    @property
    def ok(self) -> bool:
        return self.status == "ok"


def _unit(v):
    v = np.asarray(v, float)
    n = np.linalg.norm(v)
    return v / n if n > 1e-12 else np.array([0.0, 0.0, -1.0])


def _head_from_candidate(grid, labels, cand, vs, max_radius):
    """Head voxels around a crust candidate, recomputed centre, neck (Fig. 6c-d).

    Sec. 7.1 labels the voxels inside the largest expected head sphere; we take, between the
    crust radius and that largest radius, the sphere whose contact with the rest of the body
    is smallest (the cut through the neck), so that a small head does not take in the
    shoulders and a long head with its neck is taken whole.
    """
    centers = grid.centers
    free = labels == UNLABELED
    c = np.asarray(cand.center)
    d2 = np.einsum("ij,ij->i", centers - c, centers - c)
    radii = np.arange(cand.radius + 0.5 * vs, max(max_radius, cand.radius + vs) + 1e-6, 0.5 * vs)
    # The contact size of every sphere in one C++ pass, then the smallest non-zero (the first
    # of equals), as touching() on each trial labeling would count it.
    sizes = grid.sphere_border_counts(labels, UNLABELED, d2, [r * r for r in radii])
    if not (sizes > 0).any():
        return None
    r = radii[np.flatnonzero(sizes == sizes[sizes > 0].min())[0]]
    ids = np.flatnonzero(free & (d2 <= r * r))
    trial = labels.copy()
    trial[ids] = HEAD
    touching = grid.touching(trial, HEAD, UNLABELED)
    return ids, centers[ids].mean(axis=0), centers[touching].mean(axis=0), trial


def _template_fill(grid, fit, vs):
    """Occupied fraction of a fitted template: members over its volume in voxels."""
    t = fit.template
    volume = np.pi * t.r_width * t.r_depth * t.length / vs**3
    return fit.members / max(volume, 1.0)


def _grow(
    grid,
    labels,
    select,
    anchor,
    axis,
    width_axis,
    avg,
    small,
    params,
    vs,
    elliptic,
    max_length=None,
    max_radius=None,
):
    """Sec. 7.1 fit-and-grow: average template (Fig. 7), shrink, grow with re-orientation."""
    start = Template(anchor, axis, width_axis, avg[0], avg[1])
    fit = grid.fit_template(labels, select, start, 30, 1e-3)
    gp = GrowParams()
    gp.step = vs
    gp.max_empty_fraction = params.max_empty_fraction
    gp.max_length = 3.0 * avg[0] if max_length is None else max_length
    gp.max_radius = 3.0 * avg[1] if max_radius is None else max_radius
    gp.estimate_cross_axes = elliptic
    t = fit.template
    small_t = Template(anchor, t.axis, t.width_axis, small[0], small[1])
    return fit, grid.grow_template(labels, select, small_t, gp)


def _part_radius(points, a, b, vs):
    """Radius of a limb part from its voxels around the segment a-b: sqrt(2 <rho^2>) for a
    solid cylinder, plus half a voxel for the voxel centres' inset."""
    if len(points) < 3:
        return float("nan")
    ab = _unit(b - a)
    d = points - a
    rho2 = np.einsum("ij,ij->i", d, d) - (d @ ab) ** 2
    return float(np.sqrt(2.0 * max(rho2.mean(), 0.0)) + 0.5 * vs)


def _head_dimensions(head_pts, head_c, vs, crust_radius) -> dict:
    """Head length from its voxels (solid ellipsoid: variance = semi-axis^2 / 5); radius: the
    crust radius that found it. The voxels' spread (with the neck and the hull) gave 100 mm
    for a head whose best crust is 80 mm, and with that radius the tracking crust preferred
    the chest in the next frame (demo walk)."""
    ev = np.linalg.eigvalsh(np.cov((head_pts - head_c).T)) if len(head_pts) > 3 else np.ones(3)
    semi = np.sqrt(5.0 * np.maximum(ev, 0.0)) + 0.5 * vs
    return {"length": float(2 * semi[2]), "radius": float(crust_radius)}


def _standing_height(centers, body, head_ids, vs, height):
    """The person's height from the top of the head voxels when voxels reach more than two
    voxels above them (arms raised above the head, Sec. 7.1's height is the person's). With
    the top of all the voxels, jumping jack seed 5 (hands 590 mm above the head) measured
    2150 mm for 1816, the average model of that height set the Height node through the
    not-standing rule (Sec. 7.2), and the body was acquired 17 % too large."""
    top = float(centers[head_ids, 2].max()) if len(head_ids) else float("nan")
    z = centers[body, 2]
    if not np.isfinite(top) or float(z.max()) - top <= 2.0 * vs:
        return height
    return top + 0.5 * vs - (float(z.min()) - 0.5 * vs)


# Ankle height over standing height, 0.039 (Drillis & Contini as tabulated in Winter,
# "Biomechanics and Motor Control of Human Movement", Fig. 4.1; as labeling.py and bayes.py).
_ANKLE_HEIGHT = 0.039


def _sole_under(centers, foot, vs):
    """The centre z (mm) of the lowest voxel of the column of voxels under the foot point
    ``foot`` (within a voxel of its vertical line, contiguous down from it): the sole under
    the ankle. The shank's axis leaves the voxels a voxel early as often as not where it
    meets a level sole at a slant (the studio turn: feet measured 36 mm for 12)."""
    d = centers[:, :2] - foot[:2]
    z = np.sort(
        centers[(np.einsum("ij,ij->i", d, d) <= vs * vs) & (centers[:, 2] <= foot[2] + 0.5 * vs), 2]
    )[::-1]
    if z.size == 0 or z[0] < foot[2] - 1.5 * vs:
        return float(foot[2])
    gaps = np.flatnonzero(-np.diff(z) > 1.5 * vs)
    return float(z[gaps[0]] if gaps.size else z[-1])


def _slice_areas(centers, vs, origin, axis, start, stop):
    """Cross-section areas (voxels) along ``axis`` from ``start`` down to ``stop`` (mm along
    the axis, from the world origin: along z the slices are the voxel layers), one slice a
    voxel thick each; in each slice only the voxels connected (in the slice, 8-neighbourhood)
    to the one nearest the axis line through ``origin`` count, so that a raised arm beside
    the head or a hand by the neck does not widen it. Returns (levels (K,) mm along the
    axis, areas (K,) voxel counts)."""
    from scipy import ndimage

    axis = _unit(axis)
    a = np.cross(axis, [1.0, 0.0, 0.0])
    if np.linalg.norm(a) < 0.3:
        a = np.cross(axis, [0.0, 1.0, 0.0])
    a = _unit(a)
    b = np.cross(axis, a)
    d = centers - origin
    ks = np.round((centers @ axis) / vs).astype(int)
    kx, ky = np.round((d @ a) / vs).astype(int), np.round((d @ b) / vs).astype(int)
    ox, oy = int(kx.min()) - 1, int(ky.min()) - 1
    shape = (int(kx.max()) - ox + 2, int(ky.max()) - oy + 2)
    levels, areas = [], []
    for k in range(int(np.round(start / vs)), int(np.round(stop / vs)) - 1, -1):
        m = ks == k
        levels.append(k * vs)
        if not m.any():
            areas.append(0)
            continue
        img = np.zeros(shape, bool)
        img[kx[m] - ox, ky[m] - oy] = True
        comp, _ = ndimage.label(img, structure=np.ones((3, 3), bool))
        on = np.argwhere(comp > 0)
        near = on[np.argmin(((on - [-ox, -oy]) ** 2).sum(axis=1))]
        areas.append(int((comp == comp[tuple(near)]).sum()))
    return np.asarray(levels, float), np.asarray(areas, int)


def neck_base(grid, labels, max_drop=250.0):
    """The base of the neck (mm, world z) from the voxels' cross-sections: where the body
    below the head first becomes as wide as the head again.

    Slices a voxel thick across the axis from the torso's voxels' centroid to the head's
    (``_slice_areas``) are walked down from the head's centroid: the head's largest
    cross-section is the largest of the slices down to its lowest labelled voxel; below it
    the neck is the narrowest slice within ``max_drop`` (mm), and the neck's base is the
    first slice below that whose cross-section reaches the head's largest (the shoulders:
    the trunk is wider than the head, the neck narrower). The level is that slice's centre.
    Unlike the head's labelled border (the neck cut, ``height_measurement``'s "cut") it does
    not depend on how far down the head's labels reach, which repeats the model's head
    sphere (38-97 mm above the true neck on the studio sequences; this one 3 mm, sd 8.5 over
    them). None when there is no head or torso, or no such slice.
    """
    c, vs = grid.centers, grid.voxel_size
    head, torso = labels == HEAD, labels == TORSO
    if head.sum() < 3 or torso.sum() < 10:
        return None
    hc, tc = c[head].mean(axis=0), c[torso].mean(axis=0)
    axis = _unit(hc - tc)
    body = labels != _IGNORED
    low_head = float((c[head] @ axis).min())
    levels, areas = _slice_areas(c[body], vs, hc, axis, float(hc @ axis), float(tc @ axis))
    n_head = max(int(np.sum(levels >= low_head)), 1)
    i0 = int(np.argmax(areas[:n_head]))
    width = areas[i0]
    span = int(np.ceil(max_drop / vs))
    i_neck = i0 + int(np.argmin(areas[i0 : i0 + span + 1]))
    reach = np.flatnonzero(areas[i_neck:] >= width)
    if width <= 0 or reach.size == 0:
        return None
    return float((hc + axis * (levels[i_neck + reach[0]] - hc @ axis))[2])


def height_measurement(
    grid, labels, neck_fraction, points=None, valid=None, neck="cut", sole="lowest"
):
    """The Height node's measurement of one frame (Sec. 7.2): torso + thigh + calf (mm).

    The paper's height minus the head length: the height of the model's neck joint (the
    base of the neck) above the model's foot point, the end of the calf.

    ``neck`` "cut": the height of the border where the head voxels meet the body (the neck
    cut, Fig. 6) less the length of the neck above the model's neck joint,
    ``neck_fraction`` of the person's height. The top of the head drops out of the
    difference, and with it the hair, the visual hull above the head and the quantisation of
    the top voxel; the cut is a mean over many voxels. "width": the base of the neck where
    the cross-section below the neck reaches the head's (``neck_base``; the cut where that
    finds none).

    ``sole`` "lowest": the bottom of the lowest voxel. "foot": the model's sole (the calf
    ends at the sole under the ankle, as the network's anthropometric proportions have it):
    under the lower of the labels' measured foot points ``points[21]``, ``points[22]``
    (those ``valid``), the bottom of the column of voxels under it (``_sole_under``); the
    lowest voxel's bottom without them or when that sole stands higher above it than an
    ankle above the floor (0.039 of the height, anthropometric). A rolled foot (a walk's
    heel or toes) puts the lowest voxel 26-53 mm under its foot point.

    Returns
    -------
    (measurement, height) in mm, or (NaN, NaN) without head voxels touching the body.
    """
    c = grid.centers
    ids = grid.touching(labels, HEAD)
    body = labels != _IGNORED
    if ids.size == 0 or not body.any():
        return float("nan"), float("nan")
    vs = grid.voxel_size
    z = c[body, 2]
    bottom = float(z.min()) - 0.5 * vs
    height = float(z.max()) + 0.5 * vs - bottom
    height = _standing_height(c, body, np.flatnonzero(labels == HEAD), vs, height)
    foot = bottom
    if sole == "foot" and points is not None:
        feet = np.asarray(points, float)[[21, 22]]
        ok = np.isfinite(feet).all(axis=1)
        if valid is not None:
            ok &= np.asarray(valid, bool)[[21, 22]]
        # The sole under each foot point (the bottom of its column of voxels); one higher
        # above the lowest voxel than the ankle stands above the sole is not the lower
        # foot's (the labels missed the stance leg: the studio run's acquisition frames,
        # 100-200 mm high); a rolled foot's is 26-53 mm.
        lows = [_sole_under(c[body], f, vs) - 0.5 * vs for f in feet[ok]]
        if lows and min(lows) - bottom <= _ANKLE_HEIGHT * height:
            foot = float(min(lows))
    base = neck_base(grid, labels) if neck == "width" else None
    if base is not None:
        return base - foot, height
    cut = float(c[ids, 2].mean())
    return cut - foot - neck_fraction * height, height


def _part_line(centers, labels, part, toward=None, min_voxels=6):
    """Principal axis of a part's voxels: (centroid, unit direction), or None; ``toward``
    (a point) orients the direction."""
    pts = centers[labels == part]
    if len(pts) < min_voxels:
        return None
    c = pts.mean(axis=0)
    _, v = np.linalg.eigh(np.cov((pts - c).T))
    d = v[:, -1]
    if toward is not None and d @ (np.asarray(toward, float) - c) < 0:
        d = -d
    return c, d


def _thigh_line(centers, labels, upper, hip, min_voxels=6):
    """Axis of a thigh for the knee where the part axes meet: the line through the centroids
    of its slices at 30-50 % and 60-80 % of its extent from the (model's) hip. The principal
    axis of all its voxels is tilted by both ends, the pelvis and the crotch's hull at the top
    and, at the bottom, the calf voxels inside the model's thigh template that the bent knee
    pushes in: with it the knees of bent legs were found 8-25 mm (mean 17) above the true ones
    on exact studio voxels, with the slices -11..+20 (mean 6), and the calves that long."""
    return _shank_line(centers, labels, upper, hip, min_voxels, (0.3, 0.5), (0.6, 0.8))


def _arm_end(centers, mask, start, vs, extend=True):
    """Fingertips: the voxels in ``mask`` farthest from ``start`` (elbow or shoulder), plus
    half a voxel (the centres' inset), the hand continuing the forearm. A forearm is about
    one voxel thick, too thin for its axis line to stay inside it. ``extend``: on along the
    voxels past the labels (below)."""
    pts = centers[mask]
    if len(pts) == 0:
        return None
    dist = np.linalg.norm(pts - start, axis=1)
    far = pts[dist >= dist.max() - vs]
    axis = _unit(far.mean(axis=0) - start)
    e = start + axis * (float(dist.max()) + 0.5 * vs)
    # While the model's arm is short, its labels give the hand to another part: the arm
    # goes on as long as any voxels continue along it (carved walks: the first frames' arms
    # 150-250 mm short, confirming the short model) ...
    on = limb_end(centers, start, axis, vs, 1.5 * vs) if extend else None
    # ... to at most twice the labeled part (a hand is under half of a lower arm, 0.108
    # against 0.254 of the height in the anthropometric tables): farther, the line has run
    # into the body (an arm bent in front of it).
    reach = float((e - start) @ axis)
    if extend and on is not None and reach < (on - start) @ axis:
        e = start + axis * min(float((on - start) @ axis), 2.0 * reach)
    return e


def _limbs(grid, lab, model, params, refining=False):
    """``limb_measurements`` with the ``AcquisitionParams``' settings (``refining``: the
    model's arms are measured ones, not the first frame's average)."""
    return limb_measurements(
        grid,
        lab,
        model,
        params.split_min_bend,
        arm_shoulder_gap=params.arm_shoulder_gap,
        arm_raised_angle=params.arm_raised_angle,
        arm_side_shorter=params.arm_side_shorter,
        arm_thigh_longer=params.arm_thigh_longer if refining else 0.0,
        **_leg_checks(params),
    )


def _closest_point(line_a, line_b):
    """Midpoint of the closest points of two lines (c, d), and the angle between them."""
    (pa, da), (pb, db) = line_a, line_b
    cosang = float(np.clip(da @ db, -1.0, 1.0))
    den = 1.0 - cosang * cosang
    if den < 1e-6:
        return None, 0.0
    w = pa - pb
    s = (cosang * (db @ w) - (da @ w)) / den
    t = ((db @ w) - cosang * (da @ w)) / den
    return 0.5 * (pa + s * da + pb + t * db), float(np.arccos(abs(cosang)))


def limb_measurements(
    grid,
    lab,
    model,
    min_bend,
    max_joint_shift=None,
    split_arms=False,
    side_tolerance=100.0,
    arm_shoulder_gap=0.0,
    arm_raised_angle=np.pi,
    arm_side_shorter=0.0,
    arm_thigh_longer=0.0,
    knee_min_bend=None,
    calf_overrun=0.0,
    arm_extend=True,
):
    """Limb-part lengths measured from the voxels of one labeled frame (Sec. 7.2 leaf nodes).

    The elbow or knee of a bent limb is where the principal axes of its two parts' voxels
    meet (``_closest_point``), not the border between their labels: that border is where
    the upper-part template of the model's own length ends, so it repeats the model (a
    thigh's axis from its middle slices, ``_thigh_line``). A calf ends at the foot point,
    the centre of the last voxel on its shank's axis (``limb_end`` less half a voxel), a
    lower arm at its voxels farthest from the elbow. A leg bent at least ``knee_min_bend``
    gives the calf (knee to the end: data only); an arm, bent or straight, its whole length (model
    shoulder, through the elbow when bent, to the fingertips: the ``arm`` node). A limb
    whose elbow or knee is not found is measured only if the labels' border lies on its
    joint-end line. Thighs are not measured: the model's hip sits on a torso placed with the
    model's length (moving the hip ~1.15 mm per mm of torso length error on the studio
    walks), so the thigh measured from it confirms the model, as the paper says of the torso
    (Sec. 7.2); the height node and the proportions carry the thigh.

    Parameters
    ----------
    grid : OccupancyGrid the labels refer to
    lab : Labels (``labels``, ``points``, ``valid``)
    model : BodyModel the labels were made with
    min_bend : rad
    knee_min_bend : the legs' ``min_bend`` (rad; default ``min_bend``)
    calf_overrun : a calf whose labeled voxels reach farther than this (mm) beyond the foot
        point along the shank's axis is not measured (0: no check)
    max_joint_shift : an intersection farther than this (mm) from the labels' border point
        is a bad fit and is not used (default: four voxels).
    split_arms : also measure upper and lower arm of a bent arm. Off by default: on the
        carved studio walks the elbows (truly bent 15-21 degrees) were found bent 30-50
        degrees inside loose sleeves, with lower arms 100-300 mm short; the whole arm and
        the network's proportions split it better.
    side_tolerance : left and right values further apart than this (mm) are both dropped.
    arm_shoulder_gap, arm_raised_angle, arm_side_shorter, arm_thigh_longer : see
        ``AcquisitionParams`` (0, pi, 0 and 0: off).
    arm_extend : a lower arm's fingertips go on along its voxels past its labels
        (``_arm_end``; for labels of a model whose arm may be short). Off for labels of a
        tracked pose (``acquisition.track_arm_frames``): with it the hanging arms of the
        CMU walk measured 30-80 mm long, running on into the thigh.

    Returns
    -------
    dict "upper_arm", "lower_arm", "calf", "arm" -> (left, right) mm, NaN where not measured
    """
    centers = grid.centers
    vs = grid.voxel_size
    shift = 4.0 * vs if max_joint_shift is None else max_joint_shift
    points, valid, labels = lab.points, lab.valid, lab.labels
    # Shoulders from the model at the labeled torso pose, not the labels' limb-torso border
    # (``joints_from_border``): an arm hanging against the body touches the torso along the
    # whole upper arm, and from that border's centroid the arms measured 60-100 mm short
    # (studio walks). Without a state (given points), the points' own joints.
    state = getattr(lab, "state", None)
    joints = points if state is None else np.asarray(model.points(state))
    if state is None:
        up = np.array([0.0, 0.0, 1.0])
    else:
        up = np.asarray(model.part_poses(state))[0, :3, 2]
    out = {k: [np.nan, np.nan] for k in ("upper_arm", "lower_arm", "calf", "arm")}
    tips = [None, None]  # the arms' measured fingertips
    for name, upper, lower, joint, middle, _ in LIMBS:
        kind, side = name.split("_")
        i = 0 if side == "l" else 1
        if not (valid[joint] and valid[middle]):
            continue
        j, border = joints[joint], points[middle]
        shank = _shank_line(centers, labels, lower, border)
        if kind == "leg":
            thigh = _thigh_line(centers, labels, upper, j)
        else:
            thigh = _part_line(centers, labels, upper, toward=border)
        if shank is None:
            continue
        knee, bend = (None, 0.0) if thigh is None else _closest_point(thigh, shank)
        least = knee_min_bend if kind == "leg" and knee_min_bend is not None else min_bend
        bent = knee is not None and bend >= least and np.linalg.norm(knee - border) <= shift
        m = knee if bent else border
        if kind == "arm":
            if arm_shoulder_gap > 0 and thigh is not None:
                # The model's shoulder off its upper arm's axis: the labeled torso pose is
                # wrong (studio jumping jack seed 2: turned, shoulders 100-140 mm off the
                # arms' axes and 60-110 mm inside along them; the arms measured 60-110 long).
                w = j - thigh[0]
                if np.linalg.norm(w - (w @ thigh[1]) * thigh[1]) > arm_shoulder_gap:
                    continue
            e = tips[i] = _arm_end(centers, labels == lower, m, vs, arm_extend)
        else:
            # Walked from the shank's own centroid, which is inside the part. The calf ends
            # at the foot point, which is inside the foot (like every measurement point it is
            # inside all silhouettes; the studio's is 12 mm above the sole), not on the sole
            # that limb_end reaches: the centre of the last voxel on the axis, half a voxel
            # up. To the sole the calves measured 13-17 mm long on true labels (carved walks).
            e = limb_end(centers, shank[0], shank[1], vs)
            e = None if e is None else e - 0.5 * vs * shank[1]
            if e is not None and calf_overrun > 0:
                # The calf goes on beyond where its axis left the voxels: through its side.
                over = float(np.max((centers[labels == lower] - e) @ shank[1]))
                e = None if over > calf_overrun else e
        if e is None:
            continue
        if not bent:
            # Measured straight only when it is: the labels' middle on the joint-end line
            # (an arm bent 30-110 degrees in front of the body measured 250 mm short).
            cosang = _unit(border - j) @ _unit(e - border)
            if np.arccos(np.clip(cosang, -1.0, 1.0)) >= min_bend:
                continue
        if kind == "arm" and arm_raised_angle < np.pi:
            # A raised arm: the shoulder at the labeled torso pose is not to be trusted
            # (studio jumping jack seed 1, arms raised: torsos fitted 60-100 mm high, the
            # shoulders with them, the arms measured 25-107 mm short).
            if np.arccos(np.clip(_unit(e - j) @ -up, -1.0, 1.0)) > arm_raised_angle:
                continue
        if kind == "leg":
            if bent:
                out["calf"][i] = float(np.linalg.norm(e - m))
        elif bent and split_arms:
            out["upper_arm"][i] = float(np.linalg.norm(m - j))
            out["lower_arm"][i] = float(np.linalg.norm(e - m))
            out["arm"][i] = out["upper_arm"][i] + out["lower_arm"][i]
        elif bent:
            out["arm"][i] = float(np.linalg.norm(m - j) + np.linalg.norm(e - m))
        else:
            out["arm"][i] = float(np.linalg.norm(e - j))

    # The two sides are the same length (Sec. 7.2): sides that disagree by more than
    # ``side_tolerance`` mean a labeling failure on one of them, and neither is used. A whole
    # arm's failure is its forearm's labels running on into the voxels beside the hand, which
    # only lengthens it: the shorter side stands for both (``arm_side_shorter``).
    def by_thigh(tip):  # the fingertips' distance from the nearer thigh's surface
        dims = model.dimensions_view
        return min(
            float(_segment_distance(tip[None], joints[hip], joints[knee])[0])
            - float(dims[_PART[thigh]]["radius"])
            for _, thigh, _, hip, knee, _ in LIMBS[2:]
        )

    left, right = out["arm"]
    if arm_side_shorter > 0 and abs(left - right) > arm_side_shorter:  # False with a NaN
        # ... when the longer one ends by a thigh (CMU walk seed 3: its fingertips 18 mm
        # inside and 42 mm outside the thigh's surface; the reach's and the salsa's sides that
        # differ by as much, a raised or bent arm, end 400-950 mm from the thighs).
        if by_thigh(tips[int(right > left)]) <= _TIP_BY_THIGH * vs:
            out["arm"] = [min(left, right)] * 2
    if arm_thigh_longer > 0:
        # Both forearms may run into the thighs alike (colour CMU walk seed 3, acquisition
        # frames 2-7: both 70-150 mm over the model, fingertips 4-98 mm from a thigh and
        # 150-290 mm from the true ones): neither lengthens the model by more than this.
        dims = model.dimensions_view
        model_arm = float(dims["upper_arm_l"]["length"] + dims["lower_arm_l"]["length"])
        for i in (0, 1):
            if out["arm"][i] > model_arm + arm_thigh_longer:  # False with a NaN
                if by_thigh(tips[i]) <= _TIP_NEAR_THIGH * vs:
                    out["arm"][i] = np.nan
    for k, (left, right) in out.items():
        if np.isfinite(left) and np.isfinite(right) and abs(left - right) > side_tolerance:
            out[k] = [np.nan, np.nan]
    return {k: tuple(v) for k, v in out.items()}


def _weak_calf(grid, lab, model, params, z) -> bool:
    """Whether a calf of ``z`` (``limb_measurements``) is from a knee bent less than
    ``calf_frame_bend`` (only asked when ``calf_frames`` is on)."""
    calf = np.isfinite(z.get("calf", (np.nan, np.nan)))
    if params.calf_frames <= 0 or not calf.any():
        return False
    legs = _leg_checks(params, params.calf_frame_bend)
    strong = np.isfinite(limb_measurements(grid, lab, model, params.split_min_bend, **legs)["calf"])
    return bool(np.any(calf & ~strong))


def _leg_checks(params, knee_min_bend=None) -> dict:
    """``limb_measurements``' leg arguments from ``AcquisitionParams`` (``knee_min_bend``
    other than its own: the calves of knees bent ``calf_frame_bend``)."""
    bend = params.knee_min_bend if knee_min_bend is None else knee_min_bend
    return {"knee_min_bend": bend, "calf_overrun": params.calf_overrun}


def _localize_by_model(grid, labels, head_c, neck, R_torso, height, params, vs, why, crust_radius):
    """First-frame labels when the limbs are not separate regions (arms against the body,
    the visual hull filling the crotch): the Sec. 6.2 labeling with an average body of the
    measured height, started arms down in the torso frame found, refitted a few times.

    Returns an InitialEstimate ("ok" or ``why`` when even this fails).
    """
    from .body import BodyModel, default_dimensions, make_state
    from .pose_filter import PoseFilter

    if height < params.min_height:
        return InitialEstimate(why, labels, head_center=head_c, neck=neck,
                               torso_rotation=R_torso,
                               message=f"{height:.0f} mm tall: too small for a person")  # fmt: skip
    dims = default_dimensions(height)
    # The head as measured: the average head was 100 mm in radius for an 88 mm head, and its
    # crust then found a "head" on the chest in the next frame (demo walk).
    dims["head"] = _head_dimensions(grid.centers[labels == HEAD], head_c, vs, crust_radius)
    model = BodyModel(dims)
    angles = np.zeros(16)
    angles[2:4] = -np.pi / 2  # arms at the sides
    neck_local = np.asarray(model.points(make_state(np.zeros(3), np.eye(3), angles)))[10]
    state = make_state(neck - R_torso @ neck_local, R_torso, angles)
    pf = PoseFilter(model, measurement_sigma=50.0, gate=None)
    keep = labels == _IGNORED
    lab = None
    for _ in range(params.model_iterations):
        lab = label_voxels(grid, model, state, params.labeling)
        if not lab.ok:
            break
        lab.labels[keep] = _IGNORED
        pf.reset(lab.state, {"translation": 100.0, "orientation": 0.5, "neck": 1.0,
                             "shoulder": 2.0, "elbow": 2.0, "hip": 2.0, "knee": 2.0})  # fmt: skip
        for _ in range(2):
            pf.update(np.where(lab.valid[:, None], lab.points, np.nan), lab.valid)
        state = pf.state
    if lab is None or not lab.ok or lab.counts.min() < params.min_limb_voxels:
        return InitialEstimate(
            why, labels, head_center=head_c, neck=neck, torso_rotation=R_torso,
            message="model labeling failed too",
        )  # fmt: skip
    pts, valid = lab.points, lab.valid
    if params.first_forearm_unlabeled > 0:
        # A forearm the model did not reach: its labels are beside it, its voxels unlabeled
        # (first_forearm_unlabeled).
        free = grid.centers[lab.labels == UNLABELED]
        for _, upper, lower, joint, middle, end in LIMBS[:2]:
            if valid[middle] or valid[end] or not valid[joint]:
                continue
            reach = dims[_PART[upper]]["length"] + dims[_PART[lower]]["length"]
            near = np.linalg.norm(free - pts[joint], axis=1) <= reach
            if near.sum() >= params.first_forearm_unlabeled:
                valid[lower] = False
    lengths = {}
    for name, upper, lower, *_ in LIMBS:
        b = lab.bend.get(name, np.nan)
        for part in (upper, lower):
            v = lab.lengths.get(_PART[part], np.nan)
            lengths[_PART[part]] = v if np.isfinite(b) and b >= params.min_bend else np.nan
    R = np.asarray(model.part_poses(state))[0, :3, :3]
    limbs = _limbs(grid, lab, model, params)
    weak = _weak_calf(grid, lab, model, params, limbs)
    return InitialEstimate("ok", lab.labels, pts, valid, dims, lengths, height, limbs, weak,
                           head_center=head_c, neck=neck, torso_rotation=R,
                           torso_center=np.asarray(state[:3], float),
                           message=f"limbs labeled with an average model ({why})",
                           sized_by_height=True)  # fmt: skip


def localize(voxels, params: AcquisitionParams | None = None) -> InitialEstimate:
    """First-frame body-part localisation and sizes (Sec. 7.1, Figs. 9-11).

    Parameters
    ----------
    voxels : VoxelSet, OccupancyGrid or (indices, origin, voxel_size)
    params : AcquisitionParams

    Returns
    -------
    InitialEstimate (its ``status`` says why it failed; it never raises on bad data)
    """
    params = params or AcquisitionParams()
    grid = make_grid(voxels)
    m = len(grid)
    labels = np.full(m, UNLABELED, np.int32)
    if m < params.min_voxels:
        return InitialEstimate("no_voxels", labels, message=f"{m} voxels")
    vs = grid.voxel_size
    centers = grid.centers

    # One person: the largest blob; a second large blob means two people.
    comp, sizes = grid.components(labels, UNLABELED, 26)
    if len(sizes) > 1 and sizes[1] >= params.several_people_ratio * sizes[0]:
        return InitialEstimate(
            "several_people", labels, message=f"blobs of {sizes[0]} and {sizes[1]} voxels"
        )
    labels[comp != 0] = _IGNORED
    body = centers[labels != _IGNORED]
    height = float(body[:, 2].max() - body[:, 2].min() + vs)

    # Head: whole-volume search over the range of head sizes; of the best few candidates,
    # the one whose neck carries a well-filled average torso wins.
    hp = HeadSearchParams()
    hp.radii = list(params.head_radii)
    hp.shell_width = 2 * vs
    cands = grid.find_head_candidates(labels, UNLABELED, hp, params.head_candidates, 150.0)
    best = None
    for cand in cands:
        head = _head_from_candidate(grid, labels, cand, vs, params.max_head_radius)
        if head is None:
            continue
        ids, hc, neck, trial = head
        rest = trial == UNLABELED
        axis0 = _unit(centers[rest].mean(axis=0) - neck)
        start = Template(neck, axis0, [0.0, 1.0, 0.0], *params.average_torso)
        fit = grid.fit_template(trial, UNLABELED, start, 30, 1e-3)
        # People in the studio are upright more often than not: a "head" with the torso
        # above it (a knee in a jumping jack, carved studio frames) is penalised, a person
        # lying down is neutral.
        upright = -float(np.asarray(fit.template.axis)[2])
        total = cand.score + _template_fill(grid, fit, vs) + params.upright_weight * upright
        if best is None or total > best[0]:
            best = (total, cand, ids, hc, neck, fit)
    if best is None:
        return InitialEstimate("no_head", labels, message="no head-shaped blob")
    _, cand, head_ids, head_c, neck, torso_fit = best
    labels[head_ids] = HEAD
    if params.height_from_head:
        height = _standing_height(centers, labels != _IGNORED, head_ids, vs, height)

    # Torso: shrink and grow from the fitted average template (Fig. 10).
    axis = np.asarray(torso_fit.template.axis)
    width0 = np.asarray(grid.cross_section_axis(labels, UNLABELED, torso_fit.template))
    # The visual hull fills the crotch and the arms lie against the body, so growing alone
    # runs into the thighs and arms (seen on the carved studio walks: torso 800 mm long for
    # 566): the growth is bounded by the person's proportions (height measured above).
    _, grown = _grow(grid, labels, UNLABELED, neck, axis, width0, params.average_torso,
                     params.small_torso, params, vs, elliptic=True,
                     max_length=params.torso_max_length * height,
                     max_radius=params.torso_max_radius * height)  # fmt: skip
    t = grown.template
    if grown.members < params.min_limb_voxels:
        return InitialEstimate("no_torso", labels, head_center=head_c, neck=neck)
    labels[grid.inside(labels, UNLABELED, t)] = TORSO
    axis = np.asarray(t.axis)
    y = _unit(np.asarray(t.width_axis) - np.dot(t.width_axis, axis) * axis)
    z = -axis
    x = np.cross(y, z)
    R_torso = np.column_stack([x, y, z])
    torso_center = neck + axis * 0.5 * t.length

    if params.limbs_by_model:
        return _localize_by_model(
            grid, labels, head_c, neck, R_torso, height, params, vs, "limbs_missing", cand.radius
        )
    # Limbs: the four largest remaining connected regions that touch the torso.
    comp, sizes = grid.components(labels, UNLABELED, 26)
    limbs = []
    for k, n in enumerate(sizes):
        if n < params.min_limb_voxels or len(limbs) == 4:
            break
        trial = labels.copy()
        trial[comp == k] = 50
        border = np.concatenate([grid.touching(trial, 50, TORSO), grid.touching(trial, TORSO, 50)])
        if border.size == 0:
            continue
        limbs.append((k, centers[border].mean(axis=0)))
    if len(limbs) < 4:
        return _localize_by_model(
            grid, labels, head_c, neck, R_torso, height, params, vs, "limbs_missing", cand.radius
        )
    s = np.array([np.dot(j - neck, axis) for _, j in limbs])
    side = np.array([np.dot(j - torso_center, y) for _, j in limbs])
    order = np.argsort(s)
    arms, legs = order[:2], order[2:]
    if side[arms[0]] * side[arms[1]] >= 0 or side[legs[0]] * side[legs[1]] >= 0:
        return _localize_by_model(
            grid, labels, head_c, neck, R_torso, height, params, vs, "limbs_ambiguous", cand.radius
        )
    assignment = {}
    for pair, (left_idx, right_idx) in ((arms, (0, 1)), (legs, (2, 3))):
        a, b = pair
        l_, r_ = (a, b) if side[a] > 0 else (b, a)
        assignment[LIMBS[left_idx][0]] = limbs[l_]
        assignment[LIMBS[right_idx][0]] = limbs[r_]

    # Upper arms and thighs grown from the shoulders and hips; lower parts the rest.
    joints = np.full((23, 3), np.nan)
    for name, upper, lower, joint, _, _ in LIMBS:
        k, jpos = assignment[name]
        sel = 60 + upper
        labels[comp == k] = sel
        joints[joint] = jpos
        limb_c = centers[labels == sel]
        avg = params.average_arm if name.startswith("arm") else params.average_leg
        near = limb_c[np.linalg.norm(limb_c - jpos, axis=1) <= avg[0]]
        ax0 = _unit((near if len(near) else limb_c).mean(axis=0) - jpos)
        _, g = _grow(grid, labels, sel, jpos, ax0, np.cross(ax0, z), avg,
                     params.small_limb, params, vs, elliptic=False)  # fmt: skip
        labels[grid.inside(labels, sel, g.template)] = upper
        rest_ids = labels == sel
        if rest_ids.any():
            labels[rest_ids] = 70 + lower
            sub, sub_sizes = grid.components(labels, 70 + lower, 26)
            # The lower part: the largest remaining piece that touches the upper part.
            chosen = -1
            for q in range(len(sub_sizes)):
                tri = labels.copy()
                tri[sub == q] = 80
                if grid.touching(tri, 80, upper).size:
                    chosen = q
                    break
            labels[labels == 70 + lower] = UNLABELED
            if chosen >= 0:
                labels[sub == chosen] = lower
    pts, valid, counts, lengths, bend = measure_points(grid, labels, neck, None, 3)
    for limb in LIMBS:
        pts[limb[3]], valid[limb[3]] = joints[limb[3]], True

    # Sizes (Sec. 5.2: limb parts get one radius, the mean of their two small dimensions).
    dims = {
        "torso": {"length": t.length, "width": 2 * t.r_width, "depth": 2 * t.r_depth},
        "head": _head_dimensions(centers[labels == HEAD], head_c, vs, cand.radius),
    }
    measured = {}
    for name, upper, lower, joint, middle, end in LIMBS:
        for part, a, b in ((upper, joint, middle), (lower, middle, end)):
            pname = _PART[part]
            ok = valid[a] and valid[b]
            length = float(np.linalg.norm(pts[b] - pts[a])) if ok else float("nan")
            radius = _part_radius(centers[labels == part], pts[a], pts[b], vs) if ok else np.nan
            measured[pname] = (length, radius, bend.get(name, np.nan))
    for base in ("upper_arm", "lower_arm", "thigh", "calf"):
        vals = [measured[f"{base}_{s}"] for s in "lr"]
        lens = [v[0] for v in vals if np.isfinite(v[0])]
        rads = [v[1] for v in vals if np.isfinite(v[1])]
        length = float(np.mean(lens)) if lens else float("nan")
        radius = float(np.mean(rads)) if rads else float("nan")
        for s in "lr":
            dims[f"{base}_{s}"] = {"length": length, "radius": radius}
    if any(not np.isfinite(v) for d in dims.values() for v in d.values()):
        return _localize_by_model(
            grid, labels, head_c, neck, R_torso, height, params, vs, "limbs_missing", cand.radius
        )
    est_lengths = {}
    for _, upper, lower, *_ in LIMBS:
        for part in (upper, lower):
            length, _, b = measured[_PART[part]]
            est_lengths[_PART[part]] = length if np.isfinite(b) and b >= params.min_bend else np.nan
    return InitialEstimate(
        "ok",
        labels,
        pts,
        valid,
        dims,
        est_lengths,
        height,
        head_center=head_c,
        neck=neck,
        torso_rotation=R_torso,
        torso_center=torso_center,
    )


@dataclass
class AcquisitionResult:
    """What ``Acquirer.process`` reports for one frame.

    status : "not_acquired" (localisation failed on this frame; ``reason`` says why, the
        next frame is tried), "refining" (model found, lengths or orientation still being
        refined), "acquired" (done: ``model`` and ``state`` are final, tracking continues
        with ``label_voxels`` and the ``PoseFilter``).
    reason : why the frame could not be used ("no_voxels", "several_people",
        "partly_outside", "no_head", "limbs_missing", ...), or "".
    model : BodyModel or None; state : (23,) or None (with ``model``'s orientation).
    orientation : +1 / -1 once decided (Sec. 7.3), else None.
    lengths : current estimate of the five lengths (mm), or {}.
    labels : Labels (tracking frames) or InitialEstimate (first frame) of this frame.
    fit_error : Sec. 7.3 fit error of the kept hypothesis (mm), NaN if none.
    """

    status: str
    reason: str = ""
    model: object | None = None
    state: np.ndarray | None = None
    orientation: int | None = None
    lengths: dict = field(default_factory=dict)
    labels: object | None = None
    fit_error: float = float("nan")
    frames: int = 0

    @property
    def done(self) -> bool:
        return self.status == "acquired"


def _touches_volume_boundary(voxels) -> bool:
    """Voxels on a side or the top of the carving volume (the floor is allowed)."""
    shape = getattr(voxels, "grid_shape", None)
    if shape is None:
        return False
    idx = np.asarray(voxels.indices)
    if idx.size == 0:
        return False
    shape = np.asarray(shape)
    lo = (idx[:, :2] <= 0).any()
    hi = (idx >= shape - 1).any()
    return bool(lo or hi)


def _dims_with_lengths(dims: dict, lengths: dict) -> dict:
    out = {p: dict(v) for p, v in dims.items()}
    out["torso"]["length"] = lengths["torso"]
    for base in ("upper_arm", "lower_arm", "thigh", "calf"):
        for s in "lr":
            out[f"{base}_{s}"]["length"] = lengths[base]
    return out


class Acquirer:
    """Automatic model acquisition inside the tracking loop (Sec. 7, Fig. 9).

    Call ``process(voxels)`` once per frame until ``result.done``; it never raises on bad
    data, it reports a status and retries on the next frame.

    Parameters
    ----------
    params : AcquisitionParams
    filter_kwargs : keyword arguments for the ``PoseFilter`` built on each model (default
        ``measurement_sigma=50.0, gate=None``).

    ``heights`` (attribute, a list of mm or None): the Height node's measurements
    (``height_measurement``) to use instead of measuring them again, e.g. those of an earlier
    acquisition of the same person whose model failed the check against the voxels: the neck
    cut does not depend on the limbs, and a re-acquisition mid-jump measured the crouched
    person (CMU jumps seed 3: torso 481, thigh 355, calf 417 mm for 566, 452, 498).
    """

    def __init__(self, params: AcquisitionParams | None = None, **filter_kwargs):
        self.params = params or AcquisitionParams()
        # Points labeled while the model is still being learned are off by 50-100 mm: with the
        # filter's default 20 mm and gate most are rejected and the model drifts away (seen on
        # the studio walks), so the acquisition filters are looser unless told otherwise.
        self.filter_kwargs = {"measurement_sigma": 50.0, "gate": None, **filter_kwargs}
        self.heights: list[float] | None = None
        self.reset()

    @property
    def used_heights(self) -> list[float]:
        """The Height node's measurements the network used (mm; the crouch filter's
        survivors), to hand to a later acquisition as its ``heights``."""
        return list(self._measured.get("height", []))

    def reset(self) -> None:
        self.network = BodyLengthNetwork(self.params.bayes)
        self.dims: dict | None = None
        self.filters: dict[int, object] = {}
        self.orientation: int | None = None
        self._bend = 0.0
        self._knees = 0.0  # summed knee flexion of the +1 fit less that of the -1 fit (rad)
        self._errors: dict[int, float] = {}
        self._error_sums: dict[int, float] = {}
        self._summed = (0, 0)  # (refinement frames, valid points) in ``_error_sums``
        self._expected: dict[str, float] = {}
        self._measured: dict[str, list[float]] = {}
        self._used: dict[str, tuple[float, float]] = {}
        self._measured_sum: float | None = None
        self._heights: list[float] = []  # every frame's Height measurement (crouched or not)
        self._shorts: list[float] = []  # its frame's pose shortening (``height_pose_final``)
        self._deep: list[bool] = []  # its frame's hips fitted flexed (``crouch_hip``)
        self.crouched = False  # no frame so far measured standing (see ``crouch_margin``)
        self._crouch_seen = False
        self._crouched_start = False  # acquired crouched: ``standing_update`` has work
        self._standing_converged = False
        self._standing_started = False
        self._calf_pending = False  # ``calf_update`` has work (see ``calf_frames``)
        self._weak_calf = False  # a calf measured from a knee bent under ``calf_frame_bend``
        self._tracked_calves = 0
        self._tracked_heights: list[float] = []  # ``track_height_frames``' values
        self._tracked_height_frames = 0
        self.flipped = False
        self.frames = 0
        self.history: list[AcquisitionResult] = []

    @property
    def done(self) -> bool:
        return bool(self.history) and self.history[-1].done

    # -- helpers ---------------------------------------------------------------------------
    def _filter(self, dims, orientation, state, P=None):
        from .body import BodyModel
        from .pose_filter import PoseFilter

        f = PoseFilter(BodyModel(dims, orientation=orientation), **self.filter_kwargs)
        f.reset(state, P)
        return f

    def _fit(self, f, z, valid):
        """Fit a filter's model to measurements (several updates with a wide prior)."""
        res = None
        for _ in range(self.params.fit_updates):
            f.reset(f.state, {"translation": 200.0, "orientation": 1.0, "neck": 1.0,
                              "shoulder": 2.0, "elbow": 2.0, "hip": 2.0, "knee": 2.0})  # fmt: skip
            res = f.update(z, valid)
        return res

    def _decide(self, errors: dict[int, float], n_valid: int) -> int | None:
        """Sec. 7.3: the clearly better orientation, or None to wait for a later frame.

        The fit comparison of the paper is checked against the direct evidence of the bent
        joints (knees bend backward, elbows forward, accumulated over the frames so far): a
        fit decision that contradicts clear bend evidence waits; with no clear fit
        difference, clear bend evidence decides. On our synthetic walks the fit errors of
        the two assignments differ by less than the labeling noise in most frames, so a
        fit decision also needs the bend evidence to lean its way. With none to speak of,
        the two fits' knees decide (``knee_evidence``: the wrong one's limits hold them
        straight), else the errors summed over ``orientation_frames`` refinement frames or
        more.
        """
        fit_choice = self._clear(errors, n_valid)
        thr = self.params.bend_evidence
        bend_choice = None if abs(self._bend) < thr else (1 if self._bend > 0 else -1)
        if bend_choice is not None:
            return None if fit_choice not in (None, bend_choice) else bend_choice
        # Weak bend evidence: the fit decides only when it agrees with its sign.
        if fit_choice is not None and fit_choice * self._bend > 0.2 * thr:
            return fit_choice
        if abs(self._bend) > 0.2 * thr:
            return None
        knees = self.params.knee_evidence
        if knees > 0 and abs(self._knees) > knees:
            return 1 if self._knees > 0 else -1
        frames, points = self._summed
        if 0 < self.params.orientation_frames <= frames:
            return self._clear(self._error_sums, points)
        return None

    def _clear(self, errors: dict[int, float], n_valid: int) -> int | None:
        """The orientation whose fit error is lower by ``orientation_margin``, else None."""
        if len(errors) != 2:
            return None
        (a, ea), (_, eb) = sorted(errors.items(), key=lambda kv: kv[1])
        per_point, rel = self.params.orientation_margin
        return a if eb - ea > max(per_point * n_valid, rel * eb) else None

    def _add_bend_evidence(self, points, valid, R_torso):
        """Knees bend backward and elbows forward (Sec. 7.3's knee range): the signed bend
        directions along the +1 hypothesis' forward axis, weighted by how bent they are."""
        x, down = R_torso[:, 0], -R_torso[:, 2]
        s = 0.0
        for name, _, _, joint, middle, end in LIMBS:
            if not (valid[joint] and valid[middle] and valid[end]):
                continue
            u, w = _unit(points[middle] - points[joint]), _unit(points[end] - points[middle])
            if np.arccos(np.clip(u @ w, -1.0, 1.0)) < self.params.min_bend:
                continue  # too straight for its bend direction to mean anything
            raised = np.arccos(np.clip(u @ down, -1.0, 1.0)) > self.params.elbow_evidence_angle
            if name.startswith("arm") and raised:
                continue  # a raised arm's elbow need not bend forward
            b = w - u
            s += (-1.0 if name.startswith("leg") else 0.5) * float(b @ x)
        self._bend += s

    def _accumulate(self, key: str, values) -> tuple[float, float] | None:
        """Add this frame's finite ``values`` of measurement ``key``; return the value and
        sigma its network node uses now (see ``accumulate``), or None if never measured.

        The value is the median of all the frames' values so far, its sigma the standard
        error of that median (1.2533 s / sqrt(n)), s the scatter of one frame's value:
        ``frame_length_sigma`` until three values are known, then 1.4826 times their median
        absolute deviation; never below ``min_length_sigma``. Once the scatter is known, a
        node keeps its value while the median stays within a standard error of it: a
        smaller move is noise, and following it kept the estimate moving by more than the
        3 mm stopping rule in every frame.
        """
        p = self.params
        vals = self._measured.setdefault(key, [])
        vals.extend(float(x) for x in np.atleast_1d(values) if np.isfinite(x))
        if not vals:
            return None
        a = np.asarray(vals)
        med = float(np.median(a))
        if a.size >= 3:
            spread = max(1.4826 * float(np.median(np.abs(a - med))), p.min_spread)
        else:
            spread = p.frame_length_sigma
        se = 1.2533 * spread / np.sqrt(a.size)
        used = self._used.get(key)
        floor = max(p.min_length_sigma, p.arm_min_sigma) if key == "arm" else p.min_length_sigma
        if used is None or a.size < 3 or abs(med - used[0]) > used[1]:
            self._used[key] = used = (med, max(se, floor))
        return used

    def _measure_height(self, grid, labels) -> float:
        """``height_measurement`` of one frame with the configured neck and sole
        (``height_neck``, ``height_sole``); ``labels``: a ``Labels`` or an ``InitialEstimate``
        (their measured foot points) or (M,) part labels."""
        p = self.params
        h, _ = height_measurement(
            grid,
            np.asarray(getattr(labels, "labels", labels)),
            p.neck_fraction,
            getattr(labels, "points", None),
            getattr(labels, "valid", None),
            neck=p.height_neck,
            sole=p.height_sole,
        )
        return h

    def _height_of(self, grid, labels, state=None) -> float:
        """The Height node's value after this frame's measurement (``height_measurement``
        of ``labels``, see ``_measure_height``); ``state``: the pose the labels come from
        (its hips judge a crouch), None on the first frame (judged by the next frame's)."""
        h = self._measure_height(grid, labels)
        if self.heights:  # an earlier acquisition's standing ones (see the class docstring)
            self._heights = [float(x) for x in self.heights]
            self._deep = [False] * len(self._heights)
            self._shorts = [0.0] * len(self._heights)
            return self._standing_height()
        final = self.params.height_pose_final
        short = 0.0
        if state is not None and (self.params.height_pose_max > 0 or final > 0):
            short = _pose_shortening(self._lead_model(), state)
        if self.params.height_pose_max > 0 and np.isfinite(h):
            if short <= self.params.height_pose_max:
                h += short
        if state is not None:
            hips = np.asarray(state, float)[7 + np.array([10, 11])]
            deep = bool(np.max(hips) >= self.params.crouch_hip)
            self._deep += [deep] * (len(self._heights) - len(self._deep))
        if np.isfinite(h):
            self._heights.append(float(h))
            self._shorts.append(short if short <= final else np.nan)
            if state is not None:
                self._deep.append(deep)
        return self._standing_height()

    def _standing_heights(self) -> list[bool]:
        """Which of the Height measurements are not from a crouched body (see
        ``crouch_margin``), judged with the arms measured so far (the first frame has none)."""
        p = self.params
        keep = [True] * len(self._heights)
        arm = self._used.get("arm")
        if p.crouch_margin > 0 and arm is not None:
            predicted = self.network.height_given({"arm": arm[0]}, {"arm": arm[1]})
            if predicted is not None:
                # Crouched: short against the arms and with the hips fitted flexed (CMU jumps
                # seed 3, hips 40 deg: its arms were measured 180 mm long, not its height
                # short).
                deep = self._deep + [False] * (len(keep) - len(self._deep))
                cut = predicted - p.crouch_margin
                keep = [not d or h >= cut for h, d in zip(self._heights, deep, strict=True)]
        return keep

    def _standing_height(self) -> float:
        """Median (``_accumulate``) of the Height measurements not from a crouched body (see
        ``crouch_margin``): NaN, and ``crouched`` set, when there is none. The frames are
        judged again with every frame's arms."""
        keep = self._standing_heights()
        heights = [h for h, k in zip(self._heights, keep, strict=True) if k]
        self.crouched = bool(self._heights) and not heights
        self._crouch_seen |= self.crouched
        self._measured["height"] = []
        if not heights:
            self._used.pop("height", None)
            return float("nan")
        used = self._accumulate("height", heights)
        return float("nan") if used is None else used[0]

    def _lead_model(self):
        key = self.orientation if self.orientation is not None else self._best()
        return self.filters[key].model

    def _set_height(self, h: float) -> None:
        """The Height node from ``_height_of``'s value, left out while ``crouched``."""
        if self.crouched:
            self.network.clear_height()
        elif np.isfinite(h):
            self.network.set_height(h, self._measured_sum)

    def _update_lengths(self, z: dict, height_from=None) -> dict:
        """One Sec. 7.2 network step with this frame's measurements ``z`` (gated against the
        height-based expectation; accumulated over the frames, see ``accumulate``) and, given
        ``height_from`` (grid, labels), this frame's Height measurement (after the arms,
        which judge whether it is of a crouched body)."""
        p = self.params
        z = _gated(z, self._expected, p.length_gate)
        if not p.accumulate:
            if height_from is not None:
                h = self._height_of(*height_from)
                if np.isfinite(h):
                    self.network.set_height(h, self._measured_sum)
            return self.network.update(z).lengths
        for k, v in z.items():
            self._accumulate(k, v)
        if height_from is not None:
            self._set_height(self._height_of(*height_from))
        # A crouch's leg measurements are made with the crouched height's legs.
        skip = ("height", "calf", "thigh", "leg") if self.crouched else ("height",)
        return self.network.update(*self._network_evidence(skip)).lengths

    def _network_evidence(self, skip: tuple[str, ...]) -> tuple[dict, dict]:
        """The accumulated measurements (``_used``) but the nodes ``skip``, as the network's
        ``update`` takes them: (values, sigmas), mm."""
        used = {k: v for k, v in self._used.items() if k not in skip}
        return {k: v[0] for k, v in used.items()}, {k: v[1] for k, v in used.items()}

    @property
    def refines_standing(self) -> bool:
        """True after a crouched acquisition while ``standing_update`` still has work: the
        Height node is missing or the lengths have not yet converged with it."""
        if not self.done or self._standing_converged:
            return False
        return self._crouched_start or self.params.standing_gain > 0

    def standing_update(self, voxels, labels) -> dict | None:
        """One tracking frame, after a crouched acquisition (Sec. 7.2 carried on), of a
        person the tracker finds standing: its Height measurement (``height_measurement``
        from the tracking labels, judged by ``crouch_margin`` like the acquisition's); once
        ``standing_frames`` of them are known, a network step with their median as the Height
        node and the arms measured in the acquisition (not its legs: they were measured
        crouched). Returns the new lengths (``LENGTH_PARTS``, mm) after such a step, else
        None; ``refines_standing`` turns False once a step changes them by less than the
        stopping rule.

        Parameters
        ----------
        voxels : the frame's voxels (as ``make_grid`` takes them)
        labels : the frame's ``Labels`` (their foot points, ``height_sole``) or its (M,) part
            per voxel, in ``make_grid(voxels)`` order
        """
        if not self.refines_standing:
            return None
        grid = make_grid(voxels)
        h = self._measure_height(grid, labels)
        if not np.isfinite(h):
            return None
        # Only these frames' heights: the acquisition's last ones can be of a body rising.
        arm = self._used.get("arm")
        if arm is not None:
            predicted = self.network.height_given({"arm": arm[0]}, {"arm": arm[1]})
            if predicted is not None and h < predicted - self.params.crouch_margin:
                return None
        used = self._accumulate("standing_height", h)
        need = self.params.standing_frames
        if self._crouched_start and self.params.crouch_standing_frames > 0:
            need = self.params.crouch_standing_frames
        if used is None or len(self._measured["standing_height"]) < need:
            return None
        if not (self._crouched_start or self._standing_started):
            # Measured standing in the acquisition too: only a clearly taller body (one
            # that was half crouched, not seen as such) is new evidence.
            gain = used[0] - (self.network.height or used[0])
            log.debug("standing height %.0f mm, %.0f above the acquisition's", used[0], gain)
            if gain <= self.params.standing_gain:
                self._standing_converged = True
                return None
            self._standing_started = True
        self.network.set_height(used[0])
        skip = ("height", "standing_height")
        if self._crouched_start:
            skip += ("calf", "thigh", "leg")
        used = {k: v for k, v in self._used.items() if k not in skip}
        est = self.network.update(
            {k: v[0] for k, v in used.items()}, {k: v[1] for k, v in used.items()}
        )
        self._standing_converged = est.converged
        self.dims = self._resized(_dims_with_lengths(self.dims, est.lengths))
        return dict(est.lengths)

    def rising_update(self, voxels, labels, model, state) -> dict | None:
        """One tracking frame, after an acquisition that saw a crouch and before the person
        was measured standing (``standing_update``), of a person rising (hips and knees
        within ``rising_angle``, judged by the caller): its Height measurement raised by how
        much the fitted pose ``state`` of ``model`` lowers the neck above the feet
        (``_pose_shortening``). The crouched acquisition's legs are short, so the pose fitted
        with them is straighter than the person's: the raised height is still at most the
        person's. When it is more than ``rising_gain`` above the model's torso + thigh +
        calf, the network takes it as its Height node and its steps (to convergence) with
        the acquisition's measurements but the legs' give the new lengths; the standing
        frames' Height refines them further. Returns the new lengths (mm), else None.

        Parameters
        ----------
        voxels : the frame's voxels (as ``make_grid`` takes them)
        labels : (M,) int part per voxel, in ``make_grid(voxels)`` order
        model, state : the tracked BodyModel and its fitted pose
        """
        p = self.params
        if (
            p.rising_angle <= 0
            or not self.refines_standing
            or not self._crouched_start
            or self._measured.get("standing_height")
        ):
            return None
        grid = make_grid(voxels)
        h, _ = height_measurement(grid, np.asarray(labels), p.neck_fraction)
        if not np.isfinite(h):
            return None
        h += _pose_shortening(model, np.asarray(state, float))
        arm = self._used.get("arm")
        if arm is not None:
            # at most what the arms predict through the proportions
            predicted = self.network.height_given({"arm": arm[0]}, {"arm": arm[1]})
            log.debug("rising: raised Height %.0f mm, the arms predict %s", h, predicted)
            if predicted is not None:
                h = min(h, float(predicted))
        dims = model.dimensions
        current = dims["torso"]["length"] + sum(
            0.5 * (dims[f"{part}_l"]["length"] + dims[f"{part}_r"]["length"])
            for part in ("thigh", "calf")
        )
        log.debug("rising: Height %.0f mm, the model's %.0f", h, current)
        if h <= current + p.rising_gain:
            return None
        self.network.set_height(h)
        measured, sigmas = self._network_evidence(
            ("height", "standing_height", "calf", "thigh", "leg")
        )
        for _ in range(p.max_frames):
            if self.network.update(measured, sigmas).converged:
                break
        self.dims = self._resized(_dims_with_lengths(self.dims, self.network.lengths))
        return dict(self.network.lengths)

    def _resized(self, dims: dict) -> dict:
        """``crouch_sizes``: when the first frame's widths and radii were an average body's
        of its measured height (``_localize_by_model``, a crouched first frame: squat seed 4,
        1300 mm, torso 265 mm wide for 364, every radius 25 % small, the hips 26 mm inward),
        those of the average body as tall as ``dims``' lengths now make the person (the
        head as measured). ``dims`` otherwise."""
        from .body import default_dimensions

        h0 = getattr(self, "_sized_height", float("nan"))
        if not self.params.crouch_sizes or not np.isfinite(h0):
            return dims

        def body(d):
            return d["torso"]["length"] + d["thigh_l"]["length"] + d["calf_l"]["length"]

        height = h0 * body(dims) / body(default_dimensions(h0))
        average = default_dimensions(height)
        out = {p: dict(v) for p, v in dims.items()}
        for key in ("width", "depth"):
            out["torso"][key] = average["torso"][key]
        for part, sizes in out.items():
            if part not in ("torso", "head"):
                sizes["radius"] = average[part]["radius"]
        return out

    @property
    def refines_height(self) -> bool:
        """True after an acquisition not seen crouched while ``height_update`` has work (the
        first ``track_height_frames`` tracking frames)."""
        p = self.params
        return (
            self.done
            and not self._crouch_seen
            and self.network.lengths is not None
            and self.network.height is not None
            and self._tracked_height_frames < p.track_height_frames
        )

    def height_update(self, voxels, labels, model, state) -> dict | None:
        """One tracking frame of ``track_height_frames``: its Height measurement
        (``height_measurement`` of the tracking labels) raised by how much the tracked pose
        ``state`` of ``model`` lowers the neck above the feet (``_pose_shortening``; a frame
        lowered more than ``height_pose_final`` is left out). After the last of those frames,
        when their median is more than ``track_height_gain`` above the Height node, the node
        takes it and the network's steps with the acquisition's measurements refine the
        parts ``height_pose_parts``. Returns those parts' new lengths (mm) after that step,
        else None; ``refines_height`` is then False.

        Parameters
        ----------
        voxels : the frame's voxels (as ``make_grid`` takes them)
        labels : the frame's ``Labels`` (or its (M,) part per voxel, in ``make_grid(voxels)``
            order)
        model, state : the tracked BodyModel and its fitted pose
        """
        if not self.refines_height:
            return None
        p = self.params
        self._tracked_height_frames += 1
        grid = make_grid(voxels)
        h = self._measure_height(grid, labels)
        short = _pose_shortening(model, np.asarray(state, float))
        if np.isfinite(h) and short <= p.height_pose_final:
            self._tracked_heights.append(float(h + short))
        if self._tracked_height_frames < p.track_height_frames or not self._tracked_heights:
            return None
        h = float(np.median(self._tracked_heights))
        log.debug("tracked Height %.0f mm, node %.0f", h, self.network.height)
        if h - self.network.height <= p.track_height_gain:
            return None
        before = dict(self.network.lengths)
        self.network.set_height(h)
        measured, sigmas = self._network_evidence(("height", "standing_height"))
        for _ in range(p.max_frames):
            if self.network.update(measured, sigmas).converged:
                break
        parts = p.height_pose_parts
        lengths = {k: (v if k in parts else before[k]) for k, v in self.network.lengths.items()}
        self.network.lengths = lengths
        self.dims = _dims_with_lengths(self.dims, lengths)
        return {k: lengths[k] for k in parts}

    @property
    def refines_calf(self) -> bool:
        """True after an acquisition whose calves were weak or missing (``calf_frames``)
        while ``calf_update`` has work."""
        return self.done and self._calf_pending

    def calf_update(self, voxels, labels, model=None) -> dict | None:
        """One tracking frame after an acquisition whose calves came from knees bent less
        than ``calf_frame_bend`` or that measured none (``calf_frames``): its calves from
        knees bent that much (``limb_measurements`` of the tracking labels, gated as the
        acquisition's) replace the acquisition's; once ``calf_frames`` values are known,
        the network's steps with them
        and the acquisition's measurements to convergence, and only the thigh and the calf
        take the new lengths (the arms and the torso stay, as the tracked model has them).
        Returns the new lengths (mm) after that step, else None; ``refines_calf`` is then
        False.

        Parameters
        ----------
        voxels : the frame's voxels (as ``make_grid`` takes them)
        labels : the frame's ``Labels`` (``labels`` in ``make_grid(voxels)`` order,
            ``points``, ``valid``, optionally ``state``)
        model : the BodyModel the labels were made with (default: the acquired one)
        """
        if not self.refines_calf or self.network.lengths is None:
            return None
        p = self.params
        grid = make_grid(voxels)
        model = self.filters[self.orientation].model if model is None else model
        z = limb_measurements(
            grid, labels, model, p.split_min_bend, **_leg_checks(p, p.calf_frame_bend)
        )
        z = _gated({"calf": z["calf"]}, self._expected, p.length_gate)
        if not np.isfinite(z["calf"]).any():
            return None
        if self._tracked_calves == 0:
            self._measured["calf"] = []  # the acquisition's (weak or none) are replaced
            self._used.pop("calf", None)
        self._tracked_calves += int(np.isfinite(z["calf"]).sum())
        self._accumulate("calf", z["calf"])
        if self._tracked_calves < p.calf_frames:
            return None
        self._calf_pending = False
        before = dict(self.network.lengths)
        measured, sigmas = self._network_evidence(("height", "standing_height"))
        for _ in range(p.max_frames):
            if self.network.update(measured, sigmas).converged:
                break
        lengths = {
            k: (v if k in ("thigh", "calf") else before[k]) for k, v in self.network.lengths.items()
        }
        self.network.lengths = lengths
        self.dims = _dims_with_lengths(self.dims, lengths)
        log.debug("calves measured tracking: %s", lengths)
        return dict(lengths)

    def _result(self, status, reason="", labels=None, fit_error=float("nan")):
        key = self.orientation if self.orientation is not None else self._best()
        f = self.filters.get(key) if key is not None else None
        r = AcquisitionResult(
            status=status,
            reason=reason,
            model=f.model if f is not None else None,
            state=f.state if f is not None else None,
            orientation=self.orientation,
            lengths=dict(self.network.lengths or {}),
            labels=labels,
            fit_error=fit_error,
            frames=self.frames,
        )
        self.history.append(r)
        return r

    def _best(self):
        if not self.filters:
            return None
        return min(self.filters, key=lambda k: self._errors.get(k, np.inf))

    # -- the loop ----------------------------------------------------------------------------
    def process(self, voxels) -> AcquisitionResult:
        """One frame of acquisition; see ``AcquisitionResult``."""
        if self.done:
            return self.history[-1]
        try:
            grid = make_grid(voxels)
        except (TypeError, ValueError) as exc:
            return self._result("not_acquired", f"bad_voxels: {exc}")
        self.frames += 1
        if not self.filters:
            return self._first_frame(voxels, grid)
        return self._refine(grid)

    def _first_frame(self, voxels, grid) -> AcquisitionResult:
        self._errors = {}
        self._error_sums = {}
        self._summed = (0, 0)
        self._bend = 0.0
        self._knees = 0.0
        if _touches_volume_boundary(voxels):
            return self._result("not_acquired", "partly_outside")
        est = localize(grid, self.params)
        if not est.ok:
            return self._result("not_acquired", est.status, est)
        dims = est.dimensions
        head = dims["head"]["length"]
        self._measured, self._used, self._heights, self._deep = {}, {}, [], []
        self._weak_calf, self._tracked_calves = est.weak_calf, 0
        # the height the widths and radii are an average body's of (``crouch_sizes``)
        self._sized_height = est.height if est.sized_by_height else float("nan")
        self._shorts = []
        if self.params.height_head == "neck_cut":
            h = self._height_of(grid, est)
            head = est.height - h if np.isfinite(h) else head
        elif self.params.height_head == "average":
            # The head voxels stop at the chin, the model's head reaches the neck joint: the
            # measured head was 24 mm short on the carved walks, so the Height node was long.
            from .body import default_dimensions

            head = default_dimensions(est.height)["head"]["length"]
        self._measured_sum = sum(dims[p]["length"] for p in ("torso", "thigh_l", "calf_l"))
        self.network.set_height(est.height - head, self._measured_sum)
        self._expected = self.network.expected()
        if self.params.accumulate:
            # The first frame's limbs come from an average model's labels (Sec. 7.1): its
            # arms were 120-350 mm short on the carved walks (hands against the body). Its
            # knees, where the part axes meet, are kept.
            z = {"calf": est.limbs.get("calf", (np.nan, np.nan))} if est.limbs else {}
            b = self._update_lengths(z)
        else:
            b = self._update_lengths(est.limbs or _first_lengths(est.lengths))
        self.dims = _dims_with_lengths(dims, b)
        from .body import make_state

        angles = np.zeros(16)
        angles[2:4] = -np.pi / 2  # arms at the sides (shoulder abduction -90 deg)
        x0 = make_state(est.torso_center, est.torso_rotation, angles)
        for o in (1, -1):
            f = self._filter(self.dims, o, x0)
            res = self._fit(f, np.where(est.valid[:, None], est.points, np.nan), est.valid)
            self.filters[o] = f
            self._errors[o] = res.fit_error
        self._crouched_first_frame(est, x0)
        p = self.params
        if (p.height_pose_max > 0 or p.height_pose_final > 0) and len(self._heights) == 1:
            # The first frame's height, measured before any fit, corrected from its fit.
            f = self.filters[self._best()]
            short = _pose_shortening(f.model, f.state)
            if short <= p.height_pose_max:
                self._heights[0] += short
            self._shorts[0] = short if short <= p.height_pose_final else np.nan
        # No decision on the first frame: its labels come from the template growing, whose
        # limbs are much less reliable than the tracking labels of the next frames.
        return self._result("refining", "", est, self._errors[self._best()])

    def _crouched_first_frame(self, est, x0) -> None:
        """``crouch_start_hip``: on a crouched first frame, decide the orientation from the
        upper body's fits (the legs' template labels are not to be trusted), when clear.
        The chosen orientation keeps its whole-body fit (keeping the upper-body fit instead:
        squat seed 4 35.5 -> 40.9 mm, seed 3 27.6 -> 32.3)."""
        limit = self.params.crouch_start_hip
        hips = list(HIP_FLEXION)
        if limit <= 0 or max(np.abs(f.state[hips]).max() for f in self.filters.values()) < limit:
            return
        valid = est.valid & ~_LEG_POINTS
        z = np.where(valid[:, None], est.points, np.nan)
        errors = {o: self._fit(self._filter(self.dims, o, x0), z, valid).fit_error for o in (1, -1)}
        choice = self._clear(errors, int(valid.sum()))
        if choice is not None:
            log.info("crouched first frame: orientation %+d from the upper body %s", choice,
                     {k: round(v) for k, v in errors.items()})  # fmt: skip
            self.orientation = choice
            self._keep_decided()

    def _keep_decided(self):
        if self.orientation is not None:
            self.filters = {self.orientation: self.filters[self.orientation]}

    def _refine(self, grid) -> AcquisitionResult:
        key = self.orientation if self.orientation is not None else self._best()
        lead = self.filters[key]
        for f in self.filters.values():
            f.predict()
        lab = label_voxels(grid, lead.model, lead.state, self.params.labeling)
        if not lab.ok:
            return self._result("refining", lab.status, lab)
        if not self.network.converged:
            z = _limbs(grid, lab, lead.model, self.params, refining=True)
            self._weak_calf |= _weak_calf(grid, lab, lead.model, self.params, z)
            neck_cut = self.params.height_head == "neck_cut"
            b = self._update_lengths(z, (grid, lab, lead.state) if neck_cut else None)
            self.dims = _dims_with_lengths(self.dims, b)
            for o, f in list(self.filters.items()):
                self.filters[o] = self._filter(self.dims, o, f.state, f.covariance)
        z = np.where(lab.valid[:, None], lab.points, np.nan)
        for o, f in self.filters.items():
            self._errors[o] = f.update(z, lab.valid).fit_error
            self._error_sums[o] = self._error_sums.get(o, 0.0) + self._errors[o]
        self._summed = (self._summed[0] + 1, self._summed[1] + int(lab.valid.sum()))
        if self.orientation is None:
            self._add_bend_evidence(lab.points, lab.valid, lead.rotation)
            for o, f in self.filters.items():
                self._knees += o * float(np.abs(f.state[list(KNEE_FLEXION)]).sum())
            self.orientation = self._decide(self._errors, int(lab.valid.sum()))
            self._keep_decided()
        finished = self.network.converged and self.orientation is not None
        if not finished and self.frames >= self.params.max_frames:
            if self.orientation is None:
                # Undecided to the end: the assignment that fitted better over all the
                # refinement frames, not in the last one alone (studio jumping jack: the
                # wrong one, 500 mm off the person, lost every frame but the last by 6 mm
                # of 1380 and was taken).
                sums = self._error_sums
                self.orientation = min(sums, key=sums.get) if sums else self._best()
                self._keep_decided()
            finished = True
        if finished:
            self._finalise()
            return self._result("acquired", "", lab, self._errors[self.orientation])
        return self._result("refining", "", lab, self._errors[self._best()])

    def _finalise(self):
        """Express the result with orientation +1 (y to the person's left) so that left and
        right names are the person's own (BodyModel.flip_state); ``flipped`` records that
        the Sec. 7.3 decision was -1."""
        self.flipped = self.orientation == -1
        self._crouched_start = self._crouch_seen
        calves = self._measured.get("calf")
        self._calf_pending = self.params.calf_frames > 0 and (not calves or self._weak_calf)
        if self.params.height_pose_final > 0 and not self._crouch_seen:
            self._correct_for_pose()
        f = self.filters[self.orientation]
        x = f.model.flip_state(f.state) if self.flipped else f.state
        if self.flipped or self.params.height_pose_final > 0:
            P = None if self.flipped else f.covariance
            self.filters = {1: self._filter(self.dims, 1, x, P)}
            self._errors = {1: self._errors[self.orientation]}
        self.orientation = 1

    def _correct_for_pose(self) -> None:
        """``height_pose_final``: the Height node from the standing refinement frames'
        measurements, each raised by its frame's pose shortening, and the network's steps
        (the acquisition's measurements, at most ``max_frames``) to convergence; only the
        parts ``height_pose_parts`` take the new lengths. A frame whose pose shortens the
        body by more than ``height_pose_final`` is left out (its raw measurement is short
        and its fit not trusted: the run's high knees, seeds 0-3 knees 25.8 -> 21.4 mm).
        Nothing changes when the corrected median is not above the node (whose value may
        come from Sec. 7.2's not-standing rule)."""
        keep = self._standing_heights()
        corrected = [
            h + s
            for h, s, k in zip(self._heights, self._shorts, keep, strict=True)
            if k and np.isfinite(s)
        ]
        if not corrected or self.network.height is None or self.network.lengths is None:
            return
        h = float(np.median(corrected))
        log.debug("Height node %.0f mm, %.0f with the pose", self.network.height, h)
        if h <= self.network.height:
            return
        before = dict(self.network.lengths)
        self.network.set_height(h)
        measured, sigmas = self._network_evidence(("height",))
        for _ in range(self.params.max_frames):
            if self.network.update(measured, sigmas).converged:
                break
        parts = self.params.height_pose_parts
        lengths = {k: (v if k in parts else before[k]) for k, v in self.network.lengths.items()}
        self.network.lengths = lengths
        self.dims = _dims_with_lengths(self.dims, lengths)


def _pose_shortening(model, state) -> float:
    """How much lower (mm) the neck stands above the lower foot point in the pose ``state``
    than in the model's straight reference pose: what a standing person's bent knees, a
    stride and a lean take from the Height node's measurement (CMU walk: 56 mm)."""
    from .body import make_state

    def extent(x):
        p = np.asarray(model.points(x))
        return float(p[10, 2] - min(p[21, 2], p[22, 2]))

    return max(extent(make_state(np.zeros(3), np.eye(3), np.zeros(16))) - extent(state), 0.0)


def _gated(measured: dict, expected: dict, gate: float) -> dict:
    """``measured`` with the values farther than ``gate`` from ``expected`` set to NaN."""
    out = {}
    for k, v in measured.items():
        vals = np.atleast_1d(np.asarray(v, float)).copy()
        vals[np.abs(vals - expected[k]) > gate] = np.nan
        out[k] = tuple(vals)
    return out


def _first_lengths(lengths: dict) -> dict:
    out = {}
    for base in ("upper_arm", "lower_arm", "thigh", "calf"):
        out[base] = tuple(lengths.get(f"{base}_{s}", np.nan) for s in "lr")
    return out
