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

from aerial_ldp._jsonfile import read_json
from aerial_ldp.camera import Camera
from aerial_ldp.errors import DataFileError, InputError
from aerial_ldp.frontend.database import LandmarkDatabase
from aerial_ldp.frontend.match import MatchOptions, Matches, match_frame
from aerial_ldp.frontend.predict import NavPrior
from aerial_ldp.frontend.rasters import read_frame
from aerial_ldp.geo.frame import LocalFrame

__all__ = ["load_flight_inputs", "match_flight_frame"]


def _json(path: Path) -> dict:
    return read_json(path, "{path!r} does not exist", "{path!r} is not valid JSON: {error}")


def load_flight_inputs(flight_dir: str | os.PathLike, name: str):
    """(grey frame, camera, prior, local frame) of one frame of a flight directory."""
    root = Path(flight_dir)
    camera = Camera.from_dict(_json(root / "camera.json"))
    nav = _json(root / "nav.json")
    try:
        frame = LocalFrame.from_dict(nav["frame"])
        entry = next(e for e in nav["frames"] if e.get("frame") == name)
    except (KeyError, TypeError) as error:
        raise DataFileError(f"{str(root / 'nav.json')!r} lacks `frame` or `frames`") from error
    except StopIteration as error:
        raise InputError(f"`name`: no navigation record for frame {name!r} in {root}") from error
    image = read_frame(root / name, camera)
    return image, camera, NavPrior.from_nav(entry, frame), frame


def match_flight_frame(flight_dir: str | os.PathLike, name: str, database: LandmarkDatabase, *,
                       options: MatchOptions | None = None) -> Matches:
    """:func:`~aerial_ldp.frontend.match.match_frame` on one frame of a flight directory."""
    image, camera, prior, frame = load_flight_inputs(flight_dir, name)
    return match_frame(image, camera, prior, database, frame, options=options)
