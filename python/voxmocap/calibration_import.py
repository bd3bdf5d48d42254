"""Import cameras from OpenCV FileStorage files (XML or YAML) into ``calibration.toml``.

Many studios and courses keep each camera as the output of ``cv::calibrateCamera`` /
``cv::stereoCalibrate`` written with ``cv::FileStorage``: an intrinsic matrix, distortion
coefficients and a pose. The key spellings vary; these are recognised (case-insensitive):

=================  =====================================================================
intrinsics (3x3)   camera_matrix, cameraMatrix, K, intrinsic(s), intrinsic_matrix, M, mtx
distortion         distortion_coefficients, dist_coeffs, distCoeffs, distortion(s), D, dist
rotation           R, rotation, rotation_matrix (3x3), or rvec, rotation_vector, r (Rodrigues)
translation        T, t, tvec, translation, translation_vector
both               extrinsics / Rt / extrinsic_matrix (3x4 or 4x4 [R|t])
image size         image_width + image_height, or imageSize / image_size / size / resolution
=================  =====================================================================

A file holds one camera at its top level (named after the file unless it has a ``name``
entry), or several cameras as named sub-maps (``cam0: {camera_matrix: ...}``). The pose is
world→camera (``x_cam = R x_world + t``, as ``cv::solvePnP`` and ``cv::calibrateCamera``
return it) unless ``camera_to_world=True``. Translations are converted to mm from ``units``.

Worlds whose z axis points down (common when the calibration board lay on the floor, its
normal pointing into the floor) or whose y axis points up can be re-expressed with z up
(``world="z-down"`` / ``"y-up"``): the world is rotated, every camera pose follows, so every
projection stays exactly the same.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Sequence
from pathlib import Path

import cv2
import numpy as np

UNITS_TO_MM = {"mm": 1.0, "cm": 10.0, "m": 1000.0}

# R_new_old for each supported world convention (x_new = R_new_old @ x_old).
WORLD_ROTATIONS = {
    "z-up": np.eye(3),
    # A half-turn about x: z down -> z up, y -> -y (keeps the frame right-handed).
    "z-down": np.diag([1.0, -1.0, -1.0]),
    # y up -> z up: (x, y, z) -> (x, -z, y).
    "y-up": np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]]),
}

_KEYS = {
    "K": (
        "camera_matrix",
        "cameramatrix",
        "k",
        "intrinsic",
        "intrinsics",
        "intrinsic_matrix",
        "m",
        "mtx",
    ),
    "dist": (
        "distortion_coefficients",
        "dist_coeffs",
        "distcoeffs",
        "distortion",
        "distortions",
        "distortion_coeffs",
        "d",
        "dist",
    ),
    "R": ("r", "rotation", "rotation_matrix", "rmat", "rot"),
    "rvec": ("rvec", "rotation_vector", "rvecs", "om"),
    "t": ("t", "tvec", "translation", "translation_vector", "tvecs", "trans"),
    "Rt": ("extrinsics", "extrinsic", "rt", "extrinsic_matrix", "extrinsics_matrix"),
    "width": ("image_width", "imagewidth", "width", "img_width"),
    "height": ("image_height", "imageheight", "height", "img_height"),
    "size": ("imagesize", "image_size", "size", "resolution", "img_size"),
    "name": ("name", "camera_name", "cam_name"),
}


@dataclasses.dataclass
class ImportedCamera:
    """One camera read from a FileStorage file (OpenCV model, world→camera pose, mm).

    Attributes
    ----------
    name : str
    size : (width, height) px
    K : (3, 3) float64 intrinsic matrix
    dist : (n,) float64 OpenCV distortion (k1, k2, p1, p2[, k3 ...]), n in {0, 4, 5, 8, ...}
    R : (3, 3) float64 world→camera rotation
    t : (3,) float64 world→camera translation, mm
    source : path of the file it came from
    """

    name: str
    size: tuple[int, int]
    K: np.ndarray
    dist: np.ndarray
    R: np.ndarray
    t: np.ndarray
    source: Path | None = None

    def rotated_world(self, R_new_old: np.ndarray) -> ImportedCamera:
        """The same camera in a world rotated by ``R_new_old`` (x_new = R_new_old x_old).

        From x_cam = R x_old + t = (R R_new_old^T) x_new + t, so only R changes; every
        projection of a world point is unchanged once the point is expressed in the new frame.
        """
        R_new_old = np.asarray(R_new_old, np.float64)
        return dataclasses.replace(self, R=self.R @ R_new_old.T)

    def to_camera(self):
        """A ``voxmocap.Camera`` (OpenCV model with up to 5 coefficients k1 k2 p1 p2 k3).

        Coefficients beyond k3 (the rational and thin-prism models) must be zero.
        """
        from . import Camera

        dist = np.asarray(self.dist, np.float64)
        if dist.size > 5:
            if np.any(dist[5:] != 0):
                raise ValueError(
                    f"camera {self.name}: distortion has {dist.size} coefficients with nonzero "
                    f"k4..: only k1 k2 p1 p2 k3 are supported (file {self.source})"
                )
            dist = dist[:5]
        return Camera.opencv(self.name, self.size, self.K, dist, self.R, self.t)


def _node_to_python(node: cv2.FileNode):
    if node.isMap():
        keys = set(node.keys())
        if "data" in keys and ({"rows", "cols"} <= keys or "sizes" in keys):  # opencv-(nd-)matrix
            mat = node.mat()
            return None if mat is None else np.asarray(mat, np.float64)
        return {k: _node_to_python(node.getNode(k)) for k in node.keys()}
    if node.isSeq():
        return [_node_to_python(node.at(i)) for i in range(node.size())]
    if node.isInt() or node.isReal():
        return node.real()
    if node.isString():
        return node.string()
    return None


def _read_filestorage(path: Path) -> dict:
    if not path.is_file():
        raise FileNotFoundError(f"calibration file {path} does not exist")
    try:
        fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    except (cv2.error, SystemError) as exc:  # the parser's error surfaces as either
        raise ValueError(f"{path}: not an OpenCV FileStorage XML/YAML file ({exc})") from None
    try:
        if not fs.isOpened():
            raise ValueError(f"{path}: OpenCV cannot open it as a FileStorage XML/YAML file")
        root = fs.root()
        return {k: _node_to_python(root.getNode(k)) for k in root.keys()}
    finally:
        fs.release()


def _lookup(d: dict, field: str):
    lowered = {k.lower(): v for k, v in d.items()}
    for key in _KEYS[field]:
        if key in lowered and lowered[key] is not None:
            return lowered[key], key
    return None, None


def _array(value, what: str, where: str) -> np.ndarray:
    try:
        return np.asarray(value, np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{where}: {what} is not numeric (got {value!r})") from None


def _looks_like_camera(d: dict) -> bool:
    return isinstance(d, dict) and _lookup(d, "K")[0] is not None


def _parse_camera(
    d: dict,
    name: str,
    where: str,
    scale: float,
    camera_to_world: bool,
    size: tuple[int, int] | None,
) -> ImportedCamera:
    K, _ = _lookup(d, "K")
    K = _array(K, "the intrinsic matrix", where)
    if K.shape != (3, 3):
        raise ValueError(f"{where}: intrinsic matrix must be 3x3, got shape {K.shape}")
    if not (K[0, 0] > 0 and K[1, 1] > 0 and abs(K[2, 2] - 1) < 1e-9 and np.isfinite(K).all()):
        raise ValueError(f"{where}: intrinsic matrix {K.tolist()} is not a camera matrix")
    dist, _ = _lookup(d, "dist")
    dist = np.zeros(0) if dist is None else _array(dist, "the distortion", where).ravel()
    if dist.size not in (0, 4, 5, 8, 12, 14):
        raise ValueError(
            f"{where}: expected 4, 5, 8, 12 or 14 distortion coefficients, got {dist.size}"
        )

    Rt, _ = _lookup(d, "Rt")
    R, key_R = _lookup(d, "R")
    rvec, _ = _lookup(d, "rvec")
    t, _ = _lookup(d, "t")
    if Rt is not None:
        Rt = _array(Rt, "the extrinsic matrix", where)
        if Rt.shape not in ((3, 4), (4, 4)):
            raise ValueError(f"{where}: extrinsic matrix must be 3x4 or 4x4, got shape {Rt.shape}")
        R, t = Rt[:3, :3], Rt[:3, 3]
    else:
        if R is not None:
            R = _array(R, "the rotation", where)
            if R.size == 3 and key_R == "r":  # a 3-vector under "r" is a Rodrigues vector
                rvec, R = R, None
        if R is None and rvec is not None:
            rvec = _array(rvec, "the rotation vector", where).ravel()
            if rvec.size != 3:
                raise ValueError(
                    f"{where}: Rodrigues rotation vector must have 3 entries, got {rvec.size}"
                )
            R = cv2.Rodrigues(rvec)[0]
        if R is None:
            raise ValueError(
                f"{where}: no rotation (looked for {', '.join(_KEYS['R'] + _KEYS['rvec'])})"
            )
        if t is None:
            raise ValueError(f"{where}: no translation (looked for {', '.join(_KEYS['t'])})")
    R = np.asarray(R, np.float64).reshape(3, 3) if np.size(R) == 9 else np.asarray(R)
    if R.shape != (3, 3):
        raise ValueError(
            f"{where}: rotation must be 3x3 or a Rodrigues 3-vector, got shape {R.shape}"
        )
    if not np.allclose(R @ R.T, np.eye(3), atol=1e-5) or np.linalg.det(R) < 0:
        raise ValueError(
            f"{where}: rotation {R.tolist()} is not a rotation matrix (orthonormal, det +1)"
        )
    t = _array(t, "the translation", where).ravel()
    if t.size != 3:
        raise ValueError(f"{where}: translation must have 3 entries, got {t.size}")
    t = t * scale
    if camera_to_world:  # given R_world_cam and the camera centre: invert
        R, t = R.T, -R.T @ t

    w, _ = _lookup(d, "width")
    h, _ = _lookup(d, "height")
    s, _ = _lookup(d, "size")
    if w is not None and h is not None:
        found = (int(w), int(h))
    elif s is not None and np.size(s) == 2:
        found = tuple(int(v) for v in np.ravel(s))
    else:
        found = None
    if found is None and size is None:
        raise ValueError(
            f"{where}: no image size (image_width/image_height or imageSize); "
            "pass size=(width, height)"
        )
    final_size = found if found is not None else tuple(int(v) for v in size)
    if min(final_size) <= 0:
        raise ValueError(f"{where}: image size must be positive, got {final_size}")
    n, _ = _lookup(d, "name")
    return ImportedCamera(
        name=str(n) if isinstance(n, str) and n else name,
        size=final_size,
        K=K,
        dist=dist,
        R=R,
        t=t,
    )


def read_opencv_cameras(
    path: str | Path,
    *,
    units: str = "mm",
    camera_to_world: bool = False,
    size: tuple[int, int] | None = None,
    name: str | None = None,
) -> list[ImportedCamera]:
    """Read the cameras of one OpenCV FileStorage file (.xml, .yml, .yaml, .json).

    Parameters
    ----------
    path : file path
    units : "mm", "cm" or "m", the unit of the file's translations
    camera_to_world : the file stores the camera's pose in the world (R_world_cam, centre)
        instead of the world→camera transform
    size : (width, height) to use when the file has no image size
    name : camera name for a single-camera file (default: the file's stem)

    Returns
    -------
    list of ImportedCamera, in file order
    """
    path = Path(path)
    if units not in UNITS_TO_MM:
        raise ValueError(f"units: expected one of {sorted(UNITS_TO_MM)}, got {units!r}")
    scale = UNITS_TO_MM[units]
    data = _read_filestorage(path)
    if _looks_like_camera(data):
        cams = [_parse_camera(data, name or path.stem, str(path), scale, camera_to_world, size)]
    else:
        cams = [
            _parse_camera(v, k, f"{path} [{k}]", scale, camera_to_world, size)
            for k, v in data.items()
            if _looks_like_camera(v)
        ]
        for k, v in data.items():  # a sequence of cameras: cameras: [{...}, {...}]
            if isinstance(v, list):
                cams += [
                    _parse_camera(c, f"{k}{i}", f"{path} [{k}][{i}]", scale, camera_to_world, size)
                    for i, c in enumerate(v)
                    if _looks_like_camera(c)
                ]
    if not cams:
        raise ValueError(
            f"{path}: no camera found (expected an intrinsic matrix under one of "
            f"{', '.join(_KEYS['K'])})"
        )
    for c in cams:
        c.source = path
    return cams


def import_cameras(
    paths: Iterable[str | Path],
    *,
    units: str = "mm",
    world: str = "z-up",
    camera_to_world: bool = False,
    size: tuple[int, int] | None = None,
) -> list[ImportedCamera]:
    """Read cameras from several FileStorage files and re-express their world with z up.

    Parameters
    ----------
    paths : FileStorage files (one or several cameras each)
    units, camera_to_world, size : see :func:`read_opencv_cameras`
    world : "z-up" (as is), "z-down" or "y-up": the convention of the files' world frame

    Raises
    ------
    ValueError
        On an unreadable file, a malformed entry or two cameras with one name.
    """
    if world not in WORLD_ROTATIONS:
        raise ValueError(f"world: expected one of {sorted(WORLD_ROTATIONS)}, got {world!r}")
    cams: list[ImportedCamera] = []
    for p in paths:
        cams += read_opencv_cameras(p, units=units, camera_to_world=camera_to_world, size=size)
    if not cams:
        raise ValueError("paths: no calibration files given")
    names = [c.name for c in cams]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ValueError(f"camera names must be unique, got {dup} more than once")
    R_new_old = WORLD_ROTATIONS[world]
    return [c.rotated_world(R_new_old) for c in cams]


def import_calibration(
    paths: Sequence[str | Path],
    out: str | Path,
    *,
    units: str = "mm",
    world: str = "z-up",
    camera_to_world: bool = False,
    size: tuple[int, int] | None = None,
    out_units: str = "m",
):
    """Import FileStorage cameras and write them as ``calibration.toml``.

    Returns
    -------
    list of voxmocap.Camera, as written to ``out``.
    """
    from . import save_calibration

    cams = import_cameras(
        paths, units=units, world=world, camera_to_world=camera_to_world, size=size
    )
    cameras = [c.to_camera() for c in cams]
    save_calibration(out, cameras, units=out_units)
    return cameras


def write_opencv_camera(path: str | Path, camera: ImportedCamera, units: str = "mm") -> None:
    """Write one camera as an OpenCV FileStorage file (as ``cv::calibrateCamera`` users keep it).

    The rotation is stored as the 3x3 matrix ``R`` (a Rodrigues vector loses precision near a
    half-turn); the translation as ``tvec`` in ``units``.
    """
    if units not in UNITS_TO_MM:
        raise ValueError(f"units: expected one of {sorted(UNITS_TO_MM)}, got {units!r}")
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    try:
        fs.write("name", camera.name)
        fs.write("image_width", int(camera.size[0]))
        fs.write("image_height", int(camera.size[1]))
        fs.write("camera_matrix", np.asarray(camera.K, np.float64))
        fs.write("distortion_coefficients", np.asarray(camera.dist, np.float64).reshape(1, -1))
        fs.write("R", np.asarray(camera.R, np.float64))
        fs.write("tvec", np.asarray(camera.t, np.float64).reshape(3, 1) / UNITS_TO_MM[units])
    finally:
        fs.release()
