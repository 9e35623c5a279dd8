"""An ortho on disk read by windows: :class:`OrthoSource` (what the tiled landmark
builder's tiles read, each in its own process).

References
----------
Fischler & Bolles (1981), Sec. IV.E (landmarks from reference imagery).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import cv2
import numpy as np
from affine import Affine
from pyproj import CRS

from aerial_ldp.frontend.grey_levels import stretch_of, to_gray_u8
from aerial_ldp.errors import DataFileError, InputError
from aerial_ldp.geo.crs import ground_pixel_m
from aerial_ldp.io.raster import (data_pixels, read_info, read_window, read_window_mask,
                               to_gray)

__all__ = ["OrthoSource", "refuse_untagged_collar", "untagged_collar"]

_SAMPLE_PX = 1024  # side of the decimated read that fixes a non-uint8 ortho's grey stretch
# an ortho that tags no nodata is refused when more of it than this is one extreme value
# (0, or the type's largest) in regions that touch its edge: a mosaic's collar, whose edge
# would be the strongest "corner" of every chip on it
_COLLAR_FRACTION = 0.01


def untagged_collar(sample: np.ndarray) -> tuple[float, float] | None:
    """``(value, fraction)`` of the collar a decimated read of an ortho shows, or None.

    The pixels whose every band holds 0 (or the integer type's largest value)
    and that are 8-connected to the raster's edge, as a fraction of all; the
    larger of the two if it is above 1 %. A shadow or a clipped roof at the
    edge is rarely that large; a black or white collar around a mosaic's data
    always is.

    Parameters
    ----------
    sample : (C, h, w) or (h, w) array
        The ortho's bands, decimated.
    """
    b = np.asarray(sample)
    b = b[None] if b.ndim == 2 else b
    values = [0.0]
    if np.issubdtype(b.dtype, np.integer):
        values.append(float(np.iinfo(b.dtype).max))
    best = None
    for v in values:
        run = np.all(b == v, axis=0).astype(np.uint8)
        if not run.any():
            continue
        n, labels = cv2.connectedComponents(run, connectivity=8)
        edge = np.unique(np.r_[labels[0], labels[-1], labels[:, 0], labels[:, -1]])
        edge = edge[edge > 0]
        fraction = float(np.isin(labels, edge).mean()) if len(edge) else 0.0
        if fraction > _COLLAR_FRACTION and (best is None or fraction > best[1]):
            best = (v, fraction)
    return best


def refuse_untagged_collar(sample: np.ndarray, path, option: str | None = "--ortho-nodata"
                           ) -> None:
    """Raise :class:`DataFileError` naming ``path`` and the nodata value to give (as the
    CLI's ``option``; None: as a :class:`~aerial_ldp.io.raster.Raster`'s ``nodata``) when
    a decimated read of an ortho that tags no nodata shows a collar (:func:`untagged_collar`)."""
    collar = untagged_collar(sample)
    if collar is not None:
        value, fraction = collar
        fix = (f"give {option} {value:g} (or tag the file), or {option} none if they are image"
               if option else f"set the Raster's nodata to {value:g} (or tag the file)")
        raise DataFileError(
            f"ortho `{path or '(in memory)'}` tags no nodata, but {100 * fraction:.1f} % of it "
            f"is {value:g} in regions that touch its edge (a collar of no data?), whose edges "
            f"would be taken for landmarks: {fix}")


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
    def open(cls, path, *, nodata: float | str | None = None,
             option: str = "--ortho-nodata", what: str = "ortho") -> "OrthoSource":
        """Read the ortho's header (and a decimated sample for the stretch and the collar).

        Parameters
        ----------
        path : path
        nodata : float, "none" or None
            The value meaning no data (every band at it), in place of the
            file's; ``"none"``: every pixel is data, whatever the file tags. None:
            the file's, and a file that tags none and has no mask is refused
            when a collar of 0 (or of the type's largest value) surrounds its
            data (:func:`untagged_collar`).
        option : str
            The CLI option the refusal names.
        what : str
            What the file is, in the messages of a missing or unreadable one.

        Raises
        ------
        DataFileError
            Missing or unreadable file; an untagged collar.
        InputError
            An ortho without a CRS; a ``nodata`` neither a number nor "none".
        """
        info = read_info(path, what=what)
        if isinstance(nodata, str) and nodata != "none":
            raise InputError(f"ortho nodata must be a number or 'none', got {nodata!r}")
        bands = 3 if info.count >= 3 else 1
        step = max(1, int(np.ceil(max(info.shape) / _SAMPLE_PX)))
        out_shape = (-(-info.shape[0] // step), -(-info.shape[1] // step))
        check = nodata is None and info.nodata is None and not info.masked
        if nodata is not None:
            info = replace(info, nodata=None if nodata == "none" else float(nodata))
        stretch = None
        if check or info.dtype != "uint8":
            sample = read_window(info.path, (0, info.shape[0]), (0, info.shape[1]), bands=bands,
                                 what=what, out_shape=out_shape)
        if check:
            refuse_untagged_collar(sample, info.path, option)
        if info.dtype != "uint8":  # uint8 grey levels are used as they are
            # the stretch of the data, not of its nodata value (-9999, 65535) or NaN
            valid = data_pixels(sample, info.nodata)
            if info.masked:
                mask = read_window_mask(info.path, (0, info.shape[0]), (0, info.shape[1]),
                                        what=what, out_shape=out_shape)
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
