"""GeoTIFF writers: the raw frame with GCPs, and the orthorectified frame.

Both go through :func:`aerial_ldp.io.atomic.atomic_path`, so a kill never
leaves a truncated GeoTIFF under the final name, and a full disk is one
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
import tempfile
import threading
import warnings
from pathlib import Path

import numpy as np
import rasterio
import rasterio.errors

from aerial_ldp.geo.ortho import Ortho
from aerial_ldp.io.atomic import atomic_path

__all__ = ["write_frame_gcps", "write_ortho"]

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

_PROFILE = {"driver": "GTiff", "tiled": True, "blockxsize": 256, "blockysize": 256,
            "compress": "deflate"}


def _bands(image: np.ndarray) -> np.ndarray:
    img = np.asarray(image)
    return img[None] if img.ndim == 2 else np.moveaxis(img, -1, 0)


def write_frame_gcps(path, image: np.ndarray, gcps, crs) -> Path:
    """Write ``image`` (H, W[, C]) with ``gcps`` (rasterio GroundControlPoint) in ``crs``.

    The raster has no geotransform: GIS tools warp it through the GCPs
    (``gdalwarp -tps`` or a polynomial fit). GeoTIFF tie points carry no ids;
    they are stored in the order of the result JSON's ``consensus_ids``.
    """
    bands = _bands(image)
    path = Path(path)
    profile = dict(_PROFILE, count=bands.shape[0], height=bands.shape[1], width=bands.shape[2],
                   dtype=bands.dtype)
    if min(bands.shape[1:]) < 256:
        profile.update(tiled=False)
        profile.pop("blockxsize"), profile.pop("blockysize")
    with atomic_path(path) as tmp, warnings.catch_warnings(), _native_stderr_held():
        # the raster is placed by its GCPs, not by a geotransform: expected
        warnings.simplefilter("ignore", rasterio.errors.NotGeoreferencedWarning)
        with rasterio.open(tmp, "w", **profile) as dst:
            dst.write(bands)
            dst.gcps = (list(gcps), rasterio.crs.CRS.from_user_input(_wkt(crs)))
    return path


def write_ortho(path, ortho: Ortho) -> Path:
    """Write an :class:`Ortho` as a north-up GeoTIFF with an internal mask."""
    bands = _bands(ortho.image)
    path = Path(path)
    profile = dict(_PROFILE, count=bands.shape[0], height=bands.shape[1], width=bands.shape[2],
                   dtype=bands.dtype, transform=ortho.transform,
                   crs=rasterio.crs.CRS.from_user_input(_wkt(ortho.crs)))
    if min(bands.shape[1:]) < 256:
        profile.update(tiled=False)
        profile.pop("blockxsize"), profile.pop("blockysize")
    with rasterio.Env(GDAL_TIFF_INTERNAL_MASK=True):
        with atomic_path(path) as tmp, _native_stderr_held():
            with rasterio.open(tmp, "w", **profile) as dst:
                dst.write(bands)
                dst.write_mask(ortho.valid.astype(np.uint8) * 255)
    return path


def _wkt(crs) -> str:
    from aerial_ldp.geo.crs import as_crs

    return as_crs(crs).to_wkt()
