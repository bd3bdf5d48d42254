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

import logging
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .config import Config, default_config

log = logging.getLogger("voxmocap")

__all__ = ["FrameResult", "Tracker"]

STATUSES = ("acquiring", "tracking", "lost")
# A silhouette with fewer foreground pixels than this counts as empty (a dropped view).
EMPTY_VIEW_PIXELS = 50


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

    STAGES = ("segment", "carve", "acquire", "label", "filter")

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
        self._carver = Carver(
            self.cameras,
            cfg.carve.voxel_size,
            self.volume,
            samples=cfg.carve.samples,
            outside=cfg.carve.outside,
            min_views=cfg.carve.min_views,
        )
        self._cleanup = None
        if cfg.segment.cleanup:
            from .segment import Cleanup

            self._cleanup = Cleanup(
                min_area=cfg.segment.min_area, max_hole_area=cfg.segment.max_hole_area
            )
        self._fixed_dimensions = None if dimensions is None else dict(dimensions)
        self.reset(forget_body=True)

    # -- state -----------------------------------------------------------------------------
    def reset(self, forget_body: bool = False) -> None:
        """Start over at the next frame: acquire the pose again (and the body too if
        ``forget_body``, else keep the dimensions learned so far)."""
        self.frame_index = 0 if forget_body else getattr(self, "frame_index", 0)
        if forget_body:
            self.model = None
            self.orientation: int | None = None
            self.dimensions_learned = self._fixed_dimensions is not None
            self.acquisition_history: list[dict] = []
            self._acquisition_state: Any = None
        self._filter: Any = None
        self._phase = "acquire"  # acquire → refine (lengths) → track; lost → acquire
        self._bad_frames = 0
        self._refine_frames = 0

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
            self._track(voxels, result)
        self._last_status = result.status
        return result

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
        from .segment import segment

        with _Timer(timings, "segment"):
            return [
                segment(img, bg, self._cleanup)
                for img, bg in zip(images, self.background, strict=True)
            ]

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

    # -- acquisition (Sec. 7) ----------------------------------------------------------------
    def _new_filter(self, model: Any) -> Any:
        from .pose_filter import PoseFilter

        f = self.config.filter
        return PoseFilter(
            model,
            process_noise={
                "translation": f.process_noise_translation,
                "orientation": f.process_noise_orientation,
                "neck": f.process_noise_neck,
                "shoulder": f.process_noise_shoulder,
                "elbow": f.process_noise_elbow,
                "hip": f.process_noise_hip,
                "knee": f.process_noise_knee,
            },
            measurement_sigma=f.measurement_noise,
            max_iterations=f.iterations,
            gate=f.gate,
        )

    def _acquire(self, voxels: Any, result: FrameResult) -> None:
        """Sec. 7.1 initial localisation, then the EKF fit with both left/right orientations
        (Sec. 7.3); the better one is kept, decided once it is clearly better."""
        from .body import BodyModel

        t = result.timings_ms
        with _Timer(t, "acquire"):
            found = self._initial_localization(voxels)
        result.labels = found.labels
        if found.points is None or int(np.sum(found.valid)) < self.config.tracking.min_valid_points:
            n = 0 if found.valid is None else int(np.sum(found.valid))
            result.reason = f"acquisition found {n} of 23 points"
            return
        if self.model is None:
            self.model = BodyModel(found.dimensions)
            self._start_refinement(found)
        with _Timer(t, "filter"):
            fits = {}
            orientations = (self.orientation,) if self.orientation else (1, -1)
            for o in orientations:
                model = self.model.with_orientation(o)
                flt = self._new_filter(model)
                flt.reset(self._initial_state(found, model))
                update = flt.update(found.points, found.valid)
                fits[o] = (update.fit_error, flt, update)
        best = min(fits, key=lambda o: fits[o][0])
        if self.orientation is None and len(fits) == 2:
            errors = sorted(f[0] for f in fits.values())
            margin = self.config.acquisition.orientation_margin
            if errors[1] > 0 and (errors[1] - errors[0]) / errors[1] > margin:
                self.orientation = best  # Sec. 7.3: a significant difference decides
        self.model = self.model.with_orientation(best)
        _, self._filter, update = fits[best]
        self._accept(update, result, acquiring=True)
        self._phase = "track" if self.dimensions_learned else "refine"
        if result.status == "lost":
            self._lose()

    def _start_refinement(self, found: Any) -> None:
        """Sec. 7.2: the Bayesian network gets the person's height (minus the head) once."""
        from .bayes import BodyLengthNetwork, BodyLengthParams

        if self.dimensions_learned:
            return
        self._bn = BodyLengthNetwork(
            BodyLengthParams(tolerance=self.config.acquisition.convergence)
        )
        dims = self.model.dimensions
        standing = found.height - dims["head"]["length"]
        measured = sum(dims[p]["length"] for p in ("torso", "thigh_l", "calf_l"))
        self._bn.set_height(standing, measured_sum=measured)
        self._refine_frames = 0
        self.acquisition_history.append(
            {
                "frame": self.frame_index - 1,
                "stage": "initial",
                "height_mm": found.height,
                "dimensions": dims,
            }
        )

    def _refine(self, labeled: Any, state: np.ndarray) -> None:
        """One Sec. 7.2 refinement step: the limb lengths measured by this frame's labeling
        go into the network (left and right averaged); the model takes its posterior
        lengths."""
        from .body import POINT_NAMES, BodyModel

        index = {n: i for i, n in enumerate(POINT_NAMES)}
        lengths = getattr(labeled, "lengths", None) or {}
        ends = {
            "upper_arm": ("shoulder", "elbow"),
            "lower_arm": ("elbow", "fingertips"),
            "thigh": ("hip", "knee"),
            "calf": ("knee", "foot"),
        }

        def measured_length(part: str, side: str) -> float:
            value = lengths.get(f"{part}_{side}")
            if value is not None:
                return float(value)
            # Without a measured length: the distance between the part's end points.
            i, j = (index[f"{e}_{side}"] for e in ends[part])
            if labeled.valid[i] and labeled.valid[j]:
                return float(np.linalg.norm(labeled.points[i] - labeled.points[j]))
            return float("nan")

        measured = {p: [measured_length(p, s) for s in ("l", "r")] for p in ends}
        estimate = self._bn.update(measured)
        dims = self.model.dimensions
        dims["torso"]["length"] = estimate.lengths["torso"]
        for part in ("thigh", "calf", "upper_arm", "lower_arm"):
            for side in ("l", "r"):
                dims[f"{part}_{side}"]["length"] = estimate.lengths[part]
        self._refine_frames += 1
        self.acquisition_history.append(
            {
                "frame": self.frame_index - 1,
                "stage": "refine",
                "measured_mm": measured,
                "lengths_mm": estimate.lengths,
                "change_mm": estimate.change,
            }
        )
        covariance = self._filter.covariance
        self.model = BodyModel(dims, orientation=self.model.orientation)
        self._filter = self._new_filter(self.model)
        self._filter.reset(state, covariance)
        if estimate.converged or self._refine_frames >= self.config.acquisition.max_frames:
            self.dimensions_learned = True
            self._phase = "track"

    # -- tracking (Sec. 6) -------------------------------------------------------------------
    def _track(self, voxels: Any, result: FrameResult) -> None:
        t = result.timings_ms
        flt = self._filter
        with _Timer(t, "filter"):
            flt.predict()
        predicted = flt.state
        with _Timer(t, "label"):
            labeled = self._label(voxels, predicted)
        result.labels = labeled.labels
        with _Timer(t, "filter"):
            update = flt.update(labeled.points, labeled.valid)
            if self.orientation is None:
                update = self._try_other_orientation(predicted, labeled, update)
        refining = self._phase == "refine"
        if refining:
            with _Timer(t, "acquire"):
                self._refine(labeled, update.state)
        self._accept(update, result, acquiring=refining)
        if result.status == "lost":
            self._lose()

    def _try_other_orientation(self, predicted: np.ndarray, labeled: Any, update: Any) -> Any:
        """Sec. 7.3 deferred decision: fit the mirrored assignment too; switch when it fits
        clearly better, decide for the current one when it does, else wait a frame."""
        model = self.model
        other = self._new_filter(model.with_orientation(-model.orientation))
        other.reset(model.flip_state(predicted), self._filter.covariance)
        alt = other.update(labeled.points, labeled.valid)
        worse, better = max(update.fit_error, alt.fit_error), min(update.fit_error, alt.fit_error)
        decided = (
            worse > 0 and (worse - better) / worse > self.config.acquisition.orientation_margin
        )
        self._undecided_frames = getattr(self, "_undecided_frames", 0) + 1
        if alt.fit_error < update.fit_error and decided:
            self.model = other.model
            self._filter = other
            update = alt
        if decided or self._undecided_frames >= self.config.acquisition.max_frames:
            self.orientation = self.model.orientation
        return update

    def _accept(self, update: Any, result: FrameResult, acquiring: bool) -> None:
        """Record the fitted pose and judge the frame (track-loss detection)."""
        cfg = self.config.tracking
        n_used = int(np.sum(update.used))
        mean_error = update.fit_error / n_used if n_used else float("inf")
        result.state = np.asarray(update.state, dtype=float)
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
    def snapshot(self) -> dict:
        """Everything needed to continue tracking later, as plain JSON-able values."""
        snap: dict[str, Any] = {
            "frame_index": self.frame_index,
            "phase": self._phase,
            "bad_frames": self._bad_frames,
            "refine_frames": self._refine_frames,
            "undecided_frames": getattr(self, "_undecided_frames", 0),
            "orientation": self.orientation,
            "dimensions_learned": self.dimensions_learned,
            "dimensions": None if self.model is None else self.model.dimensions,
            "model_orientation": None if self.model is None else self.model.orientation,
            "history": self.acquisition_history,
            "last_status": self.status,
            "filter": None,
            "bn": None,
        }
        if self._filter is not None:
            snap["filter"] = {
                "state": self._filter.state.tolist(),
                "covariance": self._filter.covariance.tolist(),
            }
        bn = getattr(self, "_bn", None)
        if bn is not None:
            snap["bn"] = {"height": bn.height, "lengths": bn.lengths}
        return snap

    def restore(self, snap: Mapping[str, Any]) -> None:
        """Continue from a :meth:`snapshot` (taken by a tracker with the same cameras and
        configuration)."""
        from .body import BodyModel

        try:
            self.frame_index = int(snap["frame_index"])
            self._phase = str(snap["phase"])
            self._bad_frames = int(snap["bad_frames"])
            self._refine_frames = int(snap["refine_frames"])
            self._undecided_frames = int(snap["undecided_frames"])
            self.orientation = snap["orientation"]
            self.dimensions_learned = bool(snap["dimensions_learned"])
            self.acquisition_history = list(snap["history"])
            self._last_status = snap["last_status"]
            dims = snap["dimensions"]
            self.model = None if dims is None else BodyModel(dims, int(snap["model_orientation"]))
            self._filter = None
            if snap["filter"] is not None:
                self._filter = self._new_filter(self.model)
                self._filter.reset(
                    np.asarray(snap["filter"]["state"]), np.asarray(snap["filter"]["covariance"])
                )
            if snap["bn"] is not None:
                from .bayes import BodyLengthNetwork, BodyLengthParams

                self._bn = BodyLengthNetwork(
                    BodyLengthParams(tolerance=self.config.acquisition.convergence)
                )
                self._bn.height = snap["bn"]["height"]
                self._bn.lengths = snap["bn"]["lengths"]
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"snapshot: not a Tracker snapshot ({exc!r})") from None
        if self._phase not in ("acquire", "refine", "track"):
            raise ValueError(f"snapshot: unknown phase {self._phase!r}")

    # -- the labeling and acquisition stages (Sec. 6.2, 7.1; voxmocap.labeling/acquisition) --
    def _initial_localization(self, voxels: Any) -> Any:
        raise _missing_stage("model acquisition (voxmocap.acquisition, Sec. 7.1)")

    def _label(self, voxels: Any, predicted: np.ndarray) -> Any:
        """Sec. 6.2: voxels labeled from the prediction; ``.labels`` (M,), ``.points`` (23, 3)
        and ``.valid`` (23,)."""
        try:
            from .labeling import label_voxels
        except ImportError:
            raise _missing_stage("voxel labeling (voxmocap.labeling, Sec. 6.2)") from None
        labels = label_voxels(voxels, self.model, predicted)
        if not np.all(np.isfinite(labels.points[labels.valid])):
            raise AssertionError("labeling marked a non-finite point valid")
        return labels

    def _initial_state(self, found: Any, model: Any) -> np.ndarray:
        raise _missing_stage("model acquisition (voxmocap.acquisition, Sec. 7.1)")


def _missing_stage(what: str) -> RuntimeError:
    return RuntimeError(f"{what} is not available in this build of voxmocap")
