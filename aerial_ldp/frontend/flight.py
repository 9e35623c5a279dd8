"""Matching a frame of a flight directory: reads the frame, ``camera.json`` and ``nav.json`` only.

A flight directory (``data_synth.flight`` writes one; a real survey can too)
holds the frames, ``camera.json`` (``Camera.as_dict()``), ``nav.json`` (the
navigation priors, with the local frame: ``{"frame": {"crs", "origin"},
"frames": [{"frame": NAME, ...NavPrior.from_nav keys}]}``) and perhaps
``truth.json``, which nothing here opens.

References
----------
Fischler & Bolles (1981), Sec. IV.E.
"""

from __future__ import annotations

import os
from pathlib import Path

from aerial_ldp.errors import DataFileError, InputError
from aerial_ldp.frontend.database import LandmarkDatabase
from aerial_ldp.frontend.match import Matches, match_frame
from aerial_ldp.frontend.match_options import MatchOptions
from aerial_ldp.frontend.predict import NavPrior
from aerial_ldp.geo.frame import LocalFrame
from aerial_ldp.io.camera_file import read_camera
from aerial_ldp.io.navigation import read_nav
from aerial_ldp.io.raster import read_frame

__all__ = ["load_flight_inputs", "match_flight_frame"]


def load_flight_inputs(flight_dir: str | os.PathLike, name: str):
    """(grey frame, camera, prior, local frame) of one frame of a flight directory."""
    root = Path(flight_dir)
    camera = read_camera(root / "camera.json")
    nav = read_nav(root / "nav.json")
    if nav.local_frame is None:
        raise DataFileError(f"{nav.source!r} lacks `frame` (the local frame of its entries)")
    frame = LocalFrame.from_dict(nav.local_frame)
    entry = nav.entry(name, frame.pyproj_crs)
    if entry is None:
        raise InputError(f"`name`: no navigation record for frame {name!r} in {root}")
    image = read_frame(root / name, camera)
    return image, camera, NavPrior.from_nav(entry, frame), frame


def match_flight_frame(flight_dir: str | os.PathLike, name: str, database: LandmarkDatabase, *,
                       options: MatchOptions | None = None) -> Matches:
    """:func:`~aerial_ldp.frontend.match.match_frame` on one frame of a flight directory."""
    image, camera, prior, frame = load_flight_inputs(flight_dir, name)
    return match_frame(image, camera, prior, database, frame, options=options)
