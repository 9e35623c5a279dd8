"""Cameras of SfM and orthorectification tools, in OpenSfM's normalised image coordinates.

* OpenSfM / ODM ``cameras.json`` (camera id -> ``projection_type``,
  ``width``, ``height`` and the parameters normalised by ``max(width,
  height)``), or the cameras of a ``reconstruction.json``: ``perspective``
  -> RADIAL, ``simple_radial`` / ``radial`` -> SIMPLE_RADIAL / RADIAL (OPENCV
  if ``focal_x != focal_y``), ``brown`` -> FULL_OPENCV (OpenSfM's Brown
  model is OpenCV's ``k1, k2, p1, p2, k3``); the fisheye, dual and spherical
  projections are refused.
* Orthority's interior parameters (camera id -> ``type``, ``im_size``,
  ``focal_len``, ``sensor_size``, ``cx``, ``cy`` and the distortion
  coefficients, its own layout of OpenSfM's): ``pinhole`` -> PINHOLE,
  ``brown`` / ``opencv`` -> OpenCV's coefficients (FULL_OPENCV); ``fisheye``
  is refused.

Both put the image centre at (0, 0) of the normalised coordinates, whose
pixels have the centre of the top-left pixel at (0, 0): this package's
principal point is ``w / 2 + c_x * max(w, h)``.

References
----------
Fischler & Bolles (1981), Sec. IV.E (the camera's interior orientation is known).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from aerial_ldp.camera import Camera
from aerial_ldp.errors import InputError
from aerial_ldp.io.camera_source import (CameraSource, camera_from_opencv, fail,
                                         one_camera)

__all__ = ["camera_from_opensfm", "camera_from_orthority", "is_opensfm", "from_opensfm",
           "orthority_cameras", "from_orthority"]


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


def is_opensfm(d) -> bool:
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


def from_opensfm(d, path: Path) -> CameraSource:
    """The camera of an OpenSfM cameras.json or reconstruction.json (one camera)."""
    cameras: dict = {}
    for rec in d if isinstance(d, list) else [{"cameras": d}]:
        if not isinstance(rec["cameras"], dict):
            raise fail(path, "`cameras` must be an object (camera id -> camera)")
        cameras.update(rec["cameras"])
    return one_camera(cameras, path, camera_from_opensfm, "opensfm")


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


def orthority_cameras(path: Path) -> tuple[dict | None, str]:
    """The cameras of an Orthority interior parameter YAML (or of a legacy simple-ortho
    ``config.yaml``'s ``camera`` section), and why the file is not YAML.

    Returns ``(cameras, "")``; ``(None, "")`` for a YAML that is not Orthority's
    (cv::FileStorage's, with its ``%YAML`` header); ``(None, reason)`` for text
    that PyYAML cannot parse (cv::FileStorage's ``!!opencv-matrix`` tags, or a
    broken file: the caller tries cv::FileStorage and says ``reason`` if that
    fails too).
    """
    import yaml

    try:
        text = path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as error:
        raise fail(path, f"is not UTF-8 text ({error})") from error
    if text.lstrip().startswith("%YAML"):  # cv::FileStorage's header
        return None, ""
    try:
        d = yaml.safe_load(text)
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        at = f" at line {mark.line + 1}" if mark is not None else ""
        problem = getattr(error, "problem", None) or str(error).splitlines()[0]
        return None, f"is not valid YAML{at}: {problem}"

    def is_camera(v) -> bool:
        return isinstance(v, dict) and "type" in v and "im_size" in v

    if not isinstance(d, dict) or not d:
        return None, ""
    if is_camera(d):  # one camera at the top level, unnamed
        return {str(d.get("name", "camera")): d}, ""
    if is_camera(d.get("camera")):  # simple-ortho's config.yaml: the camera is named inside
        cam = dict(d["camera"])
        return {str(cam.get("name", "camera")): cam}, ""
    return (d if all(is_camera(v) for v in d.values()) else None), ""


def from_orthority(cameras: dict, path: Path) -> CameraSource:
    """The one camera of Orthority's interior parameters."""
    return one_camera(cameras, path, camera_from_orthority, "orthority")
