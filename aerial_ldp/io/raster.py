"""The one raster reader: orthophotos, DEMs and frames (any file GDAL reads, through rasterio).

Every failure names the file: a missing, corrupt or truncated raster raises
:class:`~aerial_ldp.errors.DataFileError`; a raster that is readable but
unusable (no CRS where one is needed, a frame whose size does not match the
camera) raises :class:`~aerial_ldp.errors.InputError`.

References
----------
Fischler & Bolles (1981), Sec. IV.E (the landmark database and the frame).
"""

from __future__ import annotations

import contextlib
import os
import re
import warnings
from dataclasses import dataclass
from typing import Iterator

import numpy as np
import rasterio
from affine import Affine
from pyproj import CRS
from rasterio.errors import NotGeoreferencedWarning, RasterioError

from aerial_ldp.camera import Camera
from aerial_ldp.errors import DataFileError, InputError
from aerial_ldp.io.raster_pixels import (data_pixels, has_mask, is_paletted, nodata_of,
                                       read_pixels)

__all__ = ["Raster", "RasterBands", "RasterInfo", "RasterWindows", "data_pixels", "open_windows",
           "read_bands", "read_raster", "read_frame",
           "read_frame_bands", "read_preview", "read_info", "read_window", "read_window_mask",
           "to_gray"]


@dataclass(frozen=True)
class Raster:
    """One band of a georeferenced raster.

    Parameters
    ----------
    data : (H, W) array
        Band values (grey level for an ortho, height for a DEM).
    transform : affine.Affine
        Maps continuous pixel coordinates (col, row), corner origin, to CRS x, y.
    crs : pyproj.CRS or None
        The raster's coordinate reference system.
    path : str
        Where it was read from (for error messages).
    nodata : float or None
        The band's nodata value.
    mask : (H, W) bool array or None
        True where the file's alpha band or mask band says there is data
        (None: the file has neither; nodata is then the only mark).
    """

    data: np.ndarray
    transform: Affine
    crs: CRS | None
    path: str = "<memory>"
    nodata: float | None = None
    mask: np.ndarray | None = None

    def valid(self) -> np.ndarray | None:
        """(H, W) bool: neither nodata (nor NaN) nor masked out; None when nothing marks
        a pixel so (:func:`data_pixels`, :attr:`mask`)."""
        valid = data_pixels(self.data, self.nodata)
        if self.mask is not None:
            valid = self.mask if valid is None else valid & self.mask
        return valid

    def valid_window(self, rows: tuple[int, int], cols: tuple[int, int]) -> np.ndarray | None:
        """The :attr:`mask` over rows ``[r0, r1)`` and columns ``[c0, c1)`` (clipped), as
        :meth:`RasterWindows.valid_window`; None without a mask."""
        if self.mask is None:
            return None
        r0, c0 = max(int(rows[0]), 0), max(int(cols[0]), 0)
        return self.mask[r0:max(int(rows[1]), r0), c0:max(int(cols[1]), c0)]

    @property
    def gsd(self) -> float:
        """Mean ground sample distance (CRS units per pixel)."""
        a, b, _, d, e, _ = tuple(self.transform)[:6]
        return float(np.sqrt(abs(a * e - b * d)))

    def pixel_from_xy(self, x, y) -> tuple[np.ndarray, np.ndarray]:
        """Continuous (col, row), corner origin, of CRS coordinates."""
        inv = ~self.transform
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        return inv.a * x + inv.b * y + inv.c, inv.d * x + inv.e * y + inv.f

    @property
    def shape(self) -> tuple[int, int]:
        return self.data.shape

    def window(self, rows: tuple[int, int], cols: tuple[int, int]) -> np.ndarray:
        """The band's rows ``[r0, r1)`` and columns ``[c0, c1)`` (a view); as :class:`RasterWindows`."""
        return self.data[rows[0]:rows[1], cols[0]:cols[1]]

    def bounds(self) -> tuple[float, float, float, float]:
        """(xmin, ymin, xmax, ymax) in CRS units."""
        h, w = self.data.shape
        cols = np.array([0, w, 0, w], dtype=float)
        rows = np.array([0, 0, h, h], dtype=float)
        t = self.transform
        xs = t.a * cols + t.b * rows + t.c
        ys = t.d * cols + t.e * rows + t.f
        return float(xs.min()), float(ys.min()), float(xs.max()), float(ys.max())


def to_gray(image: np.ndarray) -> np.ndarray:
    """(H, W) grey image from (H, W), (H, W, C) or rasterio's (C, H, W) bands."""
    arr = np.asarray(image)
    if arr.ndim == 2:
        return arr
    if arr.ndim != 3:
        raise InputError(f"`image` must be 2-D or 3-D, got shape {arr.shape}")
    bands_first = arr.shape[0] <= 4 and arr.shape[2] > 4
    if not bands_first:
        arr = np.moveaxis(arr, 2, 0)
    if arr.shape[0] < 3:
        return arr[0]  # grey (+ alpha)
    rgb = arr[:3].astype(np.float32)
    gray = 0.299 * rgb[0] + 0.587 * rgb[1] + 0.114 * rgb[2]
    return gray.astype(arr.dtype) if arr.dtype == np.uint8 else gray


def _unreadable(what: str, path, error: Exception) -> DataFileError:
    """The one line for a file GDAL cannot read, with GDAL's own first reason.

    rasterio reports a failed read as "Read failed. See previous exception for
    details."; the exception it means (e.g. libtiff's "Read error at row 1024 ...;
    got 11114 bytes, expected 17529" of a truncated file) is at the end of the
    chain, and is what a user can act on.
    """
    reason, cause, seen = str(error), error.__cause__ or error.__context__, set()
    while cause is not None and id(cause) not in seen:
        seen.add(id(cause))
        if str(cause):
            reason = str(cause)
        cause = cause.__cause__ or cause.__context__
    hint = " (truncated?)" if re.search(r"read error|got \d+ bytes|truncat|premature", reason,
                                        re.IGNORECASE) else ""
    return DataFileError(f"{what} file {path!r} is corrupt or unreadable{hint}: {reason}")


@contextlib.contextmanager
def _opened(path: str, what: str):
    """``rasterio.open(path)``; a missing, corrupt or truncated file (also when a
    read inside the block fails) raises :class:`DataFileError` naming it."""
    if not os.path.exists(path):
        raise DataFileError(f"{what} file {path!r} does not exist")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", NotGeoreferencedWarning)
            with rasterio.open(path) as ds:
                yield ds
    except (RasterioError, OSError, ValueError) as error:
        raise _unreadable(what, path, error) from error


@dataclass(frozen=True)
class RasterBands:
    """Every band of a raster as read, before any conversion.

    Parameters
    ----------
    bands : (C, H, W) array
        The file's bands in its own dtype.
    transform : affine.Affine
        Continuous pixel (col, row), corner origin -> CRS x, y.
    crs : pyproj.CRS or None
    nodata : float or None
    path : str
    mask : (H, W) bool array or None
        The file's dataset mask where it has an alpha band or a mask band
        (True: data), else None.
    """

    bands: np.ndarray
    transform: Affine
    crs: CRS | None
    nodata: float | None
    path: str
    mask: np.ndarray | None = None


def read_bands(path: str | os.PathLike, *, what: str = "raster", max_bands: int | None = None,
               require_crs: bool = True) -> RasterBands:
    """Read the bands of a raster with its georeferencing; every failure names the file.

    Parameters
    ----------
    path : path-like
        Any raster GDAL reads.
    what : str
        What the file is meant to be ("ortho", "DEM", "frame"), for messages.
    max_bands : int, optional
        Read only the first ``max_bands`` bands.
    require_crs : bool
        Raise :class:`InputError` when the file has no CRS.

    Raises
    ------
    DataFileError
        Missing, corrupt or truncated file.
    InputError
        No CRS although one is required.
    """
    path = os.fspath(path)
    with _opened(path, what) as ds:
        count = (3 if is_paletted(ds) else ds.count) if max_bands is None else \
            min(ds.count, max_bands)
        bands = read_pixels(ds, count, what)
        transform = ds.transform
        crs = CRS.from_user_input(ds.crs.to_wkt()) if ds.crs else None
        nodata = nodata_of(ds)
        mask = ds.dataset_mask() > 0 if has_mask(ds) else None
    if require_crs and crs is None:
        raise InputError(f"{what} file {path!r} has no CRS; georeference it first")
    return RasterBands(bands, transform, crs, nodata, path, mask)


def read_raster(path: str | os.PathLike, *, what: str = "raster",
                require_crs: bool = True) -> Raster:
    """Read a raster's first band (grey for RGB) with its georeferencing.

    Parameters, errors: as :func:`read_bands` (any file GDAL reads; GeoTIFF for
    orthos and DEMs).
    """
    r = read_bands(path, what=what, require_crs=require_crs)
    bands = r.bands if len(r.bands) >= 3 else r.bands[0]
    return Raster(to_gray(bands), r.transform, r.crs, r.path, r.nodata, r.mask)


def _tiff_orientation(path: str) -> int:
    import tifffile

    try:
        with tifffile.TiffFile(path) as tif:
            tag = tif.pages[0].tags.get(274)  # baseline TIFF Orientation
    except (tifffile.TiffFileError, OSError, IndexError) as error:
        raise _unreadable("frame", path, error) from error
    return 1 if tag is None else int(tag.value)


def read_frame_bands(path: str | os.PathLike, camera: Camera | None = None) -> np.ndarray:
    """(H, W) or (H, W, C) frame as the camera stored it (RGB and 16-bit kept).

    What the outputs (the GCP GeoTIFF, the ortho) carry; :func:`read_frame`
    makes the grey image the matcher correlates. A frame whose EXIF / TIFF
    ``Orientation`` is not 1 (it would be displayed rotated or mirrored) is
    refused: the camera calibration is in the sensor's own orientation, and
    guessing which one a calibration meant would silently turn the pixels.

    Raises
    ------
    DataFileError
        Missing, corrupt or truncated file.
    InputError
        The frame's size differs from ``camera.width x camera.height``, or its
        orientation is not 1.
    """
    path = os.fspath(path)
    with _opened(path, "frame") as ds:
        bands = read_pixels(ds, ds.count, "frame")
        orientation = ds.tags().get("EXIF_Orientation", "1")  # GDAL's JPEG driver
        driver = ds.driver
    orientation = int(orientation) if str(orientation).strip().isdigit() else 1
    if driver == "GTiff":
        orientation = _tiff_orientation(path)
    if orientation != 1:
        raise InputError(f"frame file {path!r} has EXIF Orientation {orientation} (shown rotated "
                         "or mirrored): store the frame as the sensor recorded it (Orientation 1)")
    image = bands[0] if bands.shape[0] == 1 else np.moveaxis(bands, 0, -1)
    if camera is not None and image.shape[:2] != (camera.height, camera.width):
        raise InputError(
            f"frame file {path!r} is {image.shape[1]} x {image.shape[0]} px "
            f"but the camera is {camera.width} x {camera.height} px"
        )
    return image


def read_frame(path: str | os.PathLike, camera: Camera | None = None) -> np.ndarray:
    """(H, W) grey frame read from an image file, checked against the camera.

    Raises
    ------
    DataFileError
        Missing, corrupt or truncated file.
    InputError
        The frame's size differs from ``camera.width x camera.height``, or
        its EXIF orientation is not 1 (see :func:`read_frame_bands`).
    """
    return to_gray(read_frame_bands(path, camera))


def read_preview(path: str | os.PathLike, *, max_px: int = 400, what: str = "raster"
                 ) -> tuple[np.ndarray, np.ndarray, tuple[float, float, float, float]]:
    """Band 1 decimated to about ``max_px`` on its longer side, for a figure.

    Returns
    -------
    band : (h, w) array
        Block averages of band 1 (GDAL's average resampling).
    valid : (h, w) bool array
        False where the file's mask says no data.
    bounds : (left, bottom, right, top)
        In the raster's CRS.

    Raises
    ------
    DataFileError
        Missing, corrupt or truncated file.
    """
    from rasterio.enums import Resampling

    with _opened(os.fspath(path), what) as src:
        f = max(1, int(max(src.width, src.height) / max_px))
        shape = (max(1, src.height // f), max(1, src.width // f))
        band = src.read(1, out_shape=shape, resampling=Resampling.average)
        valid = src.read_masks(1, out_shape=shape) > 0
        b = src.bounds
    return band, valid, (b.left, b.bottom, b.right, b.top)


@dataclass(frozen=True)
class RasterInfo:
    """A raster's header, without its pixels (for windowed reads of large files).

    Parameters
    ----------
    path : str
    shape : (H, W)
    count : int
        Bands, as read (a paletted band is read as its colour table's RGB: 3).
    dtype : str
    transform : affine.Affine
    crs : pyproj.CRS or None
    nodata : float or None
    block : (rows, cols)
        The file's block (tile or strip) shape of band 1.
    masked : bool
        The file has a mask beyond its nodata value: an alpha band (an
        OpenDroneMap orthophoto's RGBA) or a mask band (GDAL's ``.msk`` or
        internal mask); :func:`read_window_mask` reads it.
    """

    path: str
    shape: tuple[int, int]
    count: int
    dtype: str
    transform: Affine
    crs: CRS | None
    nodata: float | None
    block: tuple[int, int]
    masked: bool = False


def read_info(path: str | os.PathLike, *, what: str = "raster", require_crs: bool = True) -> RasterInfo:
    """The header of a raster (errors as :func:`read_bands`)."""
    path = os.fspath(path)
    with _opened(path, what) as ds:
        count = 3 if is_paletted(ds) else ds.count  # as read: a palette expanded to RGB
        info = RasterInfo(path, (ds.height, ds.width), count,
                          "uint8" if is_paletted(ds) else ds.dtypes[0], ds.transform,
                          CRS.from_user_input(ds.crs.to_wkt()) if ds.crs else None, nodata_of(ds),
                          tuple(int(v) for v in ds.block_shapes[0]), has_mask(ds))
    if require_crs and info.crs is None:
        raise InputError(f"{what} file {path!r} has no CRS; georeference it first")
    return info


def read_window(path: str | os.PathLike, rows: tuple[int, int], cols: tuple[int, int], *,
                bands: int = 1, what: str = "raster",
                out_shape: tuple[int, int] | None = None) -> np.ndarray:
    """(bands, h, w) pixels of rows ``[r0, r1)`` and columns ``[c0, c1)`` of the first bands.

    Only the file's blocks under the window are decoded. ``out_shape``
    decimates (GDAL's nearest resampling, from overviews when the file has
    them). Errors as :func:`read_bands`.
    """
    from rasterio.windows import Window

    window = Window(cols[0], rows[0], cols[1] - cols[0], rows[1] - rows[0])
    # a decimated read of a large file walks all its blocks: GDAL would keep them in
    # its block cache (5 % of the RAM by default) until the file is closed
    cache = {} if out_shape is None else {"GDAL_CACHEMAX": 64}
    with rasterio.Env(**cache), _opened(os.fspath(path), what) as ds:
        shape = None if out_shape is None else (bands, *out_shape)
        return read_pixels(ds, bands, what, window=window, out_shape=shape)


def read_window_mask(path: str | os.PathLike, rows: tuple[int, int], cols: tuple[int, int], *,
                     what: str = "raster", out_shape: tuple[int, int] | None = None) -> np.ndarray:
    """(h, w) bool: True where the file's dataset mask (alpha band, mask band or nodata,
    as GDAL combines them) says there is data, over rows ``[r0, r1)`` and columns
    ``[c0, c1)`` (``out_shape``: decimated, as :func:`read_window`). Errors as
    :func:`read_bands`."""
    from rasterio.windows import Window

    window = Window(cols[0], rows[0], cols[1] - cols[0], rows[1] - rows[0])
    with _opened(os.fspath(path), what) as ds:
        return ds.dataset_mask(window=window, out_shape=out_shape) > 0


class RasterWindows:
    """An open raster read window by window, as :func:`read_raster` would see it.

    ``window(rows, cols)`` is the same slice of :func:`read_raster`'s band
    (grey for RGB) without reading the rest of the file: only the blocks
    under the window are decoded, so memory stays bounded by the window
    for an ortho of any size. Open it with :func:`open_windows`.

    Attributes
    ----------
    path : str
    shape : (H, W)
    transform : affine.Affine
    crs : pyproj.CRS or None
    nodata : float or None
    masked : bool
        The file has an alpha band or a mask band (:meth:`valid_window`).
    pixels_read : int
        Pixels (per band) read so far.
    """

    def __init__(self, ds, path: str, what: str) -> None:
        self._ds, self.path, self._what = ds, path, what
        self.shape = (ds.height, ds.width)
        self.transform = ds.transform
        self.crs = CRS.from_user_input(ds.crs.to_wkt()) if ds.crs else None
        self.nodata = nodata_of(ds)
        self.masked = has_mask(ds)
        self.pixels_read = 0

    def valid_window(self, rows: tuple[int, int], cols: tuple[int, int]) -> np.ndarray | None:
        """(h, w) bool of the window (clipped as :meth:`window`): True where the alpha or
        mask band says there is data; None for a file with neither (nodata marks it)."""
        from rasterio.windows import Window

        if not self.masked:
            return None
        r0, r1 = max(int(rows[0]), 0), min(int(rows[1]), self.shape[0])
        c0, c1 = max(int(cols[0]), 0), min(int(cols[1]), self.shape[1])
        return self._ds.dataset_mask(
            window=Window(c0, r0, max(c1 - c0, 0), max(r1 - r0, 0))) > 0

    def window(self, rows: tuple[int, int], cols: tuple[int, int]) -> np.ndarray:
        """(h, w) grey pixels of rows ``[r0, r1)`` and columns ``[c0, c1)``."""
        from rasterio.windows import Window

        r0, r1 = max(int(rows[0]), 0), min(int(rows[1]), self.shape[0])
        c0, c1 = max(int(cols[0]), 0), min(int(cols[1]), self.shape[1])
        try:
            bands = read_pixels(self._ds, self._ds.count, self._what,
                          window=Window(c0, r0, max(c1 - c0, 0), max(r1 - r0, 0)))
        except (RasterioError, OSError, ValueError) as error:
            raise _unreadable(self._what, self.path, error) from error
        self.pixels_read += bands.shape[1] * bands.shape[2]
        # the same conversion as read_raster's, pixel by pixel
        return to_gray(bands if len(bands) >= 3 else bands[0])


@contextlib.contextmanager
def open_windows(path: str | os.PathLike, *, what: str = "raster",
                 require_crs: bool = True) -> Iterator[RasterWindows]:
    """Open ``path`` for window reads (:class:`RasterWindows`); errors as :func:`read_bands`."""
    path = os.fspath(path)
    if not os.path.exists(path):
        raise DataFileError(f"{what} file {path!r} does not exist")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", NotGeoreferencedWarning)
            ds = rasterio.open(path)
    except (RasterioError, OSError, ValueError) as error:
        raise _unreadable(what, path, error) from error
    # the caller's own errors in the block pass as they are (not "unreadable")
    with ds:
        windows = RasterWindows(ds, path, what)
        if require_crs and windows.crs is None:
            raise InputError(f"{what} file {path!r} has no CRS; georeference it first")
        yield windows
