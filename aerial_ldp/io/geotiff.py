"""GeoTIFF writers: the raw frame with GCPs, and the orthorectified frame.

Both go through :func:`aerial_ldp.io.atomic.atomic_path`, so a kill never
leaves a truncated GeoTIFF under the final name. Compression is an option
(``compress``: ``zstd`` (level 1, the default), ``deflate``, ``lzw`` or
``none``): on 2000 px frames' orthos ZSTD level 1 encoded 3-6 x faster than
deflate for 8-25 % more bytes (docs/georef.md). The ortho is written block by
block (:func:`write_ortho_blocks`, memory bounded by a block whatever its size)
and, by default, as a Cloud-Optimized GeoTIFF: GDAL's COG driver, 512 px
tiles, internal overviews (average) and mask -- the layout map servers and
``/vsicurl/`` readers fetch by ranges. A full disk is one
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
import logging
import os
import shutil
import tempfile
import threading
import warnings
from pathlib import Path
from typing import Iterable

import numpy as np
import rasterio
import rasterio.errors
import rasterio.shutil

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


def _bands(image: np.ndarray) -> np.ndarray:
    img = np.asarray(image)
    return img[None] if img.ndim == 2 else np.moveaxis(img, -1, 0)


def write_frame_gcps(path, image: np.ndarray, gcps, crs, *, compress: str = "zstd",
                     source=None) -> Path:
    """Write ``image`` (H, W[, C]) with ``gcps`` (rasterio GroundControlPoint) in ``crs``.

    The raster has no geotransform: GIS tools warp it through the GCPs
    (``gdalwarp -tps`` or a polynomial fit). GeoTIFF tie points carry no ids;
    they are stored in the order of the result JSON's ``consensus_ids``.

    ``source``: the frame file ``image`` was read from. When it is a TIFF
    without georeferencing (no geotransform, GCPs or RPCs) and holds exactly
    ``image``'s bands, the product is a byte-for-byte copy of it with the GCPs
    added to its tags: the same pixels without decoding or re-encoding them,
    in the frame's own compression and layout (``compress`` is then not
    used). Otherwise ``image`` is encoded with ``compress`` (256 px tiles).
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
                       width=bands.shape[2], dtype=bands.dtype, **_compression(compress))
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


def write_ortho(path, ortho: Ortho, *, compress: str = "zstd", cog: bool = True) -> Path:
    """Write an :class:`Ortho` as a north-up GeoTIFF with an internal mask (see :func:`write_ortho_blocks`)."""
    image = np.asarray(ortho.image)
    rows, cols = image.shape[:2]

    def blocks():
        for r in range(0, rows, _BLOCK):
            for c in range(0, cols, _BLOCK):
                yield r, c, image[r:r + _BLOCK, c:c + _BLOCK], ortho.valid[r:r + _BLOCK, c:c + _BLOCK]

    return write_ortho_blocks(path, blocks(), transform=ortho.transform, crs=ortho.crs,
                              shape=image.shape, dtype=image.dtype, compress=compress, cog=cog)


def write_ortho_blocks(path, blocks: Iterable, *, transform, crs, shape: tuple, dtype,
                       compress: str = "zstd", cog: bool = True) -> Path:
    """Write an ortho given block by block, as a (Cloud-Optimized) GeoTIFF with a mask.

    Parameters
    ----------
    path : path-like
    blocks : iterable of (row0, col0, image (h, w[, C]), valid (h, w))
        Covering the grid, e.g. :func:`aerial_ldp.geo.ortho.ortho_blocks`.
    transform : affine.Affine
    crs : CRS-like
    shape : (rows, cols[, bands])
    dtype : numpy dtype
    compress : one of :data:`COMPRESSIONS`
    cog : bool
        Cloud-Optimized GeoTIFF (COG driver: 512 px tiles, overviews); else a
        tiled GeoTIFF without overviews.

    Memory: one block at a time. For a COG the blocks first go to an
    uncompressed temporary GeoTIFF beside ``path`` (with its overviews), which
    the COG driver then compresses into place.
    """
    path = Path(path)
    rows, cols = int(shape[0]), int(shape[1])
    count = int(shape[2]) if len(shape) > 2 else 1
    codec = _compression(compress)
    profile = dict(driver="GTiff", count=count, height=rows, width=cols, dtype=np.dtype(dtype),
                   transform=transform, crs=rasterio.crs.CRS.from_user_input(_wkt(crs)))
    tiled = dict(tiled=True, blockxsize=_BLOCK, blockysize=_BLOCK) if min(rows, cols) >= _BLOCK \
        else {}
    with rasterio.Env(GDAL_TIFF_INTERNAL_MASK=True), atomic_path(path) as tmp, \
            _native_stderr_held():
        if not cog:
            _write_blocks(tmp, dict(profile, **tiled, **codec), blocks)
            return path
        fd, raw = tempfile.mkstemp(prefix=f".{path.name}.raw.", suffix=".tif.part", dir=path.parent)
        os.close(fd)
        try:
            _write_blocks(raw, dict(profile, **tiled), blocks, overviews=True)
            # the COG driver compresses with LZW unless told otherwise
            cog_options = {"compress": codec.get("compress", "none")}
            if "zstd_level" in codec:
                cog_options["level"] = codec["zstd_level"]
            rasterio.shutil.copy(raw, tmp, driver="COG", blocksize=_BLOCK,
                                 overviews="FORCE_USE_EXISTING", **cog_options)
        finally:
            os.unlink(raw)
    return path


def _write_blocks(target: Path, profile: dict, blocks: Iterable, overviews: bool = False) -> None:
    from rasterio.enums import Resampling
    from rasterio.windows import Window

    with rasterio.open(target, "w", **profile) as dst:
        for r0, c0, image, valid in blocks:
            win = Window(c0, r0, image.shape[1], image.shape[0])
            dst.write(_bands(image), window=win)
            dst.write_mask(valid.astype(np.uint8) * 255, window=win)
        if overviews:
            factors = [2 ** k for k in range(1, 12) if max(profile["height"], profile["width"])
                       // 2 ** k >= _BLOCK // 2]
            if factors:
                dst.build_overviews(factors, Resampling.average)


def _wkt(crs) -> str:
    from aerial_ldp.geo.crs import as_crs

    return as_crs(crs).to_wkt()
