"""Frames as a drone writes them: JPEG with EXIF GPS and DJI XMP attitude.

For the tests and demos of the EXIF navigation source
(``aerial_ldp.io.navigation.read_exif_nav``): the true (or noisy) prior of
a synthetic frame goes into the tags a DJI camera writes, in DJI's
conventions (gimbal pitch -90 = nadir).
"""

from __future__ import annotations

import os
from fractions import Fraction

import numpy as np

__all__ = ["dji_xmp", "write_exif_jpeg"]

_DJI = "http://www.dji.com/drone-dji/1.0/"


def dji_xmp(hpr_deg, *, flight_hpr_deg=None, absolute_altitude=None,
            relative_altitude=None, extra: dict[str, str] | None = None) -> bytes:
    """The XMP packet of a DJI frame whose camera has heading/pitch/roll ``hpr_deg``.

    This package's pitch 0 (nadir) is DJI's gimbal pitch -90. ``extra``: more
    ``drone-dji`` attributes as written (``{"DewarpData": "date;fx,fy,..."}``).
    """
    h, p, r = (float(v) for v in hpr_deg)
    attrs = {"GimbalYawDegree": h, "GimbalPitchDegree": p - 90.0, "GimbalRollDegree": r}
    if flight_hpr_deg is not None:
        fh, fp, fr = (float(v) for v in flight_hpr_deg)
        attrs.update(FlightYawDegree=fh, FlightPitchDegree=fp, FlightRollDegree=fr)
    if absolute_altitude is not None:
        attrs["AbsoluteAltitude"] = float(absolute_altitude)
    if relative_altitude is not None:
        attrs["RelativeAltitude"] = float(relative_altitude)
    body = " ".join(f'drone-dji:{k}="{v:+.10f}"' for k, v in attrs.items())
    body += "".join(f' drone-dji:{k}="{v}"' for k, v in (extra or {}).items())
    return ('<?xpacket begin="\ufeff" id="W5M0MpCehiHzreSzNTczkc9d"?>'
            '<x:xmpmeta xmlns:x="adobe:ns:meta/"><rdf:RDF '
            'xmlns:rdf="http://www.w3.org/1999/02/22-rdf-syntax-ns#">'
            f'<rdf:Description rdf:about="" xmlns:drone-dji="{_DJI}" {body}/>'
            '</rdf:RDF></x:xmpmeta><?xpacket end="w"?>').encode()


def _dms(value: float):
    from PIL.TiffImagePlugin import IFDRational

    value = abs(float(value))
    d = int(value)
    m = int((value - d) * 60)
    s = Fraction((value - d - m / 60.0) * 3600.0).limit_denominator(10**7)
    return (IFDRational(d, 1), IFDRational(m, 1), IFDRational(s.numerator, s.denominator))


def write_exif_jpeg(path: str | os.PathLike, image: np.ndarray, lon_lat_h, *, hpr_deg=None,
                    altitude_ref: int = 2, focal_mm: float | None = None,
                    focal_35mm: float | None = None, make: str = "DJI",
                    xmp: bytes | None = None, quality: int = 95, orientation: int | None = None):
    """Write ``image`` (H x W grey or RGB uint8) as a JPEG with EXIF GPS and DJI XMP.

    Parameters
    ----------
    lon_lat_h : (3,) array
        WGS 84 longitude, latitude (degrees) and height (m).
    hpr_deg : (3,) array, optional
        Camera heading, pitch, roll (this package's convention) -> DJI gimbal XMP.
    altitude_ref : int
        EXIF ``GPSAltitudeRef``: 2 (above the ellipsoid, EXIF 3.0) or 0
        (above sea level).
    """
    from PIL import ExifTags, Image
    from PIL.TiffImagePlugin import IFDRational

    lon, lat, h = (float(v) for v in lon_lat_h)
    ex = Image.Exif()
    ex[ExifTags.Base.Make] = make
    if orientation is not None:
        ex[ExifTags.Base.Orientation] = int(orientation)
    gps = ex.get_ifd(ExifTags.IFD.GPSInfo)
    gps[ExifTags.GPS.GPSLatitudeRef] = "N" if lat >= 0 else "S"
    gps[ExifTags.GPS.GPSLatitude] = _dms(lat)
    gps[ExifTags.GPS.GPSLongitudeRef] = "E" if lon >= 0 else "W"
    gps[ExifTags.GPS.GPSLongitude] = _dms(lon)
    alt = Fraction(abs(h)).limit_denominator(1000)
    gps[ExifTags.GPS.GPSAltitude] = IFDRational(alt.numerator, alt.denominator)
    gps[ExifTags.GPS.GPSAltitudeRef] = bytes([altitude_ref + (1 if h < 0 else 0)])
    sub = ex.get_ifd(ExifTags.IFD.Exif)
    if focal_mm is not None:
        sub[ExifTags.Base.FocalLength] = float(focal_mm)
    if focal_35mm is not None:
        sub[ExifTags.Base.FocalLengthIn35mmFilm] = int(round(focal_35mm))
    if xmp is None and hpr_deg is not None:
        xmp = dji_xmp(hpr_deg)
    img = np.asarray(image)
    kwargs = {"exif": ex, "quality": int(quality)}
    if xmp is not None:
        kwargs["xmp"] = xmp
    Image.fromarray(img).save(path, format="JPEG", **kwargs)
    return path
