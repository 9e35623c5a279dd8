"""GeoTIFF writers: the raw frame with GCPs, and the orthorectified frame.

Both go through :func:`aerial_ldp.io.atomic.atomic_path`, so a kill never
leaves a truncated GeoTIFF under the final name. Compression is an option
(``compress``: ``zstd`` (level 1, the default), ``deflate``, ``lzw`` or
``none``): on 2000 px frames' orthos ZSTD level 1 encoded 3-6 x faster than
deflate for 8-25 % more bytes (docs/georef.md). The GCP GeoTIFF of a plain
TIFF frame is a copy of the frame file with the GCPs added (no re-encoding).
The ortho is written block by block (:func:`write_ortho_blocks`) and, by
default, as a Cloud-Optimized GeoTIFF: GDAL's COG driver, 512 px tiles,
internal overviews (masked 2 x 2 means, made from the blocks as they pass)
and mask -- the layout map servers and ``/vsicurl/`` readers fetch by ranges. A full disk is one
:class:`~aerial_ldp.errors.DiskFullError` naming the file. libtiff prints its
own lines for a failed write (``_tiffWriteProc: No space left on device.``)
straight to the process's stderr, past GDAL's error handler: the writers
hold them back and let them through only if the write succeeds.

References
----------
Fischler & Bolles (1981), Sec. IV.A (the consensus set is the set of
verified control points written as GCPs).
"""

from __future__ import annotations

import contextlib
import functools
import logging
import os
import shutil
import tempfile
import threading
import uuid
import warnings
from pathlib import Path
from typing import Iterable

import cv2
import numpy as np
import rasterio
import rasterio.errors
import rasterio.shutil
from affine import Affine

from aerial_ldp.errors import InputError

from aerial_ldp.geo.ortho import Ortho
from aerial_ldp.io.atomic import atomic_path

__all__ = ["write_frame_gcps", "write_ortho", "write_ortho_blocks", "COMPRESSIONS"]

log = logging.getLogger("aerial_ldp.io")


@contextlib.contextmanager
def _native_stderr_held():
    """Hold back what C libraries write to file descriptor 2 inside the block.

    Replayed on a clean exit; on an exception only logged (debug), the
    exception saying what failed. Only in the main thread (a file
    descriptor is process-wide); elsewhere a no-op.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    with tempfile.TemporaryFile() as held:
        saved = os.dup(2)
        os.dup2(held.fileno(), 2)
        try:
            yield
        except BaseException:
            os.dup2(saved, 2)
            held.seek(0)
            log.debug("native library output of a failed write: %s",
                      held.read().decode(errors="replace").strip())
            raise
        else:
            os.dup2(saved, 2)
            held.seek(0)
            data = held.read()
            if data:
                os.write(2, data)
        finally:
            os.dup2(saved, 2)
            os.close(saved)


_PROFILE = {"driver": "GTiff", "tiled": True, "blockxsize": 256, "blockysize": 256}
COMPRESSIONS = ("zstd", "deflate", "lzw", "none")
_BLOCK = 512


def _compression(compress: str) -> dict:
    """GTiff creation options of one of :data:`COMPRESSIONS`."""
    if compress not in COMPRESSIONS:
        raise InputError(f"`compress` must be one of {', '.join(COMPRESSIONS)}, got {compress!r}")
    if compress == "none":
        return {}
    if compress == "zstd":
        return {"compress": "zstd", "zstd_level": 1}
    return {"compress": compress}


def _threads(threads) -> int:
    if not (isinstance(threads, int) and threads >= 1):
        raise InputError(f"`threads` must be a positive integer, got {threads!r}")
    return threads


def _bands(image: np.ndarray) -> np.ndarray:
    img = np.asarray(image)
    return img[None] if img.ndim == 2 else np.moveaxis(img, -1, 0)


def write_frame_gcps(path, image: np.ndarray, gcps, crs, *, compress: str = "zstd",
                     source=None, threads: int = 1) -> Path:
    """Write ``image`` (H, W[, C]) with ``gcps`` (rasterio GroundControlPoint) in ``crs``.

    The raster has no geotransform: GIS tools warp it through the GCPs
    (``gdalwarp -tps`` or a polynomial fit). GeoTIFF tie points carry no ids;
    they are stored in the order of the result JSON's ``consensus_ids``.

    ``source``: the frame file ``image`` was read from. When it is a TIFF
    without georeferencing (no geotransform, GCPs or RPCs) and holds exactly
    ``image``'s bands, the product is a byte-for-byte copy of it with the GCPs
    added to its tags: the same pixels without decoding or re-encoding them,
    in the frame's own compression and layout (``compress`` is then not
    used). Otherwise ``image`` is encoded with ``compress`` (256 px tiles)
    on ``threads`` GDAL threads.
    """
    path = Path(path)
    gcp_crs = rasterio.crs.CRS.from_user_input(_wkt(crs))
    copy = source is not None and _plain_tiff_of(source, image)
    with atomic_path(path) as tmp, warnings.catch_warnings(), _native_stderr_held():
        # the raster is placed by its GCPs, not by a geotransform: expected
        warnings.simplefilter("ignore", rasterio.errors.NotGeoreferencedWarning)
        if copy:
            shutil.copyfile(source, tmp)
            with rasterio.open(tmp, "r+") as dst:
                dst.gcps = (list(gcps), gcp_crs)
            return path
        bands = _bands(image)
        profile = dict(_PROFILE, count=bands.shape[0], height=bands.shape[1],
                       width=bands.shape[2], dtype=bands.dtype, num_threads=_threads(threads),
                       **_compression(compress))
        if min(bands.shape[1:]) < 256:
            profile.update(tiled=False)
            profile.pop("blockxsize"), profile.pop("blockysize")
        with rasterio.open(tmp, "w", **profile) as dst:
            dst.write(bands)
            dst.gcps = (list(gcps), gcp_crs)
    return path


def _plain_tiff_of(source, image: np.ndarray) -> bool:
    """``source`` is a TIFF without georeferencing holding ``image``'s bands (so a copy is it)."""
    img = np.asarray(image)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", rasterio.errors.NotGeoreferencedWarning)
            with rasterio.open(source) as src:
                return (src.driver == "GTiff" and src.crs is None and not src.gcps[0]
                        and src.rpcs is None and src.transform.is_identity
                        and (src.height, src.width) == img.shape[:2]
                        and src.count == (img.shape[2] if img.ndim == 3 else 1)
                        and all(np.dtype(d) == img.dtype for d in src.dtypes))
    except rasterio.errors.RasterioIOError:
        return False


def write_ortho(path, ortho: Ortho, *, compress: str = "zstd", cog: bool = True,
                threads: int = 1) -> Path:
    """Write an :class:`Ortho` as a north-up GeoTIFF with an internal mask (see :func:`write_ortho_blocks`)."""
    image = np.asarray(ortho.image)
    rows, cols = image.shape[:2]

    def blocks():
        for r in range(0, rows, _BLOCK):
            for c in range(0, cols, _BLOCK):
                yield r, c, image[r:r + _BLOCK, c:c + _BLOCK], ortho.valid[r:r + _BLOCK, c:c + _BLOCK]

    return write_ortho_blocks(path, blocks(), transform=ortho.transform, crs=ortho.crs,
                              shape=image.shape, dtype=image.dtype, compress=compress, cog=cog,
                              threads=threads)


def write_ortho_blocks(path, blocks: Iterable, *, transform, crs, shape: tuple, dtype,
                       compress: str = "zstd", cog: bool = True, threads: int = 1) -> Path:
    """Write an ortho given block by block, as a (Cloud-Optimized) GeoTIFF with a mask.

    Parameters
    ----------
    path : path-like
    blocks : iterable of (row0, col0, image (h, w[, C]), valid (h, w))
        Covering the grid in 512-cell blocks, e.g.
        :func:`aerial_ldp.geo.ortho.ortho_blocks`.
    transform : affine.Affine
    crs : CRS-like
    shape : (rows, cols[, bands])
    dtype : numpy dtype
    compress : one of :data:`COMPRESSIONS`
    cog : bool
        Cloud-Optimized GeoTIFF (COG driver: 512 px tiles, overviews); else a
        tiled GeoTIFF without overviews.
    threads : int
        GDAL's compression threads (``NUM_THREADS``); 1 keeps a worker on
        its one core.

    For a COG the overviews (mean of the valid cells of each 2 x 2 block of
    the level below, GDAL's ``average`` with a mask) are made from the blocks
    as they pass; the blocks are kept in memory (up to
    :data:`IN_MEMORY_BYTES`; a larger ortho goes to an uncompressed temporary
    GeoTIFF beside ``path``), and GDAL's COG driver reads them in place (a
    MEM dataset behind a VRT that lists the overviews) and compresses them
    and the overviews into the COG in one pass. Memory: the ortho up to :data:`IN_MEMORY_BYTES`,
    else a block, plus the overviews (a third of the ortho's bytes).
    """
    path = Path(path)
    rows, cols = int(shape[0]), int(shape[1])
    count = int(shape[2]) if len(shape) > 2 else 1
    codec = _compression(compress)
    threads = _threads(threads)
    profile = dict(driver="GTiff", count=count, height=rows, width=cols, dtype=np.dtype(dtype),
                   transform=transform, crs=rasterio.crs.CRS.from_user_input(_wkt(crs)))
    tiled = dict(tiled=True, blockxsize=_BLOCK, blockysize=_BLOCK) if min(rows, cols) >= _BLOCK \
        else {}
    with rasterio.Env(GDAL_TIFF_INTERNAL_MASK=True, GDAL_NUM_THREADS=threads), \
            atomic_path(path) as tmp, _native_stderr_held():
        if not cog:
            _write_blocks(tmp, dict(profile, **tiled, **codec, num_threads=threads), blocks)
            return path
        pyramid = _Pyramid(rows, cols, count, np.dtype(dtype))
        raw, temporary = None, []
        try:
            if rows * cols * count * np.dtype(dtype).itemsize <= IN_MEMORY_BYTES:
                # the blocks stay in memory; GDAL reads them in place
                levels = [_assemble(pyramid.passing(blocks), rows, cols, count, dtype)]
            else:
                fd, raw = tempfile.mkstemp(prefix=f".{path.name}.raw.", suffix=".tif.part",
                                           dir=path.parent)
                os.close(fd)
                _write_blocks(raw, dict(profile, **tiled), pyramid.passing(blocks))
                levels = [raw]
            # the overviews (small) as in-memory GeoTIFFs with their masks: GDAL's COG driver
            # writes the mask's overviews only from such sources, not from MEM datasets
            for k, (image, valid) in enumerate(pyramid.levels(), start=1):
                name = f"/vsimem/aerial_ldp_{uuid.uuid4().hex}_{k}.tif"
                _write_blocks(name, dict(profile, height=valid.shape[0], width=valid.shape[1],
                                         transform=transform @ Affine.scale(2 ** k)),
                              [(0, 0, image, valid)])
                temporary.append(name)
            levels += temporary
            # the COG driver compresses with LZW unless told otherwise
            cog_options = {"compress": codec.get("compress", "none")}
            if "zstd_level" in codec:
                cog_options["level"] = codec["zstd_level"]
            with rasterio.Env(GDAL_MEM_ENABLE_OPEN=True):
                rasterio.shutil.copy(_vrt_with_overviews(levels, profile), tmp, driver="COG",
                                     blocksize=_BLOCK, overviews="FORCE_USE_EXISTING",
                                     num_threads=threads, **cog_options)
        finally:
            for name in temporary:
                rasterio.shutil.delete(name)
            if raw is not None:
                os.unlink(raw)
    return path


IN_MEMORY_BYTES = 512 * 2 ** 20  # the uncompressed COG source of a larger ortho goes to disk


class _Pyramid:
    """The overviews of an ortho, made from its 512-cell blocks as they are written.

    Level k (1, 2, ...) halves level k - 1 (its size rounded up) while its
    longer side stays >= 256 cells, as GDAL's ``average`` with a mask does:
    each cell is the mean of the valid cells of its 2 x 2 block (rounded to
    the nearest for integer types), valid if any of them is.
    """

    def __init__(self, rows: int, cols: int, count: int, dtype: np.dtype):
        self.sizes = []
        h, w = rows, cols
        while max(rows, cols) // 2 ** (len(self.sizes) + 1) >= _BLOCK // 2:
            h, w = -(-h // 2), -(-w // 2)
            self.sizes.append((h, w))
        if self.sizes:
            h, w = self.sizes[0]
            self.first = np.zeros((h, w, count) if count > 1 else (h, w), dtype)
            self.first_valid = np.zeros((h, w), bool)

    def passing(self, blocks: Iterable):
        """Yield ``blocks`` unchanged, adding each to the first overview."""
        for r0, c0, image, valid in blocks:
            if self.sizes:
                if r0 % 2 or c0 % 2:
                    raise InputError(f"ortho block at ({r0}, {c0}): blocks must start at even "
                                     "rows and columns")
                half, ok = _halve(np.asarray(image).reshape(*valid.shape, *self.first.shape[2:]),
                                  valid)
                rows = slice(r0 // 2, r0 // 2 + ok.shape[0])
                cols = slice(c0 // 2, c0 // 2 + ok.shape[1])
                self.first[rows, cols] = half
                self.first_valid[rows, cols] = ok
            yield r0, c0, image, valid

    def levels(self):
        """Yield each overview as ``(image (h, w[, C]), valid (h, w))``, largest first."""
        if not self.sizes:
            return
        image, valid = self.first, self.first_valid
        for k in range(len(self.sizes)):
            if k:
                image, valid = _halve(image, valid)
            yield image, valid


_AREA_TYPES = {np.dtype(t) for t in (np.uint8, np.uint16, np.float32, np.float64)}


def _halve(image: np.ndarray, valid: np.ndarray):
    """Mean of the valid cells of each 2 x 2 block of ``image`` (h, w[, C]): (image', valid').

    Where all four cells are valid, ``cv2.resize`` with ``INTER_AREA`` (for
    8- and 16-bit data it rounds the mean to the nearest, halves up); the
    blocks at the mask's edge are averaged over their valid cells only.
    """
    dtype = image.dtype
    work = image if dtype in _AREA_TYPES else image.astype(np.float64)
    m = valid.astype(np.uint8) * np.uint8(64)  # INTER_AREA's mean of it: 16 x the valid count
    h, w = valid.shape
    if h % 2 or w % 2:
        work = cv2.copyMakeBorder(work, 0, h % 2, 0, w % 2, cv2.BORDER_CONSTANT, value=0)
        m = cv2.copyMakeBorder(m, 0, h % 2, 0, w % 2, cv2.BORDER_CONSTANT, value=0)
    if work.ndim == 3 and work.shape[2] == 1:
        work = work[..., 0]
    size = (work.shape[1] // 2, work.shape[0] // 2)
    mean = cv2.resize(work, size, interpolation=cv2.INTER_AREA).reshape(
        size[1], size[0], *image.shape[2:])
    if work.dtype != dtype:
        mean = np.floor(mean + 0.5) if np.issubdtype(dtype, np.integer) else mean
    out = mean.astype(dtype, copy=False)
    n = cv2.resize(m, size, interpolation=cv2.INTER_AREA)
    i, j = np.nonzero((n > 0) & (n < 64))
    if i.size:
        total, count = 0.0, 0
        for dy in (0, 1):
            for dx in (0, 1):
                ok = m[2 * i + dy, 2 * j + dx] > 0
                cells = work[2 * i + dy, 2 * j + dx].astype(np.float64)
                total = total + np.where(ok.reshape(-1, *[1] * (cells.ndim - 1)), cells, 0.0)
                count = count + ok
        part = total / count.reshape(-1, *[1] * (total.ndim - 1))
        out[i, j] = np.floor(part + 0.5) if np.issubdtype(dtype, np.integer) else part
    out[n == 0] = 0
    return out, n > 0


_GDAL_TYPES = {"uint8": "Byte", "uint16": "UInt16", "int16": "Int16", "uint32": "UInt32",
               "int32": "Int32", "float32": "Float32", "float64": "Float64"}


def _assemble(blocks: Iterable, rows: int, cols: int, count: int, dtype):
    """The whole ortho (rows, cols[, C]) and its 0/255 mask from its blocks."""
    image = np.zeros((rows, cols, count) if count > 1 else (rows, cols), dtype)
    mask = np.zeros((rows, cols), np.uint8)
    for r0, c0, block, valid in blocks:
        h, w = valid.shape
        image[r0:r0 + h, c0:c0 + w] = np.asarray(block).reshape(h, w, *image.shape[2:])
        mask[r0:r0 + h, c0:c0 + w] = valid
    mask *= 255
    return image, mask


def _mem_name(array: np.ndarray) -> str:
    """GDAL MEM dataset over a C-contiguous (h, w[, C]) ``array`` (the caller keeps it alive)."""
    h, w = array.shape[:2]
    c = array.shape[2] if array.ndim == 3 else 1
    size = array.dtype.itemsize
    return (f"MEM:::DATAPOINTER={array.ctypes.data},PIXELS={w},LINES={h},BANDS={c},"
            f"DATATYPE={_GDAL_TYPES[array.dtype.name]},PIXELOFFSET={c * size},"
            f"LINEOFFSET={w * c * size},BANDOFFSET={size}")


@functools.lru_cache(maxsize=16)
def _colour_interpretation(count: int, dtype: str) -> list[str]:
    """The colour interpretation GDAL's GeoTIFF driver gives such bands (RGB for 3 bytes)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", rasterio.errors.NotGeoreferencedWarning)
        with rasterio.MemoryFile() as probe, probe.open(
                driver="GTiff", width=1, height=1, count=count, dtype=dtype) as src:
            return [c.name.capitalize() for c in src.colorinterp]


def _vrt_with_overviews(levels: list, profile: dict) -> str:
    """VRT XML of the ortho whose overviews are ``levels[1:]``.

    Each level is ``(image, mask)`` arrays (read in place as MEM datasets)
    or the path of a GeoTIFF with an internal mask.
    """
    from xml.sax.saxutils import escape

    dtype = np.dtype(profile["dtype"]).name
    if dtype not in _GDAL_TYPES:
        raise InputError(f"ortho dtype {dtype} cannot be written as a COG")
    colors = _colour_interpretation(profile["count"], dtype)
    sources = []
    for level in levels:
        if isinstance(level, tuple):
            sources.append((_mem_name(level[0]), "{}", _mem_name(level[1]), "1"))
        else:
            sources.append((str(level), "{}", str(level), "mask,1"))

    def band(k: int, color: str | None = None) -> str:
        # k: a band number, or 0 for the mask
        def src(name, fmt):
            return f"<SourceFilename>{escape(name)}</SourceFilename><SourceBand>{fmt}</SourceBand>"

        picks = [(s[0], s[1].format(k)) if k else (s[2], s[3]) for s in sources]
        ovr = "".join(f"<Overview>{src(*p)}</Overview>" for p in picks[1:])
        interp = f"<ColorInterp>{color}</ColorInterp>" if color else ""
        return f"{interp}<SimpleSource>{src(*picks[0])}</SimpleSource>{ovr}"

    bands = "".join(f'<VRTRasterBand dataType="{_GDAL_TYPES[dtype]}" band="{b}">'
                    f"{band(b, colors[b - 1])}</VRTRasterBand>"
                    for b in range(1, profile["count"] + 1))
    mask = f'<MaskBand><VRTRasterBand dataType="Byte">{band(0)}</VRTRasterBand></MaskBand>'
    geo = ", ".join(repr(v) for v in profile["transform"].to_gdal())
    return (f'<VRTDataset rasterXSize="{profile["width"]}" rasterYSize="{profile["height"]}">'
            f"<SRS>{escape(profile['crs'].to_wkt())}</SRS><GeoTransform>{geo}</GeoTransform>"
            f"{bands}{mask}</VRTDataset>")


def _write_blocks(target, profile: dict, blocks: Iterable) -> None:
    from rasterio.windows import Window

    with rasterio.open(target, "w", **profile) as dst:
        for r0, c0, image, valid in blocks:
            win = Window(c0, r0, image.shape[1], image.shape[0])
            dst.write(_bands(image), window=win)
            dst.write_mask(valid.astype(np.uint8) * 255, window=win)


def _wkt(crs) -> str:
    from aerial_ldp.geo.crs import as_crs

    return as_crs(crs).to_wkt()
