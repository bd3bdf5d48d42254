"""The streaming tracker: one frame in, one pose out (Fig. 4 with Sec. 7's acquisition inside).

Per frame::

    frames ──segment──▶ masks ──carve──▶ voxels ─┬─ no model yet / track lost: acquire (Sec. 7.1)
                                                 └─ otherwise: label (Sec. 6.2) ─▶ EKF (Sec. 6.1)
                                                               └─ while refining: BN lengths (7.2)

Status of a frame: ``acquiring`` while the model is being located and its lengths refined,
``tracking`` afterwards, ``lost`` when there is no usable pose (too few voxels, or the fit has
been bad for ``tracking.max_bad_frames`` frames in a row). After a loss the next frame with
enough voxels is acquired again, keeping the body dimensions already learned.
"""

from __future__ import annotations

import dataclasses
import importlib
import logging
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import _core
from .config import Config, default_config

log = logging.getLogger("voxmocap")

__all__ = ["FrameResult", "StageUnavailable", "Tracker"]

STATUSES = ("acquiring", "tracking", "lost")
# A silhouette with fewer foreground pixels than this counts as empty (a dropped view).
EMPTY_VIEW_PIXELS = 50
# Table 2 rows of the torso, head and neck points.
_TORSO, _HEAD, _NECK = 0, 1, 10
# frames with the arms down whose head top-to-neck distance is measured before
# tracking.neck_from_vertex acts
_HEAD_TOP_FRAMES = 3
# sine of the elevation (15 degrees) above which an upper arm counts as raised for
# tracking.neck_from_vertex (jumping jack seeds 0-3 MPJPE with 0 / 15 degrees: 30.0 / 29.1 mm;
# a reach's arm just above the horizontal got a torso 10-20 mm low)
_RAISED_SIN = 0.26


def _arm_angles(model: Any, state: np.ndarray) -> list[float]:
    """The angles (rad) of the left and right arms (shoulder to fingertips) of ``state`` from
    the torso's downward axis."""
    from .labeling import LIMBS

    P = np.asarray(model.points(state))
    down = -np.asarray(model.part_poses(state))[_TORSO][:3, 2]
    out = []
    for _, _, _, joint, _, end in LIMBS[:2]:
        arm = P[end] - P[joint]
        cos = float(arm @ down) / max(float(np.linalg.norm(arm)), 1e-9)
        out.append(float(np.arccos(np.clip(cos, -1.0, 1.0))))
    return out


def _arm_angle(model: Any, state: np.ndarray) -> float:
    """The larger angle (rad) of the two arms of ``state`` from the torso's downward axis."""
    return max(_arm_angles(model, state))


@dataclass
class FrameResult:
    """What the tracker made of one frame.

    Attributes
    ----------
    frame : frame number
    status : "acquiring", "tracking" or "lost"
    state : (23,) float64 Eq. (15) pose (mm, rad), or None when lost
    joints : (23, 3) float64, mm, world: the measurement points of the fitted model, or None
    labels : the voxel labels of this frame (``.labels`` (M,) part index, -1 unlabeled), or None
    voxels : the VoxelSet carved from this frame's silhouettes (None if carving did not run)
    timings_ms : {stage: milliseconds} for the stages that ran
    fit_error : mean distance (mm) between the valid measured points and the fitted model
    n_voxels : number of voxels
    reason : why the frame is lost or bad ("" otherwise)
    ignored_cameras : cameras left out of this frame's carving (empty silhouette)
    filter_record : the EKF's prior and posterior of a tracked frame
        (:class:`voxmocap.smooth.FilterRecord`, for the offline smoother), or None
    """

    frame: int
    status: str
    state: np.ndarray | None = None
    joints: np.ndarray | None = None
    labels: Any = None
    voxels: Any = None
    timings_ms: dict[str, float] = field(default_factory=dict)
    fit_error: float = float("nan")
    n_voxels: int = 0
    reason: str = ""
    ignored_cameras: list[str] = field(default_factory=list)
    filter_record: Any = None

    @property
    def pose(self) -> np.ndarray | None:
        """Alias of ``state``: the 23 parameters of Eq. (15)."""
        return self.state

    def joint(self, name: str) -> np.ndarray:
        """(3,) mm, world: the point called ``name`` (Table 2 names, DESIGN.md)."""
        from .body import POINT_NAMES

        if self.joints is None:
            raise ValueError(f"frame {self.frame} has no pose (status {self.status})")
        if name not in POINT_NAMES:
            raise KeyError(f"no point {name!r}; points: {', '.join(POINT_NAMES)}")
        return self.joints[POINT_NAMES.index(name)]

    def joints_by_name(self) -> dict[str, np.ndarray]:
        """{point name: (3,) mm}; empty when there is no pose."""
        from .body import POINT_NAMES

        if self.joints is None:
            return {}
        return {n: self.joints[i] for i, n in enumerate(POINT_NAMES)}


class _Timer:
    def __init__(self, timings: dict[str, float], stage: str):
        self.timings, self.stage = timings, stage

    def __enter__(self):
        self.t0 = time.perf_counter()

    def __exit__(self, *exc):
        ms = 1e3 * (time.perf_counter() - self.t0)
        self.timings[self.stage] = self.timings.get(self.stage, 0.0) + ms


def _volume_from(volume: Any) -> np.ndarray | None:
    """(2, 3) mm from None, ((xmin, ymin, zmin), (xmax, ymax, zmax)) or a flat 6-list."""
    if volume is None:
        return None
    v = np.asarray(volume, dtype=float)
    if v.shape == (6,):
        v = v.reshape(2, 3)
    if v.shape != (2, 3) or not np.all(v[0] < v[1]):
        raise ValueError(
            f"volume: expected ((xmin, ymin, zmin), (xmax, ymax, zmax)) mm with min < max, "
            f"got {volume!r}"
        )
    return v


class Tracker:
    """Markerless tracking, one synchronized set of camera frames at a time.

    Parameters
    ----------
    cameras : list of voxmocap.Camera (calibrated, in a fixed order)
    config : voxmocap.config.Config, optional (default: every key at its default)
    volume : ((xmin, ymin, zmin), (xmax, ymax, zmax)) mm, optional
        Volume of interest for carving; default ``config.carve.volume`` if set, else the
        carving default (the silhouettes' bounding volume).
    background : list of voxmocap.segment.BackgroundModel, optional
        One per camera; needed when :meth:`process` is given colour frames.
    dimensions : dict, optional
        Known body-part dimensions (mm, as ``voxmocap.body.default_dimensions``); the
        Bayesian refinement of the lengths (Sec. 7.2) is then skipped.

    Examples
    --------
    >>> tracker = Tracker(load_calibration("calibration.toml"))      # doctest: +SKIP
    >>> for masks in capture():                                       # doctest: +SKIP
    ...     result = tracker.process(masks)
    ...     print(result.status, result.joint("knee_l"))
    """

    STAGES = ("segment", "carve", "acquire", "label", "limb_search", "filter")

    def __init__(
        self,
        cameras: Sequence[Any],
        config: Config | None = None,
        *,
        volume: Any = None,
        background: Sequence[Any] | None = None,
        dimensions: Mapping[str, Mapping[str, float]] | None = None,
    ):
        from .carving import Carver

        self.cameras = list(cameras)
        if not self.cameras:
            raise ValueError("cameras: need at least one camera")
        self.config = config if config is not None else default_config()
        if not isinstance(self.config, Config):
            raise ValueError(f"config: expected a voxmocap.config.Config, got {type(config)}")
        cfg = self.config
        if volume is None and cfg.carve.volume:
            volume = cfg.carve.volume
        self.volume = _volume_from(volume)
        if background is not None and len(background) != len(self.cameras):
            raise ValueError(
                f"background: expected {len(self.cameras)} models (one per camera), "
                f"got {len(background)}"
            )
        self.background = None if background is None else list(background)
        if cfg.runtime.threads:
            from . import set_num_threads

            set_num_threads(cfg.runtime.threads)

        def carver(more_misses: int = 0) -> Carver:
            return Carver(
                self.cameras,
                cfg.carve.voxel_size,
                self.volume,
                samples=cfg.carve.samples,
                outside=cfg.carve.outside,
                min_views=cfg.carve.min_views,
                max_misses=_max_misses(cfg.carve.max_misses) + more_misses,
            )

        self._carver = carver()
        # tracking.arm_search_support_misses: a second carve of the frame, made only when the
        # arms' search found an arm, that lets a sample off more cameras' silhouettes count
        misses = cfg.tracking.arm_search_support_misses
        self._loose_carver = carver(misses) if misses > 0 else None
        self._frame_masks: list | None = None
        self._process_std: tuple | None = None  # ([filter] section, (22,) std): _hold_twists
        self._cleanup = None
        if cfg.segment.cleanup:
            from .segment import Cleanup

            self._cleanup = Cleanup(
                open_radius=cfg.segment.open_radius,
                min_area=cfg.segment.min_area,
                max_hole_area=cfg.segment.max_hole_area,
            )
        self._labeling = self._labeling_params()
        # Tracking's head search: one-sided prior, highest of the near-best (the acquisition
        # keeps the symmetric prior: the run's acquisition was worse with these).
        self._track_labeling = dataclasses.replace(
            self._labeling,
            head_prior_above=cfg.tracking.head_prior_above,
            head_top_margin=cfg.tracking.head_top_margin,
            head_top_arm_distance=cfg.tracking.head_top_arm_distance,
            head_top_upper_arm_distance=cfg.tracking.head_top_upper_arm_distance,
            lower_arm_axis=cfg.tracking.lower_arm_axis,
            shoulder_from_arm=cfg.tracking.shoulder_from_arm,
            hold_toward=cfg.tracking.arm_clasp_toward,
            arm_head_margin=cfg.tracking.arm_head_margin,
        )
        self._fixed_dimensions = None if dimensions is None else dict(dimensions)
        self._mask_buffers: list[np.ndarray] | None = None
        self._workspace = _core.SegmentWorkspace()
        # Frames segmented in a row inside the previous silhouettes' regions (segment.roi_*)
        # since the last whole-frame pass; None: the workspace holds no previous masks.
        self._roi_frames: int | None = None
        self.reset(forget_body=True)
        # The modules the first frames import, imported here: the acquisition's (with
        # scipy.linalg for its Bayesian network), the limb search's, the model check's and the
        # smoother's took 35-55 ms of CPU inside frames 0-3, which a live loop saw as late
        # frames (a stage that is not built fails at its frame, as before).
        for name in ("acquisition", "limb_search", "model_check", "smooth"):
            try:
                importlib.import_module(f".{name}", __package__)
            except ImportError:
                pass

    # -- state -----------------------------------------------------------------------------
    def reset(self, forget_body: bool = False) -> None:
        """Start over at the next frame: acquire the pose again (and the body too if
        ``forget_body``, else keep the dimensions learned so far)."""
        from .body import BodyModel

        self.frame_index = 0 if forget_body else getattr(self, "frame_index", 0)
        if forget_body:
            fixed = self._fixed_dimensions
            self.model = None if fixed is None else BodyModel(fixed)
            self.orientation: int | None = None
            self.dimensions_learned = fixed is not None
            self.acquisition_history: list[dict] = []
            self.model_check: dict | None = None  # the last ModelCheckResult.as_dict()
            self._rejected_models = 0
            self._heights: list[float] = []  # the Height node's measurements (Acquirer)
            self._kept_heights: list[float] | None = None  # for acquiring again
            # sum and number of the head's top-to-neck distances measured with the arms down
            # (tracking.neck_from_vertex)
            self._head_top = [0.0, 0]
        self._acquirer: Any = None
        self._check: Any = None  # a ModelCheck while the new model's first frames are judged
        if forget_body:
            self._standing_refiner: Any = None  # Acquirer after a crouched acquisition
            self._calf_refiner: Any = None  # Acquirer after one that measured no calf
            self._height_refiner: Any = None  # acquisition.track_height_frames' Acquirer
        self._filter: Any = None
        self._arm_frames = 0  # tracking frames left to measure the arms in (_refine_arms)
        # the largest angle (rad) of an arm (shoulder to fingertips) from the torso's downward
        # axis in the acquisition's frames (acquisition.track_arm_raised)
        self._acquired_arm_angle = 0.0
        self._arm_values: list[float] = []
        self._phase = "acquire"  # acquire → track; lost → acquire
        self._bad_frames = 0
        self._undecided_frames = 0
        self._velocity: tuple | None = None  # (translation, rotation, angles) per frame
        self._limb_fitter: Any = None  # a PoseFilter for _fit_limb_to
        self._previous: np.ndarray | None = None
        self._handover = False  # the next tracked frame is the first after an acquisition
        # frames in a row each arm's fitted configuration scored below tracking.arm_lost_score
        self._arm_bad_frames = {"arm_l": 0, "arm_r": 0}
        # each arm's score the frame before (tracking.arm_lost_drop)
        self._arm_last_score: dict = {"arm_l": None, "arm_r": None}
        self._roi_frames = None  # the next colour frame is segmented whole
        # the tracked frame whose posterior the filter holds (and that posterior's state), for
        # the smoother's chain (FrameResult.filter_record)
        self._filter_frame: int | None = None
        self._held: np.ndarray | None = None

    @property
    def acquiring_body(self) -> bool:
        """True from the first to the last frame of a body acquisition (Sec. 7): the one state
        :meth:`snapshot` does not hold (a resumed run replays those frames instead)."""
        return self._acquirer is not None

    @property
    def status(self) -> str:
        """The status the last frame had ("acquiring" before the first frame)."""
        return getattr(self, "_last_status", "acquiring")

    # -- one frame -------------------------------------------------------------------------
    def process(self, frames_or_masks: Sequence[np.ndarray], frame: int | None = None):
        """Track one synchronized set of camera images.

        Parameters
        ----------
        frames_or_masks : list of one array per camera (calibration order): (H, W) uint8 or
            bool silhouettes (nonzero = person), or (H, W, 3) uint8 colour frames (segmented
            with the ``background`` models given to the constructor)
        frame : frame number for the result (default: one more than the previous)

        Returns
        -------
        FrameResult
        """
        cfg = self.config
        timings: dict[str, float] = {}
        masks = self._silhouettes(frames_or_masks, timings)  # checks the input first
        frame = self.frame_index if frame is None else int(frame)
        self.frame_index = frame + 1
        with _Timer(timings, "carve"):
            masks, ignored = self._drop_empty_views(masks)
            voxels = self._carver.carve(masks)
        self._frame_masks = masks
        result = FrameResult(
            frame=frame, status="lost", voxels=voxels, timings_ms=timings, n_voxels=len(voxels)
        )
        result.ignored_cameras = [self.cameras[i].name for i in ignored]
        if len(voxels) < cfg.tracking.min_voxels:
            # Nobody (or too little of somebody) in the volume: no pose, re-acquire later.
            result.reason = f"{len(voxels)} voxels, fewer than tracking.min_voxels"
            self._lose()
        elif self._phase == "acquire":
            self._acquire(voxels, result)
        else:
            flt = self._filter
            # the filter still holds the last tracked frame's posterior (reset() round-trips
            # the rotation through exp/log: equal to rounding)
            linked = self._filter_frame is not None and np.allclose(
                flt.state, self._held, rtol=0.0, atol=1e-9
            )
            prior_from = self._filter_frame if linked else -1
            flt.keep_prior, flt.last_prior = True, None
            self._track(voxels, result)  # may reset the tracker (a rejected model)
            result.filter_record = self._filter_record(flt, result, prior_from)
        self._filter_frame = None if result.filter_record is None else frame
        self._held = None if result.filter_record is None else result.state
        self._last_status = result.status
        return result

    def _filter_record(self, flt: Any, result: FrameResult, prior_from: int) -> Any:
        """The EKF's prior and posterior of a tracked frame (voxmocap.smooth), None for a
        frame the filter ``flt`` did not fit (lost, or the mirrored orientation taken)."""
        if result.status != "tracking" or flt.last_prior is None:
            return None
        if not np.array_equal(result.state, flt.state):
            return None  # _try_other_orientation swapped the filter: a new chain from here
        from .smooth import FilterRecord

        x_prior, P_prior = flt.last_prior
        return FilterRecord(
            frame=result.frame,
            prior_from=int(prior_from),
            good=not result.reason,
            prior_state=x_prior,
            prior_covariance=P_prior,
            state=np.array(result.state),
            covariance=flt.covariance,
            process_std=flt.process_std,
            dimensions=flt.model.dimensions_view,  # the model never changes it
            orientation=flt.model.orientation,
        )

    def _silhouettes(self, images: Sequence[np.ndarray], timings: dict[str, float]) -> list:
        if isinstance(images, np.ndarray) and images.ndim in (3, 4):
            images = list(images)
        if not isinstance(images, list | tuple):
            raise ValueError(
                f"frames_or_masks: expected a list of one image per camera, got "
                f"{type(images).__name__}"
            )
        if len(images) != len(self.cameras):
            raise ValueError(
                f"frames_or_masks: expected {len(self.cameras)} images (one per camera), "
                f"got {len(images)}"
            )
        first = np.asarray(images[0])
        if first.ndim == 2:
            self._roi_frames = None  # the workspace's masks are no longer the last frame's
            return list(images)
        if first.ndim != 3 or first.shape[2] != 3:
            raise ValueError(
                f"frames_or_masks[0]: expected (H, W) masks or (H, W, 3) colour frames, got "
                f"shape {first.shape}"
            )
        if self.background is None:
            raise ValueError(
                "colour frames need background models: Tracker(cameras, background=[...]) "
                "with one voxmocap.segment.BackgroundModel per camera"
            )
        from .segment import segment_frames

        margin = self._roi_margin()
        self._roi_frames = 0 if margin == 0 else self._roi_frames + 1
        with _Timer(timings, "segment"):
            # All cameras in one C++ call, into masks and clean-up buffers kept from the
            # previous frame (nothing outside the tracker holds on to them).
            out = self._mask_buffers
            if out is None or any(
                o.shape != np.shape(img)[:2] for o, img in zip(out, images, strict=True)
            ):
                out = [np.empty(np.shape(img)[:2], np.uint8) for img in images]
                self._mask_buffers = out
            return segment_frames(
                images,
                self.background,
                self._cleanup,
                out=out,
                workspace=self._workspace,
                roi_margin=margin,
            )

    def _roi_margin(self) -> int:
        """``segment.roi_margin`` while the last frame tracked well and the last whole-frame
        pass is fewer than ``segment.roi_full_every`` frames back, else 0 (the whole frame:
        acquiring, after a lost or bad frame, where a person may be anywhere)."""
        seg = self.config.segment
        if (
            seg.roi_margin <= 0
            or self._roi_frames is None
            or self._phase != "track"
            or self._bad_frames > 0
            or self._roi_frames + 1 >= seg.roi_full_every
        ):
            return 0
        return int(seg.roi_margin)

    def _drop_empty_views(self, masks: list) -> tuple[list, list[int]]:
        """A camera with an (almost) empty silhouette while most cameras see someone has
        dropped its frame: an all-foreground mask leaves it out of the carving (the
        intersection of the other views), instead of carving the person away."""
        if not self.config.carve.ignore_empty_views or len(masks) < 3:
            return masks, []
        counts = [int(np.count_nonzero(m)) for m in masks]
        seen = [c >= EMPTY_VIEW_PIXELS for c in counts]
        if all(seen) or sum(seen) < max(2, (len(masks) + 1) // 2):
            return masks, []
        ignored = [i for i, ok in enumerate(seen) if not ok]
        masks = list(masks)
        for i in ignored:
            masks[i] = np.full(np.shape(masks[i]), 255, np.uint8)
        log.debug("ignoring the empty views of %s", [self.cameras[i].name for i in ignored])
        return masks, ignored

    def _lose(self) -> None:
        """Track lost: the next frame with enough voxels acquires the pose again. The body
        dimensions learned so far are kept (so is an unfinished refinement's progress)."""
        self._phase = "acquire"
        self._filter = None
        self._bad_frames = 0
        # The motion and the arms' bad frames belong to the lost track (a frame with nobody in
        # the volume does not pass through _remember).
        self._velocity, self._previous = None, None
        self._arm_bad_frames = {"arm_l": 0, "arm_r": 0}
        self._arm_last_score = {"arm_l": None, "arm_r": None}

    # -- acquisition (Sec. 7) ----------------------------------------------------------------
    def _filter_kwargs(self) -> dict[str, Any]:
        f = self.config.filter
        return {
            "process_noise": {
                "translation": f.process_noise_translation,
                "orientation": f.process_noise_orientation,
                "neck": f.process_noise_neck,
                "shoulder": f.process_noise_shoulder,
                "elbow": f.process_noise_elbow,
                "hip": f.process_noise_hip,
                "knee": f.process_noise_knee,
            },
            "measurement_sigma": f.measurement_noise,
            "max_iterations": f.iterations,
            "gate": f.gate,
        }

    def _new_filter(self, model: Any) -> Any:
        from .pose_filter import PoseFilter

        return PoseFilter(model, **self._filter_kwargs())

    def _acquisition_params(self) -> Any:
        try:
            from .acquisition import HEIGHT_POSE_PARTS, AcquisitionParams
        except ImportError:
            raise _missing_stage("model acquisition (voxmocap.acquisition, Sec. 7)") from None
        from .bayes import BodyLengthParams

        a = self.config.acquisition
        return AcquisitionParams(
            max_frames=a.max_frames,
            crouch_margin=a.crouch_margin,
            standing_gain=a.standing_gain,
            rising_angle=a.rising_angle,
            rising_gain=a.rising_gain,
            crouch_sizes=a.crouch_sizes,
            crouch_standing_frames=a.crouch_standing_frames,
            track_height_frames=a.track_height_frames,
            track_height_gain=a.track_height_gain,
            height_pose_max=a.height_pose_max,
            height_pose_final=a.height_pose_final,
            height_pose_parts=HEIGHT_POSE_PARTS[a.height_pose_parts],
            orientation_margin=(a.orientation_margin_mm, a.orientation_margin),
            elbow_evidence_angle=np.deg2rad(a.elbow_evidence_angle),
            orientation_frames=a.orientation_frames,
            knee_evidence=np.deg2rad(a.knee_evidence),
            crouch_start_hip=np.deg2rad(a.crouch_start_hip),
            height_from_head=a.height_from_head,
            height_neck=a.height_neck,
            height_sole=a.height_sole,
            arm_shoulder_gap=a.arm_shoulder_gap,
            arm_raised_angle=np.deg2rad(a.arm_raised_angle),
            arm_side_shorter=a.arm_side_shorter,
            first_forearm_unlabeled=a.first_forearm_unlabeled,
            arm_thigh_longer=a.arm_thigh_longer,
            arm_min_sigma=a.arm_min_sigma,
            knee_min_bend=np.deg2rad(a.knee_min_bend),
            calf_frames=a.calf_frames,
            calf_frame_bend=np.deg2rad(a.calf_frame_bend),
            calf_overrun=a.calf_overrun,
            bayes=BodyLengthParams(tolerance=a.convergence),
            labeling=self._labeling,
        )

    def _labeling_params(self) -> Any:
        from .labeling import LabelingParams

        t = self.config.tracking
        return LabelingParams(
            foot_from_shank=t.foot_from_shank,
            foot_under_ankle=t.foot_under_ankle,
            thigh_from_joints=t.thigh_from_joints,
            thigh_radius_add=t.thigh_radius_add,
        )

    def _acquire(self, voxels: Any, result: FrameResult) -> None:
        if self.dimensions_learned:
            self._reacquire(voxels, result)
        else:
            self._acquire_body(voxels, result)

    def _acquire_body(self, voxels: Any, result: FrameResult) -> None:
        """Sec. 7 inside the loop (voxmocap.acquisition.Acquirer): first-frame localisation,
        the left/right decision (7.3) and the Bayesian refinement of the lengths (7.2), one
        frame at a time; every frame until it is done is ``acquiring``."""
        from .acquisition import Acquirer

        if self._acquirer is None:
            self._acquirer = Acquirer(self._acquisition_params(), **self._filter_kwargs())
            # Acquiring again after a failed check: the first acquisition's Height node.
            self._acquirer.heights = self._kept_heights
            self._acquired_arm_angle = 0.0
        with _Timer(result.timings_ms, "acquire"):
            r = self._acquirer.process(voxels)
        result.status = "acquiring"
        result.labels = r.labels
        result.reason = r.reason
        self.acquisition_history.append(
            {
                "frame": result.frame,
                "status": r.status,
                "reason": r.reason,
                "lengths_mm": dict(r.lengths),
                "orientation": r.orientation,
                "fit_error_mm": r.fit_error,
            }
        )
        if r.model is None or r.state is None:
            return
        model, state = _person_frame(r.model, np.asarray(r.state, dtype=float))
        result.state, result.joints = state, model.points(state)
        self._acquired_arm_angle = max(self._acquired_arm_angle, _arm_angle(model, state))
        result.fit_error = r.fit_error / max(_n_valid(r.labels), 1)
        if r.done:
            lead = self._acquirer.filters[self._acquirer.orientation]
            self._heights = self._acquirer.used_heights
            self.model, self.orientation, self.dimensions_learned = model, 1, True
            self._filter = self._new_filter(model)
            self._filter.reset(state, lead.covariance)
            crouched = self._acquirer.refines_standing
            self._standing_refiner = self._acquirer if crouched else None
            self._calf_refiner = self._acquirer if self._acquirer.refines_calf else None
            self._height_refiner = self._acquirer if self._acquirer.refines_height else None
            a = self.config.acquisition
            # The arms measured again only after an acquisition that saw them raised
            # (acquisition.track_arm_raised): there its torso sat high and the arms measured
            # short (jumping jack seed 1: -69 mm); hanging arms were measured as well as the
            # tracked pose measures them (walk seed 0: +3 against -13 mm).
            raised = self._acquired_arm_angle >= a.track_arm_raised
            self._arm_frames = a.track_arm_frames if raised else 0
            self._arm_values = []
            self._acquirer = None
            self._phase = "track"
            self._handover = True
            log.info("frame %d: body model acquired (%s)", result.frame, model)
            self._start_check()

    # -- the acquired model against the voxels (voxmocap.model_check) -----------------------
    def _start_check(self) -> None:
        a = self.config.acquisition
        self._check = None
        if a.check_frames > 0:
            from .model_check import ModelCheck

            self._check = ModelCheck(
                a.check_frames,
                a.check_outside,
                a.check_other_side,
                a.check_one_side,
                a.check_one_side_frames,
            )

    def _judge_model(self, voxels: Any, result: FrameResult) -> None:
        """Add a tracked frame to the check of a newly acquired model; when it has seen
        ``acquisition.check_frames`` frames, judge the model: a failed check re-acquires the
        body once (``check_action = "reacquire"``), otherwise it is reported."""
        if self._check is None or result.status != "tracking" or result.joints is None:
            return
        self._check.add(voxels.centers, voxels.voxel_size, result.joints)
        if not self._check.done:
            return
        verdict = self._check.result()
        self._check = None
        reacquire = (
            not verdict.ok
            and self.config.acquisition.check_action == "reacquire"
            and self._rejected_models == 0
        )
        action = "" if verdict.ok else "reacquired" if reacquire else "reported"
        check = {"frame": result.frame, **verdict.as_dict(), "action": action}
        self.acquisition_history.append(
            {"frame": result.frame, "status": "checked" if verdict.ok else "rejected",
             "reason": verdict.message, "model_check": check}
        )  # fmt: skip
        self.model_check = check
        if verdict.ok:
            return
        result.reason = verdict.message
        if not reacquire:
            log.warning("frame %d: %s", result.frame, verdict.message)
            return
        log.warning("frame %d: %s; acquiring the body again", result.frame, verdict.message)
        history, heights = self.acquisition_history, self._heights
        self.reset(forget_body=True)
        self.frame_index = result.frame + 1
        self.acquisition_history, self.model_check, self._rejected_models = history, check, 1
        # The neck cut does not depend on the limbs that failed: the next acquisition keeps
        # the Height node's measurements (``Acquirer.heights``).
        self._kept_heights = heights or None

    def _reacquire(self, voxels: Any, result: FrameResult) -> None:
        """After a loss (or with known dimensions): Sec. 7.1 localisation for the pose, the
        model's own dimensions, both left/right assignments fitted (Sec. 7.3)."""
        try:
            from .acquisition import localize
        except ImportError:
            raise _missing_stage("model acquisition (voxmocap.acquisition, Sec. 7.1)") from None
        with _Timer(result.timings_ms, "acquire"):
            found = localize(voxels, self._acquisition_params())
        result.labels = found
        if not found.ok:
            result.reason = f"re-acquisition: {found.status}"
            return
        with _Timer(result.timings_ms, "filter"):
            fits = self._fit_localized(found)
        errors = sorted(f[0] for f in fits.values())
        best = min(fits, key=lambda o: fits[o][0])
        _, flt, update = fits[best]
        decided = self._clearly_better(errors[0], errors[1], int(found.valid.sum()))
        self.orientation = 1 if decided else None
        self._undecided_frames = 0
        self._filter = self._as_person_filter(flt)
        self._accept(update, result, acquiring=True, state=self._filter.state)
        if result.status != "lost":
            self._phase = "track"

    def _fit_localized(self, found: Any) -> dict[int, tuple[float, Any, Any]]:
        """The learned model fitted to a Sec. 7.1 localisation ``found`` with both left/right
        assignments (Sec. 7.3): orientation -> (fit error, filter, update)."""
        from .body import make_state

        angles = np.zeros(16)
        angles[2:4] = -np.pi / 2  # arms at the sides, as the Acquirer starts
        x0 = make_state(found.torso_center, found.torso_rotation, angles)
        z = np.where(found.valid[:, None], found.points, np.nan)
        fits = {}
        for o in (1, -1):
            flt = self._new_filter(self.model.with_orientation(o))
            flt.reset(x0)
            for _ in range(4):  # a wide prior, several updates: x0 is only rough
                flt.reset(flt.state)
                update = flt.update(z, found.valid)
            fits[o] = (update.fit_error, flt, update)
        return fits

    def _clearly_better(self, better: float, worse: float, n_valid: int) -> bool:
        """Sec. 7.3: a significant difference in fit error decides the orientation."""
        a = self.config.acquisition
        return worse - better > max(a.orientation_margin_mm * n_valid, a.orientation_margin * worse)

    def _as_person_filter(self, flt: Any) -> Any:
        """The filter expressed with orientation +1 (the model's left is the person's left)."""
        if flt.model.orientation == -1:
            flt.flip_orientation()  # the same estimate, state and covariance mirrored
        return flt

    # -- tracking (Sec. 6) -------------------------------------------------------------------
    def _track(self, voxels: Any, result: FrameResult) -> None:
        t = result.timings_ms
        flt = self._filter
        with _Timer(t, "filter"):
            self._hold_twists(flt)
            flt.predict()
            self._extrapolate(flt)
        predicted = flt.state
        from .labeling import make_grid

        with _Timer(t, "label"):
            grid = make_grid(voxels)  # built once for every labeling pass of the frame
            params = self._frame_labeling(predicted)
            labeled = self._label(grid, predicted, params)
            if self._handover:
                self._handover = False
                predicted, labeled = self._handover_legs(flt, grid, labeled, params)
        with _Timer(t, "filter"):
            prior = flt.covariance
            prior_mean, labeled = self._recenter(flt, predicted, labeled, prior, grid, params)
            update = flt.update(labeled.points, labeled.valid)
        fitted = flt.state
        # The limb search acts through a labeling pass: with relabel = 0 it brings one along
        # when it replaced a limb.
        cfg = self.config.tracking
        search = None  # (state searched from, state found) when the search replaced a limb
        for k in range(max(cfg.relabel, int(cfg.limb_search))):
            replaced = False
            if k == 0 and cfg.limb_search:
                with _Timer(t, "limb_search"):
                    searched = self._search_limbs(
                        voxels, labeled, update, fitted, prior_mean, prior
                    )
                replaced = not np.array_equal(searched[0], fitted)
                if replaced:
                    search = (fitted, searched[0])
                fitted, prior_mean, prior = searched
            if not replaced and (cfg.relabel == 0 or self._labels_hold(labeled, update, fitted)):
                break
            # Label again from the fitted pose (closer to this frame than the prediction), and
            # fit again from the same prediction, so the frame's data count once.
            with _Timer(t, "label"):
                if self._clasped(fitted) != params.hold_lower_arms:
                    # the pose labeled from now has the hands together or apart
                    params = dataclasses.replace(params, hold_lower_arms=not params.hold_lower_arms)
                labeled = self._label(grid, fitted, params)
            with _Timer(t, "filter"):
                flt.reset(prior_mean, prior)
                update = flt.update(labeled.points, labeled.valid)
            fitted = flt.state
        if search is not None:
            with _Timer(t, "limb_search"):
                self._keep_searched_arms(voxels, *search)
        why = self._torso_implausible(flt.state)
        if why:
            # a torso fitted upside down or turned round in a frame: the person's is not
            # (gravity-up convention, Sec. 3); localised again as after a loss (Sec. 7.1)
            with _Timer(t, "acquire"):
                recovered = self._recover_torso(voxels, why)
            if recovered is not None:
                update, labeled = recovered
        result.labels = labeled
        self._learn_head_top(labeled, params)
        with _Timer(t, "filter"):
            if self.orientation is None:
                update = self._try_other_orientation(predicted, labeled, update)
        self._accept(update, result, acquiring=False, state=self._filter.state)
        if result.status == "lost":
            self._lose()
        else:
            # the frame's grid: the refinements' make_grid takes it as it is
            if self._standing_refiner is not None and not result.reason:
                self._refine_standing(grid, labeled, result)
            if self._calf_refiner is not None and not result.reason:
                self._refine_calf(grid, labeled, result)
            if self._height_refiner is not None and not result.reason:
                self._refine_height(grid, labeled, result)
            if self._arm_frames > 0:
                self._refine_arms(grid, labeled, result)
        self._remember(result)
        self._judge_model(voxels, result)

    def _handover_legs(self, flt, grid, labeled, params) -> tuple[np.ndarray, Any]:
        """The first tracked frame after an acquisition that fell behind the person (the
        labeled torso farther than ``tracking.recenter_distance`` from the handed-over
        state): with ``tracking.handover_straight_legs`` the legs are predicted hanging
        straight and the frame labeled again. The acquisition's prediction has no motion
        estimate, and a runner outran it: its last fit had the legs swapped and folded (studio
        run seed 0: feet 1000 mm off, labeled and fitted so; the limb search starting from
        there did not find them), while straight legs under the torso take each leg's voxels.
        Returns the prediction and the labels."""
        predicted = flt.state
        if not self.config.tracking.handover_straight_legs or labeled.state is None:
            return predicted, labeled
        if (
            np.linalg.norm(labeled.state[:3] - predicted[:3])
            <= self.config.tracking.recenter_distance
        ):
            return predicted, labeled
        from .limb_search import LIMB_ANGLES

        moved = predicted.copy()
        for limb, (*_, up_a, lo_a) in LIMB_ANGLES.items():
            if limb.startswith("leg"):
                moved[7 + np.array(up_a + lo_a)] = 0.0  # hip and knee angles: straight down
        flt.reset(moved, flt.covariance)  # clamped to the joint limits
        log.debug("handover behind the person: legs predicted straight")
        return flt.state, self._label(grid, flt.state, params)

    def _torso_implausible(self, state: np.ndarray) -> str:
        """Why the torso of a fitted ``state`` cannot be the person's, or "": its axis more
        than ``tracking.max_torso_tilt`` from the world's up (z), or turned more than
        ``tracking.max_torso_turn`` from the last tracked frame's torso. The studio's and the
        CMU clips' true torsos lean at most 35 degrees (the squat) and turn at most 31 a frame
        at 10 Hz; a fit that followed a wrong head (the colour run's seed 3, frame 10: the
        labeled torso upside down) leaned 74."""
        from .body import axis_angle_to_rotation

        t = self.config.tracking
        R = axis_angle_to_rotation(state[3:6], state[6])
        tilt = float(np.degrees(np.arccos(np.clip(R[2, 2], -1.0, 1.0))))
        if 0 < t.max_torso_tilt < tilt:
            return f"torso fitted {tilt:.0f} deg from upright, over tracking.max_torso_tilt"
        p = self._previous
        if t.max_torso_turn <= 0 or p is None:
            return ""
        dR = R @ axis_angle_to_rotation(p[3:6], p[6]).T
        turn = float(np.degrees(np.arccos(np.clip((np.trace(dR) - 1.0) / 2.0, -1.0, 1.0))))
        if turn > t.max_torso_turn:
            return f"torso turned {turn:.0f} deg in a frame, over tracking.max_torso_turn"
        return ""

    def _recover_torso(self, voxels: Any, why: str) -> tuple[Any, Any] | None:
        """A tracked frame whose fitted torso is implausible (``why``): the Sec. 7.1
        localisation on this frame with the learned model, fitted with both left/right
        assignments; the better fitting one whose torso passes the check, nearest the last
        tracked torso's facing when both fit alike, replaces the filter. Returns its
        (update, labels), or None (nothing localised or plausible: the fit is kept)."""
        from .acquisition import localize
        from .body import axis_angle_to_rotation

        found = localize(voxels, self._acquisition_params())
        if not found.ok:
            log.debug("%s; not localised (%s)", why, found.status)
            return None
        fits = []
        for err, flt, update in self._fit_localized(found).values():
            flt = self._as_person_filter(flt)
            if not self._torso_implausible(flt.state):
                fits.append((err, flt, update))
        if not fits:
            log.debug("%s; localised, but fitted as implausibly", why)
            return None
        fits.sort(key=lambda f: f[0])
        ref = self._previous if self._previous is not None else self._filter.state
        if len(fits) == 2 and not self._clearly_better(
            fits[0][0], fits[1][0], int(found.valid.sum())
        ):
            # alike: the one facing as the last tracked torso did
            R_ref = axis_angle_to_rotation(ref[3:6], ref[6])
            fits.sort(
                key=lambda f: (
                    -float(
                        axis_angle_to_rotation(f[1].state[3:6], f[1].state[6])[:, 0] @ R_ref[:, 0]
                    )
                )
            )
        _, flt, update = fits[0]
        self._filter = flt
        log.debug("%s; localised again", why)
        return update, found

    def _refine_standing(self, grid: Any, labeled: Any, result: FrameResult) -> None:
        """After a crouched acquisition (``acquisition.crouch_margin``): in frames where the
        fitted person stands straight (hips and knees within ``acquisition.standing_angle``,
        torso as near vertical), the Bayesian refinement of the lengths goes on with the
        standing height (``Acquirer.standing_update``); new lengths replace the model's from
        the next frame on (studio squat from a crouch: legs 180 mm short until then)."""
        from .body import axis_angle_to_rotation

        refiner = self._standing_refiner
        x = np.asarray(result.state, dtype=float)
        limit = self.config.acquisition.standing_angle
        legs = np.abs(x[7 + np.array([10, 11, 14, 15])])  # hip flexion, knee (Table 1)
        up = axis_angle_to_rotation(x[3:6], x[6])[2, 2]
        if legs.max() > limit or up < np.cos(limit):
            rising = self.config.acquisition.rising_angle
            if rising > 0 and legs.max() <= rising and up >= np.cos(rising):
                with _Timer(result.timings_ms, "acquire"):
                    lengths = refiner.rising_update(grid, labeled.labels, self.model, x)
                if lengths is not None:
                    self._replace_model(refiner.dims)
                    log.info("frame %d: lengths refined rising (%s)", result.frame, lengths)
            return
        with _Timer(result.timings_ms, "acquire"):
            lengths = refiner.standing_update(grid, labeled)
        if lengths is not None:
            self._replace_model(refiner.dims)
            log.info("frame %d: lengths refined standing (%s)", result.frame, lengths)
        if not refiner.refines_standing:
            self._standing_refiner = None

    def _replace_model(self, dims: dict) -> None:
        """The model with new part dimensions, the filter keeping its state and covariance
        (the lengths refined while tracking)."""
        from .body import BodyModel

        self.model = BodyModel(dims, orientation=1)
        flt = self._new_filter(self.model)
        flt.reset(self._filter.state, self._filter.covariance)
        self._filter = flt

    def _refine_arms(self, grid: Any, labeled: Any, result: FrameResult) -> None:
        """In the first ``acquisition.track_arm_frames`` tracking frames: the whole arms
        measured again as the acquisition does (``limb_measurements``, Sec. 7.2), but with
        the shoulders of the fitted pose, not of the filter's prediction (which placed the
        torso 30-100 mm high in the acquisition frames), and only for a hanging arm whose
        forearm labels lie along the fitted forearm (on the CMU walk the acquisition's
        forearm labels took thigh voxels). Once ``track_arm_count`` measurements agree
        within ``track_arm_spread`` (median absolute deviation), their median scales the
        model's upper and lower arms, the filter keeping its state."""
        from types import SimpleNamespace

        from .acquisition import limb_measurements
        from .labeling import LIMBS, _segment_distance

        self._arm_frames -= 1
        a = self.config.acquisition
        if not result.reason:
            x = np.asarray(self._filter.state, dtype=float)
            labels = np.asarray(labeled.labels)
            lab = SimpleNamespace(
                labels=labels, points=labeled.points, valid=labeled.valid, state=x
            )
            measured = limb_measurements(
                grid,
                lab,
                self.model,
                self._acquisition_params().split_min_bend,
                arm_extend=False,
            )["arm"]
            P = np.asarray(self.model.points(x))
            centers, vs = grid.centers, grid.voxel_size
            dims = self.model.dimensions
            for (name, _, lower, _, middle, end), value, angle in zip(
                LIMBS[:2], measured, _arm_angles(self.model, x), strict=True
            ):
                pts = centers[labels == lower]
                if not np.isfinite(value) or len(pts) == 0 or angle > a.track_arm_angle:
                    continue
                # The forearm voxels' distance from the fitted elbow-fingertip segment.
                off = _segment_distance(pts, P[middle], P[end])
                radius = dims[f"lower_arm_{name[-1]}"]["radius"] + vs
                if np.mean(off <= radius) >= a.track_arm_clean:
                    log.debug("frame %d: %s measured %.0f mm", result.frame, name, value)
                    self._arm_values.append(float(value))
        values = np.array(self._arm_values)
        if len(values) >= a.track_arm_count:
            med = float(np.median(values))
            if float(np.median(np.abs(values - med))) <= a.track_arm_spread:
                dims = self.model.dimensions
                for s in "lr":
                    up, low = dims[f"upper_arm_{s}"], dims[f"lower_arm_{s}"]
                    scale = med / (up["length"] + low["length"])
                    up["length"] *= scale
                    low["length"] *= scale
                log.info(
                    "frame %d: arms measured tracked %.0f mm (%d values)",
                    result.frame,
                    med,
                    len(values),
                )
                self._replace_model(dims)
                self._arm_frames = 0
        if self._arm_frames == 0:
            self._arm_values = []

    def _refine_calf(self, grid: Any, labeled: Any, result: FrameResult) -> None:
        """After an acquisition that measured no calf (``acquisition.calf_frames``): the
        calves of tracked frames with a knee bent enough (``Acquirer.calf_update``) refine
        the thigh and the calf; the new lengths replace the model's from the next frame on
        (CMU jumps from its real start: no knee bent 40 degrees in the acquisition)."""
        from .body import KNEE_FLEXION

        refiner = self._calf_refiner
        knees = np.abs(np.asarray(result.state, dtype=float)[list(KNEE_FLEXION)])
        if knees.max() < refiner.params.calf_frame_bend - np.deg2rad(10.0):
            return  # no knee bent enough for its axes to meet at calf_frame_bend (~2 ms saved)
        with _Timer(result.timings_ms, "acquire"):
            lengths = refiner.calf_update(grid, labeled, self.model)
        if lengths is not None:
            self._replace_model(refiner.dims)
            log.info("frame %d: calves measured tracking (%s)", result.frame, lengths)
        if not refiner.refines_calf:
            self._calf_refiner = None

    def _refine_height(self, grid: Any, labeled: Any, result: FrameResult) -> None:
        """In the first ``acquisition.track_height_frames`` tracking frames: the Height node
        measured again, raised by the tracked pose's shortening (``Acquirer.height_update``);
        new torso and leg lengths replace the model's from the next frame on, the arms
        (perhaps measured again, ``_refine_arms``) kept (CMU walk seeds 4-5: the acquisition's
        poses corrected 16-31 mm of a 54 mm shortening, torsos and thighs 9-22 mm short)."""
        refiner = self._height_refiner
        with _Timer(result.timings_ms, "acquire"):
            lengths = refiner.height_update(grid, labeled, self.model, result.state)
        if lengths is not None:
            dims = self.model.dimensions
            for part, length in lengths.items():
                for name in (part,) if part == "torso" else (f"{part}_l", f"{part}_r"):
                    dims[name]["length"] = length
            self._replace_model(dims)
            log.info("frame %d: lengths refined with the tracked height (%s)", result.frame,
                     lengths)  # fmt: skip
        if not refiner.refines_height:
            self._height_refiner = None

    def _labels_hold(self, labeled: Any, update: Any, fitted: np.ndarray) -> bool:
        """Whether labeling again from the fitted pose would start where this labeling ended:
        the fit took every measured point (none gated out) and explains every limb as the
        limb search judges it (elbow/knee and end measured, the points within
        ``limb_search_residual`` on average), and every limb part of the fitted pose (with
        the labeled torso, as the next pass places it) is within
        ``tracking.relabel_distance`` of the part as the labeling's chains were re-aimed at
        their voxels, at both ends. The chains, not the prediction, are what the labels came
        from: the fit moves the feet 100-300 mm from the prediction in every frame of a walk,
        and the chains had followed them (the labels of a second pass then differ in 0.1-1 %
        of the voxels)."""
        limit = self.config.tracking.relabel_distance
        chains = getattr(labeled, "chains", None)
        if limit <= 0 or chains is None or labeled.torso_center is None:
            return False
        if not np.all(update.used[labeled.valid]):
            return False
        from .labeling import LIMBS, state_with_torso_pose

        limit_res = self.config.tracking.limb_search_residual
        if not all(
            _limb_explained(update, [upper, lower, middle, end], limit_res)
            for _, upper, lower, _, middle, end in LIMBS
        ):
            return False

        x = state_with_torso_pose(fitted, labeled.torso_center, labeled.torso_rotation)
        P = self.model.points(x)
        ends = np.array([(P[j], P[m], P[m], P[e]) for _, _, _, j, m, e in LIMBS]).reshape(8, 2, 3)
        return float(np.max(np.linalg.norm(ends - chains, axis=2))) <= limit

    def _recenter(self, flt, predicted, labeled, prior, grid, params) -> tuple[np.ndarray, Any]:
        """The prediction with the torso where the labeling found it, when the labeled torso
        is farther than ``tracking.recenter_distance`` from the predicted one: a running
        person at 10 Hz moves 400 mm a frame with no motion estimate yet (the first frames
        after an acquisition), and a motion estimate that lags (a fit the frame before that
        stayed behind) leaves the prediction 200 mm off. The head and torso come from
        template searches, not from the prediction, but the filter's gate would reject them
        as too far from the prediction, and with them the limbs that follow (studio run: all
        but four of the 23 points, measured within 10-80 mm of the truth, gated out; the
        fit 100-400 mm off). Sets the filter's mean; returns it and the frame's labels."""
        limit = self.config.tracking.recenter_distance
        if labeled.state is None or limit <= 0:
            return predicted, labeled
        if np.linalg.norm(labeled.state[:3] - predicted[:3]) <= limit:
            return predicted, labeled
        # A far torso turned against the prediction is more likely a wrong head (a foot)
        # than a fast person: leave that to the filter's gate.
        if not _upright_as(labeled.state, predicted):
            if not self.config.tracking.recenter_relabel:
                log.debug("re-centring refused: the labeled torso is turned")
                return predicted, labeled
            # ...or a head search that started too far from a fast person (the first
            # tracked frame of a runner, the acquisition's state 690 mm behind): label again
            # from the prediction moved to the labeled torso, and take that labeling's torso
            # when it stands as the prediction does.
            moved = predicted.copy()
            moved[:3] = labeled.state[:3]
            again = self._label(grid, moved, params)
            if again.state is None or not _upright_as(again.state, predicted):
                log.debug("re-centring refused: the torso labeled again is turned too")
                return predicted, labeled
            labeled = again
            log.debug("labeled again from the prediction moved to the labeled torso")
        flt.reset(labeled.state, prior)
        log.debug("prediction re-centred on the labeled torso")
        return flt.state, labeled

    def _search_limbs(self, voxels, labeled, update, fitted, prior_mean, prior):
        """A limb whose measured points the fit does not explain (missing, gated out, or
        farther than ``tracking.limb_search_residual`` on average), or an arm whose fitted
        configuration scores below ``tracking.arm_search_score`` against the voxels, is
        searched for in the voxels (voxmocap.limb_search); a configuration that explains them
        clearly better (by ``limb_search_margin``, or ``arm_search_margin`` for an arm whose
        points the fit explains) replaces it in the pose the voxels are labeled from and in
        the prediction, whose variance for that limb is widened so the fit can take it.

        A limb whose measured points the gate threw out is also tried where those points
        put it (the limb's angles fitted to them alone): a limb that moved farther than the
        prediction's variance allows (a running arm at 10 Hz: 35 degrees a frame) is measured
        right by the labeling's re-aimed chains and gated out, and the grid search from the
        fit that ignored them can miss it (studio run: hand measured 20 mm from the truth,
        gated, fitted 630 mm off)."""
        from .limb_search import (
            LIMB_ANGLES,
            LimbSearchParams,
            VoxelEvidence,
            limb_score,
            search_limb,
        )

        cfg = self.config.tracking
        arm_params = _arm_search_params(cfg)
        # Whether an arm is searched for or lost is judged with the hull margin the thresholds
        # were set with (arm_search_score, arm_lost_score; tracking.arm_trigger_torso_margin).
        trigger_params = arm_params
        if cfg.arm_trigger_torso_margin != cfg.arm_search_torso_margin:
            trigger_params = dataclasses.replace(
                arm_params, torso_margin=cfg.arm_trigger_torso_margin
            )
        # An arm that has scored badly for a while is lost: where it was is no guide (CMU
        # jumps: the true arm 600 mm away outscored the one found near the fitted one).
        lost_params = dataclasses.replace(arm_params, stay_weight=0.0, grid=cfg.arm_lost_grid)
        leg_params = LimbSearchParams(keep_start=cfg.limb_search_keep_start)
        evidence = None
        loose = None  # the found forearms' support evidence (tracking.arm_search_support_misses)
        prior = np.array(prior, copy=True)
        prior_mean = np.array(prior_mean, copy=True)
        jump = _ArmJump.of(self, prior_mean, labeled)
        clasped = self._clasped(fitted)
        moved_arms = []
        for limb, (upper, lower, _, middle, end, up_a, lo_a) in LIMB_ANGLES.items():
            rows = [upper, lower, middle, end]
            used = update.used[rows]
            explained = _limb_explained(update, rows, cfg.limb_search_residual)
            if explained and not limb.startswith("arm"):
                continue
            if evidence is None:
                evidence = VoxelEvidence.of(voxels)
            # An arm against the body is labeled from its prediction, and the torso voxels next
            # to a wrong prediction confirm it: the fit explains its points, but the arm runs
            # through the torso or empty space (CMU salsa, clasped hands: a forearm inside the
            # torso for 28 frames, hand 250-800 mm off). Its score against the voxels tells.
            arm = limb.startswith("arm")
            if arm and explained:
                start = limb_score(evidence, self.model, fitted, limb, trigger_params)
                if start >= cfg.arm_search_score:
                    self._arm_lost(limb, start)
                    continue
            elif arm and trigger_params is not arm_params:
                start = limb_score(evidence, self.model, fitted, limb, trigger_params)
            idx = 7 + np.array(up_a + lo_a)
            candidates = []
            if (labeled.valid[rows] & ~used).any():
                measured = fitted.copy()
                measured[idx] = self._fit_limb_to(labeled, fitted, rows, idx)[idx]
                candidates.append(measured)
            found, score, before = search_limb(
                evidence,
                self.model,
                fitted,
                limb,
                arm_params if arm else leg_params,
                candidates=candidates,
            )
            margin = cfg.arm_search_margin if explained else cfg.limb_search_margin
            gain = score - before
            lost = arm and self._arm_lost(limb, before if trigger_params is arm_params else start)
            if jump is not None and arm:
                # the voxels alone can prefer a wrong forearm: one far from both its predicted
                # and its measured place must explain them by that much more
                gain -= jump.penalty(self.model.points(found), limb)
                gain += jump.penalty(self.model.points(fitted), limb)
            if lost:
                # searched again ignoring where it was; taken only when it scores well
                # (arm_lost_accept: the CMU walk's true arms against the body score below 0
                # too, and a free search alone preferred wrong ones)
                free, free_score, _ = search_limb(
                    evidence, self.model, fitted, limb, lost_params, candidates=candidates
                )
                # ... and by limb_search_margin more than the arm found near the fitted one
                # (CMU salsa: that one right, a free one 500 mm off 4 voxels better); either
                # pays no jump penalty then
                # (tracking.arm_lost_near: or, scoring less, it lies where the arm was
                # predicted, measured or a frame earlier, paying no jump penalty: CMU walk frame
                # 29, the true arm found again 64 mm off, scoring 61)
                near = (
                    cfg.arm_lost_near
                    and jump is not None
                    and jump.penalty(self.model.points(free), limb) == 0.0
                )
                if (
                    free_score >= cfg.arm_lost_accept or near
                ) and free_score - score >= cfg.limb_search_margin:
                    found, score = free, free_score
                    if jump is not None:
                        gain = score - before + jump.penalty(self.model.points(fitted), limb)
                if score >= cfg.arm_lost_accept:
                    gain = score - before
            if arm and jump is not None and cfg.arm_jump_stay > 0:
                near = self._search_near_prediction(
                    evidence, fitted, prior_mean, limb, arm_params, jump, found, score
                )
                if near is not None:
                    found, score = near
                    gain = (
                        score
                        - before
                        - jump.penalty(self.model.points(found), limb)
                        + jump.penalty(self.model.points(fitted), limb)
                    )
            if gain < margin:
                continue
            supported_in = evidence
            if arm and self._loose_support_applies(found, limb, jump):
                # tracking.arm_search_support_misses: the found forearm's own voxels counted
                # in a carve that keeps thin parts (made once a frame, when needed)
                if loose is None:
                    loose = self._loose_evidence(evidence)
                supported_in = loose
            if arm and not self._forearm_supported(supported_in, found, fitted, limb, arm_params):
                continue
            if arm and clasped and not self._clasped(found):
                # hands held together stay so: a search that parts them took a wrong arm
                # (CMU salsa seed 2 frame 11: the left hand to 457 mm off, 9 frames)
                log.debug("limb search: %s found parting the clasped hands, not taken", limb)
                continue
            fitted = found
            _widen(prior_mean, prior, found, idx, cfg.limb_search_sigma)
            if arm:
                moved_arms.append(limb)
            log.debug("limb search moved %s (score %.0f -> %.0f)", limb, before, score)
        if cfg.arm_swap_distance > 0:
            for limb in moved_arms:
                fitted = self._untangle_arms(
                    evidence, labeled, fitted, prior_mean, prior, jump, limb
                )
        return fitted, prior_mean, prior

    def _search_near_prediction(
        self, evidence, fitted, predicted, limb: str, params, jump, found, score: float
    ):
        """``tracking.arm_jump_stay``: when the arm the search ``found`` (scoring ``score``)
        pays a jump penalty (``jump``, an ``_ArmJump``: far from its predicted, measured and
        earlier places), the arm searched for again from its predicted angles (``predicted``,
        the prediction's state) with that stay weight per radian. Returns (state, score) of
        the one found so when, less its jump penalty, it scores higher than ``found`` less
        its own; else None. The grid search's best is the voxels' alone, and a wrong arm
        far off can score more than the true one near the prediction (CMU salsa seed 5
        frame 36: 190 with the hand 491 mm off, the jump penalty 69, and forgiven above
        ``arm_lost_accept`` for an arm lost; searched from the predicted arm with a stay
        weight of 100: 139 with it 49 mm off). The prediction can be the wrong place
        (jumping jack seed 2 frames 6-7: a right arm predicted 970 mm off): the arm found near
        it is taken only when it scores ``tracking.arm_jump_stay_volume`` (in voxels of
        ``evidence``)."""
        from .limb_search import LIMB_ANGLES, search_limb

        penalty = jump.penalty(self.model.points(found), limb)
        if penalty <= 0.0:
            return None
        *_, up_a, lo_a = LIMB_ANGLES[limb]
        idx = 7 + np.array(up_a + lo_a)
        start = np.array(fitted, dtype=float, copy=True)
        start[idx] = predicted[idx]
        cfg = self.config.tracking
        stay = dataclasses.replace(params, stay_weight=cfg.arm_jump_stay)
        near, near_score, _ = search_limb(evidence, self.model, start, limb, stay)
        # the score counts voxels (less its empty samples' voxel volumes): the volume over
        # the voxel's (tracking.arm_jump_stay_volume, cm^3)
        if near_score < 1000.0 * cfg.arm_jump_stay_volume / evidence.voxel_size**3:
            # the prediction can be the wrong place (jumping jack seed 2 frames 6-7: a right
            # arm predicted 970 mm off, the one found near it scoring 30 and 44 against the
            # true one far off scoring 100 and 150): an arm near it must explain the voxels
            log.debug("limb search: %s near its prediction scores %.0f", limb, near_score)
            return None
        if near_score - jump.penalty(self.model.points(near), limb) <= score - penalty:
            return None
        log.debug("limb search: %s searched near its prediction (score %.0f)", limb, near_score)
        return near, near_score

    def _loose_support_applies(self, found: np.ndarray, limb: str, jump: Any) -> bool:
        """Whether the forearm support of the arm ``found`` by the limb search is counted in
        the looser carve of ``tracking.arm_search_support_misses``: its hand lies below its
        shoulder along the torso's axis by more than ``arm_search_support_below`` and its
        elbow and hand lie at most ``arm_search_support_near`` beyond the allowances of
        the jump penalty ``jump`` (when there is one)."""
        from .limb_search import LIMB_ANGLES

        cfg = self.config.tracking
        if self._loose_carver is None:
            return False
        _, _, shoulder, _, end, *_ = LIMB_ANGLES[limb]
        P = np.asarray(self.model.points(found))
        R = np.asarray(self.model.part_poses(found)[_TORSO])[:3, :3]
        if float((R.T @ (P[end] - P[shoulder]))[2]) >= -cfg.arm_search_support_below:
            return False
        return jump is None or jump.excess(P, limb) <= cfg.arm_search_support_near

    def _loose_evidence(self, evidence: Any) -> Any:
        """The evidence of tracking.arm_search_support_misses: the frame's silhouettes carved
        again letting a sample off that many more cameras count; the frame's own ``evidence``
        when there are no masks to carve."""
        from .limb_search import VoxelEvidence

        if self._frame_masks is None:
            return evidence
        voxels = self._loose_carver.carve(self._frame_masks)
        if len(voxels.indices) == 0:
            return evidence
        return VoxelEvidence.of(voxels)

    def _untangle_arms(self, evidence, labeled, fitted, prior_mean, prior, jump, moved: str):
        """After the limb search moved the arm ``moved`` so that its hand lies within
        ``tracking.arm_swap_distance`` of the other arm's hand, while the labeling measured
        the moved arm's hand at least that far from where it is now: the two hands may have
        swapped, and the other arm is searched for again ignoring where it was (no stay
        weight), with the moved forearm as an obstacle that keeps its voxels
        (``LimbSearchParams.forearms_cross`` off). What it finds replaces it when, judged
        so, it scores ``tracking.arm_swap_margin`` higher, its hand lies within
        ``arm_swap_distance`` of the moved arm's measured hand (where the labeling found a
        hand), and its forearm has ``arm_swap_support`` of its volume in voxels of its own.

        CMU salsa frames 17-18: the crossed hands part, the labeling measures each hand
        where the other one is, the search puts the left arm right and the right one still
        lies along it: with forearms that may share voxels the true right arm scored 58 / 84
        against that one's 46 / 89; with the left forearm keeping them, 58 / 84 against
        -19 / 40 (along the torso's front the true forearm has 0.21 / 0.16 of its volume in
        voxels of its own). Updates ``prior_mean`` and ``prior`` in place like a search;
        returns the state."""
        from types import SimpleNamespace

        from .limb_search import LIMB_ANGLES, lower_part_support, search_limb

        cfg = self.config.tracking
        limit = cfg.arm_swap_distance
        other = "arm_r" if moved == "arm_l" else "arm_l"
        end_m = LIMB_ANGLES[moved][4]
        *_, end, up_a, lo_a = LIMB_ANGLES[other]
        P = np.asarray(self.model.points(fitted))
        if np.linalg.norm(P[end] - P[end_m]) >= limit:
            return fitted
        params = dataclasses.replace(_arm_search_params(cfg), forearms_cross=False, stay_weight=0.0)
        idx = 7 + np.array(up_a + lo_a)
        found, untangled = fitted, False
        measured = np.asarray(labeled.points[end_m], dtype=float)
        if labeled.valid[end_m] and np.linalg.norm(measured - P[end_m]) >= limit:
            # besides the grid, the arm's angles fitted to its own elbow and that hand
            upper, _, _, middle, *_ = LIMB_ANGLES[other]
            points = np.array(labeled.points, dtype=float, copy=True)
            points[end] = measured
            valid = np.zeros(len(points), bool)
            valid[[upper, middle, end]] = True
            valid &= np.all(np.isfinite(points), axis=1)
            candidate = fitted.copy()
            candidate[idx] = self._fit_limb_to(
                SimpleNamespace(points=points, valid=valid), fitted, [upper, middle, end], idx
            )[idx]
            found, score, before = search_limb(
                evidence, self.model, fitted, other, params, candidates=[candidate]
            )
            hand = np.asarray(self.model.points(found))[end]
            untangled = not (
                score - before < cfg.arm_swap_margin
                or np.linalg.norm(hand - measured) >= limit
                or lower_part_support(evidence, self.model, found, other, params)
                < cfg.arm_swap_support
            )
        if cfg.arm_swap_moved:
            searched = self._untangle_moved(evidence, fitted, moved, other, params, jump)
            if searched is not None:
                moved_found, moved_score = searched
                if not untangled or moved_score > self._arm_pair_score(evidence, found, params):
                    *_, up_m, lo_m = LIMB_ANGLES[moved]
                    idx_m = 7 + np.array(up_m + lo_m)
                    _widen(prior_mean, prior, moved_found, idx_m, cfg.limb_search_sigma)
                    log.debug("%s searched again beside %s", moved, other)
                    return moved_found
        if not untangled:
            return fitted
        _widen(prior_mean, prior, found, idx, cfg.limb_search_sigma)
        log.debug("%s untangled from %s (score %.0f -> %.0f)", other, moved, before, score)
        return found

    def _arm_pair_score(self, evidence, state, params) -> float:
        """Both arms' scores of ``state`` against the voxels (``params``: the forearms
        keeping their voxels from each other)."""
        from .limb_search import limb_score

        return sum(limb_score(evidence, self.model, state, a, params) for a in ("arm_l", "arm_r"))

    def _untangle_moved(self, evidence, fitted, moved: str, other: str, params, jump):
        """``tracking.arm_swap_moved``: the other reading of hands the search put together
        (``_untangle_arms``): the other arm is right and the search put the moved one on its
        hand. The moved arm searched for again anywhere (``params``: no stay weight, the other
        forearm an obstacle keeping its voxels); the state with it, when both arms then score
        ``tracking.arm_swap_margin`` higher together, its hand lies within
        ``arm_swap_reach`` of its predicted or measured place (``jump``, the search's
        ``_ArmJump``, when there is one: anywhere, a forearm 430-550 mm off scored 80-120
        higher, CMU salsa seed 1 frames 25, 36; the true one at frame 17 lay 140 mm from the
        measured hand), its hand ends at least
        ``arm_swap_distance`` from the other's, and its forearm has ``arm_swap_support`` of
        its volume in voxels of its own: (that state, both arms' score); else None. CMU
        salsa frame 17 (seeds 2, 3): the crossed hands part, the search finds the left arm
        right and moves the right one onto the left hand; taking that right arm as the true
        one searched the left arm to the right hand's place: both hands 200 mm off."""
        from .limb_search import LIMB_ANGLES, lower_part_support, search_limb

        cfg = self.config.tracking
        found, _, _ = search_limb(evidence, self.model, fitted, moved, params)
        P = np.asarray(self.model.points(found))
        if np.linalg.norm(P[LIMB_ANGLES[moved][4]] - P[LIMB_ANGLES[other][4]]) < (
            cfg.arm_swap_distance
        ):
            return None
        if jump is not None:
            hand = LIMB_ANGLES[moved][4]
            d = np.fmin(
                np.linalg.norm(P[hand] - jump.predicted[hand]),
                np.linalg.norm(P[hand] - jump.measured[hand]),
            )
            if not d <= cfg.arm_swap_reach:
                return None
        score = self._arm_pair_score(evidence, found, params)
        if score - self._arm_pair_score(evidence, fitted, params) < cfg.arm_swap_margin:
            return None
        if lower_part_support(evidence, self.model, found, moved, params) < cfg.arm_swap_support:
            return None
        return found, score

    def _keep_searched_arms(self, voxels: Any, searched_from: np.ndarray, found: np.ndarray):
        """After the labeling pass and the fit that follow a limb search: an arm the search
        replaced (its angles in ``found`` differ from ``searched_from``) whose hand the fit
        then moved more than ``tracking.arm_keep_distance`` away from the found one, onto a
        configuration that scores ``tracking.arm_keep_margin`` less against the voxels, gets
        the found angles back in the filter's state (the rest of the fit kept). The labels
        from the found arm can measure its hand where another part is, and the fit follows
        them: CMU salsa and jumps, seeds 0-3, 19 of 121 searched arms went from within 80 mm
        of the true hand to 100-260 mm off so, each scoring 20-130 voxels below the found."""
        from .limb_search import LIMB_ANGLES, VoxelEvidence, limb_score

        cfg = self.config.tracking
        if cfg.arm_keep_distance <= 0:
            return
        flt = self._filter
        x = np.asarray(flt.state, dtype=float)
        kept = x.copy()
        evidence = None
        params = _arm_search_params(cfg)
        for limb in ("arm_l", "arm_r"):
            *_, end, up_a, lo_a = LIMB_ANGLES[limb]
            idx = 7 + np.array(up_a + lo_a)
            if np.array_equal(found[idx], searched_from[idx]):
                continue
            y = x.copy()
            y[idx] = found[idx]
            if np.linalg.norm(self.model.points(y)[end] - self.model.points(x)[end]) <= (
                cfg.arm_keep_distance
            ):
                continue
            if evidence is None:
                evidence = VoxelEvidence.of(voxels)
            s_found = limb_score(evidence, self.model, y, limb, params)
            s_fit = limb_score(evidence, self.model, x, limb, params)
            if s_found - s_fit >= cfg.arm_keep_margin:
                kept[idx] = found[idx]
                log.debug("%s kept as searched (score %.0f, fitted %.0f)", limb, s_found, s_fit)
        if not np.array_equal(kept, x):
            flt.reset(kept, flt.covariance)

    def _forearm_supported(self, evidence, found, fitted, limb: str, params) -> bool:
        """Whether the limb search's arm ``found`` has voxels of its own along its forearm:
        at least ``tracking.arm_search_lower_support`` of the forearm's volume
        (voxmocap.limb_search.lower_part_support). A forearm the carving lost scores badly
        anywhere but folded over voxels the torso or its upper arm explain (studio jumping
        jack, seed 3: a forearm folded across the chest for 12 frames, hand 800-980 mm off);
        the fit's arm is kept then. A found forearm with less, but at least
        ``tracking.arm_search_weak_support``, is taken when the fitted one has at most half
        of it: then the fit's arm is no better founded (CMU walk: a thin forearm hanging by
        the thigh or raised in front, 0.12-0.2 of it in voxels of its own, against a fitted
        one through the hip or the chest with 0-0.05)."""
        cfg = self.config.tracking
        limit = cfg.arm_search_lower_support
        if limit <= 0:
            return True
        from .limb_search import lower_part_support

        support = lower_part_support(evidence, self.model, found, limb, params)
        if support >= limit:
            return True
        weak = cfg.arm_search_weak_support
        if 0 < weak <= support:
            fitted_support = lower_part_support(evidence, self.model, fitted, limb, params)
            if fitted_support <= 0.5 * support:
                log.debug(
                    "limb search: %s found with forearm support %.2f, the fit's %.2f: taken",
                    limb,
                    support,
                    fitted_support,
                )
                return True
        log.debug("limb search: %s found with forearm support %.2f, not taken", limb, support)
        return False

    def _arm_lost(self, limb: str, score: float) -> bool:
        """Count the frames in a row the arm's fitted configuration scored below
        ``tracking.arm_lost_score`` (with this frame's ``score``); whether it is lost (that
        for ``tracking.arm_lost_frames`` frames, or, with ``tracking.arm_lost_drop``, this
        frame's score that much below a last frame's of at least ``arm_search_score``)."""
        cfg = self.config.tracking
        bad = score < cfg.arm_lost_score
        self._arm_bad_frames[limb] = self._arm_bad_frames[limb] + 1 if bad else 0
        last, self._arm_last_score[limb] = self._arm_last_score[limb], float(score)
        if (
            bad
            and cfg.arm_lost_drop > 0
            and last is not None
            and last >= cfg.arm_search_score
            and last - score >= cfg.arm_lost_drop
        ):
            # tracking.arm_lost_drop: an arm that scored well the frame before and fell this
            # far is lost at once (CMU walk frame 29: a fast hand labeled across the chest)
            log.debug("%s lost: its score fell %.0f -> %.0f", limb, last, score)
            return True
        return self._arm_bad_frames[limb] >= cfg.arm_lost_frames

    def _fit_limb_to(self, labeled, state, rows, idx) -> np.ndarray:
        """``state`` with only the limb's angles (``idx``, Eq. 15 indices) fitted to the
        limb's measured points ``rows`` (the rest held: tiny variance, wide for the limb)."""
        from .pose_filter import ERROR_STATE_SIZE

        flt = self._limb_fitter
        if flt is None or flt.model is not self.model:
            flt = self._limb_fitter = self._new_filter(self.model)
        std = np.full(ERROR_STATE_SIZE, 1e-3)
        std[idx - 1] = 1.0  # rad: anywhere within the joint limits
        flt.reset(state, std)
        valid = np.zeros(len(labeled.valid), bool)
        valid[rows] = labeled.valid[rows]
        flt.update(labeled.points, valid)
        return flt.state

    def _hold_twists(self, flt: Any) -> None:
        """``filter.twist_hold``: the upper-arm twists' process noise for this frame's
        prediction, ``filter.twist_hold_factor`` of the configured one where the arm's elbow
        is bent less than ``filter.twist_hold`` degrees and the shoulder flexion is within
        ``filter.twist_hold_flexion`` of zero (or of 180°: |sin| below the limit's, away from
        the gimbal lock at ±90°) in the filter's state (the last frame's pose):
        with the elbow straight the twist moves no measured point and wandered with the
        labeling's noise, and a wrong twist turns the next frame's bent forearm."""
        f = self.config.filter
        if f.twist_hold <= 0.0:
            return
        if self._process_std is None or self._process_std[0] is not f:
            from .pose_filter import DEFAULT_PROCESS_NOISE, group_std

            # the configured noise, once per [filter] section (the per-frame copy is held)
            base = group_std(self._filter_kwargs()["process_noise"], DEFAULT_PROCESS_NOISE)
            self._process_std = (f, base)
        q = self._process_std[1].copy()
        x = flt.state
        for twist, elbow, flexion in ((12, 14, 10), (13, 15, 11)):  # error-state indices
            if abs(x[elbow + 1]) < np.radians(f.twist_hold) and abs(
                np.sin(x[flexion + 1])
            ) < np.sin(np.radians(f.twist_hold_flexion)):
                q[twist] *= f.twist_hold_factor
        flt.process_std = q

    def _extrapolate(self, flt: Any) -> None:
        """Move the prediction on by a fraction of the last frame-to-frame motion
        (``filter.velocity_*``; all zero is the paper's identity transition). At 10 Hz a
        running or turning person moves farther between frames than the head search and the
        gate reach from a standing prediction."""
        from .body import axis_angle_to_rotation, make_state, rotation_to_axis_angle

        f = self.config.filter
        if self._velocity is None:
            return
        v_t, dR, v_a = self._velocity
        x = flt.state
        w, th = rotation_to_axis_angle(dR)
        R = axis_angle_to_rotation(w, f.velocity_rotation * th) @ axis_angle_to_rotation(
            x[3:6], x[6]
        )
        moved = make_state(x[:3] + f.velocity_translation * v_t, R, x[7:] + f.velocity_angles * v_a)
        flt.reset(moved, flt.covariance)  # clamped to the joint limits

    def _remember(self, result: FrameResult) -> None:
        """Keep the frame-to-frame motion of the last two good tracked frames."""
        from .body import axis_angle_to_rotation

        if result.status != "tracking" or result.reason:
            self._velocity, self._previous = None, None
            return
        x = np.asarray(result.state, dtype=float)
        p = self._previous
        if p is not None:
            dR = axis_angle_to_rotation(x[3:6], x[6]) @ axis_angle_to_rotation(p[3:6], p[6]).T
            self._velocity = (x[:3] - p[:3], dR, x[7:] - p[7:])
        self._previous = x

    def _try_other_orientation(self, predicted: np.ndarray, labeled: Any, update: Any) -> Any:
        """Sec. 7.3 deferred decision after a re-acquisition: fit the mirrored left/right
        assignment too; swap to it when it fits clearly better, keep the current one when
        that does, else wait a frame (at most ``acquisition.max_frames``)."""
        model = self.model
        mirrored = model.with_orientation(-model.orientation)
        other = self._new_filter(mirrored)
        other.reset(model.flip_state(predicted))
        alt = other.update(labeled.points, labeled.valid)
        n_valid = int(np.sum(labeled.valid))
        self._undecided_frames += 1
        if self._clearly_better(alt.fit_error, update.fit_error, n_valid):
            self._filter = self._as_person_filter(other)  # left and right were swapped
            self.orientation = 1
            return alt
        if self._clearly_better(update.fit_error, alt.fit_error, n_valid):
            self.orientation = 1
        elif self._undecided_frames >= self.config.acquisition.max_frames:
            self.orientation = 1
        return update

    def _accept(self, update: Any, result: FrameResult, acquiring: bool, state: Any) -> None:
        """Record the fitted pose and judge the frame (track-loss detection)."""
        cfg = self.config.tracking
        n_used = int(np.sum(update.used))
        mean_error = update.fit_error / n_used if n_used else float("inf")
        result.state = np.asarray(state, dtype=float)
        result.joints = self.model.points(result.state)
        result.fit_error = mean_error
        result.status = "acquiring" if acquiring else "tracking"
        if n_used < cfg.min_valid_points:
            result.reason = f"{n_used} points used, fewer than tracking.min_valid_points"
        elif mean_error > cfg.max_fit_error:
            result.reason = f"mean fit error {mean_error:.0f} mm above tracking.max_fit_error"
        if result.reason:
            self._bad_frames += 1
            if self._bad_frames >= cfg.max_bad_frames:
                log.info("frame %d: track lost (%s)", result.frame, result.reason)
                result.status, result.state, result.joints = "lost", None, None
        else:
            self._bad_frames = 0

    # -- checkpoint ----------------------------------------------------------------------------
    def wrists(self, result: FrameResult) -> np.ndarray:
        """(2, 3) mm, left then right: the wrists of the frame just processed, measured from its
        lower arms' voxels (``[wrist]``, :mod:`voxmocap.wrist`; beyond the paper, whose lower
        arm is rigid from the elbow to the fingertips); NaN without a pose. Not part of
        ``process`` (0.5-0.8 ms a frame): call it for the frames that need wrists, before the
        next frame (it measures with the current body model). ``voxmocap run`` writes the same
        into ``wrists.csv``; :func:`voxmocap.wrist.frame_wrists` also returns which wrist
        (measured or the straight arm's) and the measured bend."""
        from .wrist import WristParams, frame_wrists

        return frame_wrists(result, self.model, WristParams.from_config(self.config))[0]

    def snapshot(self) -> dict:
        """Everything needed to continue tracking later, as plain JSON-able values (except a
        body acquisition in progress, see :attr:`acquiring_body`)."""
        snap: dict[str, Any] = {
            "frame_index": self.frame_index,
            "phase": self._phase,
            "bad_frames": self._bad_frames,
            "undecided_frames": self._undecided_frames,
            "orientation": self.orientation,
            "dimensions_learned": self.dimensions_learned,
            "dimensions": None if self.model is None else self.model.dimensions,
            "model_orientation": None if self.model is None else self.model.orientation,
            "history": [dict(h) for h in self.acquisition_history],  # a copy: it grows
            "model_check": self.model_check,
            "rejected_models": self._rejected_models,
            "heights": list(self._heights),
            "kept_heights": self._kept_heights,
            "check": None if self._check is None else self._check.values(),
            "last_status": self.status,
            "filter": None,
            "previous": None if self._previous is None else self._previous.tolist(),
            "handover": self._handover,
            "arm_bad_frames": dict(self._arm_bad_frames),
            "arm_last_score": dict(self._arm_last_score),
            "head_top": list(self._head_top),
            "velocity": None
            if self._velocity is None
            else [np.asarray(v).tolist() for v in self._velocity],
            "filter_frame": self._filter_frame,
        }
        if self._filter is not None:
            snap["filter"] = {
                "state": self._filter.state.tolist(),
                "covariance": self._filter.covariance.tolist(),
            }
        return snap

    def restore(self, snap: Mapping[str, Any]) -> None:
        """Continue from a :meth:`snapshot` (taken by a tracker with the same cameras and
        configuration)."""
        from .body import BodyModel

        try:
            self.frame_index = int(snap["frame_index"])
            self._phase = str(snap["phase"])
            self._bad_frames = int(snap["bad_frames"])
            self._undecided_frames = int(snap["undecided_frames"])
            self.orientation = snap["orientation"]
            self.dimensions_learned = bool(snap["dimensions_learned"])
            self.acquisition_history = list(snap["history"])
            self.model_check = snap.get("model_check")
            self._rejected_models = int(snap.get("rejected_models", 0))
            self._heights = [float(h) for h in snap.get("heights", [])]
            kept = snap.get("kept_heights")
            self._kept_heights = None if kept is None else [float(h) for h in kept]
            self._check = None
            if snap.get("check") is not None:
                self._start_check()
                if self._check is not None:
                    self._check.restore(snap["check"])
            self._last_status = snap["last_status"]
            dims = snap["dimensions"]
            self.model = None if dims is None else BodyModel(dims, int(snap["model_orientation"]))
            self._filter = None
            if snap["filter"] is not None:
                self._filter = self._new_filter(self.model)
                self._filter.reset(
                    np.asarray(snap["filter"]["state"]), np.asarray(snap["filter"]["covariance"])
                )
            prev, vel = snap.get("previous"), snap.get("velocity")
            self._previous = None if prev is None else np.asarray(prev, dtype=float)
            self._handover = bool(snap.get("handover", False))
            bad = snap.get("arm_bad_frames") or {}
            self._arm_bad_frames = {k: int(bad.get(k, 0)) for k in ("arm_l", "arm_r")}
            last = snap.get("arm_last_score") or {}
            self._arm_last_score = {
                k: None if last.get(k) is None else float(last[k]) for k in ("arm_l", "arm_r")
            }
            total, count = snap.get("head_top", (0.0, 0))
            self._head_top = [float(total), int(count)]
            self._velocity = None if vel is None else tuple(np.asarray(v, float) for v in vel)
            self._roi_frames = None  # the next colour frame is segmented whole
            held = snap.get("filter_frame")
            self._filter_frame = None if held is None or self._filter is None else int(held)
            self._held = None if self._filter_frame is None else self._filter.state
            # An acquisition in progress restarts at the next frame (its Bayesian network and
            # hypotheses are not part of the snapshot); the refinement of a crouched start's
            # lengths while standing (``_refine_standing``) does not go on.
            self._acquirer = None
            self._standing_refiner = None
            self._calf_refiner = None
            self._height_refiner = None
            self._arm_frames, self._arm_values = 0, []  # nor the arms' (``_refine_arms``)
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"snapshot: not a Tracker snapshot ({exc!r})") from None
        if self._phase not in ("acquire", "track"):
            raise ValueError(f"snapshot: unknown phase {self._phase!r}")

    # -- the labeling and acquisition stages (Sec. 6.2, 7.1; voxmocap.labeling/acquisition) --
    def _frame_labeling(self, predicted: np.ndarray) -> Any:
        """The labeling's parameters for a frame predicted at ``predicted``: with
        ``tracking.neck_from_vertex``, an upper arm of the prediction raised above the
        horizontal (along the torso axis) and the head's top-to-neck distance measured in
        earlier frames with the arms down, the neck is placed that far below the top of the
        head (``LabelingParams.vertex_neck_length``). With an arm so raised, the head search
        also takes the highest of the candidates within ``tracking.head_top_margin_raised``
        of the best (``LabelingParams.head_top_margin``; 0.1 by default): a prediction
        lagging the jump sits between the head above and the shoulder beside a raised arm,
        whose crust won (jumping jack seeds 0 and 1, frames 31 and 27: head 185-205 mm off,
        the body after it); of those, crusts on a predicted upper arm are passed over
        (``tracking.head_top_upper_arm_distance``): the upper arm raised beside the head is as
        high as the head. With the prediction's hands within ``tracking.arm_clasp_distance``
        the lower arms keep their predicted directions in the labeling's re-aiming passes
        (``LabelingParams.hold_lower_arms``)."""
        t = self.config.tracking
        total, n = self._head_top
        vertex = t.neck_from_vertex and n >= _HEAD_TOP_FRAMES
        raised_margin = t.head_top_margin_raised > 0.0
        changes: dict[str, Any] = {}
        if self._clasped(predicted):
            changes["hold_lower_arms"] = True
        if (vertex or raised_margin) and self._arm_raised(predicted):
            if vertex:
                changes["vertex_neck_length"] = total / n
            if raised_margin:
                changes["head_top_margin"] = t.head_top_margin_raised
        if not changes:
            return self._track_labeling
        return dataclasses.replace(self._track_labeling, **changes)

    def _clasped(self, state: np.ndarray) -> bool:
        """Whether ``state`` holds the hands together: its two fingertips within
        ``tracking.arm_clasp_distance``, and so were those of the last tracked frame's pose,
        neither hand farther than ``_CLASP_MOVE`` of that from where it was then, both above
        the hips. Clasped hands move slowly (CMU salsa frames 2-16: 12-50 mm a frame); a
        prediction that moved them on fast (seed 0 frame 30: 300 mm) needs the labeling's
        re-aiming."""
        limit = self.config.tracking.arm_clasp_distance
        if limit <= 0.0:
            return False
        points = np.asarray(self.model.points(state))
        P = points[[17, 18]]
        if np.linalg.norm(P[0] - P[1]) >= limit:
            return False
        # held in front of the body, above the hips: hands together below them lie against
        # the thighs (CMU walk seed 3 frames 3-5: both forearms fitted across the hip)
        up = np.asarray(self.model.part_poses(state))[0, :3, 2]
        if ((P - points[[13, 14]].mean(axis=0)) @ up).min() <= 0.0:
            return False
        if self._previous is None:
            return True
        Q = np.asarray(self.model.points(self._previous))[[17, 18]]
        return bool(
            np.linalg.norm(Q[0] - Q[1]) < limit
            and np.linalg.norm(P - Q, axis=1).max() < _CLASP_MOVE * limit
        )

    def _arm_elevations(self, state: np.ndarray) -> list[tuple[float, float]]:
        """Per arm of ``state``: the sines of its upper arm's elevation above the horizontal
        and of its angle out of the torso's frontal plane (forward or back)."""
        from .body import POINT_NAMES

        P = self.model.points(state)
        R = self.model.part_poses(state)[_TORSO][:3, :3]
        out = []
        for s in "lr":
            d = R.T @ (P[POINT_NAMES.index(f"elbow_{s}")] - P[POINT_NAMES.index(f"shoulder_{s}")])
            n = max(float(np.linalg.norm(d)), 1e-9)
            out.append((float(d[2]) / n, abs(float(d[0])) / n))
        return out

    def _arm_raised(self, state: np.ndarray) -> bool:
        """Whether an upper arm of ``state`` points over 15 degrees above the horizontal and
        less than 30 degrees out of the torso's frontal plane: an arm raised beside (or over)
        the head, whose hull joins the head's. Raised in front (squat, reach) the border neck
        was right and the torso from the vertex 10-20 mm low."""
        return any(up > _RAISED_SIN and out < 0.5 for up, out in self._arm_elevations(state))

    def _learn_head_top(self, labeled: Any, params: Any) -> None:
        """Add the head's top-to-neck distance of a frame labeled with the head's border
        (arms down): twice the distance of the head point from the neck
        (``LabelingParams.axis_centroids``: the head point is half way to the top)."""
        if not self.config.tracking.neck_from_vertex or params.vertex_neck_length > 0.0:
            return
        if any(up > 0.0 for up, _ in self._arm_elevations(self._filter.state)):
            return  # only with both elbows below the shoulders
        if not (labeled.valid[_HEAD] and labeled.valid[_NECK]):
            return
        top = 2.0 * float(np.linalg.norm(labeled.points[_HEAD] - labeled.points[_NECK]))
        self._head_top = [self._head_top[0] + top, self._head_top[1] + 1]

    def _label(self, voxels: Any, predicted: np.ndarray, params: Any) -> Any:
        """Sec. 6.2: voxels (a VoxelSet or its OccupancyGrid) labeled from the prediction
        with the frame's LabelingParams ``params`` (``_frame_labeling``); ``.labels`` (M,),
        ``.points`` (23, 3) and ``.valid`` (23,)."""
        try:
            from .labeling import label_voxels
        except ImportError:
            raise _missing_stage("voxel labeling (voxmocap.labeling, Sec. 6.2)") from None
        labels = label_voxels(voxels, self.model, predicted, params)
        if not np.all(np.isfinite(labels.points[labels.valid])):
            raise AssertionError("labeling marked a non-finite point valid")
        return labels


# Clasped hands move slowly: a pose whose hands moved more than this fraction of
# tracking.arm_clasp_distance since the last tracked frame is not held as clasped.
_CLASP_MOVE = 0.25


def _arm_search_params(cfg: Any) -> Any:
    """The arms' LimbSearchParams from the ``tracking`` section ``cfg``."""
    from .limb_search import LimbSearchParams

    return LimbSearchParams(
        keep_start=cfg.limb_search_keep_start,
        torso_shrink=cfg.arm_search_torso_shrink,
        forearms_cross=cfg.arm_search_forearms_cross,
        limb_margin=cfg.arm_search_limb_margin,
        stay_weight=cfg.arm_search_stay_weight,
        torso_extend=cfg.arm_search_torso_extend,
        torso_margin=cfg.arm_search_torso_margin,
        torso_empty=cfg.arm_search_torso_empty,
        hand_empty=cfg.arm_search_hand_empty,
    )


@dataclass
class _ArmJump:
    """The limb search's penalty on an arm placed far from where the prediction has it: the
    voxels alone can prefer a wrong forearm (CMU salsa, arms crossed in front: a forearm
    hanging along the thigh's hull covers more voxels than the true one through the torso's
    front). Per mm that the elbow or the hand lies beyond ``allow`` from both its predicted
    and its measured place (the labeling's point, when valid: the prediction can be the wrong
    one), ``weight`` voxels of score are lost (``tracking.arm_jump_weight``); ``allow`` is
    ``tracking.arm_jump_allow`` plus ``arm_jump_speed`` times the point's predicted motion
    since the last frame."""

    predicted: np.ndarray  # (23, 3) mm
    measured: np.ndarray  # (23, 3) mm, NaN where the labeling measured nothing
    allow: np.ndarray  # (23,) mm
    weight: float
    # (23, 3) mm: the limbs' angles of the frame before the last on the predicted torso
    # (tracking.arm_jump_earlier), or None; its allowance has two frames' motion, (23,) mm
    earlier: np.ndarray | None = None
    allow_earlier: np.ndarray | None = None

    @classmethod
    def of(cls, tracker: Any, predicted_state: np.ndarray, labeled: Any) -> _ArmJump | None:
        cfg = tracker.config.tracking
        # The first frame after an acquisition (or a bad frame) has no tracked arm to keep to.
        if cfg.arm_jump_weight <= 0 or tracker._previous is None:
            return None
        P = np.asarray(tracker.model.points(predicted_state))
        moved = np.linalg.norm(P - tracker.model.points(tracker._previous), axis=1)
        allow = cfg.arm_jump_allow + cfg.arm_jump_speed * moved
        measured = np.where(labeled.valid[:, None], labeled.points, np.nan)
        earlier = None
        if cfg.arm_jump_earlier and tracker._velocity is not None:
            # the last frame's arm can be the wrong one (CMU walk frame 28: a forearm swung up
            # in front read across the chest): where the arm was a frame before it is a place
            # to keep to as well, on this frame's predicted torso
            x = np.array(predicted_state, dtype=float, copy=True)
            x[7:] = tracker._previous[7:] - tracker._velocity[2]
            earlier = np.asarray(tracker.model.points(x))
        allow_earlier = allow + cfg.arm_jump_speed * moved
        return cls(P, measured, allow, cfg.arm_jump_weight, earlier, allow_earlier)

    def penalty(self, points: np.ndarray, limb: str) -> float:
        return self.weight * self.excess(points, limb)

    def excess(self, points: np.ndarray, limb: str) -> float:
        """The mm by which the limb's elbow and hand in ``points`` lie beyond their
        allowances (summed): what :meth:`penalty` charges per ``weight``."""
        from .limb_search import LIMB_ANGLES

        rows = list(LIMB_ANGLES[limb][3:5])  # middle (elbow), end (hand)
        p = np.asarray(points)[rows]
        d = np.linalg.norm(p - self.predicted[rows], axis=1)
        d_meas = np.linalg.norm(p - self.measured[rows], axis=1)
        excess = np.maximum(np.fmin(d, d_meas) - self.allow[rows], 0.0)
        if self.earlier is not None:
            d_early = np.linalg.norm(p - self.earlier[rows], axis=1)
            excess = np.fmin(excess, np.maximum(d_early - self.allow_earlier[rows], 0.0))
        return float(np.sum(excess))


def _upright_as(state: np.ndarray, reference: np.ndarray, max_angle: float = 45.0) -> bool:
    """Whether the torso axis of ``state`` lies within ``max_angle`` degrees of that of
    ``reference`` (both 23-parameter states)."""
    from .body import axis_angle_to_rotation

    a = axis_angle_to_rotation(state[3:6], state[6])[:, 2]
    b = axis_angle_to_rotation(reference[3:6], reference[6])[:, 2]
    return bool(np.dot(a, b) >= np.cos(np.deg2rad(max_angle)))


def _widen(prior_mean: np.ndarray, prior: np.ndarray, found: np.ndarray, idx, sigma: float):
    """The prediction takes a searched limb's angles ``found[idx]`` (Eq. 15 indices), their
    variance widened to ``sigma`` (rad) and decorrelated; in place."""
    prior_mean[idx] = found[idx]
    e = idx - 1  # error-state index of an angle (Eq. 15 without omega0's extra entry)
    prior[e, :] = 0.0
    prior[:, e] = 0.0
    prior[e, e] = sigma**2


def _limb_explained(update: Any, rows: list[int], residual: float) -> bool:
    """Whether the fit explains a limb: its middle and end points (``rows`` = upper, lower,
    middle, end, Table 2 indices) were used, and its used points lie within ``residual`` mm
    of the fit on average (``tracking.limb_search_residual``)."""
    used = update.used[rows]
    if not used[2:].all():
        return False
    return float(np.linalg.norm(update.residual[rows][used], axis=1).mean()) <= residual


def _max_misses(value: int) -> int:
    """carve.max_misses, -1 resolved: 0, whether the tracker segments colour frames or not.
    One allowed miss was needed while the segmentation lost 4-5 % of the person (walk from
    colour: 376 -> 46 mm); with the neighbourhood test it loses ~1 % and the intersection is
    better on the whole (studio colour, 60 frames, MPJPE with 0 / 1 misses: walk 28.9 / 25.2,
    squat 31.6 / 31.2, turn 31.2 / 29.2, CMU walk 58.2 / 80.9 mm)."""
    return 0 if value < 0 else int(value)


def _person_frame(model: Any, state: np.ndarray) -> tuple[Any, np.ndarray]:
    """(model, state) with orientation +1, so that point names are the person's own sides."""
    if model.orientation == 1:
        return model, state
    return model.with_orientation(1), model.flip_state(state)


def _n_valid(labels: Any) -> int:
    valid = getattr(labels, "valid", None)
    return 0 if valid is None else int(np.sum(valid))


class StageUnavailable(RuntimeError):
    """A pipeline stage this build of voxmocap does not have."""


def _missing_stage(what: str) -> StageUnavailable:
    return StageUnavailable(f"{what} is not available in this build of voxmocap")
