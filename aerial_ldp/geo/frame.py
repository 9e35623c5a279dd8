"""The local ENU frame that every solve happens in, and its link to a CRS.

CRS coordinates (easting, northing, height in a projected CRS; or lon, lat,
height) go through geodetic and ECEF (pyproj) to a right-handed east-north-up
tangent frame at a scene origin, in metres. Heights: for a 2-D CRS the third
coordinate is taken as the ellipsoidal height on that CRS's datum (the
synthetic worlds write ellipsoidal heights); a compound CRS with a vertical
datum (e.g. "EPSG:32610+5773") lets PROJ apply the geoid.

References
----------
Fischler & Bolles (1981), Sec. III: the LDP is solved "relative to the
coordinate frame of the landmarks"; this module fixes that frame.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from pyproj import CRS, Transformer

from aerial_ldp._validate import as_array
from aerial_ldp.errors import InputError

__all__ = ["LocalFrame", "ecef_from_geodetic_matrix"]

_ECEF = CRS.from_epsg(4978)


def ecef_from_geodetic_matrix(lat_rad: float, lon_rad: float) -> np.ndarray:
    """(3, 3) rotation whose columns are the local east, north, up axes in ECEF."""
    sl, cl = np.sin(lat_rad), np.cos(lat_rad)
    so, co = np.sin(lon_rad), np.cos(lon_rad)
    east = [-so, co, 0.0]
    north = [-sl * co, -sl * so, cl]
    up = [cl * co, cl * so, sl]
    return np.column_stack([east, north, up])


@dataclass(frozen=True)
class LocalFrame:
    """East-north-up tangent frame at ``origin`` (given in ``crs``).

    Parameters
    ----------
    crs : anything ``pyproj.CRS.from_user_input`` accepts
        CRS of the coordinates handed to :meth:`enu_from_crs`.
    origin : (3,) array
        The frame origin in ``crs`` coordinates (x, y, height), e.g. the
        centre of the scene at terrain height.

    Examples
    --------
    >>> f = LocalFrame("EPSG:32610", [570000.0, 4145000.0, 30.0])
    >>> np.allclose(f.enu_from_crs([[570000.0, 4145000.0, 30.0]]), 0.0, atol=1e-6)
    True
    """

    crs: object
    origin: np.ndarray
    _crs: CRS = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        try:
            crs = CRS.from_user_input(self.crs)
        except Exception as error:  # pyproj raises CRSError; keep the cause
            raise InputError(f"`crs` is not a valid CRS: {self.crs!r} ({error})") from error
        origin = np.asarray(self.origin, dtype=float)
        if origin.shape != (3,) or not np.all(np.isfinite(origin)):
            raise InputError(f"`origin` must be 3 finite numbers, got {self.origin!r}")
        object.__setattr__(self, "_crs", crs)
        object.__setattr__(self, "origin", origin)

    @property
    def pyproj_crs(self) -> CRS:
        return self._crs

    @cached_property
    def _to_ecef(self) -> Transformer:
        return Transformer.from_crs(self._crs, _ECEF, always_xy=True)

    @cached_property
    def _from_ecef(self) -> Transformer:
        return Transformer.from_crs(_ECEF, self._crs, always_xy=True)

    @cached_property
    def _geodetic(self) -> CRS:
        return self._crs.geodetic_crs

    @cached_property
    def origin_ecef(self) -> np.ndarray:
        return np.array(self._to_ecef.transform(*self.origin))

    @cached_property
    def origin_lonlat(self) -> np.ndarray:
        """(3,) longitude, latitude (degrees) and ellipsoidal height of the origin."""
        to_geo = Transformer.from_crs(_ECEF, "EPSG:4979", always_xy=True)
        return np.array(to_geo.transform(*self.origin_ecef))

    @cached_property
    def ecef_from_enu(self) -> np.ndarray:
        lon, lat, _ = np.radians(self.origin_lonlat)
        return ecef_from_geodetic_matrix(lat, lon)

    def enu_from_crs(self, points) -> np.ndarray:
        """(N, 3) local ENU metres from (N, 3) CRS coordinates."""
        pts = _points(points, "points")
        ecef = np.column_stack(self._to_ecef.transform(pts[:, 0], pts[:, 1], pts[:, 2]))
        return (ecef - self.origin_ecef) @ self.ecef_from_enu

    def crs_from_enu(self, points) -> np.ndarray:
        """(N, 3) CRS coordinates from (N, 3) local ENU metres."""
        pts = _points(points, "points")
        ecef = pts @ self.ecef_from_enu.T + self.origin_ecef
        return np.column_stack(self._from_ecef.transform(ecef[:, 0], ecef[:, 1], ecef[:, 2]))

    def lonlat_from_enu(self, points) -> np.ndarray:
        """(N, 3) longitude, latitude (degrees), ellipsoidal height from local ENU."""
        pts = _points(points, "points")
        ecef = pts @ self.ecef_from_enu.T + self.origin_ecef
        to_geo = Transformer.from_crs(_ECEF, "EPSG:4979", always_xy=True)
        return np.column_stack(to_geo.transform(ecef[:, 0], ecef[:, 1], ecef[:, 2]))

    def grid_convergence(self) -> float:
        """Angle (rad) from true north to grid north of the CRS at the origin.

        Positive when grid north lies east of true north. Heading from the
        local ENU frame is relative to true north; subtract this to refer a
        heading to grid north (as OPK exports in a projected CRS do).
        """
        step = 100.0
        p = np.array([self.origin, self.origin + [0.0, step, 0.0]])
        e = self.enu_from_crs(p)
        d = e[1] - e[0]
        return float(np.arctan2(d[0], d[1]))

    def rotation_enu_from_grid(self) -> np.ndarray:
        """(3, 3) rotation from the CRS grid axes (E, N, U) to local ENU at the origin."""
        gamma = self.grid_convergence()
        c, s = np.cos(gamma), np.sin(gamma)
        # grid north is gamma east of true north: rotate grid axes clockwise by gamma
        return np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])

    def as_dict(self) -> dict:
        return {"crs": self._crs.to_string(), "origin": self.origin.tolist()}

    @classmethod
    def from_dict(cls, d: dict) -> "LocalFrame":
        return cls(d["crs"], d["origin"])


def _points(points, name: str) -> np.ndarray:
    pts = np.asarray(points, dtype=float)
    if pts.ndim == 1 and pts.shape == (3,):
        pts = pts[None, :]
    return as_array(pts, name, (None, 3))
