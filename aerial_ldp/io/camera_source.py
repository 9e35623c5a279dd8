"""What every camera-file reader returns (:class:`CameraSource`), and OpenCV's intrinsics.

:func:`camera_from_opencv` is the one conversion of an OpenCV camera matrix
and distortion vector (OpenCV's pixel origin, shifted by +0.5 px) that the
OpenCV, Orthority and DJI readers share; :func:`one_camera` the one rule
that a flight's file names a single camera.

References
----------
Fischler & Bolles (1981), Sec. IV.E (the camera's interior orientation is known).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from aerial_ldp.camera import Camera
from aerial_ldp.errors import DataFileError, InputError

__all__ = ["CameraSource", "camera_from_opencv", "fail", "one_camera"]

# dist_coeffs positions beyond k6: s1..s4 (thin prism), tauX, tauY (tilted sensor)
_OPENCV_UNSUPPORTED = ("s1", "s2", "s3", "s4", "tauX", "tauY")


@dataclass(frozen=True)
class CameraSource:
    """A camera read from a file.

    Attributes
    ----------
    camera : Camera
    format : str
        ``"camera.json"``, ``"opencv-json"``, ``"opencv-filestorage"``,
        ``"colmap-cameras.txt"``, ``"opensfm"``, ``"orthority"``, ``"dji-dewarp"``
        (a DJI frame's factory calibration) or ``"exif"``.
    approximate : bool
        True for a camera guessed from EXIF (not a calibration).
    note : str
        How it was obtained (shown to the user for an approximate camera).
    """

    camera: Camera
    format: str
    approximate: bool = False
    note: str = ""


def fail(path, message: str) -> DataFileError:
    """A :class:`DataFileError` naming the camera file."""
    return DataFileError(f"camera file `{path}`: {message}")


def camera_from_opencv(width: int, height: int, camera_matrix, dist_coeffs=(), *,
                       where: str = "camera") -> Camera:
    """Camera from OpenCV's intrinsics (OpenCV's pixel origin, shifted by +0.5 px).

    Parameters
    ----------
    camera_matrix : (3, 3) array or (9,) array
        ``[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]``; a non-zero skew is refused.
    dist_coeffs : (0 | 4 | 5 | 8 | 12 | 14,) array
        OpenCV's ``k1, k2, p1, p2[, k3[, k4, k5, k6[, s1..s4[, tauX, tauY]]]]``:
        4 -> OPENCV, 0 -> PINHOLE, 5 or 8 -> FULL_OPENCV; the thin-prism and
        tilt terms must be zero.
    where : str
        Prefix of the error messages (the file).
    """
    K = np.asarray(camera_matrix, dtype=float)
    if K.size != 9:
        raise InputError(f"{where}: `camera_matrix` must be 3 x 3, got {K.size} values")
    K = K.reshape(3, 3)
    if not np.all(np.isfinite(K)):
        raise InputError(f"{where}: `camera_matrix` contains NaN or infinite values")
    if abs(K[0, 1]) > 1e-12 * abs(K[0, 0]):
        raise InputError(f"{where}: `camera_matrix` has a skew K[0][1] = {K[0, 1]:g}, "
                         "which the camera models cannot honour")
    if not np.allclose(K[[1, 2, 2], [0, 0, 1]], 0.0) or K[2, 2] != 1.0:
        raise InputError(f"{where}: `camera_matrix` must be [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]")
    d = np.asarray(dist_coeffs, dtype=float).ravel()
    if d.size not in (0, 4, 5, 8, 12, 14):
        raise InputError(f"{where}: `dist_coeffs` must have 0, 4, 5, 8, 12 or 14 values "
                         f"(OpenCV's k1, k2, p1, p2[, k3[, k4, k5, k6[, s1-s4[, tauX, tauY]]]]), "
                         f"got {d.size}")
    extra = d[8:]
    bad = [name for name, value in zip(_OPENCV_UNSUPPORTED, extra) if value != 0.0]
    if bad:
        raise InputError(f"{where}: `dist_coeffs` has non-zero {', '.join(bad)} (thin-prism / "
                         "tilted-sensor terms), which the camera models cannot honour")
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2] + 0.5, K[1, 2] + 0.5
    if d.size == 0:
        return Camera.from_colmap("PINHOLE", width, height, [fx, fy, cx, cy])
    if d.size == 4:
        return Camera.from_colmap("OPENCV", width, height, [fx, fy, cx, cy, *d])
    full = np.zeros(8)
    full[:min(8, d.size)] = d[:8]
    return Camera.from_colmap("FULL_OPENCV", width, height, [fx, fy, cx, cy, *full])


def one_camera(cameras: dict, path: Path, read, fmt: str) -> CameraSource:
    """The one camera of a file of ``{id: camera}``, read by ``read(d, where=...)``;
    several are a :class:`DataFileError` (a flight's frames share one camera)."""
    if len(cameras) != 1:
        raise fail(path, f"holds {len(cameras)} cameras ({', '.join(map(repr, cameras))}): "
                         "a flight's frames share one camera; keep that one")
    (key, cam), = cameras.items()
    if not isinstance(cam, dict):
        raise fail(path, f"camera {key!r} must be an object")
    try:
        return CameraSource(read(cam, where=f"camera {key!r}"), fmt)
    except InputError as error:
        raise fail(path, str(error)) from error
