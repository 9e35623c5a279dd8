"""The camera file: the one reader of the camera a batch or a flight uses, in every format users have.

Every reader returns a :class:`CameraSource`: the :class:`~aerial_ldp.camera.Camera`
and how it was obtained. A key that is not understood, or a distortion that
the camera models cannot honour (fisheye, thin prism, tilted sensor, skew),
is an error naming the file and the key: nothing is silently dropped.

Formats (docs/inputs.md, "Camera files"):

* ``camera.json``: :meth:`Camera.as_dict` keys (``width, height, focal_px
  [, principal_point]``, or ``focal_mm`` + ``pixel_pitch_um``), or ``width,
  height, model, params`` with a COLMAP model and its parameter vector; or
  OpenCV's ``camera_matrix`` (3 x 3, nested or flat) + ``dist_coeffs`` with
  ``width`` / ``height`` (or ``image_width`` / ``image_height``).
* OpenCV calibration YAML / XML / JSON written by ``cv::FileStorage``
  (``camera_matrix``, ``distortion_coefficients``, ``image_width``,
  ``image_height``, as the OpenCV calibration sample writes them).
* COLMAP ``cameras.txt`` (``CAMERA_ID MODEL WIDTH HEIGHT PARAMS...``).
* OpenSfM / ODM ``cameras.json`` (camera id -> ``projection_type``,
  ``width``, ``height`` and the parameters normalised by ``max(width,
  height)``), or the cameras of a ``reconstruction.json``: ``perspective``
  -> RADIAL, ``simple_radial`` / ``radial`` -> SIMPLE_RADIAL / RADIAL (OPENCV
  if ``focal_x != focal_y``), ``brown`` -> FULL_OPENCV (OpenSfM's Brown
  model is OpenCV's ``k1, k2, p1, p2, k3``); the fisheye, dual and spherical
  projections are refused.
* Orthority's interior parameters (``.yaml``: camera id -> ``type``,
  ``im_size``, ``focal_len``, ``sensor_size``, ``cx``, ``cy`` and the
  distortion coefficients; or the ``camera`` section of a legacy
  simple-ortho ``config.yaml``): ``pinhole`` -> PINHOLE, ``brown`` /
  ``opencv`` -> OPENCV's coefficients (FULL_OPENCV); ``fisheye`` is refused.
* A JPEG / TIFF frame: DJI's factory calibration in its XMP
  (``drone-dji:DewarpData``: the matrix and OpenCV's Brown coefficients);
  else the EXIF focal length with the sensor resolution or the 35 mm
  equivalent, **approximate** (no calibration: principal point at the
  centre, no distortion).

OpenCV's principal point has the centre of the top-left pixel at (0, 0);
it is shifted by +0.5 px into this package's (and COLMAP's) convention.

References
----------
Fischler & Bolles (1981), Sec. IV.E (the camera's interior orientation is known).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from aerial_ldp.camera import CAMERA_MODELS, Camera
from aerial_ldp.errors import DataFileError, InputError

__all__ = ["CameraSource", "read_camera", "read_camera_file", "camera_from_opencv",
           "camera_from_opensfm", "camera_from_orthority", "camera_caveat", "camera_from_exif", "read_colmap_cameras_txt"]

_IMAGE_SUFFIXES = {".jpg", ".jpeg", ".tif", ".tiff"}
_OPENCV_DIST_KEYS = ("dist_coeffs", "distortion_coefficients", "distortion_coeffs")
_OPENCV_SIZE_KEYS = {"width": ("width", "image_width"), "height": ("height", "image_height")}
# Written by OpenCV's calibration sample beside the intrinsics; they do not
# change the camera, so they are read past (documented).
_OPENCV_INFO_KEYS = {"calibration_time", "nr_of_frames", "nframes", "board_width",
                     "board_height", "board_size", "square_size", "marker_size",
                     "aspect_ratio", "flags", "flagvalue", "avg_reprojection_error",
                     "per_view_reprojection_errors", "extrinsic_parameters", "image_points",
                     "grid_points", "camera_name", "rms", "reprojection_error"}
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


def _fail(path, message: str) -> DataFileError:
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


# OpenSfM's parameters per projection type (opensfm/io.py, camera_from_json);
# ``*_prior`` keys (the calibration's starting values) are read past.
_OPENSFM_PARAMS = {
    "perspective": ("focal", "k1", "k2"),
    "simple_radial": ("focal_x", "focal_y", "c_x", "c_y", "k1"),
    "radial": ("focal_x", "focal_y", "c_x", "c_y", "k1", "k2"),
    "brown": ("focal_x", "focal_y", "c_x", "c_y", "k1", "k2", "p1", "p2", "k3"),
}
_OPENSFM_REFUSED = ("fisheye", "fisheye_opencv", "fisheye62", "fisheye624", "dual", "spherical",
                    "equirectangular")


def _is_opensfm(d) -> bool:
    """An OpenSfM cameras.json (id -> camera) or reconstruction.json (a list of reconstructions)."""
    if isinstance(d, list):
        return bool(d) and all(isinstance(r, dict) and "cameras" in r for r in d)
    return (isinstance(d, dict) and bool(d)
            and all(isinstance(v, dict) and "projection_type" in v for v in d.values()))


def camera_from_opensfm(d: dict, *, where: str = "camera") -> Camera:
    """Camera from one OpenSfM camera (``projection_type``, ``width``,
    ``height``, parameters normalised by ``max(width, height)``).

    OpenSfM's normalised image coordinates have the image centre at (0, 0);
    its pixel ``x_n * max(w, h) + (w - 1) / 2`` has the centre of the
    top-left pixel at (0, 0), so this package's principal point is
    ``w / 2 + c_x * max(w, h)``.
    """
    kind = d.get("projection_type")
    if kind in _OPENSFM_REFUSED:
        raise InputError(f"{where}: `projection_type` {kind!r} cannot be honoured by the camera "
                         f"models (supported: {', '.join(_OPENSFM_PARAMS)})")
    if kind not in _OPENSFM_PARAMS:
        raise InputError(f"{where}: unknown `projection_type` {kind!r} "
                         f"(supported: {', '.join(_OPENSFM_PARAMS)})")
    names = _OPENSFM_PARAMS[kind]
    missing = [k for k in ("width", "height", *names) if k not in d]
    if missing:
        raise InputError(f"{where}: {kind} camera lacks {', '.join(map(repr, missing))}")
    unknown = sorted(k for k in d if k not in {"projection_type", "width", "height", *names}
                     and not k.endswith("_prior"))
    if unknown:
        raise InputError(f"{where}: unknown key(s) {', '.join(map(repr, unknown))} of a {kind} "
                         "camera")
    try:
        w, h = int(d["width"]), int(d["height"])
        v = {k: float(d[k]) for k in names}
    except (TypeError, ValueError) as error:
        raise InputError(f"{where}: {error}") from error
    size = max(w, h)
    if kind == "perspective":
        return Camera.from_colmap("RADIAL", w, h, [v["focal"] * size, w / 2, h / 2,
                                                   v["k1"], v["k2"]])
    fx, fy = v["focal_x"] * size, v["focal_y"] * size
    cx, cy = w / 2 + v["c_x"] * size, h / 2 + v["c_y"] * size
    k1, k2 = v["k1"], v.get("k2", 0.0)
    if kind == "brown":
        return Camera.from_colmap("FULL_OPENCV", w, h, [fx, fy, cx, cy, k1, k2, v["p1"], v["p2"],
                                                        v["k3"], 0.0, 0.0, 0.0])
    if fx != fy:
        return Camera.from_colmap("OPENCV", w, h, [fx, fy, cx, cy, k1, k2, 0.0, 0.0])
    if kind == "simple_radial":
        return Camera.from_colmap("SIMPLE_RADIAL", w, h, [fx, cx, cy, k1])
    return Camera.from_colmap("RADIAL", w, h, [fx, cx, cy, k1, k2])


def _from_opensfm(d, path: Path) -> CameraSource:
    cameras: dict = {}
    for rec in d if isinstance(d, list) else [{"cameras": d}]:
        if not isinstance(rec["cameras"], dict):
            raise _fail(path, "`cameras` must be an object (camera id -> camera)")
        cameras.update(rec["cameras"])
    if len(cameras) != 1:
        raise _fail(path, f"holds {len(cameras)} cameras ({', '.join(map(repr, cameras))}): "
                          "a flight's frames share one camera; keep that one")
    (key, cam), = cameras.items()
    if not isinstance(cam, dict):
        raise _fail(path, f"camera {key!r} must be an object (projection_type, width, ...)")
    try:
        return CameraSource(camera_from_opensfm(cam, where=f"camera {key!r}"), "opensfm")
    except InputError as error:
        raise _fail(path, str(error)) from error


# Orthority's distortion coefficients per camera type (its interior parameter format)
_ORTHORITY_DIST = {
    "pinhole": (),
    "brown": ("k1", "k2", "p1", "p2", "k3"),
    "opencv": ("k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6", "s1", "s2", "s3", "s4", "tx", "ty"),
}
# ``alpha`` scales Orthority's undistorted ortho source; it is not part of the camera
_ORTHORITY_KEYS = {"type", "im_size", "focal_len", "sensor_size", "cx", "cy", "alpha"}


def _pair(value, what: str, where: str) -> np.ndarray:
    v = np.asarray(value, dtype=float).ravel()
    if v.size == 1:
        v = np.repeat(v, 2)
    if v.size != 2 or not np.all(np.isfinite(v)) or np.any(v <= 0):
        raise InputError(f"{where}: `{what}` must be one or two positive numbers, got {value!r}")
    return v


def camera_from_orthority(d: dict, *, where: str = "camera") -> Camera:
    """Camera from one camera of Orthority's interior parameters.

    ``im_size`` is ``[width, height]``; ``focal_len`` (one value or
    ``[x, y]``) is in the units of ``sensor_size`` ``[width, height]``, or,
    without it, normalised by ``max(width, height)``; ``cx, cy`` are the
    principal point's offsets in OpenSfM's normalised image coordinates
    (this package's principal point is ``w / 2 + cx * max(w, h)``, as for
    :func:`camera_from_opensfm`).
    """
    d = {k: v for k, v in d.items() if k != "name"}  # Orthority reads past a camera's name
    kind = str(d.get("type", "")).lower()  # as Orthority reads it
    if kind not in _ORTHORITY_DIST:
        raise InputError(f"{where}: `type` {kind!r} cannot be honoured (supported: "
                         f"{', '.join(_ORTHORITY_DIST)})")
    names = _ORTHORITY_DIST[kind]
    missing = [k for k in ("im_size", "focal_len") if k not in d]
    if missing:
        raise InputError(f"{where}: {kind} camera lacks {', '.join(map(repr, missing))}")
    unknown = sorted(set(d) - _ORTHORITY_KEYS - set(names))
    if unknown:
        raise InputError(f"{where}: unknown key(s) {', '.join(map(repr, unknown))} of a {kind} "
                         "camera")
    try:
        size_wh = np.asarray(d["im_size"], dtype=float).ravel()
        if size_wh.size != 2 or np.any(size_wh != np.round(size_wh)) or np.any(size_wh < 1):
            raise InputError(f"{where}: `im_size` must be two whole numbers [width, height], "
                             f"got {d['im_size']!r}")
        w, h = (int(v) for v in size_wh)
        focal = _pair(d["focal_len"], "focal_len", where)
        size = max(w, h)
        if d.get("sensor_size") is None and h > w:
            # Orthority's documentation divides by max(w, h), its code by the width: for a
            # portrait frame the two differ, and the focal length would be guessed
            raise InputError(f"{where}: `focal_len` without `sensor_size` on a portrait frame "
                             f"({w} x {h}) is ambiguous (normalised by the width or by the "
                             "height?): give `sensor_size`")
        scale = (np.array([w, h]) / _pair(d["sensor_size"], "sensor_size", where)
                 if d.get("sensor_size") is not None else np.array([size, size]))
        fx, fy = focal * scale
        cx, cy = w / 2 + float(d.get("cx", 0.0)) * size, h / 2 + float(d.get("cy", 0.0)) * size
        dist = [float(d.get(k, 0.0)) for k in names]
    except (TypeError, ValueError) as error:
        raise InputError(f"{where}: {error}") from error
    # OpenCV's matrix has the centre of the top-left pixel at (0, 0)
    K = [[fx, 0.0, cx - 0.5], [0.0, fy, cy - 0.5], [0.0, 0.0, 1.0]]
    return camera_from_opencv(w, h, K, dist, where=where)


def _orthority_cameras(path: Path) -> dict | None:
    """The cameras of an Orthority interior parameter YAML (or of a legacy simple-ortho
    ``config.yaml``'s ``camera`` section); None: not such a file (a cv::FileStorage one)."""
    import yaml

    try:
        text = path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as error:
        raise _fail(path, f"is not UTF-8 text ({error})") from error
    if text.lstrip().startswith("%YAML"):  # cv::FileStorage's header
        return None
    try:
        d = yaml.safe_load(text)
    except yaml.YAMLError as error:
        # perhaps cv::FileStorage's (its !!opencv-matrix tags), else broken: try that reader,
        # and if it cannot read the file either, say where the YAML breaks
        mark = getattr(error, "problem_mark", None)
        at = f" at line {mark.line + 1}" if mark is not None else ""
        problem = getattr(error, "problem", None) or str(error).splitlines()[0]
        try:
            _from_filestorage(path)
        except DataFileError:
            raise _fail(path, f"is not valid YAML{at}: {problem}") from error
        return None

    def is_camera(v) -> bool:
        return isinstance(v, dict) and "type" in v and "im_size" in v

    if not isinstance(d, dict) or not d:
        return None
    if is_camera(d):  # one camera at the top level, unnamed
        return {str(d.get("name", "camera")): d}
    if is_camera(d.get("camera")):  # simple-ortho's config.yaml: the camera is named inside
        cam = dict(d["camera"])
        return {str(cam.get("name", "camera")): cam}
    return d if all(is_camera(v) for v in d.values()) else None


def _from_orthority(cameras: dict, path: Path) -> CameraSource:
    if len(cameras) != 1:
        raise _fail(path, f"holds {len(cameras)} cameras ({', '.join(map(repr, cameras))}): "
                          "a flight's frames share one camera; keep that one")
    (key, cam), = cameras.items()
    try:
        return CameraSource(camera_from_orthority(cam, where=f"camera {key!r}"), "orthority")
    except InputError as error:
        raise _fail(path, str(error)) from error


def _size_from(d: dict, path) -> tuple[int, int]:
    out = []
    for what, keys in _OPENCV_SIZE_KEYS.items():
        found = [k for k in keys if k in d]
        if not found:
            raise _fail(path, f"needs `{keys[0]}` (or `{keys[1]}`)")
        out.append(d[found[0]])
    return out[0], out[1]


def _from_json(path: Path) -> CameraSource:
    try:
        d = json.loads(path.read_text())
    except json.JSONDecodeError as error:
        raise DataFileError(f"camera file `{path}` is not valid JSON: {error}") from error
    if _is_opensfm(d):
        return _from_opensfm(d, path)
    if not isinstance(d, dict):
        raise _fail(path, "must be a JSON object")
    if isinstance(d.get("camera"), dict):  # wrapped, as in data_synth's flight documents
        d = d["camera"]
    if "camera_matrix" in d:
        if isinstance(d["camera_matrix"], dict):  # cv::FileStorage's JSON layout
            return _from_filestorage(path)
        dist_key = [k for k in _OPENCV_DIST_KEYS if k in d]
        known = {"camera_matrix", *_OPENCV_DIST_KEYS, "width", "height", "image_width",
                 "image_height"}
        unknown = sorted(set(d) - known - _OPENCV_INFO_KEYS)
        if unknown:
            raise _fail(path, f"unknown key(s) {', '.join(map(repr, unknown))} beside "
                              "`camera_matrix`")
        w, h = _size_from(d, path)
        try:
            camera = camera_from_opencv(w, h, d["camera_matrix"],
                                        d[dist_key[0]] if dist_key else (), where=f"`{path}`")
        except InputError as error:
            raise _fail(path, str(error).removeprefix(f"`{path}`: ")) from error
        return CameraSource(camera, "opencv-json")
    try:
        return CameraSource(Camera.from_dict(d), "camera.json")
    except KeyError as error:
        raise DataFileError(f"camera file `{path}` lacks {error}") from error
    except (InputError, TypeError) as error:
        raise _fail(path, str(error).removeprefix("camera: ")) from error


def _from_filestorage(path: Path) -> CameraSource:
    import cv2

    try:
        fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    except (cv2.error, SystemError) as error:  # OpenCV's parser raises on a malformed file
        raise _fail(path, f"cv2.FileStorage cannot parse it: {str(error).strip()[:200]}") from None
    try:
        if not fs.isOpened():
            raise _fail(path, "cv2.FileStorage cannot open it (not an OpenCV YAML/XML/JSON file)")
        root = fs.root()
        keys = list(root.keys())
        known = {"camera_matrix", *_OPENCV_DIST_KEYS, "image_width", "image_height", "width",
                 "height", "fisheye_model"}
        unknown = sorted(set(keys) - known - _OPENCV_INFO_KEYS)
        if unknown:
            raise _fail(path, f"unknown key(s) {', '.join(map(repr, unknown))}")
        if "fisheye_model" in keys and int(fs.getNode("fisheye_model").real()) != 0:
            raise _fail(path, "`fisheye_model` is set: the fisheye model cannot be honoured")
        if "camera_matrix" not in keys:
            raise _fail(path, "needs `camera_matrix`")
        K = fs.getNode("camera_matrix").mat()
        dist_key = [k for k in _OPENCV_DIST_KEYS if k in keys]
        dist = fs.getNode(dist_key[0]).mat() if dist_key else np.zeros(0)
        size = {k: fs.getNode(k).real() for k in ("image_width", "image_height", "width", "height")
                if k in keys}
    finally:
        fs.release()
    if K is None:
        raise _fail(path, "`camera_matrix` is not a matrix")
    w, h = _size_from(size, path)
    try:
        camera = camera_from_opencv(int(w), int(h), K, np.zeros(0) if dist is None else dist,
                                    where=f"`{path}`")
    except InputError as error:
        raise _fail(path, str(error).removeprefix(f"`{path}`: ")) from error
    return CameraSource(camera, "opencv-filestorage")


def read_colmap_cameras_txt(path: str | os.PathLike) -> dict[int, Camera]:
    """Cameras of a COLMAP ``cameras.txt`` by camera id (COLMAP's pixel convention is ours)."""
    path = Path(path)
    out: dict[int, Camera] = {}
    for number, line in enumerate(path.read_text().splitlines(), start=1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        parts = line.split()
        if len(parts) < 4:
            raise _fail(path, f"line {number}: expected `CAMERA_ID MODEL WIDTH HEIGHT PARAMS...`")
        model = parts[1]
        if model not in CAMERA_MODELS:
            raise _fail(path, f"line {number}: camera model `{model}` cannot be honoured "
                              f"(supported: {', '.join(CAMERA_MODELS)})")
        try:
            cam_id, width, height = int(parts[0]), int(parts[2]), int(parts[3])
            params = [float(p) for p in parts[4:]]
            out[cam_id] = Camera.from_colmap(model, width, height, params)
        except (ValueError, InputError) as error:
            raise _fail(path, f"line {number}: {error}") from error
    if not out:
        raise _fail(path, "no camera lines")
    return out


_PLANE_UNIT_MM = {2: 25.4, 3: 10.0, 4: 1.0, 5: 1e-3}  # FocalPlaneResolutionUnit -> mm


def _dji_dewarp(meta, image) -> CameraSource | None:
    """The camera of DJI's factory calibration in the frame's XMP, or None without one.

    ``drone-dji:DewarpData`` is ``date;fx,fy,cx,cy,k1,k2,p1,p2,k3`` (DJI's
    metadata documentation): focal lengths in pixels, the optical centre's
    offset in pixels from ``CalibratedOpticalCenterX/Y`` (the photo's centre
    when absent), OpenCV's Brown coefficients, all for the sensor's full
    image (``ExifImageWidth`` x ``ExifImageHeight``); a resampled frame scales
    the pixels. ``DewarpFlag`` 1: the camera already removed the distortion
    (the pinhole of the same matrix).
    """
    xmp, ex = meta.xmp, meta.exif
    text = xmp.get("drone-dji:DewarpData")
    if not text:
        return None
    date, _, values = text.strip().rpartition(";")
    try:
        v = [float(s) for s in values.split(",")]
    except ValueError:
        v = []
    if len(v) != 9 or not np.all(np.isfinite(v)) or v[0] <= 0 or v[1] <= 0:
        raise _fail(image, f"XMP `drone-dji:DewarpData` {text!r} is not `date;fx,fy,cx,cy,"
                           "k1,k2,p1,p2,k3`")
    w, h = meta.width, meta.height
    full = [ex.get("ExifImageWidth"), ex.get("ExifImageHeight")]
    full_w, full_h = (float(full[0]), float(full[1])) if all(
        isinstance(s, (int, float)) and s > 0 for s in full) else (float(w), float(h))
    scale = w / full_w
    if abs(h / full_h - scale) > 1e-3 * scale:
        raise _fail(image, f"the frame ({w} x {h}) is not the sensor's image ({full_w:g} x "
                           f"{full_h:g}) scaled: DJI's calibration cannot be carried over")
    centre = [float(xmp.get("drone-dji:CalibratedOpticalCenterX", full_w / 2)),
              float(xmp.get("drone-dji:CalibratedOpticalCenterY", full_h / 2))]
    fx, fy = v[0] * scale, v[1] * scale
    # DJI's matrix is OpenCV's (the centre of the top-left pixel at 0): the +0.5 of
    # camera_from_opencv, after scaling the sensor's pixel centres to the frame's
    cx = (centre[0] + v[2] + 0.5) * scale - 0.5
    cy = (centre[1] + v[3] + 0.5) * scale - 0.5
    dewarped = str(xmp.get("drone-dji:DewarpFlag", "0")).strip() == "1"
    dist = [] if dewarped else v[4:9]
    camera = camera_from_opencv(w, h, [[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]], dist,
                                where=f"`{image}`")
    note = (f"DJI factory calibration (XMP DewarpData of {date.strip() or 'no date'}"
            + (f", scaled by {scale:g} from the sensor's {full_w:g} px" if scale != 1 else "")
            + ("; DewarpFlag 1: distortion already removed" if dewarped else "") + ")")
    return CameraSource(camera, "dji-dewarp", approximate=False, note=note)


def camera_from_exif(image: str | os.PathLike) -> CameraSource:
    """A camera from a frame's own metadata: DJI's factory calibration, else **approximate**.

    A DJI frame's XMP ``drone-dji:DewarpData`` (:func:`_dji_dewarp`) gives the
    calibrated matrix and distortion. Otherwise the focal length in pixels is
    ``FocalLength`` (mm) times ``FocalPlaneXResolution`` (pixels per
    ``FocalPlaneResolutionUnit``), else ``FocalLengthIn35mmFilm / 43.27 mm *
    image diagonal (px)`` (the CIPA definition, as COLMAP uses it); principal
    point at the image centre, no distortion: good enough to start, not a
    calibration.
    """
    from aerial_ldp.io.exif import exif_float, read_metadata

    meta = read_metadata(image)
    if meta.orientation != 1:
        raise _fail(image, f"EXIF `Orientation` is {meta.orientation}: rotated frames are not "
                           "supported; store the frame as seen (Orientation 1)")
    dji = _dji_dewarp(meta, image)
    if dji is not None:
        return dji
    w, h = meta.width, meta.height
    ex = meta.exif
    focal_px = None
    note = ""
    if "FocalLength" in ex and "FocalPlaneXResolution" in ex:
        unit = int(ex.get("FocalPlaneResolutionUnit", 2))
        if unit not in _PLANE_UNIT_MM:
            raise _fail(image, f"EXIF `FocalPlaneResolutionUnit` {unit} is not 2-5")
        px_per_mm = exif_float(ex["FocalPlaneXResolution"]) / _PLANE_UNIT_MM[unit]
        focal_mm = exif_float(ex["FocalLength"])
        focal_px = focal_mm * px_per_mm
        note = (f"EXIF FocalLength {focal_mm:g} mm x FocalPlaneXResolution "
                f"{px_per_mm:g} px/mm")
        # the focal plane's pixels are the sensor's: a frame resampled since (GDAL keeps
        # the EXIF) is ExifImageWidth / width times coarser
        sensor_w = ex.get("ExifImageWidth")
        if isinstance(sensor_w, (int, float)) and sensor_w > 0 and int(sensor_w) != w:
            focal_px *= w / float(sensor_w)
            note += f" x {w} / {int(sensor_w)} px (the frame resampled from the sensor's width)"
    elif ex.get("FocalLengthIn35mmFilm"):
        f35 = exif_float(ex["FocalLengthIn35mmFilm"])
        focal_px = f35 / 43.27 * float(np.hypot(w, h))
        note = f"EXIF FocalLengthIn35mmFilm {f35:g} mm over the 43.27 mm diagonal"
    if not focal_px or not np.isfinite(focal_px) or focal_px <= 0:
        raise _fail(image, "EXIF has neither `FocalLength` with `FocalPlaneXResolution` nor "
                           "`FocalLengthIn35mmFilm`: give a camera file")
    note = (f"approximate camera from {note} = {focal_px:.1f} px; principal point at the "
            "centre, no distortion (calibrate for accurate results)")
    return CameraSource(Camera(w, h, focal_px), "exif", approximate=True, note=note)


def read_camera_file(path: str | os.PathLike, *, camera_id: int | None = None) -> CameraSource:
    """Camera from any supported camera file (format from the suffix, then the content).

    Parameters
    ----------
    path : path
        ``.json`` (camera.json, OpenCV JSON, cv::FileStorage JSON, OpenSfM
        cameras.json or reconstruction.json), ``.yaml`` / ``.yml``
        (Orthority's interior parameters, else cv::FileStorage), ``.xml``
        (cv::FileStorage), ``.txt`` (COLMAP
        cameras.txt), ``.jpg`` / ``.tif`` (EXIF, approximate).
    camera_id : int, optional
        Which camera of a ``cameras.txt`` holding several.
    """
    path = Path(path)
    if not path.is_file():
        raise DataFileError(f"camera file `{path}` does not exist")
    suffix = path.suffix.lower()
    if suffix in _IMAGE_SUFFIXES:
        return camera_from_exif(path)
    if suffix in {".yaml", ".yml"}:
        cameras = _orthority_cameras(path)
        if cameras is not None:
            return _from_orthority(cameras, path)
    if suffix in {".yaml", ".yml", ".xml"}:
        return _from_filestorage(path)
    if suffix == ".txt":
        cams = read_colmap_cameras_txt(path)
        if camera_id is None:
            if len(cams) > 1:
                raise _fail(path, f"holds {len(cams)} cameras ({', '.join(map(str, cams))}): "
                                  "choose one with `camera_id`")
            camera_id = next(iter(cams))
        if camera_id not in cams:
            raise _fail(path, f"no camera with `camera_id` {camera_id}")
        return CameraSource(cams[camera_id], "colmap-cameras.txt")
    if camera_id is not None:
        raise InputError(f"`camera_id` applies to a COLMAP cameras.txt, not `{path}`")
    return _from_json(path)


def read_camera(path: str | os.PathLike, *, camera_id: int | None = None) -> Camera:
    """The camera of any camera file :func:`read_camera_file` reads.

    An approximate camera (from EXIF) comes with an
    :class:`~aerial_ldp.errors.AerialLDPWarning` saying so.

    Raises
    ------
    DataFileError
        The file is missing, not readable, lacks a key, has an unknown key,
        or holds a camera or distortion that cannot be honoured (the message
        names the file and the key).
    """
    import warnings

    from aerial_ldp.errors import AerialLDPWarning

    source = read_camera_file(path, camera_id=camera_id)
    caveat = camera_caveat(source)
    if caveat:
        warnings.warn(f"camera `{path}`: {caveat}", AerialLDPWarning, stacklevel=2)
    return source.camera


def camera_caveat(source: CameraSource) -> str:
    """What a user must know of a camera that is not a calibration of the flight ("" for one).

    An approximate camera (EXIF) says how it was made; DJI's factory calibration
    that the poses' standard deviations take it as exact.
    """
    if source.approximate:
        return source.note
    if source.format == "dji-dewarp":
        # measured on the real DJI frames of the benchmarks (docs/inputs.md)
        return (f"{source.note}; the poses' standard deviations take it as exact, and on "
                "real DJI frames it lies 1.4 px (median) from the flight's self-calibration, "
                "the poses 0.4-0.5 m from the truth against 0.06-0.18 m with it: give the "
                "flight's calibration where there is one (OpenDroneMap's cameras.json)")
    return ""
