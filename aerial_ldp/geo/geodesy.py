"""Geodesic distances and azimuths on the CRS's ellipsoid (GeographicLib).

References
----------
Karney (2013), "Algorithms for geodesics", J. Geodesy 87. Used for the
report's ground distances; the solve itself happens in local ENU
(Fischler & Bolles 1981, Sec. III).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from geographiclib.geodesic import Geodesic

from aerial_ldp.errors import InputError
from aerial_ldp.geo.crs import as_crs

__all__ = ["GeodesicLine", "geodesic_for", "inverse", "direct"]


@dataclass(frozen=True)
class GeodesicLine:
    """Result of the inverse problem between two points.

    Attributes
    ----------
    distance_m : (N,) array
        Geodesic distance on the ellipsoid, metres.
    azimuth1_deg, azimuth2_deg : (N,) array
        Forward azimuths at the first and second points, degrees clockwise
        from true north.
    """

    distance_m: np.ndarray
    azimuth1_deg: np.ndarray
    azimuth2_deg: np.ndarray


def geodesic_for(crs="EPSG:4326") -> Geodesic:
    """The GeographicLib :class:`Geodesic` of a CRS's ellipsoid (WGS84 by default)."""
    ellipsoid = as_crs(crs).ellipsoid
    if ellipsoid is None:
        raise InputError(f"`crs` {crs!r} has no ellipsoid")
    return Geodesic(ellipsoid.semi_major_metre, 1.0 / ellipsoid.inverse_flattening
                    if ellipsoid.inverse_flattening else 0.0)


def _lonlat(values, name: str) -> np.ndarray:
    arr = np.atleast_2d(np.asarray(values, dtype=float))
    if arr.ndim != 2 or arr.shape[1] < 2:
        raise InputError(f"`{name}` must have shape (N, 2) (lon, lat degrees), got {arr.shape}")
    if not np.all(np.isfinite(arr[:, :2])) or np.any(np.abs(arr[:, 1]) > 90):
        raise InputError(f"`{name}` must hold finite longitudes and latitudes within +-90 deg")
    return arr[:, :2]


def inverse(lonlat1, lonlat2, crs="EPSG:4326") -> GeodesicLine:
    """Distances and azimuths from ``lonlat1`` to ``lonlat2``.

    Parameters
    ----------
    lonlat1, lonlat2 : (N, 2) array
        Longitude, latitude in degrees (extra columns are ignored).
    crs : CRS-like
        Its ellipsoid is used (default WGS84).
    """
    a, b = _lonlat(lonlat1, "lonlat1"), _lonlat(lonlat2, "lonlat2")
    if len(a) != len(b):
        raise InputError(f"`lonlat1` and `lonlat2` differ in length: {len(a)} != {len(b)}")
    geod = geodesic_for(crs)
    # GeographicLib's Python port is scalar; these are report-sized lists
    out = np.array([[r["s12"], r["azi1"], r["azi2"]] for r in
                    (geod.Inverse(p[1], p[0], q[1], q[0])
                     for p, q in zip(a, b, strict=True))]).reshape(-1, 3)
    return GeodesicLine(out[:, 0], out[:, 1], out[:, 2])


def direct(lonlat, azimuth_deg, distance_m, crs="EPSG:4326") -> np.ndarray:
    """(N, 2) lon, lat reached from ``lonlat`` along ``azimuth_deg`` after ``distance_m``."""
    p = _lonlat(lonlat, "lonlat")
    az = np.broadcast_to(np.asarray(azimuth_deg, dtype=float), (len(p),))
    s = np.broadcast_to(np.asarray(distance_m, dtype=float), (len(p),))
    geod = geodesic_for(crs)
    out = [geod.Direct(q[1], q[0], a_, s_) for q, a_, s_ in zip(p, az, s, strict=True)]
    return np.array([[r["lon2"], r["lat2"]] for r in out]).reshape(-1, 2)
