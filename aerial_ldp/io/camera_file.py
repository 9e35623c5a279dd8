"""The camera file (``camera.json``): the one reader of the camera a batch or a flight uses.

References
----------
Fischler & Bolles (1981), Sec. IV.E (the camera's interior orientation is known).
"""

from __future__ import annotations

import os
from pathlib import Path

from aerial_ldp._jsonfile import read_json
from aerial_ldp.camera import Camera
from aerial_ldp.errors import DataFileError, InputError

__all__ = ["read_camera"]


def read_camera(path: str | os.PathLike) -> Camera:
    """Read a ``camera.json``.

    Parameters
    ----------
    path : path-like
        A JSON object with :meth:`Camera.as_dict` keys (``width, height,
        focal_px[, principal_point]``, or ``focal_mm`` with
        ``pixel_pitch_um``), at the top level or under ``"camera"``.

    Returns
    -------
    Camera

    Raises
    ------
    DataFileError
        The file is missing, not JSON, lacks a key or holds an impossible
        camera (the message names the file and the key).
    """
    path = Path(path)
    d = read_json(path, "camera file `{path}` does not exist",
                  "camera file `{path}` is not valid JSON: {error}")
    try:
        return Camera.from_dict(d.get("camera", d))
    except (KeyError, TypeError) as error:
        raise DataFileError(f"camera file `{path}` lacks {error}") from error
    except InputError as error:
        raise DataFileError(f"camera file `{path}`: {error}") from error
