"""Raster helpers of the worlds: the checks a world's ortho and DEM must pass, grid geometry.

Reading goes through :func:`aerial_ldp.io.raster.read_bands` and height
sampling through :func:`aerial_ldp.geo.dem.bilinear`.

Rasters are north-up grids with values at cell centres (GDAL "area"
convention, docs/conventions.md).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from rasterio.transform import Affine

from aerial_ldp.errors import DataFileError
from aerial_ldp.io.raster import read_bands

__all__ = ["read_raster", "check_covers"]


def _bounds(transform: Affine, shape) -> tuple[float, float, float, float]:
    h, w = shape
    x0, y0 = transform @ (0, 0)
    x1, y1 = transform @ (w, h)
    return (min(x0, x1), min(y0, y1), max(x0, x1), max(y0, y1))


def _to_pixel(transform: Affine, x, y) -> tuple[np.ndarray, np.ndarray]:
    inv = ~transform
    x, y = np.asarray(x, float), np.asarray(y, float)
    return inv.a * x + inv.b * y + inv.c, inv.d * x + inv.e * y + inv.f


def read_raster(path, *, kind: str) -> tuple[np.ndarray, Affine, str]:
    """Read an ortho (uint8 gray/RGB) or a DEM (float32) GeoTIFF, checking it.

    ``kind='ortho'`` converts other dtypes/band counts to uint8 gray or RGB;
    ``kind='dem'`` returns band 1 as float32 and rejects nodata cells.
    Raises DataFileError naming ``path`` for a missing, corrupt, truncated or
    CRS-less file.
    """
    path = Path(path)
    r = read_bands(path, what=kind, max_bands=3, require_crs=False)
    if r.crs is None:
        raise DataFileError(f"{path}: the {kind} has no CRS (georeference it first)")
    if r.transform.b != 0 or r.transform.d != 0:
        raise DataFileError(f"{path}: the {kind} is rotated; a north-up grid is needed")
    crs = r.crs.to_string()
    if kind == "dem":
        band = r.bands[0]
        holes = np.zeros(band.shape, bool) if r.nodata is None else (
            np.isnan(band) if np.isnan(r.nodata) else band == r.nodata)
        if holes.any():
            raise DataFileError(f"{path}: the DEM has {int(holes.sum())} nodata cells; fill them first")
        arr = np.asarray(band, dtype=np.float32)
        if not np.all(np.isfinite(arr)):
            raise DataFileError(f"{path}: the DEM has non-finite heights")
    else:
        arr = _to_uint8_image(r.bands if len(r.bands) >= 3 else r.bands[:1])
    return arr, r.transform, crs


def _to_uint8_image(bands: np.ndarray) -> np.ndarray:
    """(B, H, W) -> (H, W) or (H, W, 3) uint8, stretching other dtypes by percentiles."""
    if bands.dtype != np.uint8:
        lo, hi = np.percentile(bands, [0.5, 99.5])
        bands = np.clip((bands.astype(np.float64) - lo) / max(hi - lo, 1e-9) * 255, 0, 255)
        bands = bands.astype(np.uint8)
    return bands[0] if bands.shape[0] == 1 else np.ascontiguousarray(np.moveaxis(bands, 0, 2))


def check_covers(dem_tr: Affine, dem_shape, ortho_tr: Affine, ortho_shape, dem_path) -> None:
    """Raise DataFileError unless the DEM's extent contains the ortho's."""
    dl, db, dr, dt = _bounds(dem_tr, dem_shape)
    ol, ob, orr, ot = _bounds(ortho_tr, ortho_shape)
    tol = 1e-6 * max(abs(dem_tr.a), 1.0)
    if dl > ol + tol or db > ob + tol or dr < orr - tol or dt < ot - tol:
        raise DataFileError(
            f"{dem_path}: the DEM {dl:.1f},{db:.1f},{dr:.1f},{dt:.1f} does not cover the "
            f"ortho {ol:.1f},{ob:.1f},{orr:.1f},{ot:.1f} (left, bottom, right, top)")


def _to_utm(ortho: np.ndarray, transform: Affine, crs: str):
    """Reproject a (geographic-CRS) ortho onto the WGS 84 UTM zone of its centre."""
    from rasterio.warp import Resampling, calculate_default_transform, reproject
    from rasterio.warp import transform as warp_points

    h, w = ortho.shape[:2]
    l, b, r, t = _bounds(transform, (h, w))
    lon, lat = warp_points(crs, "EPSG:4326", [(l + r) / 2], [(b + t) / 2])
    zone = int((lon[0] + 180.0) // 6.0) % 60 + 1
    utm = f"EPSG:{(32600 if lat[0] >= 0 else 32700) + zone}"
    dst_tr, dw, dh = calculate_default_transform(crs, utm, w, h, l, b, r, t)
    src = ortho[None] if ortho.ndim == 2 else np.moveaxis(ortho, 2, 0)
    out = np.zeros((src.shape[0], dh, dw), np.uint8)
    reproject(src, out, src_transform=transform, src_crs=crs, dst_transform=dst_tr, dst_crs=utm,
              resampling=Resampling.bilinear, dst_nodata=0)
    return (out[0] if ortho.ndim == 2 else np.ascontiguousarray(np.moveaxis(out, 0, 2))), dst_tr, utm
