"""Silhouettes from colour frames: Horprasert background subtraction and mask clean-up.

The paper segments each camera image with Horprasert, Harwood and Davis (1999), "which
eliminates shadows and highlights and produces good quality silhouettes" (Mikić et al.,
Sec. 4). That method models every pixel of the empty scene by its mean colour ``E_i`` and
per-channel spread ``s_i`` and measures a new colour ``I`` by two distortions:

* brightness distortion ``alpha_i``: the scale of ``E_i`` closest to ``I`` (1 = unchanged,
  < 1 darker, > 1 brighter), and
* chromaticity distortion ``CD_i``: the distance of ``I`` from ``alpha_i E_i``, in units of
  ``s_i``.

Both are normalised per pixel by their RMS over the background frames (``a_i``, ``b_i``), so
one set of thresholds serves every pixel; thresholds come from a target detection rate on the
histograms of the normalised values over the training frames (each frame measured against the
statistics of the others, leave-one-out, so that the rate holds for new frames). A pixel is
*foreground* when its colour changed (``CD^ > tau_cd``) or it is too dark to be a shadow;
otherwise *background* when its brightness is within ``(tau_alpha2, tau_alpha1)``, *shadow*
when darker, *highlight* when brighter. A brightening beyond ``alpha_max`` (default 1.5) is
foreground: lighting hardly brightens an empty room by half, the specular spot on hair or skin
does. The per-pixel kernels are in the C++ core (``cpp/src/segment.cpp``).

Our extension, the neighbourhood chromaticity test (``window``, see ``BackgroundModel.fit``):
a pixel the per-pixel rule doubts about (shadow, highlight, or distortions beyond 0.35 of the
thresholds) is foreground when the mean colour of its 3x3 neighbourhood is chromatically
distorted and the pixel shares that change; the mask grows into such pixels from the
foreground (at most 8 px). Skin over a brown floor and grey cloth over a grey wall, which are
shadow pixel by pixel, are person again; floor shadows keep the floor's chromaticity.

The raw foreground is then cleaned up (:class:`Cleanup`, in C++; ``Cleanup.apply_opencv`` is
the same with OpenCV calls): opening removes speckle,
closing bridges small gaps, connected components smaller than ``min_area`` are dropped and
holes smaller than ``max_hole_area`` are filled.

Frames are ``(H, W, 3) uint8`` arrays in any channel order (OpenCV's BGR is fine: the
distortions are symmetric in the channels).
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Iterable
from pathlib import Path

import cv2
import numpy as np

from . import _core

BACKGROUND = 0
FOREGROUND = 1
SHADOW = 2
HIGHLIGHT = 3
CLASS_NAMES = ("background", "foreground", "shadow", "highlight")

# Colours (BGR) of the four classes in debug images.
CLASS_COLOURS = np.array([[0, 0, 0], [255, 255, 255], [160, 60, 0], [0, 200, 255]], dtype=np.uint8)

DEFAULT_DETECTION_RATE = 0.999
# Radius (pixels) of the neighbourhood chromaticity test (``BackgroundModel.window``): 3x3.
# Studio walk, 6 cameras x 10 frames: the person pixels missed fell from 4.5 % to ~1 % (skin
# over the floor and grey cloth, which pixel by pixel look like shadow), IoU 0.944 -> 0.975;
# 5x5 (tried as a blurred frame) missed less still but added twice the false border.
DEFAULT_WINDOW = 1
# Brightness ratio above which a brightening is person, not highlight (``BackgroundModel.fit``).
# Studio walk (seed 0, 60 frames x 6 cameras): the empty room's "highlight" pixels (noise,
# flicker) stay below 1.14 (99th percentile); the specular spot on the head is 1.2-5 (median
# 1.9). Horprasert's rule (inf) cut the top of the head away, the acquisition found the head
# too low and every leg 25 mm short (walk from colour: knees 38 mm, silhouettes 24 mm).
DEFAULT_ALPHA_MAX = 1.5


@dataclasses.dataclass(frozen=True)
class Cleanup:
    """Morphological clean-up of a raw foreground mask (all sizes in pixels).

    Applied in this order: opening (erode then dilate) with an elliptic kernel of radius
    ``open_radius`` removes isolated false positives; closing with radius ``close_radius``
    joins parts split by a thin false negative; 8-connected blobs smaller than ``min_area``
    are removed (``keep_largest`` > 0 keeps only that many largest blobs); enclosed background
    regions (4-connected, not touching the image border) smaller than ``max_hole_area`` are
    filled (``None``: fill every hole; 0: fill none). The hole limit matters: the gap between
    an arm held against the hip and the torso is a genuine hole that a full fill would close.
    A radius of 0 skips that step. The default hole limit, 50 px: in the studio's colour
    frames the holes left in a mask below 20 px are mostly person (missed pixels), those
    above 50 px almost never (2-5 %: gaps between the arms, legs and torso), and filling
    those gaps fattened the arms in the carving (CMU walk from colour: hands 130 -> 103 mm).
    """

    open_radius: int = 1
    close_radius: int = 1
    min_area: int = 100
    keep_largest: int = 0
    max_hole_area: int | None = 50

    def __post_init__(self) -> None:
        for name in ("open_radius", "close_radius", "min_area", "keep_largest"):
            if int(getattr(self, name)) < 0:
                raise ValueError(f"Cleanup.{name}: expected >= 0, got {getattr(self, name)}")
        if self.max_hole_area is not None and self.max_hole_area < 0:
            raise ValueError(
                f"Cleanup.max_hole_area: expected >= 0 or None, got {self.max_hole_area}"
            )

    @classmethod
    def from_dict(cls, values: dict | None) -> Cleanup:
        """Build from a configuration table; unknown keys raise ``ValueError``."""
        values = dict(values or {})
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(f"cleanup: unknown option(s) {unknown}; known: {sorted(known)}")
        return cls(**values)

    def apply(self, mask: np.ndarray) -> np.ndarray:
        """Clean a mask.

        Parameters
        ----------
        mask : (H, W) uint8, nonzero = person

        Returns
        -------
        (H, W) uint8, 255 = person, 0 elsewhere (a new array).
        """
        mask = _check_mask(mask)
        if mask.dtype != np.uint8:
            mask = (mask != 0).view(np.uint8)
        return _core.clean_mask(mask, _core_options(self))

    def apply_opencv(self, mask: np.ndarray) -> np.ndarray:
        """The same clean-up as :meth:`apply` with OpenCV calls (the reference it is tested
        and benchmarked against; about 4x slower)."""
        mask = _check_mask(mask)
        out = cv2.compare(np.ascontiguousarray(mask), 0, cv2.CMP_GT)  # 255 where nonzero
        if self.open_radius > 0:
            out = cv2.morphologyEx(out, cv2.MORPH_OPEN, _disk(self.open_radius))
        if self.close_radius > 0:
            out = cv2.morphologyEx(out, cv2.MORPH_CLOSE, _disk(self.close_radius))
        # Components and holes only inside the bounding box of what is left: outside it all
        # is background, so a background region touching the box's edge is not a hole.
        x, y, w, h = cv2.boundingRect(out)
        if w == 0 or h == 0:
            return out
        roi = out[y : y + h, x : x + w]
        if self.min_area > 0 or self.keep_largest > 0:
            if _remove_small_blobs(roi, self.min_area, self.keep_largest):
                # Same holes in the (smaller) box of what is left: the background between
                # the two boxes touches the outer box's edge, so it holds no hole.
                bx, by, w, h = cv2.boundingRect(roi)
                if w == 0 or h == 0:
                    return out
                roi = roi[by : by + h, bx : bx + w]
        if self.max_hole_area is None or self.max_hole_area > 0:
            _fill_holes(roi, self.max_hole_area)
        return out


@functools.lru_cache(maxsize=64)
def _core_options(cleanup: Cleanup) -> _core.CleanupOptions:
    return _core.CleanupOptions(
        open_radius=int(cleanup.open_radius),
        close_radius=int(cleanup.close_radius),
        min_area=int(cleanup.min_area),
        keep_largest=int(cleanup.keep_largest),
        max_hole_area=-1 if cleanup.max_hole_area is None else int(cleanup.max_hole_area),
    )


def _check_mask(mask: np.ndarray) -> np.ndarray:
    mask = np.asarray(mask)
    if mask.ndim != 2 or mask.size == 0:
        raise ValueError(f"mask: expected a non-empty (H, W) array, got shape {mask.shape}")
    return mask.view(np.uint8) if mask.dtype == bool else mask


def _disk(radius: int) -> np.ndarray:
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1, 2 * radius + 1))


def _components(image: np.ndarray, connectivity: int) -> tuple[np.ndarray, np.ndarray]:
    """Labels and stats of the connected components of a binary image (cv2's convention)."""
    # 16-bit labels are about 3x faster than 32-bit (measured on 640x480 silhouettes); OpenCV
    # raises when the provisional labels overflow (pure noise), and then 32 bits are used.
    try:
        _, labels, stats, _ = cv2.connectedComponentsWithStats(
            image, connectivity=connectivity, ltype=cv2.CV_16U
        )
    except cv2.error:
        _, labels, stats, _ = cv2.connectedComponentsWithStats(
            image, connectivity=connectivity, ltype=cv2.CV_32S
        )
    return labels, stats


def _remove_small_blobs(roi: np.ndarray, min_area: int, keep_largest: int) -> bool:
    """Clear (in place) 8-connected blobs below min_area, or beyond the keep_largest biggest.

    Returns True when something was cleared.
    """
    labels, stats = _components(roi, 8)
    areas = stats[1:, cv2.CC_STAT_AREA]
    keep = areas >= min_area
    if keep_largest > 0 and keep.sum() > keep_largest:
        order = np.argsort(-areas)
        keep[order[keep_largest:]] = False
    if keep.all():
        return False
    _paint(roi, labels, stats, np.flatnonzero(~keep) + 1, 0)
    return True


def _fill_holes(roi: np.ndarray, max_area: int | None) -> None:
    """Fill (in place) background regions not touching the edge of roi, up to max_area."""
    h, w = roi.shape
    if h < 3 or w < 3:
        return  # no pixel off the edge, so no hole
    # Holes are 4-connected background components (the dual of 8-connected foreground).
    labels, stats = _components(cv2.bitwise_not(roi), 4)
    x, y = stats[1:, cv2.CC_STAT_LEFT], stats[1:, cv2.CC_STAT_TOP]
    bw, bh = stats[1:, cv2.CC_STAT_WIDTH], stats[1:, cv2.CC_STAT_HEIGHT]
    inner = (x > 0) & (y > 0) & (x + bw < w) & (y + bh < h)
    if max_area is not None:
        inner &= stats[1:, cv2.CC_STAT_AREA] <= max_area
    if not inner.any():
        return
    _paint(roi, labels, stats, np.flatnonzero(inner) + 1, 255)


# Above this many components, or this share of the box, one gather over the box beats a
# loop over bounding boxes (the loop costs a few microseconds per component).
_PAINT_MAX_COMPONENTS = 64
_PAINT_MAX_SHARE = 0.25


def _paint(roi: np.ndarray, labels: np.ndarray, stats: np.ndarray, ids: np.ndarray, value: int):
    """Set (in place) the pixels of the components ``ids`` of ``labels`` to ``value``.

    Touches only each component's bounding box (from ``stats``), not the whole image: the
    removed specks and filled holes are usually few and small.
    """
    boxes = stats[ids, : cv2.CC_STAT_AREA]
    if len(ids) <= _PAINT_MAX_COMPONENTS and (
        int((boxes[:, 2] * boxes[:, 3]).sum()) <= _PAINT_MAX_SHARE * roi.size
    ):
        for k, (x, y, w, h) in zip(ids.tolist(), boxes.tolist(), strict=True):
            sub = roi[y : y + h, x : x + w]
            sub[labels[y : y + h, x : x + w] == k] = value
        return
    lut = np.zeros(len(stats), np.uint8)
    lut[ids] = 255
    hit = lut[labels]
    if value:
        np.bitwise_or(roi, hit, out=roi)
    else:
        np.bitwise_and(roi, ~hit, out=roi)


@dataclasses.dataclass(frozen=True)
class FitOptions:
    """Floors of the per-pixel statistics (Horprasert's handling of pixels that hardly vary).

    ``sigma_min`` (grey levels) bounds the per-channel spread from below: saturated or very
    dark pixels otherwise get ``s = 0`` and infinite distortions. ``a_min`` and ``b_min``
    bound the RMS distortions ``a_i`` (brightness ratio) and ``b_i`` (units of ``s``) likewise.
    Gaussian sensor noise gives ``b_i`` about sqrt(2); compressed video flattens chroma and
    gives much less, and normalising by that makes compression artefacts foreground (on the
    studio frames JPEG-compressed at quality 80: IoU 0.76 with ``b_min=0.05``, 0.83 with 1).
    """

    sigma_min: float = 2.0
    a_min: float = 0.005
    b_min: float = 1.0


class BackgroundModel:
    """Per-pixel model of the empty scene and the Horprasert decision thresholds.

    Build one with :meth:`fit` (from background frames) or :meth:`load` (from :meth:`save`).

    Attributes
    ----------
    thresholds : voxmocap._core.Thresholds
        ``tau_cd``, ``tau_alpha1``, ``tau_alpha2``, ``tau_alpha_lo`` (normalised units) and
        ``alpha_min``, ``alpha_max`` (raw brightness ratios); editable.
    window : voxmocap._core.ChromaWindow or None
        The neighbourhood chromaticity test (``radius``, ``tau_cd``, statistics of the
        box-filtered background), or None for the per-pixel rule alone.
    detection_rate : float or None
        The rate the thresholds were chosen for (None when set by hand or loaded without one).
    """

    def __init__(
        self,
        stats: _core.BackgroundStats,
        thresholds: _core.Thresholds,
        *,
        fit: _core.BackgroundFit | None = None,
        detection_rate: float | None = None,
        window: _core.ChromaWindow | None = None,
        window_fit: _core.BackgroundFit | None = None,
    ) -> None:
        self._stats = stats
        self._fit = fit
        self.thresholds = thresholds
        self.detection_rate = detection_rate
        self.window = window
        self._window_fit = window_fit

    @classmethod
    def fit(
        cls,
        frames: Iterable[np.ndarray] | np.ndarray,
        detection_rate: float = DEFAULT_DETECTION_RATE,
        *,
        alpha_min: float = 0.4,
        alpha_max: float = DEFAULT_ALPHA_MAX,
        tau_alpha_lo: float = float("-inf"),
        options: FitOptions | None = None,
        window: int = DEFAULT_WINDOW,
    ) -> BackgroundModel:
        """Learn the empty scene from background frames.

        Parameters
        ----------
        frames : sequence of (H, W, 3) uint8, or (K, H, W, 3) uint8; K >= 2
            Frames of the empty scene from one fixed camera (more is better: 30 or more).
        detection_rate : float in (0, 1)
            Share of the training samples that the thresholds must classify as background
            (Horprasert's ``r``); ``tau_cd``, ``tau_alpha1`` and ``tau_alpha2`` follow from it.
            Lower keeps more of a foreground that resembles the background but lets more
            noise through, which the clean-up's opening then has to remove: 0.99-0.95 suits
            clean (lossless, low-noise) cameras, 0.9999 heavily compressed video
            (``bench/segment_compare.py`` measures both).
        alpha_min : float
            A darkening below this brightness ratio is foreground, not shadow (dark clothing
            in front of a similarly coloured background); real shadows keep 40-90 % of the light.
        alpha_max : float
            A brightening above this ratio is foreground, not highlight (``inf``: never).
            Lighting does not brighten the empty scene by much (flicker, a lamp's drift),
            while the specular highlight on skin or hair in front of a dull wall does:
            Horprasert's highlight class would cut it out of the silhouette.
        tau_alpha_lo : float
            Horprasert's lower bound on the normalised brightness distortion (default off).
        options : FitOptions, optional
            Floors of the per-pixel statistics.
        window : int
            Radius (pixels, 1-7) of the neighbourhood chromaticity test; 0 turns it off. A
            pixel that the per-pixel rule calls shadow or highlight is foreground when the
            mean colour of its (2 window + 1)^2 neighbourhood is chromatically distorted
            (``tau_cd`` at the same detection rate, learned from box-filtered background
            frames): averaging divides the sensor noise, not a surface's small but consistent
            colour difference, and a true shadow keeps the background's chromaticity. Lighting
            that tints shadows (coloured ambient light) may call for 0.
        """
        stack = _stack_frames(frames)
        o = options or FitOptions()
        window = int(window)
        if not 0 <= window <= 7:
            raise ValueError(f"window: expected a radius in 0..7 pixels, got {window}")
        fit = _core.fit_background(stack, sigma_min=o.sigma_min, a_min=o.a_min, b_min=o.b_min)
        base = _core.Thresholds(
            tau_alpha_lo=_finite(tau_alpha_lo), alpha_min=alpha_min, alpha_max=_finite(alpha_max)
        )
        window_fit = chroma_window = None
        if window:
            # The mean of n pixels has 1/sqrt(n) of the noise; the spread's floor follows it
            # (but not below the rounding to whole grey levels of the filtered frames).
            window_fit = _core.fit_background(
                _core.box_filter(stack, window),
                sigma_min=max(0.5, o.sigma_min / (2 * window + 1)),
                a_min=o.a_min,
                b_min=o.b_min,
            )
            chroma_window = _core.ChromaWindow(window_fit.stats, window, 0.0)
        model = cls(fit.stats, base, fit=fit, window=chroma_window, window_fit=window_fit)
        model.set_detection_rate(detection_rate)
        return model

    def set_detection_rate(self, detection_rate: float) -> None:
        """Choose ``tau_cd``, ``tau_alpha1``, ``tau_alpha2`` for a detection rate in (0, 1).

        Needs the training histograms, i.e. a model built by :meth:`fit` or saved by one.
        """
        if self._fit is None:
            raise ValueError("set_detection_rate: this model has no training histograms")
        if not 0.0 < detection_rate < 1.0:
            raise ValueError(f"detection_rate: expected a value in (0, 1), got {detection_rate}")
        self.thresholds = self._fit.thresholds(detection_rate, self.thresholds)
        if self.window is not None and self._window_fit is not None:
            self.window.tau_cd = self._window_fit.thresholds(detection_rate).tau_cd
        self.detection_rate = float(detection_rate)

    @property
    def shape(self) -> tuple[int, int]:
        """(H, W) of the frames this model accepts."""
        return tuple(self._stats.shape)

    @property
    def mean(self) -> np.ndarray:
        """(H, W, 3) float32 mean background colour ``E_i``."""
        return self._stats.mean

    @property
    def sigma(self) -> np.ndarray:
        """(H, W, 3) float32 per-channel spread ``s_i`` (floored)."""
        return self._stats.sigma

    def classify(self, frame: np.ndarray) -> np.ndarray:
        """(H, W) uint8 classes of a frame: 0 background, 1 foreground, 2 shadow, 3 highlight
        (shadow and highlight pixels that fail the window test are foreground)."""
        return _core.classify_frame(self._stats, self.thresholds, frame, self.window)

    def foreground(self, frame: np.ndarray) -> np.ndarray:
        """(H, W) uint8 raw foreground mask (255 = foreground), before clean-up."""
        return _core.foreground_mask(self._stats, self.thresholds, frame, window=self.window)

    def distortions(self, frame: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Normalised brightness and chromaticity distortions, each (H, W) float32."""
        return _core.normalized_distortions(self._stats, frame)

    def save(self, path: str | Path) -> None:
        """Write the model (statistics, thresholds, histograms) to an ``.npz`` file."""
        t = self.thresholds
        data = {
            "mean": self._stats.mean,
            "sigma": self._stats.sigma,
            "a": self._stats.a,
            "b": self._stats.b,
            "thresholds": np.array(
                [t.tau_cd, t.tau_alpha1, t.tau_alpha2, t.tau_alpha_lo, t.alpha_min, t.alpha_max],
                np.float64,
            ),
            "detection_rate": np.float64(
                np.nan if self.detection_rate is None else self.detection_rate
            ),
        }
        if self._fit is not None:
            data["alpha_hist"] = self._fit.alpha_hist
            data["cd_hist"] = self._fit.cd_hist
            data["ranges"] = np.array([self._fit.alpha_range, self._fit.cd_range])
        if self.window is not None:
            w = self.window.stats
            data.update(window_mean=w.mean, window_sigma=w.sigma, window_a=w.a, window_b=w.b)
            data["window"] = np.array(
                [self.window.radius, self.window.tau_cd, self.window.candidate], np.float64
            )
        np.savez_compressed(path, **data)

    @classmethod
    def load(cls, path: str | Path) -> BackgroundModel:
        """Read a model written by :meth:`save`."""
        try:
            with np.load(path) as z:
                stats = _core.BackgroundStats(z["mean"], z["sigma"], z["a"], z["b"])
                t = [float(v) for v in z["thresholds"]]
                rate = float(z["detection_rate"])
                window = None
                if "window" in z:
                    radius, tau, candidate = z["window"]
                    w_stats = _core.BackgroundStats(
                        z["window_mean"], z["window_sigma"], z["window_a"], z["window_b"]
                    )
                    window = _core.ChromaWindow(w_stats, int(radius), float(tau), float(candidate))
        except KeyError as exc:
            raise ValueError(f"{path}: not a background model file (missing {exc})") from None
        thresholds = _core.Thresholds(*t)
        return cls(
            stats, thresholds, detection_rate=None if np.isnan(rate) else rate, window=window
        )


def _finite(v: float) -> float:
    # The core stores float32 thresholds; +-inf are written as +-1e30 (same behaviour).
    return float(np.clip(v, -1e30, 1e30))


def _stack_frames(frames) -> np.ndarray:
    if isinstance(frames, np.ndarray):
        stack = frames
    else:
        frames = list(frames)
        if not frames:
            raise ValueError("frames: need at least 2 background frames, got 0")
        shapes = {np.shape(f) for f in frames}
        if len(shapes) > 1:
            raise ValueError(
                f"frames: all background frames must have one shape, got {sorted(shapes)}"
            )
        stack = np.stack([np.asarray(f) for f in frames])
    if stack.dtype != np.uint8:
        raise ValueError(f"frames: expected dtype uint8, got {stack.dtype}")
    if stack.ndim != 4 or stack.shape[-1] != 3:
        raise ValueError(
            f"frames: expected (K, H, W, 3) or K frames of (H, W, 3), got {stack.shape}"
        )
    return stack


DEFAULT_CLEANUP = Cleanup()


def segment(
    frame: np.ndarray, model: BackgroundModel, cleanup: Cleanup | None = DEFAULT_CLEANUP
) -> np.ndarray:
    """Silhouette of one frame.

    Parameters
    ----------
    frame : (H, W, 3) uint8
    model : BackgroundModel
        Fitted to the same camera.
    cleanup : Cleanup or None
        Clean-up of the raw foreground (None: the raw Horprasert foreground).

    Returns
    -------
    (H, W) uint8 mask, 255 = person, 0 elsewhere.
    """
    return segment_frames([frame], [model], cleanup)[0]


def segment_frames(
    frames,
    models,
    cleanup: Cleanup | None = DEFAULT_CLEANUP,
    *,
    out: list[np.ndarray] | None = None,
    workspace: _core.SegmentWorkspace | None = None,
    roi_margin: int = 0,
) -> list[np.ndarray]:
    """Silhouettes of one synchronized set of frames, all cameras in one C++ call.

    The same masks as :func:`segment` per camera; the cameras run in parallel with the GIL
    released.

    Parameters
    ----------
    frames : list of (H, W, 3) uint8, one per camera
    models : list of BackgroundModel, one per camera (same order)
    cleanup : Cleanup or None (the raw Horprasert foreground)
    out : list of (H, W) uint8 C-contiguous arrays, optional
        Written in place and returned (saves the allocation per frame).
    workspace : voxmocap._core.SegmentWorkspace, optional
        Clean-up buffers kept from one call to the next.
    roi_margin : int, pixels (``segment.roi_margin``; 0: whole frames)
        Segment each camera only inside the bounding box of its previous mask in
        ``workspace`` grown by this margin (needs ``workspace``). A mask that reaches the
        edge of its region is made again from the whole frame in the same call, so the
        person's mask is the whole frame's; something that appears entirely outside the
        region (a second person entering) is not seen: pass 0 to look at whole frames.

    Returns
    -------
    list of (H, W) uint8 masks, 255 = person, 0 elsewhere.
    """
    if len(frames) != len(models):
        raise ValueError(
            f"frames: expected {len(models)} (one per background model), got {len(frames)}"
        )
    return _core.segment_views(
        [m._stats for m in models],
        [m.thresholds for m in models],
        frames,
        out,
        None if cleanup is None else _core_options(cleanup),
        workspace,
        [m.window for m in models],
        int(roi_margin),
    )


def class_image(classes: np.ndarray) -> np.ndarray:
    """(H, W, 3) uint8 BGR debug picture of a class image (see ``CLASS_COLOURS``)."""
    classes = np.asarray(classes)
    if classes.ndim != 2 or classes.dtype != np.uint8 or classes.max(initial=0) > 3:
        raise ValueError(
            f"classes: expected (H, W) uint8 in 0..3, got {classes.shape} {classes.dtype}"
        )
    return CLASS_COLOURS[classes]


# Keys of a segmentation table (the ``[segment]`` section of the run configuration).
OPTION_KEYS = (
    "detection_rate",
    "background_frames",
    "alpha_min",
    "alpha_max",
    "window",
    "cleanup",
    "open_radius",
    "close_radius",
    "min_area",
    "keep_largest",
    "max_hole_area",
)


class Segmenter:
    """Raw frames of a camera set → silhouettes: one background model per camera + clean-up.

    Parameters
    ----------
    models : list of BackgroundModel, one per camera (calibration order)
    cleanup : Cleanup or None (raw Horprasert foreground)
    """

    def __init__(self, models, cleanup: Cleanup | None = DEFAULT_CLEANUP) -> None:
        self.models = list(models)
        self.cleanup = cleanup
        self._workspace = _core.SegmentWorkspace()

    @classmethod
    def fit(cls, backgrounds, options: dict | None = None) -> Segmenter:
        """Fit one model per camera.

        Parameters
        ----------
        backgrounds : list (one per camera) of lists of (H, W, 3) uint8 empty-scene frames
        options : dict with any of ``OPTION_KEYS`` (``cleanup`` False disables the clean-up;
            the other clean-up keys are :class:`Cleanup` fields)
        """
        o = dict(options or {})
        unknown = sorted(set(o) - set(OPTION_KEYS))
        if unknown:
            raise ValueError(f"segmentation options: unknown {unknown}; known: {list(OPTION_KEYS)}")
        rate = float(o.get("detection_rate", DEFAULT_DETECTION_RATE))
        alpha_min = float(o.get("alpha_min", 0.4))
        alpha_max = float(o.get("alpha_max", DEFAULT_ALPHA_MAX))
        window = int(o.get("window", DEFAULT_WINDOW))
        cleanup = None
        if o.get("cleanup", True):
            fields = {f.name for f in dataclasses.fields(Cleanup)}
            cleanup = Cleanup(**{k: v for k, v in o.items() if k in fields})
        models = [
            BackgroundModel.fit(b, rate, alpha_min=alpha_min, alpha_max=alpha_max, window=window)
            for b in backgrounds
        ]
        return cls(models, cleanup)

    def masks(self, frames) -> list[np.ndarray]:
        """(H, W) uint8 silhouettes (255 = person) of one synchronized set of frames."""
        if len(frames) != len(self.models):
            raise ValueError(
                f"frames: expected {len(self.models)} (one per camera), got {len(frames)}"
            )
        return segment_frames(frames, self.models, self.cleanup, workspace=self._workspace)

    def classes(self, frames) -> list[np.ndarray]:
        """(H, W) uint8 Horprasert classes of one synchronized set of frames."""
        if len(frames) != len(self.models):
            raise ValueError(
                f"frames: expected {len(self.models)} (one per camera), got {len(frames)}"
            )
        return [m.classify(f) for f, m in zip(frames, self.models, strict=True)]
