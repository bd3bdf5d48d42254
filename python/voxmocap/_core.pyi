"""
voxmocap C++ core (Eigen, OpenMP)
"""

from __future__ import annotations
import collections.abc
import numpy
import numpy.typing
import typing

__all__: list[str] = [
    "BODY_ANGLE_GROUPS",
    "BODY_ANGLE_NAMES",
    "BODY_AXIS_LIMITS_DEG",
    "BODY_AXIS_OMEGA",
    "BODY_JOINT_NAMES",
    "BODY_PART_NAMES",
    "BODY_POINT_NAMES",
    "BackgroundFit",
    "BackgroundStats",
    "BodyModelCore",
    "Camera",
    "Carver",
    "ChromaWindow",
    "CleanupOptions",
    "CrustResult",
    "FilterConfig",
    "FilterUpdate",
    "FitResult",
    "GrowParams",
    "GrowResult",
    "HeadSearchParams",
    "HeadSearchResult",
    "MAX_PRIMITIVES",
    "OccupancyGrid",
    "PRIMITIVE_COLS",
    "PixelClass",
    "PoseFilterCore",
    "SegmentWorkspace",
    "StudioRenderer",
    "Template",
    "Thresholds",
    "body_default_dimensions",
    "box_filter",
    "classify_frame",
    "clean_mask",
    "ellipse_rows",
    "fit_background",
    "foreground_mask",
    "get_num_threads",
    "limb_pool",
    "near_grid",
    "nearest_primitive",
    "normalized_distortions",
    "occlusion",
    "search_limb",
    "segment_views",
    "set_num_threads",
    "uniform_samples",
]

class Camera:
    """
    A calibrated camera: x_cam = R @ x_world + t (world→camera, mm), OpenCV pixel convention.

    Two models: OpenCV pinhole with (k1, k2, p1, p2, k3) distortion, and Tsai's model of
    Mikić et al. Sec. 4. Build with Camera.opencv(...) or Camera.tsai(...). Each camera owns the
    paper's lookup table from undistorted normalized coordinates (x_c/z_c, y_c/z_c) to pixels,
    which does not depend on the pose: with_pose() shares it (pan/tilt cameras).
    """
    @staticmethod
    def opencv(
        name: str, size: typing.Any, K: typing.Any, dist: typing.Any, R: typing.Any, t: typing.Any
    ) -> Camera:
        """
        OpenCV camera.

        Parameters
        ----------
        name : str
        size : (width, height) int, pixels
        K : (3, 3) float, [[fx, s, cx], [0, fy, cy], [0, 0, 1]] in pixels
        dist : (0,), (4,) or (5,) float, (k1, k2, p1, p2[, k3])
        R : (3, 3) float, world→camera rotation
        t : (3,) float, world→camera translation in mm
        """
    @staticmethod
    def tsai(
        name: str,
        size: typing.Any,
        f: typing.SupportsFloat | typing.SupportsIndex,
        kappa1: typing.SupportsFloat | typing.SupportsIndex,
        Cx: typing.SupportsFloat | typing.SupportsIndex,
        Cy: typing.SupportsFloat | typing.SupportsIndex,
        sx: typing.SupportsFloat | typing.SupportsIndex,
        dx: typing.SupportsFloat | typing.SupportsIndex,
        dy: typing.SupportsFloat | typing.SupportsIndex,
        R: typing.Any,
        T: typing.Any,
    ) -> Camera:
        """
        Tsai camera (Sec. 4): X_u = f x_c/z_c, X_u = X_d (1 + kappa1 (X_d² + Y_d²)),
        X_f = sx X_d / dx + Cx, Y_f = Y_d / dy + Cy.

        f, dx, dy in sensor units (e.g. mm), kappa1 in 1/unit², (Cx, Cy) pixels; R (3, 3)
        world→camera rotation, T (3,) world→camera translation in mm.
        """
    def __getstate__(self) -> tuple: ...
    def __repr__(self) -> str: ...
    def __setstate__(self, arg0: tuple) -> None: ...
    def lut_pixels(self, normalized: typing.Any) -> numpy.typing.NDArray[numpy.float64]:
        """
        Pixels (N, 2) of normalized coordinates through the lookup table (what carving uses); NaN outside.
        """
    def pixels_to_normalized(self, uv: typing.Any) -> numpy.typing.NDArray[numpy.float64]:
        """
        Undistorted normalized coordinates (N, 2) of pixels (N, 2): the ray (x, y, 1) in the camera frame.
        """
    def project(self, points_world: typing.Any) -> numpy.typing.NDArray[numpy.float64]:
        """
        Pixels (N, 2) of world points (N, 3) mm with the exact model; NaN rows at or behind the camera.
        """
    def to_normalized(self, points_world: typing.Any) -> numpy.typing.NDArray[numpy.float64]:
        """
        Undistorted normalized coordinates (x_c/z_c, y_c/z_c), (N, 2); NaN behind.
        """
    def with_pose(self, R: typing.Any, t: typing.Any) -> Camera:
        """
        The same intrinsics and lookup table with a new pose (R (3,3), t (3,) mm).
        """
    @property
    def K(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 3]"]:
        """
        (3, 3) calibration matrix (Tsai: of the distortion-free part)
        """
    @property
    def R(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 3]"]:
        """
        (3, 3) world→camera rotation
        """
    @property
    def center(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 1]"]:
        """
        (3,) camera centre in the world frame, mm
        """
    @property
    def dist(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        """
        (5,) OpenCV (k1, k2, p1, p2, k3); empty for Tsai cameras (see tsai_params)
        """
    @property
    def height(self) -> int: ...
    @property
    def lut_info(self) -> dict:
        """
        The lookup table: normalized step, origin, (ny, nx) nodes, measured error (px), identity (shared by with_pose copies)
        """
    @property
    def model(self) -> str: ...
    @property
    def name(self) -> str: ...
    @property
    def size(self) -> tuple[int, int]:
        """
        (width, height) in pixels
        """
    @property
    def t(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 1]"]:
        """
        (3,) world→camera translation, mm
        """
    @property
    def tsai_params(self) -> typing.Any:
        """
        dict f, kappa1, Cx, Cy, sx, dx, dy of a Tsai camera (None for OpenCV)
        """
    @property
    def width(self) -> int: ...

class Carver:
    """
    Voxel carving from silhouettes (Sec. 4); see voxmocap.carve().
    """
    def __init__(
        self,
        cameras: collections.abc.Sequence[Camera],
        voxel_size: typing.SupportsFloat | typing.SupportsIndex = 25.0,
        volume: typing.Any = None,
        samples: typing.Any = None,
        outside: str = "ignore",
        min_views: typing.SupportsInt | typing.SupportsIndex = 1,
        bound: bool = True,
        person_radius: typing.SupportsFloat | typing.SupportsIndex = 2500.0,
        block: typing.SupportsInt | typing.SupportsIndex = 0,
        max_voxels: typing.SupportsFloat | typing.SupportsIndex = 400000000.0,
        max_misses: typing.SupportsInt | typing.SupportsIndex = 0,
    ) -> None: ...
    def carve(self, masks: collections.abc.Sequence) -> dict:
        """
        Carve one frame: masks is a list of (H, W) uint8 arrays, one per camera. Returns a dict with indices (M, 3) int32, surface (M,) bool, origin (3,) mm, shape (nx, ny, nz), stats.
        """
    @property
    def cameras(self) -> list[Camera]: ...
    @property
    def samples(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 3]"]: ...
    @property
    def voxel_size(self) -> float: ...

class BodyModelCore:
    """
    Twist body model (Sec. 5) over the paper's skeleton table; see voxmocap.BodyModel.
    """
    def __init__(
        self,
        torso_size: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"],
        lengths: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"],
        radii: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"],
        orientation: typing.SupportsInt | typing.SupportsIndex = 1,
    ) -> None: ...
    def axis_points(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 3]"]: ...
    def jacobian(
        self, state: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]
    ) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"]: ...
    def jacobian_error_state(
        self, state: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]
    ) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"]:
        """
        d points / d [t0, delta phi (world rotation vector), theta], (69, 22).
        """
    def joint_positions(
        self,
    ) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 3]"]: ...
    def mirror_axes(self) -> tuple[list[int], list[int]]:
        """
        (mirror axis a*, sign s_a) per axis: the Sec. 7.3 correspondence theta'_a = s_a theta_{a*}.
        """
    def part_chain(self, part_index: typing.SupportsInt | typing.SupportsIndex) -> list[int]: ...
    def part_poses(
        self, state: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]
    ) -> numpy.typing.NDArray[numpy.float64]: ...
    def point_reference(
        self,
    ) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 3]"]: ...
    def points(
        self, state: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]
    ) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 3]"]: ...
    def points_on_part(
        self,
        part_index: typing.SupportsInt | typing.SupportsIndex,
        local_points: typing.Annotated[
            numpy.typing.NDArray[numpy.float64], "[m, 3]", "flags.c_contiguous"
        ],
        state: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"],
    ) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 3]"]: ...
    def with_orientation(
        self, orientation: typing.SupportsInt | typing.SupportsIndex
    ) -> BodyModelCore: ...
    @property
    def error_state_size(self) -> int: ...
    @property
    def lower(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]: ...
    @property
    def n_parts(self) -> int: ...
    @property
    def n_points(self) -> int: ...
    @property
    def orientation(self) -> int: ...
    @property
    def state_size(self) -> int: ...
    @property
    def upper(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]: ...

class FilterConfig:
    """
    Settings of the iterated EKF (ekf.hpp).
    """

    finite_difference_jacobian: bool
    def __init__(self, model: BodyModelCore) -> None: ...
    @property
    def gate_chi2(self) -> float: ...
    @gate_chi2.setter
    def gate_chi2(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def max_damping_steps(self) -> int: ...
    @max_damping_steps.setter
    def max_damping_steps(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None: ...
    @property
    def max_iterations(self) -> int: ...
    @max_iterations.setter
    def max_iterations(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None: ...
    @property
    def measurement_std(
        self,
    ) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]: ...
    @measurement_std.setter
    def measurement_std(
        self, arg0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"]
    ) -> None: ...
    @property
    def process_std(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]: ...
    @process_std.setter
    def process_std(
        self, arg0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"]
    ) -> None: ...
    @property
    def tolerance_angle(self) -> float: ...
    @tolerance_angle.setter
    def tolerance_angle(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def tolerance_translation(self) -> float: ...
    @tolerance_translation.setter
    def tolerance_translation(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...

class FilterUpdate:
    """
    Outcome of one PoseFilter.update().
    """
    @property
    def converged(self) -> bool: ...
    @property
    def cost(self) -> float: ...
    @property
    def fit_error(self) -> float: ...
    @property
    def innovation(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 3]"]: ...
    @property
    def iterations(self) -> int: ...
    @property
    def mahalanobis(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]: ...
    @property
    def nis(self) -> float: ...
    @property
    def nis_dof(self) -> int: ...
    @property
    def residual(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 3]"]: ...
    @property
    def state(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]: ...
    @property
    def used(self) -> typing.Annotated[numpy.typing.NDArray[numpy.bool], "[m, 1]"]: ...

class PoseFilterCore:
    """
    Iterated EKF of Sec. 6.1; see voxmocap.PoseFilter.
    """

    config: FilterConfig
    def __init__(self, model: BodyModelCore, config: FilterConfig) -> None: ...
    def predict(self) -> None: ...
    def reset(
        self,
        state: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"],
        P: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]", "flags.f_contiguous"],
    ) -> None: ...
    def update(
        self,
        z: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 3]", "flags.c_contiguous"],
        valid: typing.Annotated[numpy.typing.NDArray[numpy.bool], "[m, 1]"],
        sigma: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"],
    ) -> FilterUpdate: ...
    @property
    def covariance(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"]: ...
    @property
    def model(self) -> BodyModelCore: ...
    @property
    def orientation(self) -> int: ...
    @orientation.setter
    def orientation(self, arg1: typing.SupportsInt | typing.SupportsIndex) -> None: ...
    @property
    def rotation(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 3]"]: ...
    @property
    def state(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]: ...

class CleanupOptions:
    """
    Mask clean-up parameters (see voxmocap.segment.Cleanup), pixels.
    """
    def __init__(
        self,
        open_radius: typing.SupportsInt | typing.SupportsIndex = 1,
        close_radius: typing.SupportsInt | typing.SupportsIndex = 1,
        min_area: typing.SupportsInt | typing.SupportsIndex = 100,
        keep_largest: typing.SupportsInt | typing.SupportsIndex = 0,
        max_hole_area: typing.SupportsInt | typing.SupportsIndex = 500,
    ) -> None:
        """
        max_hole_area < 0 fills every hole, 0 none.
        """
    @property
    def close_radius(self) -> int: ...
    @property
    def keep_largest(self) -> int: ...
    @property
    def max_hole_area(self) -> int: ...
    @property
    def min_area(self) -> int: ...
    @property
    def open_radius(self) -> int: ...

class SegmentWorkspace:
    """
    Reusable clean-up buffers, one per camera (pass the same one every frame), and what the last segment_views call found.
    """
    def __init__(self) -> None: ...
    @property
    def boxes(self) -> list:
        """
        Per camera of the last call: (r0, r1, c0, c1) half-open bounding box of its mask, or None when the mask is empty.
        """
    @property
    def roi_fallbacks(self) -> int:
        """
        Cameras of the last call whose mask reached the edge of their region and were segmented again over the whole frame.
        """
    @property
    def rois(self) -> list:
        """
        Per camera of the last call: (r0, r1, c0, c1) the region it segmented (the whole frame unless roi_margin > 0 found a previous box).
        """

class PixelClass:
    """
    Horprasert pixel classes as stored in a class image.

    Members:

      BACKGROUND

      FOREGROUND

      SHADOW

      HIGHLIGHT
    """

    BACKGROUND: typing.ClassVar[PixelClass]
    FOREGROUND: typing.ClassVar[PixelClass]
    HIGHLIGHT: typing.ClassVar[PixelClass]
    SHADOW: typing.ClassVar[PixelClass]
    __members__: typing.ClassVar[dict[str, PixelClass]]
    @typing.overload
    def __eq__(self, other: PixelClass) -> bool: ...
    @typing.overload
    def __eq__(self, other: typing.Any) -> bool: ...
    def __getstate__(self) -> int: ...
    def __hash__(self) -> int: ...
    def __index__(self) -> int: ...
    def __init__(self, value: typing.SupportsInt | typing.SupportsIndex) -> None: ...
    def __int__(self) -> int: ...
    @typing.overload
    def __ne__(self, other: PixelClass) -> bool: ...
    @typing.overload
    def __ne__(self, other: typing.Any) -> bool: ...
    def __repr__(self) -> str: ...
    def __setstate__(self, state: typing.SupportsInt | typing.SupportsIndex) -> None: ...
    def __str__(self) -> str: ...
    @property
    def name(self) -> str: ...
    @property
    def value(self) -> int: ...

class Thresholds:
    """
    Decision thresholds on the normalised distortions (Horprasert et al. 1999, Sec. 4.2).
    """
    def __init__(
        self,
        tau_cd: typing.SupportsFloat | typing.SupportsIndex = 10.0,
        tau_alpha1: typing.SupportsFloat | typing.SupportsIndex = 8.0,
        tau_alpha2: typing.SupportsFloat | typing.SupportsIndex = -8.0,
        tau_alpha_lo: typing.SupportsFloat | typing.SupportsIndex = -1.0000000150474662e30,
        alpha_min: typing.SupportsFloat | typing.SupportsIndex = 0.4000000059604645,
        alpha_max: typing.SupportsFloat | typing.SupportsIndex = 1.0000000150474662e30,
    ) -> None: ...
    def __repr__(self) -> str: ...
    @property
    def alpha_max(self) -> float: ...
    @alpha_max.setter
    def alpha_max(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def alpha_min(self) -> float: ...
    @alpha_min.setter
    def alpha_min(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def tau_alpha1(self) -> float: ...
    @tau_alpha1.setter
    def tau_alpha1(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def tau_alpha2(self) -> float: ...
    @tau_alpha2.setter
    def tau_alpha2(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def tau_alpha_lo(self) -> float: ...
    @tau_alpha_lo.setter
    def tau_alpha_lo(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def tau_cd(self) -> float: ...
    @tau_cd.setter
    def tau_cd(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...

class BackgroundStats:
    """
    Per-pixel background statistics of Horprasert et al. (mean, spread, a_i, b_i).
    """
    def __init__(
        self,
        mean: numpy.ndarray[typing.Any, numpy.dtype[typing.Any]],
        sigma: numpy.ndarray[typing.Any, numpy.dtype[typing.Any]],
        a: numpy.ndarray[typing.Any, numpy.dtype[typing.Any]],
        b: numpy.ndarray[typing.Any, numpy.dtype[typing.Any]],
    ) -> None:
        """
        From stored statistics: mean, sigma (H, W, 3) float32 grey levels; a, b (H, W) float32.
        """
    @property
    def a(self) -> numpy.typing.NDArray[numpy.float32]: ...
    @property
    def b(self) -> numpy.typing.NDArray[numpy.float32]: ...
    @property
    def mean(self) -> numpy.typing.NDArray[numpy.float32]: ...
    @property
    def shape(self) -> tuple[int, int]: ...
    @property
    def sigma(self) -> numpy.typing.NDArray[numpy.float32]: ...

class BackgroundFit:
    """
    Statistics and distortion histograms fitted from background frames.
    """
    def thresholds(
        self, detection_rate: typing.SupportsFloat | typing.SupportsIndex, base: Thresholds = ...
    ) -> Thresholds:
        """
        Thresholds for which the share detection_rate of training samples is background.
        """
    @property
    def alpha_hist(self) -> numpy.typing.NDArray[numpy.int64]: ...
    @property
    def alpha_range(self) -> float: ...
    @property
    def cd_hist(self) -> numpy.typing.NDArray[numpy.int64]: ...
    @property
    def cd_range(self) -> float: ...
    @property
    def stats(self) -> BackgroundStats: ...

class ChromaWindow:
    """
    Neighbourhood chromaticity test: candidate pixels (distortions beyond `candidate` times the per-pixel thresholds) whose (2r+1)^2 neighbourhood's mean colour is chromatically distorted beyond tau_cd (statistics of box-filtered background frames) are foreground.
    """
    def __init__(
        self,
        stats: BackgroundStats,
        radius: typing.SupportsInt | typing.SupportsIndex,
        tau_cd: typing.SupportsFloat | typing.SupportsIndex,
        candidate: typing.SupportsFloat | typing.SupportsIndex = 0.3499999940395355,
        reach: typing.SupportsInt | typing.SupportsIndex = 8,
    ) -> None: ...
    @property
    def candidate(self) -> float: ...
    @property
    def radius(self) -> int: ...
    @property
    def reach(self) -> int: ...
    @property
    def stats(self) -> BackgroundStats: ...
    @property
    def tau_cd(self) -> float: ...
    @tau_cd.setter
    def tau_cd(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...

class StudioRenderer:
    """
    Ray caster of the synthetic studio: exact silhouettes of a union of ellipsoids and round cones in several cameras.
    """
    def __init__(self) -> None: ...
    def add_camera(
        self,
        width: typing.SupportsInt | typing.SupportsIndex,
        height: typing.SupportsInt | typing.SupportsIndex,
        R: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 3]"],
        t: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"],
        normalized: typing.Annotated[numpy.typing.ArrayLike, numpy.float64],
    ) -> None:
        """
        Add a camera: size, world->camera pose (mm) and the (width*height, 2) undistorted normalized coordinates of its pixels in row-major order.
        """
    def render_hits(
        self, primitives: typing.Annotated[numpy.typing.ArrayLike, numpy.float64]
    ) -> tuple[list, list, list]:
        """
        Nearest hit per pixel in every camera: (ids, depth, normals) lists of (H, W) int16 primitive index (-1 background), (H, W) float32 distance along the ray in mm (inf background) and (H, W, 3) float32 world normals.
        """
    def render_masks(
        self, primitives: typing.Annotated[numpy.typing.ArrayLike, numpy.float64]
    ) -> list:
        """
        Silhouette of the primitives ((P, PRIMITIVE_COLS) float64) in every camera: a list of (height, width) uint8 masks, 255 = subject.
        """
    @property
    def num_cameras(self) -> int: ...

class Template:
    """
    Elliptic-cylinder body-part template anchored at its base (Sec. 6.2, Fig. 7): anchor (3,) mm, unit axis away from the anchor, width_axis, length, r_width, r_depth (mm).
    """
    def __init__(
        self,
        anchor: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"],
        axis: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"],
        width_axis: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"],
        length: typing.SupportsFloat | typing.SupportsIndex,
        r_width: typing.SupportsFloat | typing.SupportsIndex,
        r_depth: typing.SupportsFloat | typing.SupportsIndex = ...,
    ) -> None: ...
    def __repr__(self) -> str: ...
    def contains(
        self, point: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"]
    ) -> bool: ...
    @property
    def anchor(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 1]"]: ...
    @anchor.setter
    def anchor(
        self, arg0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"]
    ) -> None: ...
    @property
    def axis(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 1]"]: ...
    @axis.setter
    def axis(
        self, arg0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"]
    ) -> None: ...
    @property
    def end(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 1]"]: ...
    @property
    def length(self) -> float: ...
    @length.setter
    def length(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def r_depth(self) -> float: ...
    @r_depth.setter
    def r_depth(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def r_width(self) -> float: ...
    @r_width.setter
    def r_width(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def width_axis(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 1]"]: ...
    @width_axis.setter
    def width_axis(
        self, arg0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"]
    ) -> None: ...

class CrustResult:
    @property
    def candidates(self) -> int: ...
    @property
    def center(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 1]"]: ...
    @property
    def found(self) -> bool: ...
    @property
    def score(self) -> int: ...
    @property
    def voxel(self) -> int: ...

class HeadSearchParams:
    """
    Normalised multi-size crust search parameters (mm).
    """

    isotropy: bool
    def __init__(self) -> None: ...
    @property
    def band(self) -> float: ...
    @band.setter
    def band(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def min_depth(self) -> float: ...
    @min_depth.setter
    def min_depth(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def prefilter(self) -> float: ...
    @prefilter.setter
    def prefilter(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def radii(self) -> list[float]: ...
    @radii.setter
    def radii(
        self, arg0: collections.abc.Sequence[typing.SupportsFloat | typing.SupportsIndex]
    ) -> None: ...
    @property
    def shell_weight(self) -> float: ...
    @shell_weight.setter
    def shell_weight(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def shell_width(self) -> float: ...
    @shell_width.setter
    def shell_width(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...

class HeadSearchResult:
    @property
    def candidates(self) -> int: ...
    @property
    def center(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 1]"]: ...
    @property
    def crust_fraction(self) -> float: ...
    @property
    def found(self) -> bool: ...
    @property
    def isotropy(self) -> float: ...
    @property
    def radius(self) -> float: ...
    @property
    def score(self) -> float: ...
    @property
    def shell_fraction(self) -> float: ...
    @property
    def voxel(self) -> int: ...

class FitResult:
    @property
    def converged(self) -> bool: ...
    @property
    def iterations(self) -> int: ...
    @property
    def members(self) -> int: ...
    @property
    def template(self) -> Template: ...

class GrowResult:
    @property
    def hit_limit(self) -> bool: ...
    @property
    def members(self) -> int: ...
    @property
    def steps(self) -> int: ...
    @property
    def template(self) -> Template: ...

class GrowParams:
    """
    Parameters of template growing (Sec. 7.1, Fig. 10).
    """

    estimate_cross_axes: bool
    grow_depth: bool
    grow_length: bool
    grow_width: bool
    def __init__(self) -> None: ...
    @property
    def length_core(self) -> float: ...
    @length_core.setter
    def length_core(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def max_empty_fraction(self) -> float: ...
    @max_empty_fraction.setter
    def max_empty_fraction(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def max_length(self) -> float: ...
    @max_length.setter
    def max_length(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def max_radius(self) -> float: ...
    @max_radius.setter
    def max_radius(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def reorient_iterations(self) -> int: ...
    @reorient_iterations.setter
    def reorient_iterations(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None: ...
    @property
    def step(self) -> float: ...
    @step.setter
    def step(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...

class OccupancyGrid:
    """
    Dense occupancy workspace over a voxel set for labeling (Sec. 6.2, 7.1). indices (M,3) int32 grid indices, origin (3,) mm (centre of voxel 0,0,0), voxel_size mm. Per-voxel labels are (M,) int32 arrays; methods act on the voxels whose label equals `select`.
    """
    def __init__(
        self,
        indices: typing.Annotated[numpy.typing.ArrayLike, numpy.int32],
        origin: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"],
        voxel_size: typing.SupportsFloat | typing.SupportsIndex,
    ) -> None: ...
    def __len__(self) -> int: ...
    def assign_mahalanobis(
        self,
        labels: typing.Annotated[numpy.typing.NDArray[numpy.int32], "[m, 1]"],
        select: typing.SupportsInt | typing.SupportsIndex,
        centers: typing.Annotated[
            numpy.typing.NDArray[numpy.float64], "[m, 3]", "flags.c_contiguous"
        ],
        rotations: typing.Annotated[
            numpy.typing.NDArray[numpy.float64], "[m, n]", "flags.c_contiguous"
        ],
        sigmas: typing.Annotated[
            numpy.typing.NDArray[numpy.float64], "[m, 3]", "flags.c_contiguous"
        ],
        max_d2: typing.SupportsFloat | typing.SupportsIndex = ...,
    ) -> typing.Annotated[numpy.typing.NDArray[numpy.int32], "[m, 1]"]:
        """
        Nearest part by Mahalanobis distance for each selected voxel (Sec. 6.2): centers (K,3) mm, rotations (K,9) row-major part->world, sigmas (K,3) mm along the part axes; -1 beyond max_d2.
        """
    def assign_nearest_surface(
        self,
        labels: typing.Annotated[numpy.typing.NDArray[numpy.int32], "[m, 1]"],
        select: typing.SupportsInt | typing.SupportsIndex,
        starts: typing.Annotated[
            numpy.typing.NDArray[numpy.float64], "[m, 3]", "flags.c_contiguous"
        ],
        ends: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 3]", "flags.c_contiguous"],
        width_axes: typing.Annotated[
            numpy.typing.NDArray[numpy.float64], "[m, 3]", "flags.c_contiguous"
        ],
        radii: typing.Annotated[
            numpy.typing.NDArray[numpy.float64], "[m, n]", "flags.c_contiguous"
        ],
        rounded: typing.Annotated[numpy.typing.ArrayLike, numpy.bool],
        max_distance: typing.SupportsFloat | typing.SupportsIndex = ...,
    ) -> tuple[
        typing.Annotated[numpy.typing.NDArray[numpy.int32], "[m, 1]"],
        typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"],
        typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"],
    ]:
        """
        Nearest part surface for each selected voxel: parts as segments starts -> ends (K,3) mm with radii (K,2) (r_width along width_axes, r_depth across): elliptic cylinders, flat at the start, rounded (K,) at the end or flat. Returns (part (M,) int32, -1 unselected or beyond max_distance; best (M,) signed distance mm; second (M,) the runner-up's).
        """
    def components(
        self,
        labels: typing.Annotated[numpy.typing.NDArray[numpy.int32], "[m, 1]"],
        select: typing.SupportsInt | typing.SupportsIndex,
        connectivity: typing.SupportsInt | typing.SupportsIndex = 26,
    ) -> tuple[
        typing.Annotated[numpy.typing.NDArray[numpy.int32], "[m, 1]"],
        numpy.typing.NDArray[numpy.int32],
    ]:
        """
        Connected components of the selected voxels -> (component id per voxel, -1 unselected; sizes). Components are numbered by decreasing size.
        """
    def cross_section_axis(
        self,
        labels: typing.Annotated[numpy.typing.NDArray[numpy.int32], "[m, 1]"],
        select: typing.SupportsInt | typing.SupportsIndex,
        template: Template,
    ) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 1]"]:
        """
        Principal spread direction of the selected voxels inside the template, perpendicular to its axis.
        """
    def find_crust_center(
        self,
        labels: typing.Annotated[numpy.typing.NDArray[numpy.int32], "[m, 1]"],
        select: typing.SupportsInt | typing.SupportsIndex,
        inner_radius: typing.SupportsFloat | typing.SupportsIndex,
        outer_radius: typing.SupportsFloat | typing.SupportsIndex,
        center: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"] | None = None,
        search_radius: typing.SupportsFloat | typing.SupportsIndex = ...,
    ) -> CrustResult:
        """
        Spherical-crust head search (Fig. 6): the selected voxel whose crust holds the most surface voxels; with `center`, only voxels within search_radius of it are tried.
        """
    def find_head(
        self,
        labels: typing.Annotated[numpy.typing.NDArray[numpy.int32], "[m, 1]"],
        select: typing.SupportsInt | typing.SupportsIndex,
        params: HeadSearchParams = ...,
        center: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"] | None = None,
        search_radius: typing.SupportsFloat | typing.SupportsIndex = ...,
    ) -> HeadSearchResult:
        """
        Head search with one crust per candidate radius, normalised, minus the occupied outer shell (see labeling.hpp).
        """
    def find_head_candidates(
        self,
        labels: typing.Annotated[numpy.typing.NDArray[numpy.int32], "[m, 1]"],
        select: typing.SupportsInt | typing.SupportsIndex,
        params: HeadSearchParams = ...,
        k: typing.SupportsInt | typing.SupportsIndex = 4,
        min_separation: typing.SupportsFloat | typing.SupportsIndex = 150.0,
        center: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"] | None = None,
        search_radius: typing.SupportsFloat | typing.SupportsIndex = ...,
    ) -> list[HeadSearchResult]:
        """
        The k best head candidates, best first, at least min_separation mm apart.
        """
    def fit_template(
        self,
        labels: typing.Annotated[numpy.typing.NDArray[numpy.int32], "[m, 1]"],
        select: typing.SupportsInt | typing.SupportsIndex,
        template: Template,
        max_iter: typing.SupportsInt | typing.SupportsIndex = 30,
        tol: typing.SupportsFloat | typing.SupportsIndex = 0.001,
    ) -> FitResult:
        """
        Fig. 7: keep the base at the anchor, turn the axis to the centroid of the selected voxels inside the template until it stops moving (tol rad).
        """
    def grow_template(
        self,
        labels: typing.Annotated[numpy.typing.NDArray[numpy.int32], "[m, 1]"],
        select: typing.SupportsInt | typing.SupportsIndex,
        template: Template,
        params: GrowParams = ...,
    ) -> GrowResult:
        """
        Fig. 10: grow the template in length and radii, re-oriented at every step, until a step would add mostly empty cells.
        """
    def inside(
        self,
        labels: typing.Annotated[numpy.typing.NDArray[numpy.int32], "[m, 1]"],
        select: typing.SupportsInt | typing.SupportsIndex,
        template: Template,
    ) -> numpy.typing.NDArray[numpy.bool]:
        """
        (M,) bool: selected voxels whose centres lie inside the template.
        """
    def label_by_chains(
        self,
        labels: numpy.ndarray[typing.Any, numpy.dtype[typing.Any]],
        keep: typing.SupportsInt | typing.SupportsIndex,
        starts: typing.Annotated[
            numpy.typing.NDArray[numpy.float64], "[m, 3]", "flags.c_contiguous"
        ],
        ends: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 3]", "flags.c_contiguous"],
        width_axes: typing.Annotated[
            numpy.typing.NDArray[numpy.float64], "[m, 3]", "flags.c_contiguous"
        ],
        radii: typing.Annotated[
            numpy.typing.NDArray[numpy.float64], "[m, n]", "flags.c_contiguous"
        ],
        rounded: typing.Annotated[numpy.typing.ArrayLike, numpy.bool],
        lengths: collections.abc.Sequence[typing.SupportsFloat | typing.SupportsIndex],
        part_labels: collections.abc.Sequence[typing.SupportsInt | typing.SupportsIndex],
        unlabeled: typing.SupportsInt | typing.SupportsIndex = -1,
        iterations: typing.SupportsInt | typing.SupportsIndex = 3,
        cos_max_turn: typing.SupportsFloat | typing.SupportsIndex = 0.0,
        min_part_voxels: typing.SupportsInt | typing.SupportsIndex = 3,
        fixed_margin: typing.SupportsFloat | typing.SupportsIndex = 100.0,
        max_distance: typing.SupportsFloat | typing.SupportsIndex = ...,
        hold_mask: typing.SupportsInt | typing.SupportsIndex = 0,
        hold_toward: bool = False,
        head_mask: typing.SupportsInt | typing.SupportsIndex = 0,
        head_center: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"] = ...,
        head_radius: typing.SupportsFloat | typing.SupportsIndex = 0.0,
    ) -> tuple[
        typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 3]"],
        typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 3]"],
    ]:
        """
        Sec. 6.2 limbs by the nearest part surface with the chains re-aimed at their voxels (labeling.hpp label_by_chains). Parts as in assign_nearest_surface, K = 2C + 1 rows (upper, lower of each chain, then the torso); lengths (2C,) mm; part_labels (K,); hold_mask: bit q set keeps limb part q's direction (moved with its chain); hold_toward: a lower part of the mask only in a pass whose re-aiming would bring its end nearer the nearest end of the mask's other lower parts; head_mask: bit q set lets the head sphere (head_center (3,) mm, head_radius mm) compete with limb part q while it points to the head's side of its start (a voxel outside the part and nearer the sphere's surface is unlabeled). Writes the labels of every voxel not labeled `keep` in place (labels: writable (M,) int32). Returns the re-aimed (starts, ends) (K,3).
        """
    def label_sphere(
        self,
        labels: numpy.ndarray[typing.Any, numpy.dtype[typing.Any]],
        select: typing.SupportsInt | typing.SupportsIndex,
        label: typing.SupportsInt | typing.SupportsIndex,
        center: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"],
        radius: typing.SupportsFloat | typing.SupportsIndex,
    ) -> tuple[
        numpy.typing.NDArray[numpy.int32],
        typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 1]"],
        typing.Any,
    ]:
        """
        Fig. 6c-d: selected voxels within radius (mm) of center become `label` (labels: writable (M,) int32, in place). Returns (ids (K,) int32, their centroid (3,) mm, the neck: centroid of those touching a voxel still selected, or None).
        """
    def measure_points(
        self,
        labels: typing.Annotated[numpy.typing.NDArray[numpy.int32], "[m, 1]"],
        limbs: typing.Annotated[numpy.typing.NDArray[numpy.int32], "[m, n]", "flags.c_contiguous"],
        joints: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 3]"] | None = None,
        min_voxels: typing.SupportsInt | typing.SupportsIndex = 3,
        knee_min_sin: typing.SupportsFloat | typing.SupportsIndex = ...,
    ) -> tuple[
        typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 3]"],
        numpy.typing.NDArray[numpy.bool],
        numpy.typing.NDArray[numpy.int64],
        numpy.typing.NDArray[numpy.float64],
        typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"],
    ]:
        """
        Table 2 points from labeled voxels (labeling.hpp measure_points): limbs (L,6) int rows (upper, lower, joint, middle, end, arm); joints (23,3) or None (shoulders and hips from the torso border); knee_min_sin NaN: knees from the border only. Returns (points (23,3) NaN where invalid, valid (23,), counts (10,) int64, lengths (10,) mm per part NaN unmeasured, bend_cos (L,) NaN unknown). The neck is the caller's.
        """
    def recenter_torso(
        self,
        labels: numpy.ndarray[typing.Any, numpy.dtype[typing.Any]],
        torso_label: typing.SupportsInt | typing.SupportsIndex,
        free_label: typing.SupportsInt | typing.SupportsIndex,
        t_head: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"],
        up: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"],
        width_axis: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"],
        neck_offset: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"],
        length: typing.SupportsFloat | typing.SupportsIndex,
        r_width: typing.SupportsFloat | typing.SupportsIndex,
        r_depth: typing.SupportsFloat | typing.SupportsIndex,
        core_halfwidth: typing.SupportsFloat | typing.SupportsIndex,
        max_shift: typing.SupportsFloat | typing.SupportsIndex,
        iterations: typing.SupportsInt | typing.SupportsIndex,
        min_voxels: typing.SupportsInt | typing.SupportsIndex,
    ) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 1]"]:
        """
        Sec. 6.2 torso placement at the centroid of its core voxels, re-placed `iterations` times (labeling.hpp recenter_torso); labels (writable (M,) int32) in place. Returns the torso position (3,) mm.
        """
    def sphere_border_counts(
        self,
        labels: typing.Annotated[numpy.typing.NDArray[numpy.int32], "[m, 1]"],
        select: typing.SupportsInt | typing.SupportsIndex,
        d2: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"],
        thresholds: collections.abc.Sequence[typing.SupportsFloat | typing.SupportsIndex],
    ) -> numpy.typing.NDArray[numpy.int32]:
        """
        Fig. 6's head cut for several sphere sizes: per threshold t (mm^2) the number of selected voxels with d2 <= t that have a selected 26-neighbour with d2 > t (= touching(labels with HEAD where d2 <= t, HEAD, select).size).
        """
    def touching(
        self,
        labels: typing.Annotated[numpy.typing.NDArray[numpy.int32], "[m, 1]"],
        a: typing.SupportsInt | typing.SupportsIndex,
        b: typing.SupportsInt | typing.SupportsIndex = -2,
    ) -> numpy.typing.NDArray[numpy.int32]:
        """
        Ids of voxels labelled a with a 26-neighbour labelled b (b=-2: any other label).
        """
    def voxel_at(
        self, point: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"]
    ) -> int:
        """
        Voxel id of the cell holding point (mm), or -1.
        """
    @property
    def centers(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 3]"]:
        """
        (M,3) float64 voxel centres, mm
        """
    @property
    def indices(self) -> typing.Annotated[numpy.typing.NDArray[numpy.int32], "[m, 3]"]: ...
    @property
    def origin(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 1]"]: ...
    @property
    def size(self) -> int: ...
    @property
    def surface(self) -> numpy.typing.NDArray[numpy.bool]:
        """
        (M,) bool: voxel with an empty 6-neighbour
        """
    @property
    def voxel_size(self) -> float: ...

def _foreground_avx2(enable: bool | None = None) -> bool:
    """
    Whether the foreground kernel uses AVX2 (enable=True/False asks for it; True is granted only on a CPU with AVX2). For tests and benchmarks: both give the same masks.
    """

def _window_fast(enable: bool | None = None) -> bool:
    """
    Whether the window test uses its unrolled 3x3 sums (enable=True/False sets it). For tests and benchmarks: both give the same masks.
    """

def body_default_dimensions(
    height_mm: typing.SupportsFloat | typing.SupportsIndex = 1750.0,
) -> tuple[
    typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 1]"],
    typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"],
    typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"],
]:
    """
    (torso_size (3,), lengths (10,), radii (10,)) in mm for a standing height in mm.
    """

def box_filter(
    frames: numpy.ndarray[typing.Any, numpy.dtype[typing.Any]],
    radius: typing.SupportsInt | typing.SupportsIndex,
) -> numpy.typing.NDArray[numpy.uint8]:
    """
    Box-filtered copy of (H, W, 3) or (K, H, W, 3) uint8 frames: each channel the rounded mean of the (2 radius + 1)^2 pixels around (edge replicated), as the window test uses.
    """

def classify_frame(
    stats: BackgroundStats,
    thresholds: Thresholds,
    frame: numpy.ndarray[typing.Any, numpy.dtype[typing.Any]],
    window: ChromaWindow = None,
) -> numpy.typing.NDArray[numpy.uint8]:
    """
    (H, W) uint8 classes of an (H, W, 3) uint8 frame: 0 background, 1 foreground, 2 shadow, 3 highlight.
    """

def clean_mask(
    mask: numpy.ndarray[typing.Any, numpy.dtype[typing.Any]], options: CleanupOptions
) -> numpy.typing.NDArray[numpy.uint8]:
    """
    Cleaned copy of an (H, W) uint8 mask (nonzero = person): 255 = person, 0 elsewhere.
    """

def ellipse_rows(radius: typing.SupportsInt | typing.SupportsIndex) -> list[tuple[int, int]]:
    """
    [begin, end) columns of each row of OpenCV's (2r+1)^2 elliptic structuring element.
    """

def fit_background(
    frames: numpy.ndarray[typing.Any, numpy.dtype[typing.Any]],
    sigma_min: typing.SupportsFloat | typing.SupportsIndex = 2.0,
    a_min: typing.SupportsFloat | typing.SupportsIndex = 0.004999999888241291,
    b_min: typing.SupportsFloat | typing.SupportsIndex = 1.0,
    alpha_range: typing.SupportsFloat | typing.SupportsIndex = 64.0,
    cd_range: typing.SupportsFloat | typing.SupportsIndex = 64.0,
    bins: typing.SupportsInt | typing.SupportsIndex = 16384,
) -> BackgroundFit:
    """
    Fit per-pixel statistics from (K, H, W, 3) uint8 background frames (K >= 2).
    """

def foreground_mask(
    stats: BackgroundStats,
    thresholds: Thresholds,
    frame: numpy.ndarray[typing.Any, numpy.dtype[typing.Any]],
    on: typing.SupportsInt | typing.SupportsIndex = 255,
    window: ChromaWindow = None,
) -> numpy.typing.NDArray[numpy.uint8]:
    """
    (H, W) uint8 mask, `on` where the frame is foreground, 0 elsewhere.
    """

def get_num_threads() -> int: ...
def limb_pool(
    centers: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 3]", "flags.c_contiguous"],
    joint: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"],
    reach: typing.SupportsFloat | typing.SupportsIndex,
    torso: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[4, 4]"],
    torso_a: typing.SupportsFloat | typing.SupportsIndex,
    torso_b: typing.SupportsFloat | typing.SupportsIndex,
    torso_half_length: typing.SupportsFloat | typing.SupportsIndex,
    head: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"],
    head_reach: typing.SupportsFloat | typing.SupportsIndex,
    others: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]", "flags.c_contiguous"],
) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 3]"]:
    """
    The voxel centres (N, 3) mm a limb may explain, in their order: within reach of the joint, outside the torso's elliptic cylinder (semi-axes torso_a, torso_b in its part frame x, y; |z| <= torso_half_length), the head's sphere (head_reach) and the other limbs' parts (others: (K, 7) rows a, b, radius). See voxmocap.limb_search.
    """

def mean_rows(points: numpy.ndarray) -> numpy.typing.NDArray[numpy.float64]:
    """
    Column means (3,) of C-contiguous (N, 3) float64 points, equal to points.mean(axis=0) bit for bit (NaN for N = 0).
    """

def near_grid(
    indices: typing.Annotated[numpy.typing.NDArray[numpy.int64], "[m, 3]", "flags.c_contiguous"],
) -> tuple[
    numpy.typing.NDArray[numpy.uint8], typing.Annotated[numpy.typing.NDArray[numpy.int64], "[3, 1]"]
]:
    """
    (M, 3) int64 voxel indices -> (near (uint8 3-D), lo (3,)): their occupancy one cell larger all round, dilated by the 3x3x3 cube (cell index = voxel index - lo). ValueError when M = 0.
    """

def nearest_primitive(
    primitives: typing.Annotated[numpy.typing.ArrayLike, numpy.float64],
    points: typing.Annotated[numpy.typing.ArrayLike, numpy.float64],
) -> tuple[numpy.typing.NDArray[numpy.int32], numpy.typing.NDArray[numpy.float64]]:
    """
    Per point the primitive with the smallest signed distance (index (N,) int32, distance (N,) float64 mm, < 0 inside).
    """

def normalized_distortions(
    stats: BackgroundStats, frame: numpy.ndarray[typing.Any, numpy.dtype[typing.Any]]
) -> tuple[numpy.typing.NDArray[numpy.float32], numpy.typing.NDArray[numpy.float32]]:
    """
    Normalised brightness and chromaticity distortions (alpha^, CD^), each (H, W) float32.
    """

def occlusion(
    primitives: typing.Annotated[numpy.typing.ArrayLike, numpy.float64],
    origins: typing.Annotated[numpy.typing.ArrayLike, numpy.float64],
    light_point: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"],
) -> numpy.typing.NDArray[numpy.uint8]:
    """
    (N,) uint8: 1 where the segment from origins[i] (mm) to light_point is blocked.
    """

def search_limb(
    model: BodyModelCore,
    state: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"],
    points: tuple,
    upper_axes: collections.abc.Sequence[typing.SupportsInt | typing.SupportsIndex],
    lower_axes: collections.abc.Sequence[typing.SupportsInt | typing.SupportsIndex],
    radii: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[2, 1]"],
    near: typing.Annotated[numpy.typing.ArrayLike, numpy.uint8],
    lo: typing.Annotated[numpy.typing.ArrayLike, numpy.int32, "[3, 1]"],
    origin: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"],
    voxel_size: typing.SupportsFloat | typing.SupportsIndex,
    pool: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 3]", "flags.c_contiguous"],
    torso: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[4, 4]"],
    torso_half: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"],
    head: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"],
    head_radius: typing.SupportsFloat | typing.SupportsIndex,
    others: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]", "flags.c_contiguous"],
    empty_weight: typing.SupportsFloat | typing.SupportsIndex,
    torso_weight: typing.SupportsFloat | typing.SupportsIndex,
    grid: typing.SupportsInt | typing.SupportsIndex,
    keep: typing.SupportsInt | typing.SupportsIndex,
    stay_weight: typing.SupportsFloat | typing.SupportsIndex,
    search: bool = True,
    keep_start: bool = False,
    torso_empty: typing.SupportsFloat | typing.SupportsIndex = 0.0,
    hand_empty: typing.SupportsFloat | typing.SupportsIndex = 1.0,
) -> tuple[typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"], float, float]:
    """
    Limb search (limb_search.hpp) -> (state, score, start score); search=False scores the given state only; keep_start also searches the lower part under the start's upper direction; torso_empty: how much a lower-part sample in a near cell of value 2 (next to the torso's hull only) counts as empty; hand_empty: how much an empty sample on the hand (the lower part's last 0.4) counts. See voxmocap.limb_search.
    """

def segment_views(
    stats: collections.abc.Sequence,
    thresholds: collections.abc.Sequence,
    frames: collections.abc.Sequence,
    out: typing.Any = None,
    cleanup: CleanupOptions = None,
    workspace: SegmentWorkspace = None,
    windows: typing.Any = None,
    roi_margin: typing.SupportsInt | typing.SupportsIndex = 0,
) -> list:
    """
    Silhouettes of N cameras in one call: list of (H, W) uint8 masks (255 = person), written into `out` (list of (H, W) uint8 C-contiguous arrays) when given; `cleanup` None gives the raw Horprasert foreground; `windows`: one ChromaWindow (or None) per camera. roi_margin > 0 (pixels, needs `workspace`): each camera only inside the bounding box of its previous mask in the workspace grown by the margin, the whole frame again when the mask reaches the region's edge (see SegmentWorkspace.roi_fallbacks).
    """

def set_num_threads(n: typing.SupportsInt | typing.SupportsIndex) -> None:
    """
    Threads used by the core's OpenMP kernels (n <= 0: the default).
    """

def uniform_samples(
    n0: typing.SupportsInt | typing.SupportsIndex,
    n1: typing.SupportsInt | typing.SupportsIndex,
    n2: typing.SupportsInt | typing.SupportsIndex,
) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 3]"]:
    """
    Sample offsets (n0·n1·n2, 3) in voxel units: centres of a uniform subdivision.
    """

BODY_ANGLE_GROUPS: list = [
    "neck",
    "neck",
    "shoulder",
    "shoulder",
    "shoulder",
    "shoulder",
    "shoulder",
    "shoulder",
    "elbow",
    "elbow",
    "hip",
    "hip",
    "hip",
    "hip",
    "knee",
    "knee",
]
BODY_ANGLE_NAMES: list = [
    "neck_flexion",
    "neck_lateral",
    "shoulder_abduction_l",
    "shoulder_abduction_r",
    "shoulder_flexion_l",
    "shoulder_flexion_r",
    "shoulder_rotation_l",
    "shoulder_rotation_r",
    "elbow_flexion_l",
    "elbow_flexion_r",
    "hip_flexion_l",
    "hip_flexion_r",
    "hip_abduction_l",
    "hip_abduction_r",
    "knee_flexion_l",
    "knee_flexion_r",
]
BODY_AXIS_LIMITS_DEG: numpy.ndarray
BODY_AXIS_OMEGA: numpy.ndarray
BODY_JOINT_NAMES: list = [
    "neck",
    "shoulder_l",
    "shoulder_r",
    "hip_l",
    "hip_r",
    "elbow_l",
    "elbow_r",
    "knee_l",
    "knee_r",
]
BODY_PART_NAMES: list = [
    "torso",
    "head",
    "upper_arm_l",
    "upper_arm_r",
    "thigh_l",
    "thigh_r",
    "lower_arm_l",
    "lower_arm_r",
    "calf_l",
    "calf_r",
]
BODY_POINT_NAMES: list = [
    "torso",
    "head",
    "upper_arm_l",
    "upper_arm_r",
    "thigh_l",
    "thigh_r",
    "lower_arm_l",
    "lower_arm_r",
    "calf_l",
    "calf_r",
    "neck",
    "shoulder_l",
    "shoulder_r",
    "hip_l",
    "hip_r",
    "elbow_l",
    "elbow_r",
    "fingertips_l",
    "fingertips_r",
    "knee_l",
    "knee_r",
    "foot_l",
    "foot_r",
]
MAX_PRIMITIVES: int = 64
PRIMITIVE_COLS: int = 18
__version__: str = "0.1.0"
