"""OpenDroneMap's image geolocation file (``geo.txt``), or a space / comma CSV of that layout.

First line the CRS (``EPSG:code``, a PROJ string, or ``WGS84 UTM
<zone>[N|S]``); then ``image x y [z [yaw pitch roll [horizontal vertical
accuracy]]] [extras]``, x, y in the CRS's ``always_xy`` order (longitude first
for EPSG:4326), z the third coordinate (ellipsoidal for a 2-D CRS; give a
compound CRS such as ``EPSG:32610+5773`` for orthometric heights). yaw, pitch,
roll in degrees as ODM normalises them: yaw 0 = image top to the north, 90 =
to the east; pitch 0 = nadir, 90 = looking forward; roll 0 = level -- which is
this package's heading/pitch/roll. Accuracies in metres (1 sigma).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from pyproj import CRS

from aerial_ldp.errors import DataFileError
from aerial_ldp.io.navigation.records import Navigation, frame_name, navigation_table

__all__ = ["read_geo_txt"]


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

    See :mod:`aerial_ldp.io.navigation.geo_txt` for the columns and conventions. A line of 4-6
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
    return navigation_table(path, crs, names, xyz, hpr, sxy, sz, attitude="geo.txt")
