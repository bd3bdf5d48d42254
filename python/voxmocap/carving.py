"""Voxel reconstruction of the person from N calibrated silhouettes (Mikić et al. Sec. 4).

The work is done by the C++ core (``voxmocap._core.Carver``): the bounding volume of the
person from the silhouettes' bounding boxes and centroids, then for each candidate voxel a
uniform pattern of sample points mapped world → camera → undistorted normalized coordinates →
pixel through each camera's lookup table. A sample is inside when it lands on a foreground
pixel in every camera that sees it; a voxel is occupied when a strict majority of its samples
are inside.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from . import _core
from ._core import Camera

__all__ = ["VoxelSet", "Carver", "carve", "load_voxels", "sample_pattern"]


def _readonly(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


class VoxelSet:
    """Occupied voxels of a regular grid.

    Attributes
    ----------
    indices : (M, 3) int32
        Grid indices (i, j, k) of the occupied voxels, in C order of the grid.
    origin : (3,) float64, mm
        World position of the centre of voxel (0, 0, 0).
    voxel_size : float, mm
    grid_shape : (nx, ny, nz)
        The grid the indices live in (``dense()`` has this shape).
    centers : (M, 3) float64, mm, world frame
        ``origin + indices * voxel_size``.
    surface : (M,) bool
        True for voxels with at least one empty 6-neighbour (outside the grid is empty).
    stats : dict
        What the carve measured (bounding volume, candidates, pruned blocks, timings in ms);
        empty for sets built otherwise.
    """

    def __init__(
        self,
        indices: np.ndarray,
        origin: Any,
        voxel_size: float,
        grid_shape: tuple[int, int, int] | None = None,
        surface: np.ndarray | None = None,
        stats: dict | None = None,
    ):
        indices = np.asarray(indices)
        if indices.ndim != 2 or indices.shape[1] != 3:
            raise ValueError(f"indices: expected shape (M, 3), got {indices.shape}")
        if indices.size and not np.issubdtype(indices.dtype, np.integer):
            raise ValueError(f"indices: expected integers, got dtype {indices.dtype}")
        if indices.size and indices.min() < 0:
            raise ValueError("indices: must be >= 0 (relative to origin)")
        self._indices = _readonly(np.ascontiguousarray(indices, dtype=np.int32))
        origin = np.asarray(origin, dtype=np.float64)
        if origin.shape != (3,) or not np.all(np.isfinite(origin)):
            raise ValueError(f"origin: expected 3 finite numbers (mm), got {origin!r}")
        self._origin = _readonly(origin.copy())
        if not (np.isfinite(voxel_size) and voxel_size > 0):
            raise ValueError(f"voxel_size: expected a positive size in mm, got {voxel_size}")
        self._voxel_size = float(voxel_size)
        extent = self._indices.max(axis=0) + 1 if len(self._indices) else np.zeros(3, int)
        if grid_shape is None:
            grid_shape = tuple(int(e) for e in extent)
        grid_shape = tuple(int(g) for g in grid_shape)
        if len(grid_shape) != 3 or np.any(np.asarray(grid_shape) < extent):
            raise ValueError(
                f"grid_shape {grid_shape} does not contain the indices (need >= {extent})"
            )
        self._grid_shape = grid_shape
        if surface is not None:
            surface = np.asarray(surface, dtype=bool)
            if surface.shape != (len(self._indices),):
                raise ValueError(
                    f"surface: expected shape ({len(self._indices)},), got {surface.shape}"
                )
            self._surface = _readonly(surface)
        else:
            self._surface = None
        self._centers: np.ndarray | None = None
        self.stats = dict(stats or {})

    @classmethod
    def _of_carve(cls, r: dict, voxel_size: float) -> VoxelSet:
        """The set of a ``_core.Carver.carve`` result, whose arrays are already what the
        constructor makes of its arguments (int32 C-ordered indices inside ``shape``, a finite
        origin, a bool surface per voxel): the same set without its per-frame checks."""
        self = cls.__new__(cls)
        self._indices = _readonly(r["indices"])
        self._origin = _readonly(r["origin"])
        self._voxel_size = float(voxel_size)
        self._grid_shape = tuple(int(g) for g in r["shape"])
        self._surface = _readonly(r["surface"])
        self._centers = None
        self.stats = dict(r["stats"])
        return self

    @classmethod
    def from_indices(cls, indices: np.ndarray, origin: Any, voxel_size: float) -> VoxelSet:
        """A set from grid indices (M, 3), the centre of voxel (0, 0, 0) (mm) and the size (mm)."""
        return cls(indices, origin, voxel_size)

    @property
    def indices(self) -> np.ndarray:
        return self._indices

    @property
    def origin(self) -> np.ndarray:
        return self._origin

    @property
    def voxel_size(self) -> float:
        return self._voxel_size

    @property
    def grid_shape(self) -> tuple[int, int, int]:
        return self._grid_shape

    @property
    def centers(self) -> np.ndarray:
        if self._centers is None:
            self._centers = _readonly(self._origin + self._indices * self._voxel_size)
        return self._centers

    @property
    def surface(self) -> np.ndarray:
        if self._surface is None:
            grid = np.pad(self.dense(), 1)
            i, j, k = (self._indices + 1).T
            full = np.ones(len(self._indices), dtype=bool)
            for axis in range(3):
                for step in (-1, 1):
                    n = [i, j, k]
                    n[axis] = n[axis] + step
                    full &= grid[n[0], n[1], n[2]] != 0
            self._surface = _readonly(~full)
        return self._surface

    def __len__(self) -> int:
        return len(self._indices)

    def __repr__(self) -> str:
        return (
            f"VoxelSet({len(self)} voxels of {self._voxel_size:g} mm, grid {self._grid_shape}, "
            f"origin {np.round(self._origin, 3).tolist()})"
        )

    def dense(self) -> np.ndarray:
        """The occupancy grid, (nx, ny, nz) uint8 (1 = occupied)."""
        grid = np.zeros(self._grid_shape, dtype=np.uint8)
        if len(self._indices):
            grid[tuple(self._indices.T)] = 1
        return grid

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """World box (min, max) in mm covered by the occupied voxels (their full extent)."""
        if not len(self):
            raise ValueError("bounds of an empty voxel set")
        half = 0.5 * self._voxel_size
        c = self.centers
        return c.min(axis=0) - half, c.max(axis=0) + half

    def save(self, path: str | Path) -> Path:
        """Write the DESIGN.md voxel file: ``centers_mm, indices, origin_mm, voxel_size_mm``."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        with path.open("wb") as fh:
            np.savez_compressed(
                fh,
                centers_mm=self.centers,
                indices=self._indices,
                origin_mm=self._origin,
                voxel_size_mm=np.float64(self._voxel_size),
                grid_shape=np.asarray(self._grid_shape, dtype=np.int64),
            )
        return path

    def to_ply(self, path: str | Path, surface_only: bool = False) -> Path:
        """Write the voxel centres as a binary PLY point cloud (MeshLab, CloudCompare, Open3D).

        Surface voxels are coloured orange, interior ones grey.
        """
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        keep = self.surface if surface_only else np.ones(len(self), dtype=bool)
        pts = self.centers[keep].astype("<f4")
        colour = np.where(self.surface[keep, None], [[255, 140, 0]], [[160, 160, 160]]).astype(
            np.uint8
        )
        rec = np.empty(len(pts), dtype=[("xyz", "<f4", 3), ("rgb", "u1", 3)])
        rec["xyz"], rec["rgb"] = pts, colour
        header = (
            "ply\nformat binary_little_endian 1.0\n"
            f"comment voxmocap voxels, voxel size {self._voxel_size:g} mm, world frame mm\n"
            f"element vertex {len(pts)}\n"
            "property float x\nproperty float y\nproperty float z\n"
            "property uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n"
        )
        with path.open("wb") as fh:
            fh.write(header.encode("ascii"))
            fh.write(rec.tobytes())
        return path


def load_voxels(path: str | Path) -> VoxelSet:
    """Read a voxel file written by ``VoxelSet.save`` (or any npz with the DESIGN.md keys)."""
    path = Path(path)
    with np.load(path) as data:
        missing = [k for k in ("indices", "origin_mm", "voxel_size_mm") if k not in data]
        if missing:
            raise ValueError(f"{path}: not a voxel file, missing {missing}")
        grid_shape = tuple(data["grid_shape"]) if "grid_shape" in data else None
        return VoxelSet(
            data["indices"], data["origin_mm"], float(data["voxel_size_mm"]), grid_shape=grid_shape
        )


def sample_pattern(samples: int | Sequence[int] | np.ndarray = 2) -> np.ndarray:
    """Sample offsets (K, 3) inside a voxel, in units of the voxel size.

    ``n`` gives the uniform n×n×n pattern, ``(n0, n1, n2)`` an anisotropic one; a (K, 3)
    array is used as it is (each coordinate in [-0.5, 0.5]).
    """
    if isinstance(samples, (int, np.integer)):
        return _core.uniform_samples(int(samples), int(samples), int(samples))
    arr = np.asarray(samples)
    if arr.shape == (3,) and np.issubdtype(arr.dtype, np.integer):
        return _core.uniform_samples(*(int(n) for n in arr))
    if arr.ndim != 2 or arr.shape[1] != 3 or len(arr) == 0:
        raise ValueError(
            f"samples: expected an int, three ints or (K, 3) offsets, got shape {arr.shape}"
        )
    return np.ascontiguousarray(arr, dtype=np.float64)


class Carver:
    """Carve frame after frame with fixed cameras and options (reuses its workspace).

    Parameters
    ----------
    cameras : list of Camera
    voxel_size : float, mm
    volume : ((xmin, ymin, zmin), (xmax, ymax, zmax)) mm, optional
        Volume of interest: the grid is aligned to its minimum corner and the bounding volume
        is clipped to it. Without it the grid is aligned to the world origin (voxel edges at
        multiples of ``voxel_size``).
    samples : int, (3,) ints or (K, 3) offsets
        Sample pattern per voxel (default 2×2×2); a voxel needs a strict majority.
    outside : {"ignore", "carve"}
        What a camera does with a sample outside its image, behind it or beyond its lookup
        table: ``"ignore"`` (default) does not carve it, so the person may leave one camera's
        view; ``"carve"`` rejects it, so only what every camera sees survives.
    min_views : int
        A sample must also land on foreground in at least this many cameras (default 1: a
        point that no camera sees is not kept).
    max_misses : int
        A sample off the silhouette in at most this many cameras still counts as inside
        (default 0: the intersection of Sec. 4). 1 keeps a body part that one camera's
        segmentation missed (dark clothing read as shadow) at the price of a fatter hull.
        The silhouettes' bounding volume still applies (a view that misses a hand at the
        edge of its silhouette's box still cuts it; holes inside the box do not).
    bound : bool
        Restrict the candidates to the bounding volume of the silhouettes (Sec. 4). False
        carves every voxel of ``volume``. With ``outside="ignore"`` a camera whose silhouette
        touches its image border does not bound the volume.
    person_radius : float, mm
        Half-size of the box around the triangulated silhouette centroid that caps the
        bounding volume (<= 0: no cap).
    block : int
        Edge of the blocks (voxels) that are tested as a whole first and skipped when a
        camera shows no foreground under them; 0 picks about 200 mm, 1 disables.
    """

    def __init__(
        self,
        cameras: Sequence[Camera],
        voxel_size: float = 25.0,
        volume: Any = None,
        *,
        samples: int | Sequence[int] | np.ndarray = 2,
        outside: str = "ignore",
        min_views: int = 1,
        max_misses: int = 0,
        bound: bool = True,
        person_radius: float = 2500.0,
        block: int = 0,
    ):
        cameras = list(cameras)
        for i, cam in enumerate(cameras):
            if not isinstance(cam, Camera):
                raise ValueError(
                    f"cameras[{i}]: expected a voxmocap.Camera, got {type(cam).__name__}"
                )
        self._core = _core.Carver(
            cameras,
            voxel_size=float(voxel_size),
            volume=None if volume is None else np.asarray(volume, dtype=np.float64),
            samples=sample_pattern(samples),
            outside=outside,
            min_views=min_views,
            bound=bound,
            max_misses=int(max_misses),
            person_radius=person_radius,
            block=block,
        )

    @property
    def cameras(self) -> list[Camera]:
        return self._core.cameras

    @property
    def voxel_size(self) -> float:
        return self._core.voxel_size

    @property
    def samples(self) -> np.ndarray:
        """(K, 3) sample offsets in units of the voxel size."""
        return self._core.samples

    def carve(self, masks: Sequence[np.ndarray]) -> VoxelSet:
        """Carve one frame: one (H, W) uint8 mask per camera (nonzero = person)."""
        if isinstance(masks, np.ndarray) and masks.ndim == 3:
            masks = list(masks)
        if not isinstance(masks, (list, tuple)):
            raise ValueError(
                f"masks: expected a list of (H, W) uint8 arrays, got {type(masks).__name__}"
            )
        r = self._core.carve(masks)
        if (
            r["indices"].dtype == np.int32
            and r["indices"].flags.c_contiguous
            and r["surface"].dtype == np.bool_
            and r["surface"].shape == (len(r["indices"]),)
        ):
            return VoxelSet._of_carve(r, self.voxel_size)
        return VoxelSet(
            r["indices"],
            r["origin"],
            self.voxel_size,
            grid_shape=r["shape"],
            surface=r["surface"],
            stats=r["stats"],
        )


def carve(
    masks: Sequence[np.ndarray],
    cameras: Sequence[Camera],
    voxel_size: float = 25.0,
    volume: Any = None,
    **options: Any,
) -> VoxelSet:
    """Voxel reconstruction from silhouettes (Sec. 4).

    Parameters
    ----------
    masks : list of (H, W) uint8
        One silhouette per camera, nonzero = person, each of its camera's size (image sizes
        may differ between cameras). bool masks are accepted as well.
    cameras : list of Camera
    voxel_size : float, mm
    volume : ((xmin, ymin, zmin), (xmax, ymax, zmax)) mm, optional
        Volume of interest (see ``Carver``).
    **options
        ``samples, outside, min_views, bound, person_radius, block`` (see ``Carver``).

    Returns
    -------
    VoxelSet
        Empty when the silhouettes are empty.

    Raises
    ------
    ValueError
        Mismatched numbers of masks and cameras, a mask that is not uint8/bool or not 2-D, a
        mask whose size differs from its camera's, bad options.
    """
    return Carver(cameras, voxel_size, volume, **options).carve(masks)
