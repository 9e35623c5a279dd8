"""Frame images and the flight's JSON files (truth, nav, camera).

Frames are 8-bit baseline TIFF images without georeferencing, RGB (or gray as
the world's ortho), one per file ``frame_0000.tif``, ``frame_0001.tif``, ...
:func:`read_frame` returns RGB order.

References
----------
Fischler & Bolles (1981), Sec. IV.E: the digitised frame the landmarks are
correlated against.
"""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np

from aerial_ldp.io.jsonfile import read_json as _read_json
from aerial_ldp.errors import DataFileError, InputError
from aerial_ldp.io.raster import read_bands

__all__ = ["write_frame", "read_frame", "write_json", "read_json"]


def write_frame(path, image: np.ndarray) -> Path:
    """Write a (H, W) or (H, W, 3) uint8 RGB frame as TIFF (or PNG by extension)."""
    path = Path(path)
    if image.dtype != np.uint8 or image.ndim not in (2, 3):
        raise InputError(f"`image` must be (H, W) or (H, W, 3) uint8, got {image.dtype} {image.shape}")
    data = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_RGB2BGR)
    if not cv2.imwrite(str(path), data):
        raise DataFileError(f"{path}: could not write the frame")
    return path


def read_frame(path) -> np.ndarray:
    """Read a frame written by :func:`write_frame`: (H, W) or (H, W, 3) uint8 RGB.

    Through :func:`aerial_ldp.io.raster.read_bands`, the package's one raster
    reader (a missing or corrupt file raises ``DataFileError`` naming it).
    """
    bands = read_bands(path, what="frame", max_bands=3, require_crs=False).bands
    if len(bands) < 3:
        return bands[0]
    return np.ascontiguousarray(np.moveaxis(bands, 0, 2))


def write_json(path, doc: dict) -> Path:
    path = Path(path)
    path.write_text(json.dumps(doc, indent=2))
    return path


def read_json(path) -> dict:
    return _read_json(path)
