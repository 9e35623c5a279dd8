"""A digital elevation model on a regular CRS grid, and the one bilinear DEM sampler.

Vertical reference: the DEM's values are heights in its CRS's vertical
reference. For a 2-D CRS (e.g. EPSG:32610) they are taken as ellipsoidal
heights on that CRS's datum, which is what the synthetic worlds write; a
DEM of orthometric heights must carry a compound CRS (e.g.
``EPSG:32610+5773``) so that PROJ applies the geoid. This is the
convention of :class:`aerial_ldp.geo.frame.LocalFrame`.

References
----------
Fischler & Bolles (1981), Sec. IV.E (landmark heights come from a terrain
model; here the same DEM also closes the image rays).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from affine import Affine
from pyproj import CRS, Transformer
from scipy.ndimage import map_coordinates

from aerial_ldp.errors import DataFileError, InputError
from aerial_ldp.geo.crs import require_crs

__all__ = ["Dem", "bilinear", "check_dem_nodata", "sample_dem"]


def bilinear(grid: np.ndarray, col, row) -> np.ndarray:
    """Bilinear samples of ``grid`` at array-index positions, clamped at the edges.

    Parameters
    ----------
    grid : (H, W) array
        Values at cell centres; index (row, col) is the centre of that cell.
    col, row : arrays of one shape
        Fractional column and row indices (a cell centre is an integer).

    Returns
    -------
    array, shape of ``col``, float64
        Positions beyond the grid take the nearest edge value; NaN cells
        spread to their neighbours.
    """
    col = np.asarray(col, dtype=float)
    row = np.asarray(row, dtype=float)
    return map_coordinates(np.asarray(grid), [row.ravel(), col.ravel()], order=1, mode="nearest",
                           prefilter=False, output=np.float64).reshape(col.shape)


def _heights_at(grid: np.ndarray, transform: Affine, x, y) -> np.ndarray:
    """Bilinear heights at CRS ``x, y`` on a pixel-is-area grid; NaN off the grid."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    inv = ~transform
    col = inv.a * x + inv.b * y + inv.c - 0.5  # cell centres sit at +0.5
    row = inv.d * x + inv.e * y + inv.f - 0.5
    h, w = grid.shape
    out = bilinear(grid, col, row)
    outside = (col < -0.5) | (col > w - 0.5) | (row < -0.5) | (row > h - 0.5)
    return np.where(outside, np.nan, out)


def sample_dem(dem, x, y, crs=None) -> np.ndarray:
    """(N,) heights at CRS points by bilinear DEM sampling; NaN outside the DEM.

    Parameters
    ----------
    dem : aerial_ldp.io.raster.Raster
        A DEM as read (band values, transform, CRS, nodata -> NaN).
    x, y : array-like
        Points, flattened to (N,).
    crs : CRS-like, optional
        The CRS of ``x, y`` (None: the DEM's own).
    """
    x = np.asarray(x, dtype=float).ravel()
    y = np.asarray(y, dtype=float).ravel()
    if crs is not None and dem.crs is not None and dem.crs != crs:
        x, y = Transformer.from_crs(crs, dem.crs, always_xy=True).transform(x, y)
    data = dem.data.astype(np.float64)
    if dem.nodata is not None:
        data = np.where(data == dem.nodata, np.nan, data)
    mask = getattr(dem, "mask", None)  # a Raster's alpha or mask band
    if mask is not None:
        data = np.where(mask, data, np.nan)
    return _heights_at(data, dem.transform, x, y)


# values GIS tools write for "no height" when they do not tag the file
_NODATA_MARKERS = (-9999.0, -32768.0, -32767.0)
_FLOAT32_LOWEST = -3.4028234663852886e38


def _refuse_untagged_markers(path: Path, heights: np.ndarray) -> None:
    for marker in _NODATA_MARKERS:
        n = int(np.count_nonzero(heights == marker))
        if n:
            break
    else:
        n = int(np.count_nonzero(heights <= _FLOAT32_LOWEST * 0.999))
        marker = _FLOAT32_LOWEST
    if n:
        raise DataFileError(
            f"DEM `{path}` has no nodata value but {n} cells hold {marker:g}, a common nodata "
            f"marker that would be taken for a height; give it as nodata (--dem-nodata "
            f"{marker:g}) or tag the file")


def check_dem_nodata(path, nodata: float | None = None, *, info=None) -> None:
    """Refuse a DEM file that tags no nodata but holds a common marker (:class:`Dem`'s
    rule, for readers that take it by windows), read block by block.

    ``nodata``: the caller's value for such a file (then nothing is refused);
    ``info``: its :class:`~aerial_ldp.io.raster.RasterInfo`, if the caller has read it.
    """
    import rasterio

    from aerial_ldp.io.raster import read_info

    info = info or read_info(path, what="DEM")
    if info.nodata is not None or nodata is not None:
        return
    with rasterio.open(path) as ds:
        for _, window in ds.block_windows(1):
            _refuse_untagged_markers(Path(path), ds.read(1, window=window).astype(float))


@dataclass(frozen=True)
class Dem:
    """Heights on a north-up grid.

    Parameters
    ----------
    heights : (H, W) float array
        Heights in metres; NaN where unknown.
    transform : affine.Affine
        GDAL geotransform: pixel (col, row) corner coordinates -> CRS (x, y).
    crs : pyproj.CRS
    """

    heights: np.ndarray
    transform: Affine
    crs: CRS

    def __post_init__(self) -> None:
        h = np.asarray(self.heights, dtype=float)
        if h.ndim != 2 or min(h.shape) < 2:
            raise InputError(f"`heights` must be a 2-D grid of at least 2 x 2, got {h.shape}")
        if abs(self.transform.b) > 0 or abs(self.transform.d) > 0:
            raise InputError("`transform` must be north-up (no rotation terms)")
        object.__setattr__(self, "heights", h)
        object.__setattr__(self, "crs", require_crs(self.crs, "crs"))

    @classmethod
    def from_file(cls, path, nodata: float | None = None) -> "Dem":
        """Read band 1 of a DEM raster (nodata -> NaN); the file must have a CRS.

        Parameters
        ----------
        path : path-like
        nodata : float, optional
            A value that marks cells without a height, for a file that does
            not tag its own (the file's nodata, if any, is honoured too).

        Raises
        ------
        DataFileError
            Unreadable, no CRS, or untagged cells holding a common nodata
            marker (-9999, -32768, -32767, float32's lowest) with ``nodata``
            not given: they would be taken for heights.
        """
        from aerial_ldp.io.raster import read_bands

        r = read_bands(path, what="DEM", max_bands=1, require_crs=False)
        if r.crs is None:
            raise DataFileError(f"DEM `{path}` has no CRS")
        heights = r.bands[0].astype(float)
        if r.nodata is not None:
            heights[heights == r.nodata] = np.nan
        if r.mask is not None:  # an alpha or mask band
            heights[~r.mask] = np.nan
        if nodata is not None:
            heights[heights == float(nodata)] = np.nan
        elif r.nodata is None:
            _refuse_untagged_markers(Path(path), heights)
        return cls(heights, r.transform, r.crs)

    @property
    def shape(self) -> tuple[int, int]:
        return self.heights.shape

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(xmin, ymin, xmax, ymax) of the grid's outer edges."""
        h, w = self.shape
        xs = [self.transform.c, self.transform.c + w * self.transform.a]
        ys = [self.transform.f, self.transform.f + h * self.transform.e]
        return min(xs), min(ys), max(xs), max(ys)

    @property
    def resolution(self) -> float:
        return float(min(abs(self.transform.a), abs(self.transform.e)))

    def height(self, x, y) -> np.ndarray:
        """Bilinear heights at CRS ``x, y`` (any matching shapes); NaN off the grid."""
        return _heights_at(self.heights, self.transform, x, y)
