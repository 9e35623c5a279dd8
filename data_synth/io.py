"""Frame images and the flight's JSON files (truth, nav, camera).

Frames are 8-bit baseline TIFF images without georeferencing, RGB (or gray as
the world's ortho), one per file ``frame_0000.tif``, ``frame_0001.tif``, ...
:func:`read_frame` returns RGB order (``cv2.imread`` gives BGR).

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

from aerial_ldp._jsonfile import read_json as _read_json
from aerial_ldp.errors import DataFileError, InputError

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
    """Read a frame written by :func:`write_frame`: (H, W) or (H, W, 3) uint8 RGB."""
    path = Path(path)
    if not path.is_file():
        raise DataFileError(f"{path}: no such frame")
    data = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if data is None:
        raise DataFileError(f"{path}: corrupt or truncated frame image")
    if data.ndim == 3:
        data = cv2.cvtColor(data[..., :3], cv2.COLOR_BGR2RGB)
    return data


def write_json(path, doc: dict) -> Path:
    path = Path(path)
    path.write_text(json.dumps(doc, indent=2))
    return path


def read_json(path) -> dict:
    return _read_json(path)
