"""The run configuration: a TOML file whose every key has a documented default.

A user file only needs the keys it changes::

    [carve]
    voxel_size = 20.0

    [tracking]
    max_bad_frames = 5

Keys are checked when the file is read: an unknown section or key, or a value of the wrong
type, raises ``ValueError`` naming the file, the section and the key (with the closest known
key when it looks like a typo). ``voxmocap config --defaults`` prints every key with its default
and its documentation; that output is itself a valid configuration file.

Python use::

    cfg = load_config("my.toml")          # defaults with my.toml merged over them
    cfg.carve.voxel_size                  # 20.0
    cfg = cfg.replace(filter={"iterations": 5})
"""

from __future__ import annotations

import difflib
import math
import sys
import textwrap
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on 3.10 only
    import tomli as tomllib

import tomli_w

__all__ = ["Config", "Key", "SCHEMA", "default_config", "defaults_toml", "load_config"]


@dataclass(frozen=True)
class Key:
    """One configuration key: its default, its type and what it does.

    ``kind`` is one of ``"float"``, ``"int"``, ``"bool"``, ``"str"``, ``"floats"`` (a list
    of numbers). ``check`` returns an error message for an invalid value, or None.
    """

    name: str
    default: Any
    kind: str
    doc: str
    unit: str = ""
    choices: tuple[str, ...] = ()
    check: Callable[[Any], str | None] | None = None


def _at_least_minus_one(v: Any) -> str | None:
    return None if v >= -1 else "must be -1 (automatic) or >= 0"


def _positive(value: Any) -> str | None:
    return None if value > 0 else "must be > 0"


def _non_negative(value: Any) -> str | None:
    return None if value >= 0 else "must be >= 0"


def _right_angle(value: Any) -> str | None:
    return None if 0.0 <= value <= 90.0 else "must be between 0 and 90 (degrees)"


def _fraction(value: Any) -> str | None:
    return None if 0.0 <= value <= 1.0 else "must be between 0 and 1"


def _volume(value: list[float]) -> str | None:
    if len(value) == 0:
        return None
    if len(value) != 6:
        return f"must be empty or 6 numbers [xmin, ymin, zmin, xmax, ymax, zmax], got {len(value)}"
    if not all(lo < hi for lo, hi in zip(value[:3], value[3:], strict=True)):
        return "each minimum must be smaller than its maximum"
    return None


# Section name -> (what the section is for, its keys). The order here is the order of
# `voxmocap config --defaults`, which follows the pipeline: segment → carve → acquire → track.
SCHEMA: dict[str, tuple[str, tuple[Key, ...]]] = {
    "segment": (
        "Silhouettes from raw frames: Horprasert background subtraction (Sec. 4), used when a "
        "sequence has no silhouettes/ folder.",
        (
            Key(
                "detection_rate",
                0.999,
                "float",
                "share of the background frames' pixels the thresholds must call background "
                "(Horprasert's r); lower: more foreground, more noise",
                check=lambda v: None if 0.0 < v < 1.0 else "must be between 0 and 1 (exclusive)",
            ),
            Key(
                "background_frames",
                100,
                "int",
                "at most this many frames of background/<cam> to learn the empty scene from",
                check=lambda v: None if v >= 2 else "must be >= 2",
            ),
            Key(
                "alpha_max",
                1.5,
                "float",
                "a pixel brighter than this ratio of the empty scene's brightness is person, "
                "not highlight (the specular highlight on hair or skin in front of a dull "
                "wall); a huge value (1e9) restores Horprasert's rule, where any brightening of "
                "the same chromaticity is background",
                check=lambda v: None if v > 1.0 else "must be > 1",
            ),
            Key(
                "window",
                1,
                "int",
                "radius of the neighbourhood chromaticity test: a pixel that looks like shadow "
                "or highlight is person when the mean colour of its (2r+1)^2 neighbourhood "
                "differs in chromaticity from the empty scene's (skin or grey cloth over a "
                "similar floor); 0 turns it off (e.g. lighting that tints the shadows)",
                unit="px",
                check=lambda v: None if 0 <= v <= 7 else "must be between 0 and 7",
            ),
            Key(
                "cleanup",
                True,
                "bool",
                "morphological clean-up of every mask (opening, closing, small blobs removed, "
                "small holes filled)",
            ),
            Key(
                "open_radius",
                1,
                "int",
                "radius of the clean-up's opening, which removes speckle; it also cuts the thin "
                "ends of hands and feet, and 0 keeps them (studio, colour, seeds 0-3: walk, "
                "squat, turn 9-15 % better, the CMU walk worse)",
                unit="px",
                check=_non_negative,
            ),
            Key(
                "min_area",
                100,
                "int",
                "clean-up removes foreground blobs smaller than this",
                unit="px",
                check=_non_negative,
            ),
            Key(
                "roi_margin",
                48,
                "int",
                "while tracking, each camera is segmented only inside the bounding box of its "
                "previous silhouette grown by this margin, and over the whole frame again in "
                "the same call when the silhouette reaches the region's edge (same masks; "
                "studio walk and run, 48 px: 0 and 7 % of the camera-frames redone); acquiring, "
                "after a lost or bad frame and every roi_full_every frames the whole frame is "
                "segmented (a person entering elsewhere is found then); 0: always whole frames",
                unit="px",
                check=_non_negative,
            ),
            Key(
                "roi_full_every",
                10,
                "int",
                "while tracking with roi_margin, every this many frames one is segmented over "
                "the whole frame (1: every frame, the region is never used)",
                unit="frames",
                check=lambda v: None if v >= 1 else "must be >= 1",
            ),
            Key(
                "max_hole_area",
                50,
                "int",
                "clean-up fills holes up to this size (not larger: the gap between an arm and "
                "the body is a real hole; studio CMU walk from colour, seeds 0-3: of the holes "
                "of 50-500 px 2-5 % of the pixels are person, and 500 made the MPJPE 51.6 mm "
                "against 44.9 with 50)",
                unit="px",
                check=_non_negative,
            ),
        ),
    ),
    "carve": (
        "Voxel reconstruction from the silhouettes (Sec. 4).",
        (
            Key(
                "voxel_size",
                25.0,
                "float",
                "edge length of a voxel (the paper uses 25 mm)",
                unit="mm",
                check=_positive,
            ),
            Key(
                "volume",
                [],
                "floats",
                "volume of interest [xmin, ymin, zmin, xmax, ymax, zmax], world frame; empty: "
                "the sequence's sequence.toml volume, else the carving default",
                unit="mm",
                check=_volume,
            ),
            Key(
                "samples",
                2,
                "int",
                "samples per voxel edge (n×n×n points per voxel); a voxel is kept when a strict "
                "majority of its samples is on the silhouette in every camera that sees it",
                check=_positive,
            ),
            Key(
                "outside",
                "ignore",
                "str",
                "a sample outside a camera's image: ignore (that camera does not carve it, so "
                "the person may leave one view) or carve (only what every camera sees remains)",
                choices=("ignore", "carve"),
            ),
            Key(
                "ignore_empty_views",
                True,
                "bool",
                "a camera whose silhouette is (nearly) empty while most others see someone is "
                "left out of that frame's carving (a dropped or failed frame) instead of carving "
                "the person away",
            ),
            Key(
                "min_views",
                1,
                "int",
                "a sample must be on the silhouette in at least this many cameras",
                check=_positive,
            ),
            Key(
                "max_misses",
                -1,
                "int",
                "a sample off the silhouette in at most this many cameras still counts as "
                "inside (0: the intersection of Sec. 4; 1 keeps a part that one camera's "
                "segmentation missed, with a fatter hull); -1: the default for the input, "
                "now 0 for colour frames and silhouettes alike",
                check=_at_least_minus_one,
            ),
        ),
    ),
    "filter": (
        "The iterated extended Kalman filter that fits the body model (Sec. 6.1). Process noise "
        "is the standard deviation of a parameter's change from one frame to the next (Q of "
        "Eq. 14), by group.",
        (
            Key(
                "iterations",
                10,
                "int",
                "at most this many filter iterations per frame, the measurement Jacobian "
                "recomputed in each (they stop earlier once the steps are tiny)",
                check=_positive,
            ),
            Key(
                "measurement_noise",
                20.0,
                "float",
                "standard deviation of a measured point (R of Eq. 14)",
                unit="mm",
                check=_positive,
            ),
            Key(
                "gate",
                16.266,
                "float",
                "a measured point whose squared Mahalanobis distance from the prediction exceeds "
                "this is ignored in that frame (16.27: the chi-square(3) 99.9 % quantile)",
                check=_positive,
            ),
            Key(
                "velocity_translation",
                1.0,
                "float",
                "fraction of the torso centroid's last frame-to-frame motion carried into the "
                "prediction (0: the paper's identity transition, 1: constant velocity)",
                check=_fraction,
            ),
            Key(
                "velocity_rotation",
                1.0,
                "float",
                "the same for the torso's rotation",
                check=_fraction,
            ),
            Key(
                "velocity_angles",
                0.0,
                "float",
                "the same for the sixteen joint angles",
                check=_fraction,
            ),
            Key(
                "twist_hold",
                25.0,
                "float",
                "0 (off) or an elbow flexion: where the filter's last pose has an arm's elbow "
                "bent less than this (and its shoulder flexion within twist_hold_flexion of "
                "zero), that arm's upper-arm twist (θ7 / θ8), which then moves no measured "
                "point, gets twist_hold_factor of its process noise in the next prediction. "
                "Seeds 0-3, 0 -> 25: jumping jack MPJPE 24.5 -> 24.4, elbows 24.5 -> 23.3, "
                "hands 31.7 -> 32.5 mm, elbow flexion 4.8 -> 4.4, precision 4.7 -> 4.4 deg; "
                "CMU walk 36.0 -> 35.9 (hands 65.8 -> 64.5); the other seven the same",
                unit="deg",
                check=_non_negative,
            ),
            Key(
                "twist_hold_factor",
                0.1,
                "float",
                "see filter.twist_hold",
                check=_fraction,
            ),
            Key(
                "twist_hold_flexion",
                45.0,
                "float",
                "see filter.twist_hold (the shoulder's gimbal lock at ±90°: there the twist "
                "and the abduction turn the arm about the same axis)",
                unit="deg",
                check=_right_angle,
            ),
            Key(
                "process_noise_translation",
                40.0,
                "float",
                "torso centroid",
                unit="mm",
                check=_positive,
            ),
            Key(
                "process_noise_orientation",
                0.1,
                "float",
                "torso orientation",
                unit="rad",
                check=_positive,
            ),
            Key(
                "process_noise_neck",
                0.1,
                "float",
                "neck angles",
                unit="rad",
                check=_positive,
            ),
            Key(
                "process_noise_shoulder",
                0.2,
                "float",
                "shoulder angles",
                unit="rad",
                check=_positive,
            ),
            Key(
                "process_noise_elbow",
                0.25,
                "float",
                "elbow angles",
                unit="rad",
                check=_positive,
            ),
            Key(
                "process_noise_hip",
                0.2,
                "float",
                "hip angles",
                unit="rad",
                check=_positive,
            ),
            Key(
                "process_noise_knee",
                0.3,
                "float",
                "knee angles",
                unit="rad",
                check=_positive,
            ),
        ),
    ),
    "acquisition": (
        "Model acquisition at the start of tracking and after a loss (Sec. 7).",
        (
            Key(
                "convergence",
                3.0,
                "float",
                "refinement of body-part lengths stops when their summed change between frames "
                "falls below this (Sec. 7.2 and 8.1)",
                unit="mm",
                check=_positive,
            ),
            Key(
                "max_frames",
                15,
                "int",
                "acquisition ends after this many frames even when the lengths have not "
                "converged or the orientation is undecided (the better fit is then kept)",
                check=_positive,
            ),
            Key(
                "crouch_margin",
                150.0,
                "float",
                "a height measured more than this below what the measured arms predict through "
                "the proportions is of a crouched body: it is not used for the legs, which come "
                "from the arms until the person is seen standing during tracking (then the "
                "standing height refines them); 0: off",
                unit="mm",
                check=_non_negative,
            ),
            Key(
                "standing_angle",
                0.26,
                "float",
                "after an acquisition, a tracked person with hips and knees flexed less than "
                "this and the torso within it of vertical is standing: the height measured "
                "then refines the lengths (see crouch_margin, standing_gain)",
                unit="rad",
                check=_positive,
            ),
            # Session 12 (legs45): the legs of a crouched acquisition lengthened while rising.
            Key(
                "rising_angle",
                0.6,
                "float",
                "after an acquisition that saw a crouch and before the person is seen standing "
                "(standing_angle), a tracked person with hips and knees flexed at most this "
                "and the torso within it of vertical gives a height raised by the fitted pose's "
                "lowering of the neck; more than rising_gain above the model's torso + legs, it "
                "lengthens them at once (the crouched acquisition's legs are short: squat "
                "seed 4, 95 mm for 5 frames); 0: off",
                unit="rad",
                check=_non_negative,
            ),
            Key(
                "rising_gain",
                20.0,
                "float",
                "see rising_angle",
                unit="mm",
                check=_non_negative,
            ),
            Key(
                "crouch_sizes",
                True,
                "bool",
                "when the lengths are refined after a crouched start (standing_angle, "
                "rising_angle) and the first frame's torso width and depth and limb radii were "
                "an average body's of its crouched height (squat seed 4: torso 265 mm wide for "
                "364, the hips 26 mm inward), they become the average body's of the new height",
            ),
            Key(
                "crouch_standing_frames",
                1,
                "int",
                "after an acquisition that saw a crouch, the standing frames measured before "
                "their height refines the lengths (the others wait for 3); 0: as the others",
                check=_non_negative,
            ),
            Key(
                "track_arm_frames",
                20,
                "int",
                "the first this many tracking frames after an acquisition measure the arms "
                "again (shoulder at the fitted pose to the forearm voxels' fingertips) where "
                "the fit is good, the arm hangs (within track_arm_angle of the torso's "
                "downward axis) and its forearm labels lie within the fitted forearm's "
                "radius; when at least track_arm_count measurements agree within "
                "track_arm_spread their median replaces the model's arms (the acquisition "
                "measured them at the filter's predicted torso, 30-100 mm high). At 20 the "
                "acquired arms' mean |error| over seeds 0-3 of five motions 27.9 -> 14.5 mm, "
                "MPJPE walk 18.6 -> 18.3, run 20.8 -> 20.2, CMU walk 38.8 -> 38.6, but the "
                "jumping jack 30.2 -> 39.5 (seed 1, arms now right, loses its arms in frames "
                "15-46, as with arm_raised_angle: the head search took the shoulder's crust). "
                "With tracking.head_top_margin_raised 0.1 as well (now the default), seeds "
                "0-3, main de804d0: jumping jack 31.1 -> 28.0 (seed 1 loses frames 38-40), "
                "walk 18.5 -> 18.7, run 20.8 -> 20.2, CMU walk 37.8 -> 38.3 (hands 77.3 -> "
                "82.6), CMU salsa the same (bench/README.md). With "
                "tracking.head_top_upper_arm_distance 100 as well (now the default), main "
                "60916d3: jumping jack 27.6 -> 25.6 (hands 43.6 -> 33.3 mm), run 20.8 -> 20.2, "
                "but walk 18.5 -> 18.7 (seed 0's arms measured 13 mm short, acquired 3 mm "
                "long) and CMU walk 37.8 -> 38.3 (seed 1's right arm lost to the arm search in "
                "frames 30-33); with track_arm_raised 2.09 (on): jumping jack 27.6 -> 25.8 "
                "(seeds 1 and 2 measured again; elbows 30.4 -> 26.9, hands 43.6 -> 33.3 mm), "
                "the other eight the same per seed; 0: off",
                check=_non_negative,
            ),
            Key(
                "track_arm_raised",
                2.09,
                "float",
                "track_arm_frames acts only after an acquisition in whose frames an arm "
                "(shoulder to fingertips) came at least this far from the torso's downward "
                "axis (120 degrees: raised over the shoulder): raised arms were measured short "
                "(the torso predicted high; jumping jack seed 1 -69 mm), hanging ones as well "
                "as the tracked pose measures them (walk seed 0 +3 against -13 mm). The "
                "acquisitions' largest arm angles over seeds 0-3: jumping jack 32-171 degrees "
                "(seeds 1, 2: 171, 159), run 49-102, CMU jumps 85, salsa 80, reach 62, the "
                "others 26-36 (0: after every acquisition)",
                unit="rad",
                check=_non_negative,
            ),
            Key(
                "track_arm_count",
                6,
                "int",
                "measurements (both sides counted) needed by track_arm_frames",
                check=_positive,
            ),
            Key(
                "track_arm_spread",
                25.0,
                "float",
                "track_arm_frames' measurements agree when their median absolute deviation "
                "from their median is at most this",
                unit="mm",
                check=_positive,
            ),
            Key(
                "track_arm_angle",
                0.79,
                "float",
                "track_arm_frames measures only arms within this of the torso's downward axis",
                unit="rad",
                check=_positive,
            ),
            Key(
                "track_arm_clean",
                0.95,
                "float",
                "track_arm_frames measures an arm only when at least this fraction of its "
                "forearm voxels lie within the fitted forearm's radius plus a voxel",
                check=_fraction,
            ),
            Key(
                "standing_gain",
                40.0,
                "float",
                "after an acquisition not seen crouched, the height of the first standing "
                "frames refines the lengths only if it is more than this above the acquisition's "
                "(a half-crouched start); 0: only after a crouched acquisition",
                unit="mm",
                check=_non_negative,
            ),
            Key(
                "track_height_frames",
                10,
                "int",
                "after an acquisition not seen crouched, the first this many tracking frames "
                "measure the height again, each raised by how much the tracked pose lowers the "
                "neck above the feet (frames lowered more than height_pose_final left out); "
                "their median, when more than track_height_gain above the acquisition's, "
                "refines the parts height_pose_parts (the acquisition's poses, fitted loosely to "
                "a short model's labels, corrected CMU walk seeds 4-5 by 16-31 mm of 54: their "
                "torsos and thighs 9-22 mm short); 0: off",
                unit="frames",
                check=_non_negative,
            ),
            Key(
                "track_height_gain",
                15.0,
                "float",
                "track_height_frames' median height refines the lengths only when it is more "
                "than this above the acquisition's Height node (only raised: moved down, the "
                "studio run and reach tracked worse)",
                unit="mm",
                check=_non_negative,
            ),
            Key(
                "height_pose_max",
                0.0,
                "float",
                "the height measured in an acquisition frame is corrected by how much the "
                "fitted pose (bent knees, stride, lean) lowers the neck above the feet, when "
                "that is at most this; 0: off",
                unit="mm",
                check=_non_negative,
            ),
            Key(
                "height_pose_final",
                100.0,
                "float",
                "the same correction (each frame's Height measurement raised by how much its "
                "fitted pose lowers the neck above the feet; frames lowered more are left "
                "out) applied once the lengths are acquired: the corrected Height node refines "
                "the parts height_pose_parts, the acquisition's labels (and the arms they "
                "measure) stay those of the uncorrected model (seeds 0-3, MPJPE: walk 21.6 -> "
                "18.6, run 25.5 -> 20.8, jumping jack 39.4 -> 35.4, CMU walk 43.9 -> 41.2, "
                "salsa 35.1 -> 31.4 mm); 0: off",
                unit="mm",
                check=_non_negative,
            ),
            Key(
                "height_pose_parts",
                "torso_legs",
                "str",
                "the lengths height_pose_final refines: 'legs' (thigh, calf), 'torso_legs' "
                "(torso, thigh, calf), 'torso_thigh' (torso, thigh) or 'all' (the arms too)",
                choices=("legs", "torso_legs", "torso_thigh", "all"),
            ),
            Key(
                "orientation_margin",
                0.15,
                "float",
                "the left/right orientation (Sec. 7.3) is decided when the two fit errors "
                "differ by more than this fraction of the larger one and by more than "
                "orientation_margin_mm per measured point; otherwise the decision waits",
                check=_fraction,
            ),
            Key(
                "elbow_evidence_angle",
                45.0,
                "float",
                "an elbow's bend counts toward the orientation decision (Sec. 7.3: knees bend "
                "backward, elbows forward) only while its upper arm is within this angle of "
                "the torso's downward axis; a raised arm's elbow bends any way (180: every "
                "elbow; the colour jumping jack's seed 1 was then decided mirrored by one "
                "raised elbow and tracked facing backwards, 497.7 mm)",
                unit="deg",
            ),
            Key(
                "arm_min_sigma",
                0.0,
                "float",
                "floor of the standard deviation the network gives the accumulated whole-arm "
                "measurement, so that the height's proportions weigh against arms measured "
                "long (at 150, seeds 0-3 MPJPE: CMU walk 39.1 -> 37.2, jumps 31.8 -> 29.1, "
                "walk 18.6 -> 17.4 mm, but jumping jack 33.0 -> 38.3 and run 21.6 -> 24.7 "
                "from a few frames' tracking failures; at 75 the run 20.8 -> 21.6); 0: "
                "acquisition's own floor",
                unit="mm",
                check=_non_negative,
            ),
            Key(
                "arm_shoulder_gap",
                100.0,
                "float",
                "an arm is not measured in an acquisition frame whose model shoulder lies "
                "farther than this from the axis of the arm's upper-arm voxels (the torso "
                "pose is wrong: studio jumping jack seed 2, arms measured 60-110 mm long, "
                "acquired +78 -> -16 mm; seeds 0-3 jumping jack MPJPE 32.4 -> 30.2 mm, elbow "
                "flexion 8.4 -> 6.8 deg, the other motions unchanged); 0: off",
                unit="mm",
                check=_non_negative,
            ),
            Key(
                "arm_side_shorter",
                40.0,
                "float",
                "when an acquisition frame's two whole-arm measurements differ by more than "
                "this and the longer one's fingertips lie within three voxels of a thigh's "
                "surface, the shorter one stands for both (a forearm's labels that run on into "
                "the thigh's hull beside a hanging hand only lengthen it, and the longer model "
                "labels more of it: CMU walk seed 3 acquired 104 mm long, 3 with 40). Seeds 0-3 "
                "with 0 / 40: CMU walk MPJPE 37.8 / 36.6, hands 77.3 / 68.1, elbows 44.8 / "
                "40.2 mm, elbow flexion 10.9 / 9.3 deg (knees 39.6 / 40.5 mm); the other eight "
                "motions the same. Without the thigh condition reach 17.0 -> 19.0 and salsa "
                "32.3 -> 34.4 mm; 0: off",
                unit="mm",
                check=_non_negative,
            ),
            Key(
                "first_forearm_unlabeled",
                20,
                "int",
                "a first frame's (Sec. 7.1 localisation's) lower-arm point is not fitted when "
                "neither its elbow nor its fingertips were measured and at least this many "
                "voxels within the arm's length of its shoulder stayed unlabeled: the average "
                "model did not reach the forearm and its labels lie beside it (CMU jumps seed "
                "3's T-pose: the right forearm labeled on the thigh, the fit bent into it, the "
                "first refinement frame measured that arm 129 mm long and the arms were "
                "acquired 110 mm long; with 20: -15 mm, seeds 0-3 MPJPE 27.8 -> 25.3, hands "
                "44.8 -> 32.8 mm, the other eight motions identical); 0: off",
                unit="voxels",
                check=_non_negative,
            ),
            Key(
                "arm_thigh_longer",
                100.0,
                "float",
                "after the first acquisition frame, an arm whose fingertips lie within five "
                "voxels of a thigh's surface and that measures more than this over the model's "
                "whole arm is not measured: both forearms' labels can run into the thighs "
                "alike, which arm_side_shorter does not see (colour CMU walk seed 3 acquired "
                "+125 mm, 100: -26; silhouette seed 5 +96, 100: +17; seeds 0-4 the same); "
                "0: off",
                unit="mm",
                check=_non_negative,
            ),
            Key(
                "arm_raised_angle",
                180.0,
                "float",
                "an arm more than this from the torso's downward axis (raised) is not measured "
                "in an acquisition frame: its shoulder at the fitted torso pose is not to be "
                "trusted (studio jumping jack seed 1: torsos fitted 60-100 mm high, the arms "
                "measured 25-107 mm short; at 100 acquired right, -68 -> -1 mm, but its "
                "tracking then broke in frames 15-18, MPJPE 37.7 -> 48.1 mm); 180: off",
                unit="deg",
                check=_positive,
            ),
            Key(
                "orientation_frames",
                3,
                "int",
                "with no usable bend evidence (straight knees, raised arms) the fit errors "
                "summed over at least this many refinement frames decide the orientation when "
                "they differ by orientation_margin, instead of waiting for max_frames (a "
                "jumping jack starting with the arms raised); 0: wait",
                check=_non_negative,
            ),
            Key(
                "knee_evidence",
                30.0,
                "float",
                "with no usable bend evidence the knees of the two fitted orientations decide "
                "first (Sec. 7.3: the wrong one's knee limits hold its knees straight while "
                "the right one's bend): their flexions' difference, summed over both knees "
                "and the refinement frames, decides once it exceeds this; 0: off",
                unit="deg",
                check=_non_negative,
            ),
            Key(
                "crouch_start_hip",
                60.0,
                "float",
                "a first frame fitted with a hip flexed at least this much is a crouch, whose "
                "legs the standing template labels wrongly (studio squat seeds 4-5: tracked "
                "with left and right swapped, 379 mm): the orientation is then decided from "
                "the upper body's fits when they differ by orientation_margin; 0: off",
                unit="deg",
                check=_non_negative,
            ),
            Key(
                "orientation_margin_mm",
                5.0,
                "float",
                "see orientation_margin",
                unit="mm",
                check=_non_negative,
            ),
            Key(
                "height_from_head",
                True,
                "bool",
                "the first frame's height is measured to the top of the head, not to the top "
                "of the voxels, when voxels reach more than two voxels above the head (arms "
                "raised: without it a jumping jack's start gave a body 17 % too large)",
            ),
            # Session 12 (height): the Height node's neck and sole from the voxels' shape.
            Key(
                "height_neck",
                "cut",
                "str",
                "top of the Height node (height minus head): 'cut' (the head's labelled border "
                "with the body less a calibrated neck length, 0.0475 of the height) or 'width' "
                "(the base of the neck where the cross-section below the neck first reaches "
                "the head's: the shoulders; 3 mm above the true neck against the cut's 38-97, "
                "but with height_sole = 'foot' the studio run 17.7 -> 23.4, CMU jumps 23.4 -> "
                "26.0, turn 24.9 -> 21.9 mm, seeds 0-3: off, bench/README.md Session 12: height)",
                choices=("cut", "width"),
            ),
            Key(
                "height_sole",
                "lowest",
                "str",
                "bottom of the Height node: 'lowest' (the lowest voxel) or 'foot' (the lower of "
                "the labels' measured foot points, where the calf measurements end; a rolled "
                "stance foot puts the lowest voxel 26-53 mm under it)",
                choices=("lowest", "foot"),
            ),
            Key(
                "knee_min_bend",
                30.0,
                "float",
                "a knee measures the calf (from where the thigh's and the shank's axes meet) "
                "only when the axes are at least this far from parallel: nearer parallel the "
                "meeting point slides along the shank (CMU jumps from its real start, knees bent "
                "24 deg: calves 10-24 % long at 30 deg, right at 40; but 40 left the turn's "
                "calves to the proportions, knees 35.5 -> 38.7 mm: see calf_frames)",
                unit="deg",
                check=_non_negative,
            ),
            Key(
                "calf_frames",
                3,
                "int",
                "when the acquisition's calves came only from knees bent less than "
                "calf_frame_bend (or it measured none), the calves of the first tracked frames "
                "with knees bent that much replace them once there are this many values (both "
                "legs count) and refine the thigh and the calf (CMU jumps from its real start: "
                "seeds 0-3 knees 51.5 -> 35.7 mm); 0: off",
                check=_non_negative,
            ),
            Key(
                "calf_frame_bend",
                40.0,
                "float",
                "see calf_frames: the angle between the thigh's and the shank's axes that a "
                "knee needs for its calf to count",
                unit="deg",
                check=_non_negative,
            ),
            Key(
                "calf_overrun",
                50.0,
                "float",
                "a calf whose voxels reach farther than this beyond its foot point along the "
                "shank's axis is not measured (the axis left the calf through its side, the "
                "foot point is short); 0: no check",
                unit="mm",
                check=_non_negative,
            ),
            Key(
                "check_frames",
                10,
                "int",
                "after an acquisition, the body model is checked against the voxels over this "
                "many tracked frames (voxmocap.model_check: a limb part sticking out of the "
                "voxels means a wrong size); 0 turns the check off",
                check=_non_negative,
            ),
            Key(
                "check_outside",
                0.2,
                "float",
                "the model fails the check when a limb part's axis lies outside the voxels "
                "for more than this fraction of its length (median over check_frames)",
                check=lambda v: None if 0.0 < v < 1.0 else "must be between 0 and 1 (exclusive)",
            ),
            Key(
                "check_other_side",
                0.1,
                "float",
                "a limb part over check_outside fails the check only when the other side's part "
                "lies outside the voxels for more than this fraction too (the model has one "
                "length per left/right pair, so a wrong length shows on both sides; one limb "
                "lost by the tracking sticks out on its own: CMU jumps from its real start, "
                "seed 3, the right forearm lost in frames 7-17, 31 % outside, the left 4 %); "
                "0: one side is enough",
                check=lambda v: None if 0.0 <= v < 1.0 else "must be in [0, 1)",
            ),
            Key(
                "check_one_side",
                0.3,
                "float",
                "... or on its own (the other side's part inside) when it lies outside the "
                "voxels for more than this fraction in check_one_side_frames of the frames: "
                "a wrong length can hide on one side (an arm folded or against the body), a "
                "limb lost by the tracking comes and goes (fixed bodies tracked from the "
                "first frame, 15 sequences: the true bodies' worst one-sided part over 30 % in "
                "at most 7 of 10 frames; of 150 wrong bodies 3 more fail, 50 for 47: CMU jumps "
                "upper arms +80 mm, the left forearm over 30 % in 9 frames, the right's median "
                "2 %); 0: off (session 11's check; bench/README.md Session 12: modelcheck2)",
                check=lambda v: None if 0.0 <= v < 1.0 else "must be in [0, 1)",
            ),
            Key(
                "check_one_side_frames",
                0.9,
                "float",
                "the fraction of check_frames in which a part must lie outside by more than "
                "check_one_side to fail on its own (0.9: 9 of 10; 0.8 failed 2 more of the "
                "wrong bodies, but a true body's lost forearm was over 30 % in 7 of 10)",
                check=lambda v: None if 0.0 < v <= 1.0 else "must be in (0, 1]",
            ),
            Key(
                "check_action",
                "reacquire",
                "str",
                "what a failed check does: 'reacquire' (forget the body and acquire it again "
                "from the next frame, keeping the first acquisition's height measurements; once: "
                "a second failure is reported) or 'report' (keep the model); either way the "
                "frame's reason, body_model.json's model_check and the run summary say so",
                choices=("reacquire", "report"),
            ),
        ),
    ),
    "tracking": (
        "Track-loss detection and re-acquisition.",
        (
            Key(
                "relabel",
                0,
                "int",
                "after the filter's update the voxels are labeled again from the updated pose "
                "and the update is redone from the same prediction, this many times per frame "
                "(0: label once from the prediction, as in Sec. 6.2, and a second time only in "
                "a frame where the limb search replaced a limb; as accurate as 1 over seeds 0-3 "
                "since session 5, and 10-20 % faster)",
                check=_non_negative,
            ),
            Key(
                "relabel_distance",
                0.0,
                "float",
                "a relabeling pass is skipped in a frame where the limb search replaced no "
                "limb, the fit took every measured point and explains every limb "
                "(limb_search_residual), and every limb part of the fitted pose lies within "
                "this distance (at both ends) of the part as the labeling's chains were "
                "re-aimed at the voxels: the labels would hardly change (0: always relabel)",
                unit="mm",
                check=_non_negative,
            ),
            Key(
                "foot_from_shank",
                True,
                "bool",
                "measure each foot where the calf's axis (through two slices of its voxels) "
                "leaves the voxels, rather than at the calf voxels farthest from the knee: a "
                "foot at right angles to a calf kicked back tilted that axis (studio run, seeds "
                "0-3: feet 73 -> 47 mm, knee flexion 8.6 -> 4.9 degrees)",
            ),
            Key(
                "foot_under_ankle",
                True,
                "bool",
                "with foot_from_shank: a foot whose sole is level (the calf's lowest voxel layer "
                "long along the floor) is measured below the ankle (on the shank's axis at the "
                "anthropometric ankle height), not where the leaning shank's axis leaves the "
                "sole (seeds 0-3, feet: CMU walk 40.4 -> 39.4, jumps 38.0 -> 34.3, salsa "
                "38.7 -> 35.7 mm; studio motions within 0.4 mm)",
            ),
            Key(
                "thigh_from_joints",
                True,
                "bool",
                "the thigh's point is the midpoint of the measured hip and knee, not its voxels' "
                "centroid, which the thigh's taper and the hull at the crotch put 36-70 mm high "
                "(seeds 0-3, knees: walk 37 -> 31, turn 46 -> 41 mm; elbow flexion +0.3-0.5 "
                "degrees, bench/README.md)",
            ),
            Key(
                "lower_arm_axis",
                True,
                "bool",
                "the lower arm's point is the centroid of its axis from the elbow to the "
                "fingertips (each voxel-thick slice counts once), not its voxels' centroid, "
                "which the forearm's taper and the hull at the elbow put toward the elbow: the "
                "fit bent the elbows too far (seeds 0-3, elbow flexion: walk 5.0 -> 3.5, run "
                "5.6 -> 4.7, turn 5.1 -> 3.8, reach 4.7 -> 3.9 degrees; CMU salsa 16.6 -> 17.6)",
            ),
            Key(
                "shoulder_from_arm",
                False,
                "bool",
                "measure each shoulder at the proximal end of its upper arm's voxels (along "
                "their principal axis), not at the centroid of the arm's border with the "
                "torso, which runs down a hanging arm (55-70 mm low at the true pose)",
            ),
            Key(
                "neck_from_vertex",
                True,
                "bool",
                "in a frame whose prediction has an upper arm raised over 15 degrees beside the "
                "head, place the neck below the top of the head by the head's top-to-neck distance "
                "measured with the arms down, not at the head's border with the rest, and leave "
                "the torso voxels above it out of the torso's point: the hull fills between "
                "raised arms and the head and the whole body was fitted 25-80 mm high (seeds 0-3, "
                "jumping jack: MPJPE 39.9 -> 35.2, elbows 41.2 -> 39.5, knees 39.5 -> 33.0, hands "
                "88.0 -> 80.9 mm; CMU walk 41.1 -> 41.5; the other motions the same)",
            ),
            Key(
                "thigh_radius_add",
                20.0,
                "float",
                "lower-arm voxels nearer to a thigh's surface widened by this than to their own "
                "forearm's (widened as much for the torso) are the thigh's: a forearm hanging "
                "beside the thigh took the thigh's hull (0: off)",
                unit="mm",
                check=_non_negative,
            ),
            Key(
                "arm_head_margin",
                25.0,
                "float",
                "the head competes with the upper arms in the tracking's labeling as the sphere "
                "of the head's radius plus this around the head crust's centre: a voxel of an "
                "upper arm raised to the head's side of its shoulder, outside the arm's surface "
                "and nearer that sphere, is left unlabeled (the "
                "hull between an arm raised beside the head and the head pulled the arm's "
                "re-aiming and its elbow; jumping jack seed 3: elbows measured 150-240 mm off). "
                "Negative: off",
                unit="mm",
            ),
            Key(
                "recenter_distance",
                150.0,
                "float",
                "when the labeling finds the torso farther than this from the prediction (no "
                "motion estimate yet just after an acquisition, or one that lags a runner), "
                "the prediction is moved there before the fit (0: never)",
                unit="mm",
                check=_non_negative,
            ),
            Key(
                "max_torso_tilt",
                60.0,
                "float",
                "a tracked frame whose fitted torso axis leans more than this from the world's "
                "up (z) is localised again (Sec. 7.1) with the learned body; the studio's and "
                "the CMU clips' torsos lean at most 35 deg (0: off)",
                unit="deg",
                check=_non_negative,
            ),
            Key(
                "max_torso_turn",
                90.0,
                "float",
                "the same for a fitted torso turned more than this from the last tracked "
                "frame's (true torsos turn at most 31 deg a frame at 10 Hz; 0: off)",
                unit="deg",
                check=_non_negative,
            ),
            Key(
                "handover_straight_legs",
                True,
                "bool",
                "the first tracked frame after an acquisition that fell behind the person (the "
                "labeled torso farther than recenter_distance from the handed-over pose): the "
                "legs are predicted hanging straight and the frame labeled again (the handed-"
                "over legs of a runner were swapped and folded)",
            ),
            Key(
                "recenter_relabel",
                True,
                "bool",
                "when the labeled torso is far from the prediction and turned more than 45 deg "
                "against it (re-centring refused), label the frame again from the prediction "
                "moved to the labeled torso and re-centre on that labeling's torso if it stands "
                "as the prediction does (a head search that started too far behind a runner)",
            ),
            Key(
                "head_prior_above",
                0.0,
                "float",
                "the head search near the predicted head prefers candidates near it; the part "
                "of a candidate's distance that lies above the prediction along the predicted "
                "torso axis counts this many times (1: all directions alike)",
                check=_fraction,
            ),
            Key(
                "head_top_margin",
                0.0,
                "float",
                "of the head candidates whose score (with the prior) is within this of the best, "
                "the highest along the predicted torso axis is the head (0: the best; 0.1 "
                "over seeds 0-3: jumping jack 41.5 -> 41.6 mm, better on seed 0, worse on 3)",
                check=_non_negative,
            ),
            Key(
                "head_top_margin_raised",
                0.1,
                "float",
                "tracking.head_top_margin in frames whose prediction has an upper arm raised "
                "beside the head (over 15 degrees above the horizontal, within 30 degrees of "
                "the frontal plane, as tracking.neck_from_vertex): the shoulder beside a raised "
                "arm scored like the head below a prediction that lagged the jump (jumping jack "
                "seeds 0/1 frames 31-33/27-28; 0: head_top_margin in every frame). Seeds 0-3, "
                "0 -> 0.1: jumping jack MPJPE 32.4 -> 30.6, elbows 38.3 -> 34.8, hands 60.8 -> "
                "55.7 mm; CMU salsa, CMU jumps, CMU walk, walk, run, squat, turn, reach the same "
                "per seed (salsa's seed 0 frame 39 left hand, 438 mm off, is main's too); after "
                "main 72f1278: jumping jack 30.2 -> 28.3, elbows 34.3 -> 30.7, hands 51.6 -> "
                "46.5, the other eight the same per seed; main de804d0 31.1 -> 28.6; with "
                "acquisition.track_arm_frames 20 (the arms right) 33.4 -> 28.0 (seed 1 52.8 -> "
                "37.1: a raised arm's crust above the head taken in frame 38)",
                check=_non_negative,
            ),
            Key(
                "head_top_arm_distance",
                0.0,
                "float",
                "with a head_top_margin in force, a head candidate whose centre is within this "
                "of a predicted forearm (elbow to fingertips) is not taken as the highest unless "
                "it also scored best: a hand raised over the head has a head-sized crust (0: "
                "off). Seeds 0-3 with 100: jumping jack MPJPE 30.6 -> "
                "30.7 (elbows 34.8 -> 35.3, hands 55.7 -> 55.1 mm; its head crust lay 130 mm "
                "from the predicted forearm), CMU salsa the same: off",
                unit="mm",
                check=_non_negative,
            ),
            Key(
                "head_top_upper_arm_distance",
                100.0,
                "float",
                "with a head_top_margin in force, a head candidate whose centre is within this "
                "of a predicted upper arm (shoulder to elbow) is not taken as the highest "
                "unless it also scored best: at the top of a jumping jack the crust on an "
                "upper arm raised beside the head is as high as the head's (seed 1 frames "
                "15/27/38: those crusts 7-71 mm from the predicted upper arm, the head's "
                "135-180 mm). Seeds 0-3, 0 -> 100: jumping jack MPJPE 28.6 -> 27.6 (seed 1 "
                "37.4 -> 33.5), elbows 31.2 -> 30.4, hands 47.7 -> 43.6 mm, elbow flexion "
                "6.0 -> 5.6 deg; the other eight motions the same per seed; with "
                "acquisition.track_arm_frames 20 the jumping jack 28.0 -> 25.6 (0: off)",
                unit="mm",
                check=_non_negative,
            ),
            Key(
                "limb_search",
                True,
                "bool",
                "search the voxels for a limb the fit does not explain (voxmocap.limb_search) "
                "before the first relabeling pass (with relabel = 0, the default, it brings "
                "one pass along in the frames where it replaced a limb)",
            ),
            Key(
                "limb_search_residual",
                50.0,
                "float",
                "a limb is searched for when its points' mean distance from the fitted model "
                "exceeds this, or its elbow/knee or end point is missing",
                unit="mm",
                check=_positive,
            ),
            Key(
                "arm_search_score",
                120.0,
                "float",
                "an arm is searched for also when its fitted configuration scores below this "
                "(voxels, the limb search's score): an arm the fit explains but that runs "
                "through the torso or empty space (a wrong arm the labeling keeps confirming); "
                "-1000: never",
            ),
            Key(
                "arm_search_margin",
                60.0,
                "float",
                "an arm searched for only for its score (its points fitted well) is replaced "
                "when the found configuration scores higher by this many voxels: the "
                "measurements agree with it, the voxels must clearly not",
                check=_non_negative,
            ),
            Key(
                "limb_search_margin",
                20.0,
                "float",
                "the found configuration replaces the limb's when its score (voxels explained "
                "minus voxel volume of its axis in empty space or in the torso) is higher by "
                "this many voxels",
                check=_non_negative,
            ),
            Key(
                "limb_search_keep_start",
                True,
                "bool",
                "the limb search also tries the lower part's angles under the fitted upper "
                "part's direction (an arm whose elbow is right and forearm wrong: CMU walk and "
                "salsa, hand 400-700 mm off)",
            ),
            Key(
                "arm_search_torso_shrink",
                0.6,
                "float",
                "the limb search's torso obstacle for an arm: its ellipse as this fraction of "
                "the torso's half width and depth (0.8 before: the CMU clips' forearms pass "
                "through the torso's front, 0.5 of its ellipse, and lost to wrong ones)",
                check=_positive,
            ),
            Key(
                "arm_search_forearms_cross",
                True,
                "bool",
                "the limb search lets an arm's parts cross the other forearm (neither an "
                "obstacle nor keeping its voxels from this arm): arms crossed in front (CMU "
                "salsa: the left forearm held half the right one's voxels)",
            ),
            Key(
                "arm_search_limb_margin",
                1.0,
                "float",
                "for the limb search of an arm, voxels within this many voxel edges outside "
                "another limb's radius (its hull excess) are that limb's, not evidence for the "
                "arm (a forearm hanging along the thigh's hull outscored the true one)",
                check=_non_negative,
            ),
            Key(
                "arm_search_torso_extend",
                150.0,
                "float",
                "for the limb search of an arm, the torso reaches this far below its bottom "
                "(along its axis): the hull fills the crotch between the thighs' tops, which "
                "no part explains, and a forearm through it outscored the true one in front "
                "of the body (seeds 0-3, hands with 0 / 150: CMU walk 98.9 / 81.5, jumps "
                "79.1 / 69.6, salsa 81.7 / 78.6 mm; walk, turn, reach, jumping jack the same)",
                unit="mm",
                check=_non_negative,
            ),
            Key(
                "arm_search_torso_margin",
                1.0,
                "float",
                "for the limb search of an arm, voxels within this many voxel edges outside "
                "the torso's ellipse are the torso's (its hull excess), not evidence for the "
                "arm: the CMU clips' hull lies up to two voxels outside the chest and back, and "
                "a wrong forearm laid along it outscored the true one. Seeds 0-3, hands with 1 "
                "/ 2 on main 6695d8e: CMU walk 96.4 / 83.1, salsa 60.7 / 58.8, jumps 68.6 / "
                "73.0 mm (47.7 / 41.7 without seed 3's frames 5-14, whose body model fails its "
                "check), the procedural motions the same or better; on main cee3b42: CMU walk "
                "88.3 / 77.6, salsa 65.6 / 67.7 (elbows 40.7 / 47.4), jumps 67.7 / 76.2 mm: "
                "left at 1",
                check=_non_negative,
            ),
            Key(
                "arm_search_torso_empty",
                0.5,
                "float",
                "for the limb search of an arm, how much an axis sample of the forearm whose only"
                " voxels nearby are the torso's hull (those tracking.arm_search_torso_margin "
                "leaves to the torso) counts as empty (0: not at all, 1: as an empty one): a "
                "forearm laid across the chest had no empty samples and outscored the true one "
                "raised in front, whose thin hand the carving had partly lost (CMU walk frames "
                "28-30). Seeds 0-3 on main 72f1278, hands with 0 / 0.5: CMU walk 91.3 / 77.3, "
                "salsa 63.7 / 62.5, jumps 65.5 / 45.5, but jumping jack 51.6 / 57.0 mm (seed 0 "
                "frames 33-34: the best arm found fails arm_search_lower_support); elbows CMU "
                "walk 45.9 / 44.8, salsa 40.0 / 38.4; the procedural motions the same; 1 (before "
                "arm_search_lower_support): CMU walk 74.0 but salsa 72.5",
                check=_non_negative,
            ),
            Key(
                "arm_search_hand_empty",
                1.0,
                "float",
                "for the limb search of an arm, how much an empty axis sample on the hand (the "
                "forearm's last 0.4 to the fingertips) counts against one on the forearm (1: the "
                "same): the hand is thinner than the model's forearm and bent at the wrist, and "
                "the carving loses it first. Meant for CMU walk frames 28-29 (the true arm raised "
                "in front scores below one laid across the chest); seeds 0-3 with 0.5: CMU walk "
                "hands 68.1 -> 71.3 mm (frame 28 still wrong in every seed: seed 0's true "
                "forearm has 0.13-0.24 of its volume in voxels in frames 28-29, below "
                "arm_search_lower_support): 1",
                check=_non_negative,
            ),
            Key(
                "arm_trigger_torso_margin",
                1.0,
                "float",
                "the hull margin (voxel edges, as tracking.arm_search_torso_margin) of the "
                "arm's score that decides whether it is searched for (arm_search_score) and "
                "whether it is lost (arm_lost_score), the margin those thresholds were set "
                "with: with arm_search_torso_margin and this at 2 the procedural walk searched 70 "
                "arms in 60 frames, not 29 (seeds 0-3 the same but CMU salsa hands 57.6, not "
                "58.8 mm, main 6695d8e)",
                check=_non_negative,
            ),
            Key(
                "arm_search_stay_weight",
                30.0,
                "float",
                "score an arm found by the limb search loses per radian of its angles away "
                "from the fitted ones (seeds 0-3 hands with 10 / 30: CMU walk 100 / 109, "
                "jumps 119 / 99, salsa 61 / 61, jumping jack 54 / 46 mm)",
                check=_non_negative,
            ),
            Key(
                "arm_jump_weight",
                0.5,
                "float",
                "an arm the limb search found must gain this many voxels of score more per mm "
                "that its elbow or hand lies beyond tracking.arm_jump_allow of both its "
                "predicted and its measured place (0: none): the voxels alone can prefer a "
                "wrong forearm far away",
                check=_non_negative,
            ),
            Key(
                "arm_jump_allow",
                200.0,
                "float",
                "distance an arm's elbow or hand may lie from its predicted (or measured) "
                "place before tracking.arm_jump_weight counts, plus tracking.arm_jump_speed "
                "times the point's predicted motion since the last frame",
                unit="mm",
                check=_non_negative,
            ),
            Key(
                "arm_jump_speed",
                1.0,
                "float",
                "the allowance of tracking.arm_jump_allow grows by this times the point's "
                "predicted motion since the last frame (a fast arm may land farther)",
                check=_non_negative,
            ),
            Key(
                "arm_jump_earlier",
                True,
                "bool",
                "tracking.arm_jump_weight also measures from where the arm was the frame before "
                "the last (its angles then, on the predicted torso; the allowance with two "
                "frames' arm_jump_speed motion): the last frame's arm can "
                "be the wrong one (CMU walk frame 28, a forearm swung up in front read across "
                "the chest; frame 29 the search found it again, 64-84 mm off, and the penalty "
                "kept the wrong one)",
            ),
            Key(
                "arm_lost_score",
                60.0,
                "float",
                "an arm whose fitted configuration scored below this (voxels, the limb "
                "search's score) in tracking.arm_lost_frames frames in a row is lost: it is "
                "also searched for ignoring where it was (no arm_search_stay_weight; CMU "
                "jumps: the true arm 600 mm away outscored the one found near the fitted one), "
                "see arm_lost_accept (seeds 0-3, hands with -1000 / 60: CMU walk 81.5 / 78.6, "
                "jumps 69.6 / 66.6, salsa 78.6 / 64.8 mm, salsa elbows 36.7 / 38.6; walk, "
                "turn, reach, run, squat, jumping jack the same); -1000: never",
            ),
            Key(
                "arm_lost_frames",
                2,
                "int",
                "see tracking.arm_lost_score",
                check=_positive,
            ),
            Key(
                "arm_lost_drop",
                0.0,
                "float",
                "an arm whose fitted configuration scored at least tracking.arm_search_score "
                "the frame before and now scores below tracking.arm_lost_score, by this many "
                "voxels less, is lost at once (not after arm_lost_frames). Seeds 0-3 with 120: "
                "CMU walk MPJPE 34.5 -> 34.6, hands 61.8 -> 61.6 (seed 2 frame 29's right hand "
                "391 -> 81 mm, its left 54 -> 267 at frame 23), salsa 29.2 -> 29.3, hands "
                "46.7 -> 47.3; jumping jack and seeds 4-5 the same. 0: off",
                check=_non_negative,
            ),
            Key(
                "arm_lost_grid",
                13,
                "int",
                "steps per angle of the search of a lost arm (tracking.arm_lost_score; the "
                "search's grid is 13; seeds 0-3 with 19: jumping jack hands 55.2 -> 53.1 mm, "
                "CMU salsa elbows 38.6 -> 40.8, CMU walk hands 78.6 -> 79.5)",
                check=_positive,
            ),
            Key(
                "arm_lost_accept",
                100.0,
                "float",
                "the arm the search of a lost arm (tracking.arm_lost_score) found ignoring "
                "where it was is taken when it scores at least this (voxels) and by "
                "limb_search_margin more than the one found near the fitted arm; either found "
                "arm scoring at least this pays no arm_jump_weight (the CMU walk's true arms "
                "against the body score below 0 too: a free search alone preferred wrong ones)",
            ),
            Key(
                "arm_lost_near",
                True,
                "bool",
                "the arm the search of a lost arm found ignoring where it was is also taken "
                "below tracking.arm_lost_accept when it pays no arm_jump_weight (it lies where "
                "the arm was predicted, measured or, with arm_jump_earlier, a frame before) "
                "and scores limb_search_margin more than the one found near the fitted arm "
                "(CMU walk frame 29: the true arm found again 64 mm off, scoring 61)",
            ),
            Key(
                "arm_search_lower_support",
                0.25,
                "float",
                "an arm the limb search found replaces the fitted one only when the voxels that "
                "its forearm alone explains (not the torso, head, other limbs or its own upper "
                "arm) fill at least this fraction of the forearm's volume "
                "(voxmocap.limb_search.lower_part_support): a forearm the carving lost was "
                "folded over the chest's hull instead (supports 0.05-0.09; taken arms 0.15-0.85). "
                "Seeds 0-3, jumping jack MPJPE / hands with 0 / 0.15 / 0.2 / 0.25 / 0.3: 35.2 / "
                "80.9, 34.3 / 69.5, 32.6 / 59.6, 32.4 / 60.8, 40.4 / 85.9 mm; with 0.25 CMU walk "
                "hands 88.9 -> 83.8, the other seven motions the same (0.2: CMU salsa elbows "
                "40.7 -> 41.6). 0: no such check",
                check=_non_negative,
            ),
            Key(
                "arm_search_weak_support",
                0.0,
                "float",
                "an arm the limb search found whose forearm support is below "
                "tracking.arm_search_lower_support is still taken when it is at least this and "
                "the fitted arm's forearm has at most half of it (CMU walk: a thin forearm "
                "hanging by the thigh or raised in front, 0.12-0.2, against a fitted one through "
                "the hip or chest, 0-0.05). Seeds 0-3 with 0.1 (and arm_jump_earlier, "
                "arm_lost_near on): CMU walk MPJPE 35.8, hands 63.9 mm (main 36.2, 67.2), but "
                "jumping jack 24.5 -> 24.7, elbows 24.5 -> 25.7 mm, "
                "elbow flexion 4.8 -> 5.5 deg (a forearm folded over the chest taken again; "
                "without the half: 25.4, 6.8 deg; 0.15 without it: 24.8, 5.5 deg). 0: off",
                check=_non_negative,
            ),
            Key(
                "arm_jump_stay",
                100.0,
                "float",
                "when the arm the limb search found pays a jump penalty "
                "(tracking.arm_jump_weight), the arm is searched for again from its predicted "
                "angles with this stay weight "
                "(score per radian away from them), and that arm taken when it scores more, "
                "each less its jump penalty (Tracker._search_near_prediction; 0: off). The "
                "grid search's best is the voxels' alone: CMU salsa seed 5 frame 36, a lost "
                "arm found 491 mm off scoring 190 (penalty 69, forgiven above arm_lost_accept), "
                "the true one 143; from the prediction with 100: 139, 49 mm off. Seeds 0-3 with "
                "0 / 100: CMU salsa hands 51.2 / 48.2 mm, MPJPE 29.9 / 29.5; CMU walk hands "
                "65.8 / 65.0 (seeds 4-5 identical); salsa seeds 4-5 hands 60.9 / 55.0; but "
                "jumping jack seed 2 MPJPE 19.9 / 22.3, elbow flexion 4.8 / 5.4 deg over the "
                "seeds (frames 6-7: the right arm's prediction 970 mm off, searched near it). "
                "Only with the arm found near scoring arm_lost_accept: salsa hands 49.6, CMU "
                "walk 36.1 (hands 66.4, seed 2 worse); only for a lost arm: salsa hands 51.1, "
                "the jumping jack as with 100. With tracking.arm_jump_stay_score (60) the "
                "jumping jack is main's; see there",
                check=_non_negative,
            ),
            Key(
                "arm_jump_stay_volume",
                937.5,
                "float",
                "the arm tracking.arm_jump_stay found near the prediction is taken only when it "
                "scores at least this volume against the voxels (the score counts voxels, "
                "less its empty samples' voxel volumes: the threshold is this over "
                "carve.voxel_size^3, the same for every voxel size; 937.5 = 60 voxels of 25 mm; "
                "session 11's arm_jump_stay_score 60, modelcheck2). The prediction can be the "
                "wrong place: jumping jack seed 2 frames 6-7, the right arm predicted 970 mm "
                "off, the arm near it scoring 30 and 44 voxels against the true one's 100 and "
                "150. Seeds 0-3, arm_jump_stay 100 with no guard / 60 voxels: jumping jack "
                "MPJPE 25.2 / 24.0 (main 24.0), hands 35.8 / 29.7, elbow flexion 5.3 / 4.4 deg; "
                "CMU salsa hands 46.7 / 46.8 (main 50.1); 40 voxels measured as 60)",
                unit="cm^3",
            ),
            Key(
                "arm_search_support_misses",
                1,
                "int",
                "the forearm support of an arm the limb search found "
                "(tracking.arm_search_lower_support, arm_search_weak_support) is counted in a "
                "second carve of the frame, made only then, in which a sample off this many "
                "more cameras' silhouettes than carve.max_misses allows still counts as inside: "
                "calibration error and a 1-pixel erosion carve a thin forearm or hand away at "
                "25 mm (CMU walk: true forearms with 0.02-0.2 of their volume in voxels of "
                "their own have 0.2-0.45 in that carve; found arms 40-200 mm closer to the "
                "truth were refused). The search and its scores keep the frame's voxels (the "
                "looser carve's ghosts drew arms 300-700 mm off). 0: the frame's voxels",
                check=_non_negative,
            ),
            Key(
                "arm_search_support_near",
                120.0,
                "float",
                "tracking.arm_search_support_misses counts only for a found arm whose elbow "
                "and hand lie together at most this far beyond the allowances of "
                "tracking.arm_jump_weight (the mm it pays for; no limit in a frame without a "
                "jump penalty); a farther one's support is counted in the frame's voxels. The "
                "looser carve's fattened chest gave a forearm folded across it (studio "
                "jumping jack seed 3 frames 11 and 35: hand 830-920 mm off, 300 and 520 mm "
                "beyond) 0.6-0.8 of its volume, against 0.08-0.19 in the frame's voxels "
                "(with arm_search_support_below at 0, 60-250 mm the same there; no limit: "
                "its unsmoothed hands 32 -> 89 mm)",
                unit="mm",
                check=_non_negative,
            ),
            Key(
                "arm_search_support_below",
                0.0,
                "float",
                "tracking.arm_search_support_misses counts only for a found arm whose hand "
                "lies more than this below its shoulder along the torso's axis (0: below the "
                "shoulder). Raised over the head the looser carve gave the studio jumping "
                "jack's arms 0.4-0.56 where the frame's voxels had 0.12-0.23, and its found "
                "arms were no better: seeds 0-3 elbow flexion 4.8 -> 5.4 deg counting every "
                "arm there, 4.8 with this (CMU walk hands 61.3 / 62.3 mm); the CMU walk's thin "
                "forearms hang. Seeds 0-3 with the three keys' defaults against "
                "arm_search_support_misses 0: CMU walk MPJPE 36.0 -> 35.4, hands 65.8 -> 62.3 "
                "mm; jumping jack 24.5 -> 24.0, hands 31.7 -> 28.2; salsa 30.2 -> 30.1; CMU "
                "jumps 25.3 -> 25.2; the other five the same (bench/README.md, Session 11: "
                "cmuwalk3)",
                unit="mm",
            ),
            Key(
                "arm_swap_distance",
                100.0,
                "float",
                "when the limb search moved an arm so that its hand lies within this of the "
                "other hand while the labeling measured the moved hand at least this far from "
                "it, the other arm is searched for again, anywhere, with the moved forearm as "
                "an obstacle keeping its voxels, and replaced by an arm whose hand lies within "
                "this of that measured hand (Tracker._untangle_arms; 0: off): the crossed "
                "hands of CMU salsa part (frames 17-18), the labeling measures each hand "
                "where the other is and one arm lies along the other's forearm. Seeds 0-3, "
                "0 / 100: CMU salsa hands 62.5 / 59.5 mm (knees 35.1 / 34.3, knee flexion "
                "4.8 / 5.0 deg), the other eight motions identical",
                unit="mm",
                check=_non_negative,
            ),
            Key(
                "arm_swap_margin",
                20.0,
                "float",
                "the other arm of tracking.arm_swap_distance is replaced when the arm found "
                "scores at least this many voxels higher, forearms not sharing voxels",
                check=_non_negative,
            ),
            Key(
                "arm_swap_support",
                0.1,
                "float",
                "... and its forearm alone explains voxels filling at least this fraction of "
                "its volume (as tracking.arm_search_lower_support: a forearm the carving lost, "
                "folded over the chest, had 0.05-0.09; the true one along the torso's front "
                "0.14-0.21)",
                check=_non_negative,
            ),
            Key(
                "arm_swap_moved",
                True,
                "bool",
                "with tracking.arm_swap_distance, the other reading of the hands the search put "
                "together is tried too: the other arm right, the moved one searched for again "
                "anywhere beside it (forearms keeping their voxels); taken when both arms "
                "score tracking.arm_swap_margin higher together than the searched state and "
                "than the other arm untangled, its hand ends arm_swap_distance from the other "
                "one's and its forearm has arm_swap_support (Tracker._untangle_moved). CMU salsa "
                "frame 17 (seeds 2, 3): the search moved the right arm onto the left hand, and "
                "the left arm, untangled from it, went to the right hand's place",
            ),
            Key(
                "arm_swap_reach",
                250.0,
                "float",
                "the moved arm of tracking.arm_swap_moved is taken only with its hand within "
                "this of its predicted or measured place: searched for anywhere, forearms "
                "430-550 mm off scored 80-120 voxels higher (CMU salsa seed 1 frames 25, 36); "
                "the true one of frame 17 lay 140 mm from the measured hand",
                unit="mm",
                check=_non_negative,
            ),
            Key(
                "arm_clasp_distance",
                170.0,
                "float",
                "hands held together: with the fingertips within this of each other in the "
                "prediction and in the last tracked pose, neither moved a quarter of this "
                "since, both above the hips, the labeling keeps both lower arms in their "
                "predicted directions "
                "(LabelingParams.hold_lower_arms) and an arm search that parts the hands is "
                "not taken (Tracker._clasped; 0: off). The clasped hands' hull merges, and a "
                "forearm re-aimed at the centroid of its voxels turned 80-130 mm toward the "
                "other hand (CMU salsa frames 4-16, even from the true pose). Seeds 0-3, "
                "0 / 170 / 200: CMU salsa hands 58.3 / 54.2 / 56.9 mm, elbow flexion 5.6 / "
                "4.9 / 4.9 deg; the other eight motions identical with 170",
                unit="mm",
                check=_non_negative,
            ),
            Key(
                "arm_clasp_toward",
                False,
                "bool",
                "with tracking.arm_clasp_distance, a lower arm is held in a labeling re-aiming "
                "pass only when the re-aiming would bring its fingertips nearer the other "
                "lower arm's (the one the clasped hands' merged hull drags); the other is "
                "re-aimed as usual (LabelingParams.hold_toward; off: both held). Holding both, "
                "the left forearm held where the prediction had it took 20-38 torso voxels "
                "(CMU salsa frames 4-16) and the right one stayed with the left hand as the "
                "hands parted (frame 17)",
            ),
            Key(
                "arm_keep_distance",
                0.0,
                "float",
                "after the labeling pass and fit that follow a limb search, an arm the search "
                "replaced whose hand the fit moved more than this from the found one, onto a "
                "configuration scoring tracking.arm_keep_margin less against the voxels, gets "
                "the found angles back (Tracker._keep_searched_arms; 0: off): the labels from "
                "the found arm can measure its hand on another part (CMU salsa and jumps: 19 "
                "of 121 searched arms went from within 80 mm of the true hand to 100-260 mm "
                "off, each scoring 20-130 voxels below the found one). Seeds 0-3, hands with 0 "
                "/ 50: CMU salsa 59.5 / 55.7, jumps 45.5 / 42.3, but CMU walk 77.3 / 80.4 mm "
                "(its arms against the body score higher where they are wrong): off",
                unit="mm",
                check=_non_negative,
            ),
            Key(
                "arm_keep_margin",
                20.0,
                "float",
                "see tracking.arm_keep_distance (voxels of the limb search's score)",
                check=_non_negative,
            ),
            Key(
                "limb_search_sigma",
                0.3,
                "float",
                "standard deviation of a searched limb's angles in the prediction",
                unit="rad",
                check=_positive,
            ),
            Key(
                "min_voxels",
                60,
                "int",
                "a frame with fewer voxels has nobody in the volume",
                check=_non_negative,
            ),
            Key(
                "min_valid_points",
                10,
                "int",
                "a frame with fewer valid measured points (of the 23 of Table 2) is a bad frame",
                check=_non_negative,
            ),
            Key(
                "max_fit_error",
                150.0,
                "float",
                "mean distance between the measured points and the fitted model above which a "
                "frame is a bad frame",
                unit="mm",
                check=_positive,
            ),
            Key(
                "max_bad_frames",
                5,
                "int",
                "this many bad frames in a row declare the track lost; the next frame re-acquires "
                "the pose, keeping the body dimensions already learned",
                check=_positive,
            ),
        ),
    ),
    "smooth": (
        "Offline smoothing of a batch run (voxmocap run, demo; voxmocap.smooth): a Rauch-Tung-"
        "Striebel smoother over the EKF's stored priors and posteriors, each tracked segment on "
        "its own (acquisition, lost and flagged frames and restarts end a segment). On: "
        "poses.csv, joint_angles.csv, joints.csv and motion.bvh hold the smoothed poses and "
        "poses_filtered.csv, joint_angles_filtered.csv, joints_filtered.csv the filter's; the "
        "streaming Tracker is not affected.",
        (
            Key("enabled", True, "bool", "smooth the poses of a run"),
            Key(
                "model",
                "random_walk",
                "str",
                "the smoother's motion model: random_walk (the filter's identity transition) or "
                "constant_velocity (white acceleration noise)",
                choices=("random_walk", "constant_velocity"),
            ),
            Key(
                "noise",
                "data",
                "str",
                "its process noise per frame and parameter: data (each segment's own filtered "
                "poses: the RMS of their frame-to-frame changes, of the second differences for "
                "constant_velocity), filter (filter.process_noise_*) or local_level "
                "(random_walk only: data less the jitter, Var + 2 Cov of the changes)",
                choices=("data", "filter", "local_level"),
            ),
            Key(
                "noise_scale",
                1.3,
                "float",
                "factor on that noise; smaller: smoother (seeds 0-3 of the nine accuracy "
                "motions: 1.5 and 2 better than the filter on every measure, 1 not; 1.3 with "
                "outlier 5.5 and twist_hold 35 against 1.5 / 0 / 25: precision lower on all "
                "nine, jumping jack 4.28 -> 3.99 deg (seeds 4-5 4.17 -> 3.94, colour 3.78 -> "
                "3.68), the turn's knee flexion 2.34 -> 2.43 deg; bench/README.md Session 11: "
                "smooth11)",
                check=_positive,
            ),
            Key(
                "outlier",
                5.5,
                "float",
                "0 (off) or the threshold k of the smoother's outlier test: a limb's evidence "
                "in a frame that disagrees with the rest of its segment more than k^2 times "
                "the segment's median gets the weight (k^2 / that ratio)^2 (3 costs the "
                "reach's hands 2 mm, bench/README.md Session 10: jjprec; 5 and below cost them "
                "0.7-1.4 mm, 6 and above leave them; 5.5 with noise_scale 1.3, Session 11: "
                "smooth11)",
                check=_non_negative,
            ),
            Key(
                "twist_hold",
                35.0,
                "float",
                "0 (off) or an elbow flexion: from one frame to the next where an arm's elbow "
                "(smoothed) is bent less than this in both and its shoulder flexion within "
                "twist_hold_flexion of zero, its upper-arm twist (θ7 / θ8, unobservable with the "
                "elbow straight) keeps twist_hold_factor of its process noise. Seeds 0-3 with "
                "filter.twist_hold 25, 0 -> 25: jumping jack precision 4.45 -> 4.27 deg, the "
                "other eight within 0.1 mm; 40: 4.21 deg but the turn's hands 25.4 -> 25.6 mm; 35 "
                "with noise_scale 1.3 and outlier 5.5 (Session 11: smooth11)",
                unit="deg",
                check=_non_negative,
            ),
            Key(
                "twist_hold_factor",
                0.1,
                "float",
                "the factor on a held twist's process noise (0: not allowed to change; 0.05 "
                "and 0.1 the same to 0.01 deg)",
                check=_fraction,
            ),
            Key(
                "twist_hold_flexion",
                45.0,
                "float",
                "see smooth.twist_hold (at ±90°, the arm pointing forward, the twist and the "
                "abduction turn the arm about the same axis: held anywhere, the squat's hands "
                "18.8 -> 22.2 mm); 90: anywhere",
                unit="deg",
                check=_right_angle,
            ),
        ),
    ),
    "wrist": (
        "The wrists measured from the voxels (beyond the paper, voxmocap.wrist): after a frame "
        "is tracked and labeled, a two-segment chain (forearm, hand) hung from the tracked "
        "elbow is fitted to each lower arm's voxels; the wrist goes to OUT/wrists.csv (the "
        "columns of groundtruth/wrists.csv), what was used to OUT/wrist_fit.csv. The model, "
        "poses.csv and joints.csv are not affected; voxmocap evaluate scores the run's own "
        "wrists when the file exists.",
        (
            Key(
                "enabled",
                True,
                "bool",
                "measure the wrists and write wrists.csv, wrist_fit.csv (CMU walk seeds 0-3: "
                "wrists 62.8 -> 47.7 mm, elbow flexion 9.0 -> 7.9 deg; bench/README.md "
                "Session 12: wristfit)",
            ),
            Key(
                "forearm_fraction",
                0.146 / (0.146 + 0.108),
                "float",
                "the forearm's length (elbow to wrist) as a fraction of the model's lower arm "
                "(elbow to fingertips): anthropometric, as voxmocap.evaluate.WRIST_FRACTION",
                check=_fraction,
            ),
            Key(
                "min_evidence",
                0.3,
                "float",
                "a forearm with fewer of its voxels than this fraction of a full forearm's is "
                "too thin to measure: the wrist on the model's straight lower arm (source thin)",
                check=_non_negative,
            ),
            Key(
                "min_bend",
                15.0,
                "float",
                "the measured wrist is used only where the hand bends at least this much from "
                "the measured forearm; else the wrist on the model's straight lower arm (source "
                "straight)",
                unit="deg",
                check=_non_negative,
            ),
            Key(
                "min_gain",
                0.1,
                "float",
                "... and only where the chain (forearm, hand) has this fraction more of the lower "
                "arm's voxels within a radius and half a voxel of it than the model's straight "
                "lower arm: a bend measured from stray voxels keeps the model (source straight; "
                "CMU salsa seed 0: wrists 35.4 -> 32.4 mm, the rule 32.6; 0 = off)",
                check=_non_negative,
            ),
            Key(
                "cone",
                40.0,
                "float",
                "the measured forearm turns at most this far from the model's lower arm",
                unit="deg",
                check=_positive,
            ),
            Key(
                "iterations",
                3,
                "int",
                "forearm line fits, each on the voxels about the last one's axis",
                check=_positive,
            ),
        ),
    ),
    "output": (
        "What a run writes besides poses.csv, joints.csv, joint_angles.csv, body_model.json.",
        (
            Key("bvh", True, "bool", "write motion.bvh"),
            Key(
                "bvh_scale",
                1.0,
                "float",
                "BVH length unit per millimetre (0.1 for centimetres, 0.001 for metres)",
                check=_positive,
            ),
            Key("plots", True, "bool", "write plots/ (joint angles, torso path, timings)"),
            Key("overlay", True, "bool", "write the model drawn over one camera's images"),
            Key(
                "overlay_camera",
                "",
                "str",
                "camera for the overlay, by name; empty: the first camera",
            ),
            Key(
                "overlay_format",
                "png",
                "str",
                "overlay as an image sequence (png) or one video (mp4)",
                choices=("png", "mp4"),
            ),
            Key(
                "overlay_max_frames",
                300,
                "int",
                "at most this many overlay frames, evenly spaced (0: every frame)",
                check=_non_negative,
            ),
            Key("voxels", False, "bool", "also write voxels/<frame>.npz for every frame"),
            Key(
                "rerun",
                False,
                "bool",
                "write recording.rrd: a Rerun recording of the voxels coloured by body-part "
                "label, the fitted model, the status and the cameras, per frame (needs "
                "rerun-sdk: pip install 'voxmocap[viz]')",
            ),
        ),
    ),
    "runtime": (
        "Resources.",
        (
            Key(
                "threads",
                0,
                "int",
                "OpenMP threads for the C++ stages (0: all cores)",
                check=_non_negative,
            ),
        ),
    ),
}


class Section(Mapping):
    """The keys of one section, read-only, by item (``s["iterations"]``) or attribute."""

    def __init__(self, name: str, values: dict[str, Any]):
        self._name = name
        self._values = dict(values)

    def __getattr__(self, key: str) -> Any:
        try:
            return self.__dict__["_values"][key]
        except KeyError:
            raise AttributeError(f"config section [{self._name}] has no key {key!r}") from None

    def __getitem__(self, key: str) -> Any:
        return self._values[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._values)

    def __len__(self) -> int:
        return len(self._values)

    def __repr__(self) -> str:
        return f"Section({self._name!r}, {self._values!r})"


class Config(Mapping):
    """A complete, validated configuration (every key present). Immutable; see ``replace``."""

    def __init__(self, values: Mapping[str, Mapping[str, Any]] | None = None, source: str = ""):
        merged = _merge(_defaults(), values or {}, source or "configuration")
        self._sections = {name: Section(name, keys) for name, keys in merged.items()}

    def __getattr__(self, name: str) -> Section:
        sections = self.__dict__.get("_sections", {})
        if name in sections:
            return sections[name]
        raise AttributeError(f"configuration has no section [{name}]")

    def __getitem__(self, name: str) -> Section:
        return self._sections[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._sections)

    def __len__(self) -> int:
        return len(self._sections)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Config) and self.to_dict() == other.to_dict()

    def __hash__(self) -> int:  # pragma: no cover - immutable, but not meant as a dict key
        return hash(self.to_toml())

    def __repr__(self) -> str:
        return f"Config({self.to_dict()!r})"

    def to_dict(self) -> dict[str, dict[str, Any]]:
        """Plain nested dict {section: {key: value}} (lists copied)."""
        return {
            name: {k: list(v) if isinstance(v, list) else v for k, v in section.items()}
            for name, section in self._sections.items()
        }

    def to_toml(self) -> str:
        """The configuration as TOML text (no comments; see ``defaults_toml`` for those)."""
        return tomli_w.dumps(self.to_dict())

    def replace(self, **sections: Mapping[str, Any]) -> Config:
        """A copy with some keys changed: ``cfg.replace(carve={"voxel_size": 20.0})``."""
        values = self.to_dict()
        checked = _merge(values, sections, "replace()")
        return Config(checked)


def _defaults() -> dict[str, dict[str, Any]]:
    return {
        name: {k.name: list(k.default) if isinstance(k.default, list) else k.default for k in keys}
        for name, (_, keys) in SCHEMA.items()
    }


def _suggest(name: str, known: list[str]) -> str:
    close = difflib.get_close_matches(name, known, n=1)
    hint = f"; did you mean {close[0]!r}?" if close else ""
    return f"(known: {', '.join(known)}){hint}"


def _check_value(key: Key, value: Any, where: str) -> Any:
    """Return the value converted to the key's type, or raise ValueError naming ``where``."""

    def fail(expected: str) -> ValueError:
        return ValueError(f"{where}: expected {expected}, got {type(value).__name__} {value!r}")

    if key.kind == "bool":
        if not isinstance(value, bool):
            raise fail("true or false")
    elif key.kind == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise fail("an integer")
    elif key.kind == "float":
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise fail("a number")
        value = float(value)
        if not math.isfinite(value):
            raise fail("a finite number")
    elif key.kind == "str":
        if not isinstance(value, str):
            raise fail("a string")
        if key.choices and value not in key.choices:
            raise ValueError(f"{where}: expected one of {list(key.choices)}, got {value!r}")
    elif key.kind == "floats":
        if not isinstance(value, list | tuple) or any(
            isinstance(v, bool) or not isinstance(v, int | float) for v in value
        ):
            raise fail("a list of numbers")
        value = [float(v) for v in value]
    else:  # pragma: no cover - a schema bug, not a user error
        raise AssertionError(f"unknown key kind {key.kind!r}")
    if key.check is not None:
        problem = key.check(value)
        if problem:
            raise ValueError(f"{where}: {problem}, got {value!r}")
    return value


def _merge(
    base: dict[str, dict[str, Any]], user: Mapping[str, Any], source: str
) -> dict[str, dict[str, Any]]:
    """Validate ``user`` against the schema and return ``base`` updated with it."""
    if not isinstance(user, Mapping):
        raise ValueError(f"{source}: expected a table of sections, got {type(user).__name__}")
    out = {name: dict(keys) for name, keys in base.items()}
    sections = list(SCHEMA)
    for section, values in user.items():
        if section not in SCHEMA:
            raise ValueError(f"{source}: unknown section [{section}] {_suggest(section, sections)}")
        if not isinstance(values, Mapping):
            raise ValueError(
                f"{source}: [{section}] must be a table of keys, got {type(values).__name__}"
            )
        schema_keys = {k.name: k for k in SCHEMA[section][1]}
        for name, value in values.items():
            if name not in schema_keys:
                known = _suggest(name, list(schema_keys))
                raise ValueError(f"{source}: [{section}] unknown key {name!r} {known}")
            out[section][name] = _check_value(
                schema_keys[name], value, f"{source}: {section}.{name}"
            )
    return out


def default_config() -> Config:
    """The configuration with every key at its default."""
    return Config()


def load_config(
    path: str | Path | None = None, overrides: Mapping[str, Mapping[str, Any]] | None = None
) -> Config:
    """Defaults, then the TOML file at ``path`` (if given), then ``overrides`` (if given).

    Raises
    ------
    FileNotFoundError
        ``path`` does not exist.
    ValueError
        The file is not valid TOML, or has an unknown section or key, or a value of the wrong
        type or out of range; the message names the file and ``section.key``.
    """
    values: dict[str, dict[str, Any]] = _defaults()
    if path is not None:
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"configuration file not found: {path}")
        try:
            with path.open("rb") as f:
                data = tomllib.load(f)
        except tomllib.TOMLDecodeError as exc:
            raise ValueError(f"{path}: not valid TOML: {exc}") from None
        values = _merge(values, data, str(path))
    if overrides:
        values = _merge(values, overrides, "overrides")
    return Config(values)


def _toml_value(value: Any) -> str:
    return tomli_w.dumps({"v": value}).split("=", 1)[1].strip()


def _comment(text: str) -> list[str]:
    return ["# " + line for line in textwrap.wrap(text, 96, break_on_hyphens=False)]


def defaults_toml() -> str:
    """Every key with its default and its documentation, as a commented TOML file."""
    lines = [
        "# voxmocap configuration: every key with its default.",
        "# A file passed with --config needs only the keys it changes.",
    ]
    for section, (doc, keys) in SCHEMA.items():
        lines += ["", *_comment(doc), f"[{section}]"]
        for key in keys:
            unit = f" [{key.unit}]" if key.unit else ""
            choices = f" (one of: {', '.join(key.choices)})" if key.choices else ""
            lines += _comment(f"{key.doc}{unit}{choices}")
            lines.append(f"{key.name} = {_toml_value(key.default)}")
    return "\n".join(lines) + "\n"
