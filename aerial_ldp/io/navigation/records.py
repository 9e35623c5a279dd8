"""The navigation of a flight: the one reader of the frames' priors, from every source users have.

nav.json, ODM geo.txt / CSV, or the EXIF GPS + XMP attitude of the frames.
Every reader returns a :class:`Navigation`: per frame a position in the
source's CRS, an attitude (heading, pitch, roll in this package's convention,
degrees) and accuracies where the source gives them; :meth:`Navigation.entries`
converts them into the solving frame (``NavPrior.from_nav`` entries with the
centre in the frame's CRS, heights ellipsoidal unless that CRS is compound).

References
----------
Fischler & Bolles (1981), Sec. IV.E (a navigation prior of every frame).

Units and conventions of each source (docs/inputs.md, "Navigation sources"):

* **nav.json**: this package's file; the top-level ``crs`` is honoured
  (``center_crs`` / ``easting, northing, height`` are in it; ``lon_deg,
  lat_deg, height_m`` are WGS 84 with an ellipsoidal height); angles in
  degrees (``heading_deg, pitch_deg, roll_deg`` or ``hpr_deg``) in this
  package's convention; sigmas in metres and degrees.
* **geo.txt** (OpenDroneMap): first line the CRS (``EPSG:code``, a PROJ
  string, or ``WGS84 UTM <zone>[N|S]``); then ``image x y [z [yaw pitch roll
  [horizontal vertical accuracy]]] [extras]``, x, y in the CRS's
  ``always_xy`` order (longitude first for EPSG:4326), z the third coordinate
  (ellipsoidal for a 2-D CRS; give a compound CRS such as ``EPSG:32610+5773``
  for orthometric heights). yaw, pitch, roll in degrees as ODM normalises
  them: yaw 0 = image top to the north, 90 = to the east; pitch 0 = nadir,
  90 = looking forward; roll 0 = level -- which is this package's
  heading/pitch/roll. Accuracies in metres (1 sigma).
* **EXIF + XMP**: GPS latitude/longitude (degrees, minutes, seconds + N/S/E/W
  refs), ``GPSAltitude`` with ``GPSAltitudeRef`` (0/1 above/below sea level
  -- orthometric, so the height reference must be stated; 2/3 above/below the
  ellipsoid, EXIF 3.0); ``GPSHPositioningError`` (m) as the horizontal sigma.
  Attitude from DJI XMP (``drone-dji:Gimbal{Yaw,Pitch,Roll}Degree`` -- the
  camera's own attitude in NED, gimbal pitch -90 = nadir, so pitch + 90; or
  ``drone-dji:Flight{Yaw,Pitch,Roll}Degree`` -- the airframe, for a camera
  fixed nadir with its image top forward), and ``Camera:Yaw/Pitch/Roll``
  (the Pix4D camera namespace of MicaSense / Parrot / senseFly files, read as
  ODM reads them: already pitch 0 = nadir). ``drone-dji:AbsoluteAltitude``
  stands in for a missing GPSAltitude; ``RelativeAltitude`` (above the
  take-off point) is never used as a height. DJI RTK sigmas
  (``drone-dji:RtkStdLon/Lat/Hgt``) are read.
"""

from __future__ import annotations

import dataclasses
import json
import os
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pyproj import CRS
from pyproj.crs import CompoundCRS
from pyproj.transformer import TransformerGroup

from aerial_ldp.errors import DataFileError, InputError
from aerial_ldp.geo.plausibility import check_geographic
from aerial_ldp.io.exif import exif_dms, exif_float

__all__ = ["Navigation", "read_nav", "read_geo_txt", "read_nav_json", "read_exif_nav", "frame_name",
           "HEIGHT_REFERENCES", "ATTITUDE_SOURCES"]

#: ``height_reference`` values: ``"ellipsoidal"``, or a vertical CRS (e.g. ``"EPSG:5773"``,
#: EGM96) for orthometric heights, converted with the geoid grid if PROJ has it.
HEIGHT_REFERENCES = ("ellipsoidal", "EPSG:<vertical CRS code>")
#: Which XMP attitude an EXIF frame's prior takes (see the module docstring).
ATTITUDE_SOURCES = ("gimbal", "body")
_WGS84_3D = "EPSG:4979"


def frame_name(path: str | os.PathLike) -> str:
    """The key of a frame in a navigation source and in the outputs: its file stem."""
    return Path(path).stem


@dataclass(frozen=True)
class Navigation:
    """Navigation records of a flight, in the source's CRS.

    Attributes
    ----------
    source : str
        File (or directory of frames) the records come from, for messages.
    crs : pyproj.CRS
        CRS of ``xyz`` (compound when heights are orthometric).
    names : tuple of str
        Frame names (image file stems).
    xyz : (N, 3) array
        Positions, ``always_xy`` axis order; NaN height where none was given.
    hpr_deg : (N, 3) array
        Heading, pitch, roll (degrees, docs/conventions.md); NaN where absent.
    sigma_xy_m, sigma_z_m : (N,) array
        Horizontal / vertical 1-sigma (m); NaN where the source gives none.
    sigma_hpr_deg : (N, 3) array
        Attitude 1-sigma (degrees); NaN where none.
    attitude : str
        Where the attitude came from (``"nav.json"``, ``"geo.txt"``,
        ``"gimbal"``, ``"body"``, ``"Camera"``).
    local_frame : dict or None
        The solving frame the source fixes (a nav.json ``frame`` /
        ``local_frame``), else None.
    """

    source: str
    crs: CRS
    names: tuple
    xyz: np.ndarray
    hpr_deg: np.ndarray
    sigma_xy_m: np.ndarray
    sigma_z_m: np.ndarray
    sigma_hpr_deg: np.ndarray
    attitude: str
    local_frame: dict | None = None

    def __post_init__(self) -> None:
        if len(set(self.names)) != len(self.names):
            dupes = sorted({n for n in self.names if self.names.count(n) > 1})
            raise DataFileError(f"`{self.source}`: frames listed twice: {dupes}")
        check_geographic(self.crs, self.xyz[:, :2], where=f"`{self.source}`", names=self.names)

    def __len__(self) -> int:
        return len(self.names)

    def in_crs(self, target) -> np.ndarray:
        """(N, 3) positions in ``target`` (3-D; heights through the geoid if needed).

        Raises
        ------
        InputError
            A height conversion needs a geoid grid that PROJ does not have
            here: install it (``projsync`` / PROJ_DATA) or state ellipsoidal
            heights; the heights are never guessed.
        """
        src = self.crs if len(self.crs.axis_info) == 3 else self.crs.to_3d()
        dst = CRS.from_user_input(target)
        dst = dst if len(dst.axis_info) == 3 else dst.to_3d()
        with warnings.catch_warnings():
            # pyproj warns when the best operation lacks a grid; that case is an error below
            warnings.simplefilter("ignore", UserWarning)
            group = TransformerGroup(src, dst, always_xy=True)
        if not group.best_available or not group.transformers:
            missing = sorted({g.short_name for op in group.unavailable_operations
                              for g in op.grids if not g.available})
            raise InputError(
                f"`{self.source}`: heights in {self.crs.name} need the grid(s) "
                f"{', '.join(missing) or '?'} to reach {dst.name}, and PROJ does not have them "
                "here; install them (PROJ_DATA, projsync) or give ellipsoidal heights")
        x, y, z = group.transformers[0].transform(*self.xyz.T)
        return np.column_stack([x, y, z])

    def entry(self, frame, frame_crs, **defaults) -> dict | None:
        """The :meth:`entries` entry of ``frame`` (a name or an image path), or None."""
        name = frame_name(frame)
        if name not in self.names:
            return None
        i = self.names.index(name)
        return self._row(i, self.in_crs(frame_crs)[i], **defaults)

    def entries(self, frame_crs, *, sigma_xy_m: float | None = None,
                sigma_z_m: float | None = None, sigma_hpr_deg: float | None = None,
                ) -> dict[str, dict]:
        """``NavPrior.from_nav`` entries by frame name, the centre in ``frame_crs``.

        Sigmas the source lacks come from the keyword defaults; a frame
        without an attitude, a height or a sigma (and no default) is an error
        naming the source and the frame.
        """
        xyz = self.in_crs(frame_crs)
        return {name: self._row(i, xyz[i], sigma_xy_m=sigma_xy_m, sigma_z_m=sigma_z_m,
                                sigma_hpr_deg=sigma_hpr_deg)
                for i, name in enumerate(self.names)}

    def _row(self, i: int, xyz, *, sigma_xy_m=None, sigma_z_m=None, sigma_hpr_deg=None) -> dict:
        name = self.names[i]
        if not np.all(np.isfinite(self.hpr_deg[i])):
            raise InputError(f"`{self.source}`: frame `{name}` has no attitude (yaw pitch "
                             "roll); the landmark search needs an attitude prior")
        if not np.all(np.isfinite(xyz)):
            raise InputError(f"`{self.source}`: frame `{name}` has no height")
        sxy = _pick(self.sigma_xy_m[i], sigma_xy_m, self.source, name, "horizontal accuracy")
        sz = _pick(self.sigma_z_m[i], sigma_z_m, self.source, name, "vertical accuracy")
        sa = [_pick(s, sigma_hpr_deg, self.source, name, "attitude accuracy")
              for s in self.sigma_hpr_deg[i]]
        return {"center_crs": np.asarray(xyz, float).tolist(), "hpr_deg": self.hpr_deg[i].tolist(),
                "sigma_center_m": [sxy, sxy, sz], "sigma_hpr_deg": sa}


def _pick(value, default, source, name, what) -> float:
    if np.isfinite(value):
        return float(value)
    if default is None:
        raise InputError(f"`{source}`: frame `{name}` has no {what} and no default was given")
    return float(default)


def _table(source, crs, names, xyz, hpr, sxy=None, sz=None, shpr=None, attitude="",
           local_frame=None) -> Navigation:
    n = len(names)
    nan = np.full(n, np.nan)
    return Navigation(str(source), crs, tuple(names), np.asarray(xyz, float).reshape(n, 3),
                    np.asarray(hpr, float).reshape(n, 3),
                    nan if sxy is None else np.asarray(sxy, float),
                    nan if sz is None else np.asarray(sz, float),
                    np.full((n, 3), np.nan) if shpr is None else np.asarray(shpr, float),
                    attitude, local_frame)


def _vertical(height_reference: str | None, where: str) -> CRS | None:
    """None for ellipsoidal heights, else the vertical CRS of orthometric ones."""
    if height_reference is None:
        return None
    if height_reference == "ellipsoidal":
        return None
    try:
        v = CRS.from_user_input(height_reference)
    except Exception as error:  # pyproj.exceptions.CRSError
        raise InputError(f"{where}: `height_reference` {height_reference!r} is neither "
                         f"'ellipsoidal' nor a vertical CRS: {error}") from error
    if not v.is_vertical:
        raise InputError(f"{where}: `height_reference` {height_reference!r} is not a vertical CRS")
    return v


def _with_heights(horizontal: CRS, vertical: CRS | None) -> CRS:
    if vertical is None:
        return horizontal
    return CompoundCRS(f"{horizontal.name} + {vertical.name}", [horizontal, vertical])


# --------------------------------------------------------------------------- geo.txt

def _geo_txt_crs(line: str, path) -> CRS:
    text = line.strip()
    parts = text.split()
    if len(parts) == 3 and parts[0].upper() == "WGS84" and parts[1].upper() == "UTM":
        zone, hemi = parts[2][:-1], parts[2][-1].upper()
        if not zone.isdigit() or hemi not in "NS":
            raise DataFileError(f"`{path}` line 1: `{text}` is not `WGS84 UTM <zone>[N|S]`")
        return CRS.from_epsg((32600 if hemi == "N" else 32700) + int(zone))
    try:
        return CRS.from_user_input(text)
    except Exception as error:  # pyproj.exceptions.CRSError
        raise DataFileError(f"`{path}` line 1: `{text}` is not a CRS (EPSG:code, a PROJ "
                            f"string or WGS84 UTM <zone>[N|S]): {error}") from error


def read_geo_txt(path: str | os.PathLike) -> Navigation:
    """OpenDroneMap's image geolocation file (``geo.txt``; also a space/comma CSV of that layout).

    See the module docstring for the columns and conventions. A line of 4-6
    or 8 fields (a partial attitude or a single accuracy) is an error.
    """
    path = Path(path)
    if not path.is_file():
        raise DataFileError(f"navigation file `{path}` does not exist")
    lines = path.read_text(encoding="utf-8-sig").splitlines()
    if not lines:
        raise DataFileError(f"`{path}` is empty (line 1 must be the CRS)")
    crs = _geo_txt_crs(lines[0], path)
    names, xyz, hpr, sxy, sz = [], [], [], [], []
    for number, raw in enumerate(lines[1:], start=2):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        parts = line.replace(",", " ").split()
        nf = len(parts)
        if nf < 3 or nf in (5, 6, 8):
            raise DataFileError(
                f"`{path}` line {number}: {nf} fields; expected `image x y [z [yaw pitch roll "
                "[horizontal vertical accuracy]]]`")
        try:
            vals = [float(p) for p in parts[1:min(nf, 10)]]
        except ValueError as error:
            raise DataFileError(f"`{path}` line {number}: {error}") from error
        vals += [np.nan] * (9 - len(vals))
        names.append(frame_name(parts[0]))
        xyz.append(vals[0:3])
        hpr.append(vals[3:6])
        sxy.append(vals[6])
        sz.append(vals[7])
    if not names:
        raise DataFileError(f"`{path}` has no image lines")
    return _table(path, crs, names, xyz, hpr, sxy, sz, attitude="geo.txt")


# --------------------------------------------------------------------------- nav.json

_NAV_TOP = {"format", "crs", "frame", "local_frame", "world", "camera", "seed", "frames",
            "entries", "sigma_center_m", "sigma_xy_m", "sigma_z_m", "sigma_hpr_deg",
            "sigma_attitude_deg", "sigma_hpr_rad", "height_reference"}
_NAV_ENTRY = {"frame", "name", "image", "file", "center_crs", "center_enu", "easting",
              "northing", "height", "lon_deg", "lat_deg", "height_m", "hpr_deg", "hpr_rad",
              "heading_deg", "pitch_deg", "roll_deg", "sigma_center_m", "sigma_xy_m",
              "sigma_z_m", "sigma_hpr_deg", "sigma_hpr_rad", "sigma_attitude_deg"}


_NAV_NAME_KEYS = {"frame", "name", "image", "file"}


def _triple(value, n=3) -> np.ndarray:
    return np.broadcast_to(np.asarray(value, dtype=float), (n,)).astype(float)


def _check_numbers(path, frame, entry: dict) -> None:
    """Refuse a prior value that is not a number (or numbers), naming the key."""
    def number(v):
        return isinstance(v, (int, float)) and not isinstance(v, bool)

    for k, v in entry.items():
        if k in _NAV_NAME_KEYS or v is None:
            continue
        if not (number(v) or (isinstance(v, list) and v and all(map(number, v)))):
            raise DataFileError(f"navigation file `{path}`: frame `{frame}`: `{k}` must be a "
                                f"number or a list of numbers, got {v!r}")


def read_nav_json(path: str | os.PathLike) -> Navigation:
    """This package's ``nav.json`` with its top-level ``crs`` honoured.

    Layout: ``{"crs": ..., "frames": [{"frame": NAME, ...}, ...]}`` (or
    ``frames`` as ``{name: entry}``); positions as ``center_crs`` /
    ``easting, northing, height`` in ``crs``, or ``lon_deg, lat_deg,
    height_m`` (WGS 84, ellipsoidal), or ``center_enu`` in the file's
    ``frame`` / ``local_frame``; ``height_reference`` (top level) as in
    :func:`read_exif_nav` for orthometric heights in a 2-D ``crs``. Unknown
    keys are errors naming the file and the key.
    """
    from aerial_ldp.geo.frame import LocalFrame

    path = Path(path)
    try:
        d = json.loads(path.read_text())
    except FileNotFoundError as error:
        raise DataFileError(f"navigation file `{path}` does not exist") from error
    except json.JSONDecodeError as error:
        raise DataFileError(f"navigation file `{path}` is not valid JSON: {error}") from error
    if isinstance(d, list):  # a bare list of entries
        d = {"frames": d}
    elif isinstance(d, dict) and "frames" not in d and "entries" not in d:
        # {name: entry}: every object-valued key is a frame
        frames = {k: v for k, v in d.items() if isinstance(v, dict) and k not in _NAV_TOP}
        d = {**{k: v for k, v in d.items() if k not in frames}, "frames": frames}
    if not isinstance(d, dict) or not isinstance(d.get("frames", d.get("entries")), (list, dict)) \
            or not d.get("frames", d.get("entries")):
        raise DataFileError(f"navigation file `{path}` has no frame entries (a `frames` list)")
    unknown = sorted(set(d) - _NAV_TOP)
    if unknown:
        raise DataFileError(f"navigation file `{path}`: unknown key(s) "
                            f"{', '.join(map(repr, unknown))}")
    local = d.get("local_frame") or (d["frame"] if isinstance(d.get("frame"), dict) else None)
    local = LocalFrame.from_dict(local) if local else None
    crs_text = d.get("crs") or (local.crs if local is not None else None)
    entries = d.get("frames", d.get("entries"))
    if isinstance(entries, dict):
        entries = [{"frame": k, **v} for k, v in entries.items()]
    names, xyz, hpr, sxy, sz, shpr, crs_of = [], [], [], [], [], [], []
    defaults = {k: d[k] for k in _NAV_ENTRY & set(d)}
    for i, e in enumerate(entries):
        if not isinstance(e, dict):
            raise DataFileError(f"navigation file `{path}`: frame entry {i + 1} is not an object")
        bad = sorted(set(e) - _NAV_ENTRY)
        key = e.get("frame") or e.get("name") or e.get("image") or e.get("file")
        if bad:
            raise DataFileError(f"navigation file `{path}`: frame `{key}`: unknown key(s) "
                                f"{', '.join(map(repr, bad))}")
        if key is None:
            raise DataFileError(f"navigation file `{path}`: frame entry {i + 1} has no `frame`")
        e = {**defaults, **e}
        _check_numbers(path, key, e)
        names.append(frame_name(str(key)))
        try:
            if "center_crs" in e or {"easting", "northing"} <= e.keys():
                if crs_text is None:
                    raise DataFileError(f"navigation file `{path}` gives `center_crs` but no "
                                        "`crs`")
                p = e["center_crs"] if "center_crs" in e else [e["easting"], e["northing"],
                                                               e.get("height", np.nan)]
                crs_of.append("crs")
            elif {"lon_deg", "lat_deg"} <= e.keys():
                p = [e["lon_deg"], e["lat_deg"], e.get("height_m", np.nan)]
                crs_of.append("wgs84")
            elif "center_enu" in e:
                if local is None:
                    raise DataFileError(f"navigation file `{path}` gives `center_enu` but no "
                                        "`frame` / `local_frame`")
                p = local.crs_from_enu(np.asarray(e["center_enu"], float)[None])[0]
                crs_of.append("frame")
            else:
                raise DataFileError(f"navigation file `{path}`: frame `{key}` needs `center_crs`"
                                    ", `lon_deg`/`lat_deg` or `center_enu`")
            p = np.asarray(p, float).ravel()
            if p.size == 2:
                p = np.r_[p, np.nan]
            xyz.append(p)
            if "hpr_rad" in e:
                hpr.append(np.degrees(_triple(e["hpr_rad"])))
            elif "hpr_deg" in e:
                hpr.append(_triple(e["hpr_deg"]))
            elif {"heading_deg", "pitch_deg", "roll_deg"} <= e.keys():
                hpr.append([e["heading_deg"], e["pitch_deg"], e["roll_deg"]])
            else:
                hpr.append([np.nan] * 3)
            if "sigma_center_m" in e:
                s = _triple(e["sigma_center_m"])
                sxy.append(max(s[0], s[1]))
                sz.append(s[2])
            else:
                sxy.append(e.get("sigma_xy_m", np.nan))
                sz.append(e.get("sigma_z_m", e.get("sigma_xy_m", np.nan)))
            if "sigma_hpr_rad" in e:
                shpr.append(np.degrees(_triple(e["sigma_hpr_rad"])))
            else:
                shpr.append(_triple(e.get("sigma_hpr_deg", e.get("sigma_attitude_deg", np.nan))))
        except (TypeError, ValueError) as error:
            raise DataFileError(f"navigation file `{path}`: frame `{key}`: {error}") from error
    if len(set(crs_of)) > 1:
        raise DataFileError(f"navigation file `{path}` mixes `center_crs`, `lon_deg`/`lat_deg` "
                            "and `center_enu` positions; use one")
    vertical = _vertical(d.get("height_reference"), f"navigation file `{path}`")
    if crs_of[0] == "wgs84":
        crs = _with_heights(CRS.from_epsg(4326), vertical) if vertical else CRS(_WGS84_3D)
    elif crs_of[0] == "frame":
        crs = local.pyproj_crs
    else:
        try:
            crs = CRS.from_user_input(crs_text)
        except Exception as error:  # pyproj.exceptions.CRSError
            raise DataFileError(f"navigation file `{path}`: `crs` {crs_text!r}: {error}") from error
        if vertical is not None:
            crs = _with_heights(crs, vertical)
    return _table(path, crs, names, xyz, hpr, sxy, sz, shpr, attitude="nav.json",
                  local_frame=None if local is None else local.as_dict())


# --------------------------------------------------------------------------- EXIF / XMP

def _ref(value) -> str:
    if isinstance(value, bytes):
        value = value.decode(errors="replace")
    return str(value).strip("\x00 ").upper()


def _altitude_ref(value) -> int:
    if isinstance(value, bytes):
        return value[0] if value else 0
    return int(value)


def _xmp_angles(xmp: dict, prefix: str, names: tuple[str, str, str]):
    keys = [f"{prefix}:{n}" for n in names]
    if not all(k in xmp for k in keys):
        return None
    return [float(xmp[k]) for k in keys]


def _exif_record(meta, attitude: str, vertical_given: bool):
    """(lon, lat, h, height kind, hpr, sigma_xy, sigma_z, attitude label) of one frame."""
    where = f"image `{meta.path}`"
    gps = meta.gps
    if "GPSLatitude" not in gps or "GPSLongitude" not in gps:
        raise DataFileError(f"{where}: EXIF has no `GPSLatitude` / `GPSLongitude`")
    try:
        lat = exif_dms(gps["GPSLatitude"]) * (-1 if _ref(gps.get("GPSLatitudeRef", "N")) == "S" else 1)
        lon = exif_dms(gps["GPSLongitude"]) * (-1 if _ref(gps.get("GPSLongitudeRef", "E")) == "W"
                                           else 1)
    except (TypeError, ValueError, ZeroDivisionError) as error:
        raise DataFileError(f"{where}: EXIF `GPSLatitude` / `GPSLongitude`: {error}") from error
    xmp = meta.xmp
    kind = None
    if "GPSAltitude" in gps:
        ref = _altitude_ref(gps.get("GPSAltitudeRef", 0))
        if ref not in (0, 1, 2, 3):
            raise DataFileError(f"{where}: EXIF `GPSAltitudeRef` {ref} is not 0-3")
        h = exif_float(gps["GPSAltitude"]) * (-1 if ref in (1, 3) else 1)
        kind = "ellipsoidal" if ref in (2, 3) else "sea level"
    elif "drone-dji:AbsoluteAltitude" in xmp:
        h = float(xmp["drone-dji:AbsoluteAltitude"])
        kind = "sea level"
    else:
        raise DataFileError(f"{where}: neither EXIF `GPSAltitude` nor XMP "
                            "`drone-dji:AbsoluteAltitude` (RelativeAltitude is above the take-off "
                            "point, not a height)")
    if kind == "sea level" and not vertical_given:
        raise InputError(f"{where}: the altitude's reference is not stated (EXIF `GPSAltitudeRef` "
                         "0 means above sea level on an unnamed geoid; DJI's `AbsoluteAltitude` "
                         "differs by model); state `height_reference` ('ellipsoidal' if the "
                         "receiver writes ellipsoidal heights, or the vertical CRS, e.g. "
                         "EPSG:5773 for EGM96)")
    if attitude == "gimbal" and (a := _xmp_angles(
            xmp, "drone-dji", ("GimbalYawDegree", "GimbalPitchDegree", "GimbalRollDegree"))):
        hpr, label = [a[0], a[1] + 90.0, a[2]], "gimbal"
    elif attitude == "body" and (a := _xmp_angles(
            xmp, "drone-dji", ("FlightYawDegree", "FlightPitchDegree", "FlightRollDegree"))):
        hpr, label = a, "body"
    elif a := _xmp_angles(xmp, "Camera", ("Yaw", "Pitch", "Roll")):
        hpr, label = a, "Camera"
    else:
        want = ("drone-dji:Gimbal{Yaw,Pitch,Roll}Degree" if attitude == "gimbal"
                else "drone-dji:Flight{Yaw,Pitch,Roll}Degree")
        hpr, label = [np.nan] * 3, f"none (no XMP {want} or Camera:Yaw/Pitch/Roll)"
    sxy = sz = np.nan
    if "GPSHPositioningError" in gps:
        sxy = exif_float(gps["GPSHPositioningError"])
    if "drone-dji:RtkStdLat" in xmp and "drone-dji:RtkStdLon" in xmp:
        sxy = max(float(xmp["drone-dji:RtkStdLat"]), float(xmp["drone-dji:RtkStdLon"]))
    if "drone-dji:RtkStdHgt" in xmp:
        sz = float(xmp["drone-dji:RtkStdHgt"])
    return lon, lat, h, kind, hpr, sxy, sz, label


def read_exif_nav(images, *, height_reference: str | None = None,
                  attitude: str = "gimbal") -> Navigation:
    """Navigation priors from the EXIF GPS and XMP attitude of the frames themselves.

    Parameters
    ----------
    images : sequence of path
        JPEG / TIFF frames straight from the camera.
    height_reference : str, optional
        How to read altitudes given above sea level: ``"ellipsoidal"`` (the
        receiver writes ellipsoidal heights there) or a vertical CRS
        (``"EPSG:5773"`` EGM96, ...), converted with the geoid grid if PROJ
        has it, else refused. Required for such altitudes; frames whose
        ``GPSAltitudeRef`` says "ellipsoid" (2 / 3) need none.
    attitude : {"gimbal", "body"}
        DJI's gimbal angles (the camera's attitude) or the airframe's (a
        camera fixed nadir, image top forward).
    """
    from aerial_ldp.io.exif import read_metadata

    if attitude not in ATTITUDE_SOURCES:
        raise InputError(f"`attitude` must be one of {ATTITUDE_SOURCES}, got {attitude!r}")
    images = [Path(p) for p in images]
    if not images:
        raise InputError("`images` is empty")
    where = f"{images[0].parent}/ (EXIF)"
    vertical = _vertical(height_reference, where)
    rows = [_exif_record(read_metadata(p), attitude, height_reference is not None)
            for p in images]
    kinds = {r[3] for r in rows}
    if kinds == {"ellipsoidal"} or (height_reference == "ellipsoidal"):
        crs = CRS(_WGS84_3D)
    elif kinds == {"sea level"}:
        crs = _with_heights(CRS.from_epsg(4326), vertical)
    else:
        raise DataFileError(f"{where}: some frames give ellipsoidal and others sea-level "
                            "altitudes (EXIF `GPSAltitudeRef`); make them agree")
    labels = {r[7] for r in rows}
    return _table(where, crs, [frame_name(p) for p in images], [r[:3] for r in rows],
                  [r[4] for r in rows], [r[5] for r in rows], [r[6] for r in rows],
                  attitude=", ".join(sorted(labels)))


def read_nav(nav=None, frames=(), *, height_reference: str | None = None,
                    attitude: str = "gimbal") -> Navigation:
    """The navigation of a batch from whichever source the user has.

    Parameters
    ----------
    nav : path or None
        ``.json``: :func:`read_nav_json`; ``.txt`` / ``.csv``: :func:`read_geo_txt`;
        None: the EXIF GPS and XMP attitude of ``frames`` (:func:`read_exif_nav`).
    frames : sequence of path
        The frames (only read when ``nav`` is None).
    height_reference : str, optional
        ``"ellipsoidal"`` or a vertical CRS: how the source's heights are to
        be read (see :func:`read_exif_nav`). For a nav.json / geo.txt whose
        CRS is 2-D it puts that vertical CRS under the heights; for one whose
        CRS already states its heights, it is an error (two statements).
    attitude : {"gimbal", "body"}
        For the EXIF source only; anything but the default with a nav file
        is an error.
    """
    if nav is None:
        return read_exif_nav(frames, height_reference=height_reference, attitude=attitude)
    path = Path(nav)
    if attitude != "gimbal":
        raise InputError(f"`attitude` {attitude!r} applies to EXIF / XMP navigation, not to "
                         f"`{path}`")
    table = read_geo_txt(path) if path.suffix.lower() in {".txt", ".csv"} else read_nav_json(path)
    if height_reference is None:
        return table
    vertical = _vertical(height_reference, f"`{path}`")
    stated = len(table.crs.axis_info) == 3  # compound, or 3-D lon/lat/ellipsoidal height
    if stated and not (vertical is None and not table.crs.is_compound):
        raise InputError(f"`height_reference` {height_reference!r}: `{path}` already states its "
                         f"heights ({table.crs.name}); give one or the other")
    if stated:
        return table
    return dataclasses.replace(table, crs=_with_heights(table.crs, vertical))
