"""This package's ``nav.json``: the navigation file with its top-level ``crs`` honoured.

The top-level ``crs`` is honoured (``center_crs`` / ``easting, northing,
height`` are in it; ``lon_deg, lat_deg, height_m`` are WGS 84 with an
ellipsoidal height); angles in degrees (``heading_deg, pitch_deg, roll_deg``
or ``hpr_deg``) in this package's convention; sigmas in metres and degrees.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
from pyproj import CRS

from aerial_ldp.errors import DataFileError
from aerial_ldp.io.navigation.heights import WGS84_3D, vertical_crs, with_heights
from aerial_ldp.io.navigation.records import Navigation, frame_name, navigation_table

__all__ = ["read_nav_json"]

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
    except UnicodeDecodeError as error:
        raise DataFileError(f"navigation file `{path}` is not text (a nav.json, ODM geo.txt or "
                            f"CSV): {error.reason} at byte {error.start}") from error
    except OSError as error:
        raise DataFileError(f"navigation file `{path}` cannot be read: "
                            f"{error.strerror or error}") from error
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
    vertical = vertical_crs(d.get("height_reference"), f"navigation file `{path}`")
    if crs_of[0] == "wgs84":
        crs = with_heights(CRS.from_epsg(4326), vertical) if vertical else CRS(WGS84_3D)
    elif crs_of[0] == "frame":
        crs = local.pyproj_crs
    else:
        try:
            crs = CRS.from_user_input(crs_text)
        except Exception as error:  # pyproj.exceptions.CRSError
            raise DataFileError(f"navigation file `{path}`: `crs` {crs_text!r}: {error}") from error
        if vertical is not None:
            crs = with_heights(crs, vertical)
    return navigation_table(path, crs, names, xyz, hpr, sxy, sz, shpr, attitude="nav.json",
                  local_frame=None if local is None else local.as_dict())
