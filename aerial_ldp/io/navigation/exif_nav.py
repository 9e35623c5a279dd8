"""Navigation priors from the EXIF GPS and XMP attitude of the frames themselves.

GPS latitude/longitude (degrees, minutes, seconds + N/S/E/W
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

import warnings
from pathlib import Path

import numpy as np
from pyproj import CRS

from aerial_ldp.errors import AerialLDPWarning, DataFileError, InputError
from aerial_ldp.io.exif import exif_dms, exif_float
from aerial_ldp.io.navigation.heights import WGS84_3D, vertical_crs, with_heights
from aerial_ldp.io.navigation.records import Navigation, frame_name, navigation_table

__all__ = ["read_exif_nav", "ATTITUDE_SOURCES"]

#: Which XMP attitude an EXIF frame's prior takes (see the module docstring).
ATTITUDE_SOURCES = ("gimbal", "body")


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


def _decimal_degrees(value) -> bool:
    """Degrees with a fraction and zero minutes and seconds: the whole angle in one rational."""
    try:
        d, m, sec = (exif_float(v) for v in value)
    except (TypeError, ValueError, ZeroDivisionError):
        return False
    return d != int(d) and m == 0 and sec == 0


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
    coarse = [k for k in ("GPSLatitude", "GPSLongitude") if k in meta.from_gdal
              and _decimal_degrees(gps[k])]
    if coarse:
        # GDAL prints a rational with 6 significant digits: seconds keep millimetres,
        # decimal degrees in the degrees' rational keep only 1e-3 deg (up to ~55 m)
        warnings.warn(f"{where}: EXIF {' / '.join(f'`{k}`' for k in coarse)} came through "
                      "GDAL's metadata as decimal degrees, printed to 6 significant digits "
                      "(up to ~55 m off): read the camera's original file, or give a nav file",
                      AerialLDPWarning, stacklevel=3)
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
    vertical = vertical_crs(height_reference, where)
    # a frame whose EXIF gives no prior fails alone (Navigation.unread); the others go on
    rows, names, unread, files = [], [], {}, {}
    for p in images:
        try:
            rows.append(_exif_record(read_metadata(p), attitude, height_reference is not None))
            names.append(frame_name(p))
            files[frame_name(p)] = str(p)
        except DataFileError as error:  # this file's (a batch-wide InputError passes)
            unread[frame_name(p)] = error
    if not rows:
        first = next(iter(unread.values()))
        if len(unread) == 1:
            raise first
        raise DataFileError(f"{where}: no frame's EXIF gives a navigation prior ({len(unread)} "
                            f"frames; the first: {first})")
    unread = {name: str(error) for name, error in unread.items()}
    kinds = {r[3] for r in rows}
    if kinds == {"ellipsoidal"} or (height_reference == "ellipsoidal"):
        crs = CRS(WGS84_3D)
    elif kinds == {"sea level"}:
        crs = with_heights(CRS.from_epsg(4326), vertical)
    else:
        raise DataFileError(f"{where}: some frames give ellipsoidal and others sea-level "
                            "altitudes (EXIF `GPSAltitudeRef`); make them agree")
    labels = {r[7] for r in rows}
    return navigation_table(where, crs, names, [r[:3] for r in rows],
                  [r[4] for r in rows], [r[5] for r in rows], [r[6] for r in rows],
                  attitude=", ".join(sorted(labels)), unread=unread, files=files)
