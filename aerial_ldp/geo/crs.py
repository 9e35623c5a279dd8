"""CRS handling and reprojection (pyproj, axis order always explicit).

Every transformer here is built with ``always_xy=True``: coordinates are
(x, y[, z]) = (easting, northing) or (longitude, latitude), whatever the
CRS's own axis order, so a geographic CRS never silently swaps lat and lon.

References
----------
Fischler & Bolles (1981), Sec. III: the LDP is solved in the landmarks'
coordinate frame; this module brings every input into one CRS first.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from pyproj import CRS, Transformer

from aerial_ldp.errors import CRSMismatchError, InputError
from aerial_ldp.geo.frame import LocalFrame

__all__ = [
    "as_crs",
    "require_crs",
    "crs_label",
    "transformer",
    "reproject",
    "enu_from_grid_at",
    "ground_pixel_m",
    "vertical_of",
    "height_label",
    "with_vertical",
    "heights_transformer",
    "require_metre_heights",
    "units_label",
]


def as_crs(value, name: str = "crs") -> CRS:
    """A :class:`pyproj.CRS` from anything ``CRS.from_user_input`` accepts.

    Raises
    ------
    InputError
        ``value`` is not a CRS (the message names ``name``).
    """
    if isinstance(value, CRS):
        return value
    if value is None or (isinstance(value, str) and not value.strip()):
        raise InputError(f"`{name}` is missing: a coordinate reference system is required")
    try:
        return CRS.from_user_input(value)
    except Exception as error:  # pyproj.CRSError; keep the cause in the message
        raise InputError(f"`{name}` is not a valid CRS: {value!r} ({error})") from error


def require_crs(value, name: str) -> CRS:
    """As :func:`as_crs`, but a missing CRS is a :class:`CRSMismatchError`.

    Used for data (landmarks, DEMs) whose coordinates are meaningless
    without a CRS: guessing one would silently misplace every point.
    """
    if value is None or (isinstance(value, str) and not value.strip()):
        raise CRSMismatchError(
            f"`{name}` has no CRS: its coordinates cannot be placed on the Earth "
            "(write the CRS into the file, e.g. EPSG:32610)"
        )
    return as_crs(value, name)


def crs_label(crs) -> str:
    """Short text for a CRS: ``EPSG:32610`` when it has an EPSG code, else WKT."""
    crs = as_crs(crs)
    auth = crs.to_authority()
    if auth is not None:
        return f"{auth[0]}:{auth[1]}"
    return crs.to_wkt()


@lru_cache(maxsize=64)
def _transformer(src_wkt: str, dst_wkt: str) -> Transformer:
    return Transformer.from_crs(CRS.from_wkt(src_wkt), CRS.from_wkt(dst_wkt), always_xy=True)


def transformer(crs_from, crs_to) -> Transformer:
    """Cached ``Transformer.from_crs(crs_from, crs_to, always_xy=True)``."""
    return _transformer(as_crs(crs_from, "crs_from").to_wkt(), as_crs(crs_to, "crs_to").to_wkt())


def reproject(points, crs_from, crs_to) -> np.ndarray:
    """(N, 2) or (N, 3) points from ``crs_from`` to ``crs_to`` (x/lon first).

    Parameters
    ----------
    points : (N, 2) or (N, 3) array
        Coordinates in ``crs_from``; the third column, if any, is a height
        in that CRS's vertical reference (ellipsoidal for a 2-D CRS).
    crs_from, crs_to : CRS-like

    Returns
    -------
    (N, 2) or (N, 3) array
    """
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] not in (2, 3):
        raise InputError(f"`points` must have shape (N, 2) or (N, 3), got {pts.shape}")
    if not np.all(np.isfinite(pts)):
        raise InputError("`points` contains NaN or infinite values")
    src, dst = as_crs(crs_from, "crs_from"), as_crs(crs_to, "crs_to")
    if src == dst:
        return pts.copy()
    out = transformer(src, dst).transform(*pts.T)
    out = np.column_stack(out)
    if not np.all(np.isfinite(out)):
        raise CRSMismatchError(
            f"`points` fall outside the area where {crs_label(src)} -> {crs_label(dst)} is defined"
        )
    return out


def vertical_of(crs) -> CRS | None:
    """The vertical CRS of a compound CRS's heights (EGM96, NAVD88, ...); None for a 2-D or
    3-D CRS, whose heights are ellipsoidal (this package's convention for a 2-D one)."""
    c = as_crs(crs)
    if c.is_vertical and not c.is_compound:
        return c
    for sub in c.sub_crs_list if c.is_compound else ():
        if sub.is_vertical:
            return sub
    return None


def require_metre_heights(crs, where: str) -> None:
    """Refuse heights that a compound CRS gives in another unit than the metre (NAVD88 in
    US survey feet, EPSG:6360): the landmarks' heights are metres, as their ENU frame is."""
    v = vertical_of(crs)
    if v is None or not v.axis_info:
        return
    unit = v.axis_info[0]
    if abs(unit.unit_conversion_factor - 1.0) > 1e-12:
        raise InputError(f"{where}: its heights are in {unit.unit_name} ({height_label(v)}); "
                         "give them in metres (e.g. gdal_calc.py, or the same datum's metre "
                         "CRS)")


def height_label(vertical: CRS | None) -> str:
    """``"ellipsoidal"`` or the vertical CRS as ``EPSG:code`` (else its name)."""
    if vertical is None:
        return "ellipsoidal"
    code = vertical.to_epsg()
    return f"EPSG:{code}" if code else vertical.name


def units_label(crs) -> str:
    """What a CRS's x, y, z mean and their units, for a text export's header.

    The heights of a 2-D CRS are ellipsoidal metres (this package's convention),
    whatever its horizontal unit: a CRS in US survey feet gives x, y in feet and z
    in metres, which a reader must be told.

    >>> units_label("EPSG:2227")
    'X, Y: US survey foot; Z: metre (ellipsoidal height)'
    """
    c = as_crs(crs)
    horizontal = c
    if c.is_compound:
        horizontal = next(sub for sub in c.sub_crs_list if not sub.is_vertical)
    axes = horizontal.axis_info
    xy = axes[0].unit_name if axes else "unknown"
    names = "X, Y (longitude, latitude)" if horizontal.is_geographic else "X, Y"
    v = vertical_of(c)
    if v is not None and v.axis_info:
        z = f"{v.axis_info[0].unit_name} ({height_label(v)} height)"
    else:
        z = "metre (ellipsoidal height)"
    return f"{names}: {xy}; Z: {z}"


def with_vertical(horizontal, vertical: CRS | None) -> CRS:
    """``horizontal`` (its horizontal part) with heights in ``vertical``: a compound CRS;
    with ``vertical`` None, the horizontal CRS in 3-D (ellipsoidal heights)."""
    from pyproj.crs import CompoundCRS

    c = as_crs(horizontal)
    if c.is_compound:
        c = next(sub for sub in c.sub_crs_list if not sub.is_vertical)
    if vertical is None:
        return c if len(c.axis_info) == 3 else c.to_3d()
    return CompoundCRS(f"{c.name} + {vertical.name}", [c, vertical])


def heights_transformer(src, dst, where: str, *, what: str = "heights") -> Transformer:
    """A 3-D transformer ``src -> dst`` (2-D CRSs taken as ellipsoidal), refused when its
    best operation needs a grid PROJ does not have here: without the geoid the heights
    would pass unchanged, silently off by the geoid undulation (tens of metres).

    Raises
    ------
    InputError
        Naming ``where``, the grids missing and how to proceed.
    """
    import warnings

    from pyproj.transformer import TransformerGroup

    a, b = as_crs(src), as_crs(dst)
    a = a if len(a.axis_info) == 3 else a.to_3d()
    b = b if len(b.axis_info) == 3 else b.to_3d()
    with warnings.catch_warnings():
        # pyproj warns when the best operation lacks a grid; that case is an error below
        warnings.simplefilter("ignore", UserWarning)
        group = TransformerGroup(a, b, always_xy=True)
    if not group.best_available or not group.transformers:
        missing = sorted({g.short_name for op in group.unavailable_operations
                          for g in op.grids if not g.available})
        raise InputError(
            f"{where}: {what} are {height_label(vertical_of(a))}, and reaching "
            f"{height_label(vertical_of(b))} heights needs the grid(s) "
            f"{', '.join(missing) or '?'}, which PROJ does not have here; install them "
            "(PROJ_DATA, projsync), or give both in the same heights")
    return group.transformers[0]


def ground_pixel_m(transform, crs, shape) -> float:
    """Metres per pixel of a raster, whatever its CRS's units.

    ``transform`` (affine, pixel -> CRS), ``crs`` and ``shape`` (rows, cols).
    A projected CRS: the pixel's side in CRS units (the root of its area, as
    :attr:`Raster.gsd`) times the metres of its linear unit (1 for metres,
    1200 / 3937 for US survey feet), so that a 0.5 m ortho is 0.5 m, over the
    projection's scale at the raster's centre where it departs from 1 by more
    than 1 % (Web Mercator: 1 / cos(latitude), a 0.25 m EPSG:3857 pixel at
    50 deg N is 0.16 m on the ground; UTM and national grids, within 0.1 %,
    are taken as they are). A geographic CRS (degrees): the geodesic lengths
    on WGS 84 of one column and one row step at the raster's centre, their
    geometric mean.
    """
    from pyproj import Geod, Proj

    c = as_crs(crs)
    t = transform
    r, col = shape[0] / 2.0, shape[1] / 2.0
    px = np.array([[col, r], [col + 1.0, r], [col, r + 1.0]])
    x = t.a * px[:, 0] + t.b * px[:, 1] + t.c
    y = t.d * px[:, 0] + t.e * px[:, 1] + t.f
    if not c.is_geographic:
        unit = c.axis_info[0].unit_conversion_factor if c.axis_info else 1.0
        side = float(np.sqrt(abs(t.a * t.e - t.b * t.d)) * unit)
        try:
            lon, lat = transformer(c, CRS.from_epsg(4326)).transform(x[0], y[0])
            scale = float(np.sqrt(Proj(c).get_factors(lon, lat).areal_scale))
        except Exception:  # noqa: BLE001 - a CRS pyproj cannot take factors of: as stated
            scale = 1.0
        return side / scale if np.isfinite(scale) and abs(scale - 1.0) > 0.01 else side
    lon, lat = transformer(c, CRS.from_epsg(4326)).transform(x, y)
    _, _, d = Geod(ellps="WGS84").inv(np.full(2, lon[0]), np.full(2, lat[0]), lon[1:], lat[1:])
    return float(np.sqrt(d[0] * d[1]))


def enu_from_grid_at(frame: LocalFrame, point_crs, step: float = 1.0) -> np.ndarray:
    """(3, 3) rotation: the CRS grid axes at a point, written in the frame's ENU.

    Columns are grid east, grid north and the height axis of ``frame.crs``
    at ``point_crs`` (x, y, h), expressed in the local ENU frame of
    ``frame`` (differenced over ``step`` metres, then made orthonormal).
    It contains the grid convergence at that point and the tilt of the local
    vertical against the frame origin's; omega/phi/kappa in the CRS use it.
    """
    p = np.asarray(point_crs, dtype=float).reshape(3)
    probes = p + np.vstack([np.zeros(3), step * np.eye(3)])
    enu = frame.enu_from_crs(probes)
    axes = (enu[1:] - enu[0]).T  # columns: d/dx, d/dy, d/dh
    # the projection's scale factor and rounding make the columns slightly
    # non-orthonormal; the nearest rotation is the polar factor
    u, _, vt = np.linalg.svd(axes)
    R = u @ vt
    if np.linalg.det(R) < 0:
        raise CRSMismatchError(f"`{frame.as_dict()['crs']}` is not a right-handed (x east, y north) CRS")
    return R
