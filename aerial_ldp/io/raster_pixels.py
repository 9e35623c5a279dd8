"""What a raster's pixels hold: its bands as read, its nodata and its mask.

One rule for every reader of :mod:`aerial_ldp.io.raster`: a paletted band is
read through its colour table (its values are indices, not grey levels), its
nodata is the index's (honoured through GDAL's mask), and a pixel is no data
where every band holds the nodata value or, in a float raster, any band is
not finite (:func:`data_pixels`).

References
----------
Fischler & Bolles (1981), Sec. IV.E: the landmarks are cut from the reference
image's data, never from its fill.
"""

from __future__ import annotations

import numpy as np

from aerial_ldp.errors import DataFileError

__all__ = ["data_pixels", "has_mask", "is_paletted", "nodata_of", "read_pixels"]


def has_mask(ds) -> bool:
    """The open dataset has an alpha band or a mask band (beyond a nodata value)."""
    from rasterio.enums import MaskFlags

    flags = set(ds.mask_flag_enums[0]) if ds.count else set()
    # a paletted file's nodata is a colour index: its mask (GDAL's, from the index) says
    # where there is no data, its expanded RGB cannot
    return bool(flags & {MaskFlags.alpha, MaskFlags.per_dataset}) or (
        is_paletted(ds) and ds.nodata is not None)


def nodata_of(ds):
    """The band's nodata value as the pixels are read (None for a paletted file: its nodata
    is an index, honoured through :func:`has_mask`'s mask)."""
    return None if is_paletted(ds) else ds.nodata


def is_paletted(ds) -> bool:
    """Band 1 holds indices into a colour table (a paletted GeoTIFF, PNG or GIF)."""
    from rasterio.enums import ColorInterp

    return ds.count == 1 and ds.colorinterp[0] == ColorInterp.palette


def read_pixels(ds, count: int, what: str, **kw) -> np.ndarray:
    """(count, h, w) of bands 1..count; a paletted band expanded through its colour table
    to RGB (its indices are no grey levels): always 3 bands, whatever ``count``. A DEM's
    palette is refused: colour indices are no heights. The table's alpha is not read."""
    if not is_paletted(ds):
        return ds.read(list(range(1, count + 1)), **kw)
    if what == "DEM":
        raise DataFileError(f"DEM file {ds.name!r} is paletted: its values are colour indices, "
                            "not heights")
    table = ds.colormap(1)
    lut = np.zeros((256 if ds.dtypes[0] == "uint8" else 65536, 3), np.uint8)
    for index, rgba in table.items():
        if index < len(lut):
            lut[index] = rgba[:3]
    if kw.get("out_shape") is not None:  # (bands, h, w) for the bands asked, (h, w) here
        kw = {**kw, "out_shape": tuple(kw["out_shape"])[-2:]}
    return np.moveaxis(lut[ds.read(1, **kw)], -1, 0)


def data_pixels(bands: np.ndarray, nodata: float | None) -> np.ndarray | None:
    """(H, W) bool: True where a pixel is data by its values: not every band at
    ``nodata`` (a NaN nodata is any NaN) and, in float rasters, every band finite. None
    when nothing marks a pixel so (no nodata, integer values).

    ``bands``: (H, W) or (C, H, W).
    """
    b = np.asarray(bands)
    b = b[None] if b.ndim == 2 else b
    floating = np.issubdtype(b.dtype, np.floating)
    if nodata is None and not floating:
        return None
    valid = np.all(np.isfinite(b), axis=0) if floating else np.ones(b.shape[1:], bool)
    if nodata is not None and not np.isnan(nodata):
        # no data where every band holds it, as GDAL's dataset mask (a dark red pixel of
        # an RGB ortho with nodata 0 is data)
        valid &= np.any(b != nodata, axis=0)
    return valid
