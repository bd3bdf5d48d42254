"""Cameras and the ``calibration.toml`` camera file.

``calibration.toml`` is the anipose / aniposelib / Pose2Sim camera file: one table per camera
with ``name``, ``size = [width, height]``, ``matrix`` (3×3 K), ``distortions`` (OpenCV order
k1 k2 p1 p2 [k3]), ``rotation`` (Rodrigues vector, world→camera), ``translation``
(world→camera) and optionally ``fisheye = false``. Translations are in metres unless a
``[metadata]`` table says ``units = "mm"``. A table with ``model = "tsai"`` holds Tsai's
model of Mikić et al. Sec. 4 instead: ``f, kappa1, Cx, Cy, sx, dx, dy`` and ``R`` (3×3, or a
Rodrigues vector) and ``T``. Inside the library every length is in mm.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from ._core import Camera

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = ["Camera", "CalibrationError", "load_calibration", "save_calibration"]

_UNIT_SCALE = {"m": 1000.0, "mm": 1.0}
_TSAI_FIELDS = ("f", "kappa1", "Cx", "Cy", "sx", "dx", "dy")


class CalibrationError(ValueError):
    """A malformed calibration file; the message names the file, the camera and the field."""


class _Where:
    """Builds error messages of the form ``<file>: camera 'A' [cam_0]: field 'matrix': ...``."""

    def __init__(self, path: Path, table: str, name: str | None = None):
        self.path, self.table, self.name = path, table, name

    def error(self, field: str | None, message: str) -> CalibrationError:
        cam = f"camera '{self.name}' [{self.table}]" if self.name else f"camera [{self.table}]"
        where = f"{self.path}: {cam}"
        if field:
            where += f": field '{field}'"
        return CalibrationError(f"{where}: {message}")


def _get(table: Mapping[str, Any], key: str, where: _Where, *alternatives: str) -> Any:
    for k in (key, *alternatives):
        if k in table:
            return table[k]
    names = " or ".join(repr(k) for k in (key, *alternatives))
    raise where.error(key, f"missing key {names}")


def _array(value: Any, field: str, where: _Where, shapes: Iterable[tuple[int, ...]]) -> np.ndarray:
    shapes = tuple(shapes)
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise where.error(field, f"expected numbers, got {value!r}") from None
    if a.shape not in shapes:
        want = " or ".join(str(s) for s in shapes)
        raise where.error(field, f"expected shape {want}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise where.error(field, "contains NaN or infinite values")
    return a


def _number(value: Any, field: str, where: _Where) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise where.error(field, f"expected a number, got {value!r}")
    if not math.isfinite(value):
        raise where.error(field, f"must be finite, got {value}")
    return float(value)


def _rotation(value: Any, field: str, where: _Where) -> np.ndarray:
    """World→camera rotation from a Rodrigues vector (3,) or a matrix (3, 3)."""
    a = _array(value, field, where, [(3,), (3, 1), (1, 3), (3, 3)])
    if a.shape == (3, 3):
        orth = np.abs(a @ a.T - np.eye(3)).max()
        det = np.linalg.det(a)
        if orth > 1e-6 or abs(det - 1.0) > 1e-6:
            raise where.error(
                field, f"not a rotation matrix (|R Rᵀ - I| = {orth:.3g}, det = {det:.6g})"
            )
        return a
    return cv2.Rodrigues(a.reshape(3, 1))[0]


def _size(value: Any, where: _Where) -> tuple[int, int]:
    a = _array(value, "size", where, [(2,)])
    if np.any(a != np.round(a)) or np.any(a <= 0):
        raise where.error("size", f"expected two positive integers [width, height], got {value!r}")
    return int(a[0]), int(a[1])


def _camera_from_table(table: Mapping[str, Any], where: _Where, scale: float) -> Camera:
    size = _size(_get(table, "size", where), where)
    model = table.get("model", "opencv")
    if model == "tsai":
        p = {k: _number(_get(table, k, where), k, where) for k in _TSAI_FIELDS}
        if p["f"] <= 0:
            raise where.error("f", f"focal length must be > 0, got {p['f']}")
        for k in ("sx", "dx", "dy"):
            if p[k] <= 0:
                raise where.error(k, f"must be > 0, got {p[k]}")
        R = _rotation(_get(table, "R", where, "rotation"), "R", where)
        T = _array(_get(table, "T", where, "translation"), "T", where, [(3,), (3, 1), (1, 3)])
        return Camera.tsai(where.name, size, R=R, T=T.reshape(3) * scale, **p)
    if model != "opencv":
        raise where.error("model", f"expected 'opencv' or 'tsai', got {model!r}")
    if table.get("fisheye", False):
        raise where.error("fisheye", "fisheye cameras are not supported")
    K = _array(_get(table, "matrix", where), "matrix", where, [(3, 3)])
    if K[0, 0] <= 0 or K[1, 1] <= 0:
        raise where.error("matrix", f"focal lengths must be > 0, got fx={K[0, 0]}, fy={K[1, 1]}")
    if np.any(K[2] != (0, 0, 1)) or K[1, 0] != 0:
        raise where.error("matrix", "expected [[fx, s, cx], [0, fy, cy], [0, 0, 1]]")
    dist = _array(_get(table, "distortions", where), "distortions", where, [(0,), (4,), (5,)])
    R = _rotation(_get(table, "rotation", where), "rotation", where)
    t = _array(_get(table, "translation", where), "translation", where, [(3,), (3, 1), (1, 3)])
    return Camera.opencv(where.name, size, K, dist, R, t.reshape(3) * scale)


def load_calibration(path: str | Path) -> list[Camera]:
    """Read the cameras of a ``calibration.toml`` (anipose / Pose2Sim format).

    Parameters
    ----------
    path : str or Path
        The TOML file. Translations are read in metres unless ``[metadata] units = "mm"``.

    Returns
    -------
    list of Camera
        In file order, translations in mm.

    Raises
    ------
    CalibrationError (a ValueError)
        Naming the file, the camera and the field: a missing key, a wrong matrix shape, a
        non-rotation, NaN, a zero focal length, duplicate camera names.
    FileNotFoundError
        When the file does not exist.
    """
    path = Path(path)
    with path.open("rb") as fh:
        try:
            doc = tomllib.load(fh)
        except tomllib.TOMLDecodeError as exc:
            raise CalibrationError(f"{path}: not valid TOML: {exc}") from None
    meta = doc.get("metadata", {})
    units = meta.get("units", "m") if isinstance(meta, Mapping) else "m"
    if units not in _UNIT_SCALE:
        raise CalibrationError(f"{path}: [metadata] units: expected 'm' or 'mm', got {units!r}")
    scale = _UNIT_SCALE[units]
    cameras: list[Camera] = []
    seen: dict[str, str] = {}
    for key, table in doc.items():
        if key == "metadata":
            continue
        if not isinstance(table, Mapping):
            raise CalibrationError(f"{path}: top-level key '{key}' is not a camera table")
        where = _Where(path, key)
        name = table.get("name", key)
        if not isinstance(name, str) or not name:
            raise where.error("name", f"expected a non-empty string, got {name!r}")
        where.name = name
        if name in seen:
            raise where.error("name", f"duplicate camera name (also in [{seen[name]}])")
        seen[name] = key
        try:
            cameras.append(_camera_from_table(table, where, scale))
        except CalibrationError:
            raise
        except ValueError as exc:  # the core's own checks
            raise CalibrationError(f"{path}: [{key}]: {exc}") from None
    if not cameras:
        raise CalibrationError(f"{path}: no camera tables")
    return cameras


def _toml_value(v: Any) -> Any:
    if isinstance(v, np.ndarray):
        return v.tolist()
    return v


def save_calibration(path: str | Path, cameras: Iterable[Camera], units: str = "m") -> Path:
    """Write cameras to ``calibration.toml`` (anipose / Pose2Sim format).

    Parameters
    ----------
    path : str or Path
    cameras : iterable of Camera
        Names must be unique.
    units : {"m", "mm"}
        Unit of the written translations; ``"m"`` is what Pose2Sim and anipose expect,
        ``"mm"`` adds ``[metadata] units = "mm"``.

    Returns
    -------
    Path
        The written file.
    """
    import tomli_w

    if units not in _UNIT_SCALE:
        raise ValueError(f"units: expected 'm' or 'mm', got {units!r}")
    scale = 1.0 / _UNIT_SCALE[units]
    cameras = list(cameras)
    names = [c.name for c in cameras]
    dupes = sorted({n for n in names if names.count(n) > 1})
    if dupes:
        raise ValueError(f"cameras: duplicate names {dupes}")
    doc: dict[str, Any] = {}
    for i, cam in enumerate(cameras):
        table: dict[str, Any] = {"name": cam.name, "size": [cam.width, cam.height]}
        if cam.model == "tsai":
            table["model"] = "tsai"
            table.update({k: float(v) for k, v in cam.tsai_params.items()})
            table["R"] = cam.R.tolist()
            table["T"] = (cam.t * scale).tolist()
        else:
            table["matrix"] = cam.K.tolist()
            table["distortions"] = cam.dist.tolist()
            table["rotation"] = cv2.Rodrigues(cam.R)[0].reshape(3).tolist()
            table["translation"] = (cam.t * scale).tolist()
            table["fisheye"] = False
        doc[f"cam_{i}"] = {k: _toml_value(v) for k, v in table.items()}
    doc["metadata"] = {"units": units, "adjusted": False, "error": 0.0}
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("wb") as fh:
        tomli_w.dump(doc, fh)
    return path
