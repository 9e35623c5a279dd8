"""An ortho on disk read by windows: :class:`OrthoSource` (what the tiled landmark
builder's tiles read, each in its own process).

References
----------
Fischler & Bolles (1981), Sec. IV.E (landmarks from reference imagery).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from affine import Affine
from pyproj import CRS

from aerial_ldp.frontend.grey_levels import stretch_of, to_gray_u8
from aerial_ldp.geo.crs import ground_pixel_m
from aerial_ldp.io.raster import (data_pixels, read_info, read_window, read_window_mask,
                               to_gray)

__all__ = ["OrthoSource"]

_SAMPLE_PX = 1024  # side of the decimated read that fixes a non-uint8 ortho's grey stretch


@dataclass(frozen=True)
class OrthoSource:
    """An ortho on disk, read by windows (picklable: the file is opened per read).

    Attributes
    ----------
    path : str
    shape : (H, W)
    transform : affine.Affine
    crs_wkt : str
    block : (rows, cols)
        The file's block (tile or strip) shape.
    bands : int
        Bands read: 3 (RGB -> grey) or 1.
    stretch : (lo, hi) or None
        Grey stretch of a non-uint8 ortho (from a decimated read), None for uint8.
    nodata : float or None
    masked : bool
        The file has an alpha band or a mask band (:attr:`RasterInfo.masked`),
        honoured with the nodata value.
    """

    path: str
    shape: tuple[int, int]
    transform: Affine
    crs_wkt: str
    block: tuple[int, int]
    bands: int
    stretch: tuple[float, float] | None
    nodata: float | None = None
    masked: bool = False

    @classmethod
    def open(cls, path) -> "OrthoSource":
        """Read the ortho's header (and a decimated sample for the stretch).

        Raises
        ------
        DataFileError
            Missing or unreadable file.
        InputError
            An ortho without a CRS.
        """
        info = read_info(path, what="ortho")
        bands = 3 if info.count >= 3 else 1
        stretch = None
        if info.dtype != "uint8":  # uint8 grey levels are used as they are
            step = max(1, int(np.ceil(max(info.shape) / _SAMPLE_PX)))
            out_shape = (-(-info.shape[0] // step), -(-info.shape[1] // step))
            sample = read_window(info.path, (0, info.shape[0]), (0, info.shape[1]), bands=bands,
                                 what="ortho", out_shape=out_shape)
            # the stretch of the data, not of its nodata value (-9999, 65535) or NaN
            valid = data_pixels(sample, info.nodata)
            if info.masked:
                mask = read_window_mask(info.path, (0, info.shape[0]), (0, info.shape[1]),
                                        what="ortho", out_shape=out_shape)
                valid = mask if valid is None else valid & mask
            stretch = stretch_of(to_gray(sample), valid)
        return cls(info.path, info.shape, info.transform, info.crs.to_wkt(), info.block, bands,
                   stretch, info.nodata, info.masked)

    @property
    def gsd(self) -> float:
        a, b, _, d, e, _ = tuple(self.transform)[:6]
        return float(np.sqrt(abs(a * e - b * d)))

    @property
    def crs(self) -> CRS:
        return CRS.from_wkt(self.crs_wkt)

    @property
    def gsd_m(self) -> float:
        """Metres per pixel on the ground (:attr:`gsd` is in the CRS's units: degrees for a
        lon/lat ortho, feet for a State Plane one); the rules in metres use this."""
        return ground_pixel_m(self.transform, self.crs, self.shape)

    def read(self, r0: int, r1: int, c0: int, c1: int, *, with_bands: bool = False):
        """uint8 grey pixels of rows ``[r0, r1)`` and columns ``[c0, c1)``.

        ``with_bands``: also the valid mask (False on nodata and where the
        alpha or mask band says no data; None without either) and the RGB
        (h, w, 3) (None for a grey ortho).
        """
        data = read_window(self.path, (r0, r1), (c0, c1), bands=self.bands, what="ortho")
        grey = np.ascontiguousarray(to_gray_u8(to_gray(data), self.stretch))
        if not with_bands:
            return grey
        valid = data_pixels(data, self.nodata)
        if self.masked:
            mask = read_window_mask(self.path, (r0, r1), (c0, c1), what="ortho")
            valid = mask if valid is None else valid & mask
        colour = np.moveaxis(data, 0, -1) if self.bands == 3 else None
        return grey, valid, colour
