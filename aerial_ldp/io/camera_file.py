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
* OpenSfM / ODM ``cameras.json`` or a ``reconstruction.json``, and
  Orthority's interior parameters (``.yaml``, or the ``camera`` section of a
  legacy simple-ortho ``config.yaml``): :mod:`aerial_ldp.io.camera_sfm`.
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
from pathlib import Path

import numpy as np

from aerial_ldp.camera import CAMERA_MODELS, Camera, IntrinsicsPrior
from aerial_ldp.errors import DataFileError, InputError
from aerial_ldp.io.camera_sfm import (camera_from_opensfm, camera_from_orthority, from_opensfm,
                                      from_orthority, is_opensfm, orthority_cameras)
from aerial_ldp.io.camera_source import CameraSource, camera_from_opencv
from aerial_ldp.io.camera_source import fail as _fail

# the readers of camera_sfm and camera_source are this module's too (one import for users)
__all__ = ["CameraSource", "read_camera", "read_camera_file", "camera_from_opencv",
           "camera_from_opensfm", "camera_from_orthority", "camera_caveat", "camera_sigma_of",
           "camera_from_exif",
           "read_colmap_cameras_txt"]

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
    if is_opensfm(d):
        return from_opensfm(d, path)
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


def camera_from_exif(image: str | os.PathLike, *, factory: bool = True) -> CameraSource:
    """A camera from a frame's own metadata: DJI's factory calibration, else **approximate**.

    ``factory=False``: the approximate camera even of a frame that carries a factory
    calibration (what a camera without one gives; the benchmarks use it).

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
    dji = _dji_dewarp(meta, image) if factory else None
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
        cameras, not_yaml = orthority_cameras(path)
        if cameras is not None:
            return from_orthority(cameras, path)
        try:
            return _from_filestorage(path)
        except DataFileError:
            if not_yaml:  # neither PyYAML nor cv::FileStorage reads it: where the YAML breaks
                raise _fail(path, not_yaml) from None
            raise
    if suffix == ".xml":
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


# How well a camera that is not a calibration of the flight is known (1 sigma).
# DJI's factory calibration: on the real DJI frames of the benchmarks the flight's
# self-calibration has a focal length 0.28 % (fx) and 0.10 % (fy) shorter and a
# principal point 1.3 px (of 1368) away (docs/benchmarks.md); DJI states no accuracy.
DJI_FACTORY_SIGMA = {"focal_rel": 0.005, "principal_point_frac": 0.005}
# An EXIF camera: a focal length rounded in the EXIF, a principal point assumed at
# the centre, no distortion where drone lenses have k1 of -0.3 to 0.1, k2 of -0.1 to
# 0.2 and p1, p2 of a few 1e-3 (the real DJI lens of the benchmarks: -0.27, 0.11, 9e-4).
EXIF_SIGMA = {"focal_rel": 0.03, "principal_point_frac": 0.02, "k1": 0.1, "k2": 0.1,
              "tangential": 0.002}


def camera_sigma_of(source: CameraSource) -> dict:
    """How well a camera file's camera is known: :class:`aerial_ldp.camera.IntrinsicsPrior`
    fields, ``{}`` for a calibration (held exact).

    A principal point's sigma is given as a fraction of the larger image side.
    """
    table = (EXIF_SIGMA if source.approximate
             else DJI_FACTORY_SIGMA if source.format == "dji-dewarp" else None)
    if table is None:
        return {}
    side = max(source.camera.width, source.camera.height)
    sigma = {k: v for k, v in table.items() if k != "principal_point_frac"}
    return IntrinsicsPrior(principal_point_px=round(table["principal_point_frac"] * side, 3),
                           **sigma).as_dict()


def _adjusted_with(sigma: dict) -> str:
    """How a pose is adjusted with a camera of these sigmas, in words."""
    if not IntrinsicsPrior(**sigma):
        return ("it is held exact (--camera-sigma exact): the poses' standard deviations take "
                "it as exact")
    lens = [f"{k} {sigma[k]:g}" for k in ("k1", "k2") if sigma.get(k)]
    if sigma.get("tangential"):
        lens.append(f"p1 and p2 {sigma['tangential']:g}")
    terms = ([f"focal length ({100 * sigma['focal_rel']:g} %)"] if sigma.get("focal_rel") else [])
    if sigma.get("principal_point_px"):
        terms.append(f"principal point ({sigma['principal_point_px']:g} px)")
    if lens:
        terms.append(f"lens ({', '.join(lens)})")
    said = terms[0] if len(terms) == 1 else f"{', '.join(terms[:-1])} and {terms[-1]}"
    return f"each pose is adjusted with its {said} as uncertain (--camera-sigma)"


def camera_caveat(source: CameraSource, sigma: dict | None = None) -> str:
    """What a user must know of a camera that is not a calibration of the flight ("" for one).

    An approximate camera (EXIF) says how it was made, DJI's factory calibration how far
    it lies from a flight's own; both say how the poses are adjusted with it: with
    ``sigma`` (:class:`aerial_ldp.camera.IntrinsicsPrior` fields, ``--camera-sigma``),
    else the file's own (:func:`camera_sigma_of`).
    """
    sig = camera_sigma_of(source) if sigma is None else sigma
    if source.approximate:
        return f"{source.note}; {_adjusted_with(sig)}"
    if source.format == "dji-dewarp":
        # measured on the real DJI frames of the benchmarks (docs/inputs.md)
        return (f"{source.note}; on real DJI frames it lies 1.4 px (median) from the flight's "
                f"self-calibration: {_adjusted_with(sig)}; give the flight's calibration "
                "where there is one (OpenDroneMap's cameras.json)")
    return ""
