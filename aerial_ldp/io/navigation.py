"""The navigation file (``nav.json``): the one reader of the frames' navigation priors.

References
----------
Fischler & Bolles (1981), Sec. IV.E (a navigation prior of every frame).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from aerial_ldp._jsonfile import read_json
from aerial_ldp.errors import DataFileError

__all__ = ["Navigation", "read_nav", "frame_name"]

# batch-wide sigmas (as data_synth writes them): defaults for every entry
_NAV_DEFAULTS = ("sigma_center_m", "sigma_xy_m", "sigma_z_m", "sigma_hpr_deg", "sigma_hpr_rad",
                 "sigma_attitude_deg")


def frame_name(path: str | os.PathLike) -> str:
    """The key of a frame in a nav file and in the outputs: its file stem."""
    return Path(path).stem


@dataclass(frozen=True)
class Navigation:
    """The contents of a navigation file.

    Attributes
    ----------
    path : Path
        The file read.
    entries : dict
        ``{frame name: entry}``; each entry has the keys of
        :meth:`aerial_ldp.frontend.predict.NavPrior.from_nav`, with the file's
        batch-wide sigmas filled in.
    local_frame : dict or None
        ``{"crs", "origin"}`` of the ENU frame the ``center_enu`` entries are
        in (:meth:`aerial_ldp.geo.frame.LocalFrame.from_dict`), if the file
        gives one.
    """

    path: Path
    entries: dict
    local_frame: dict | None

    def entry(self, frame) -> dict | None:
        """The entry of ``frame`` (a name or an image path, matched by stem), or None."""
        return self.entries.get(frame_name(frame))


def read_nav(path: str | os.PathLike) -> Navigation:
    """Read a ``nav.json``.

    Accepted layouts: ``{"frames": [{"name"|"frame"|"image": ..., ...}, ...]}``,
    ``{"frames": {name: entry}}``, a bare list of entries, or ``{name: entry}``;
    a top-level ``"local_frame"`` / ``"frame"`` ({crs, origin}) gives the ENU
    frame that ``center_enu`` entries are in. Entries keyed by an image file
    name are matched by stem.

    Parameters
    ----------
    path : path-like

    Returns
    -------
    Navigation

    Raises
    ------
    DataFileError
        The file is missing, not JSON, has no frame entries, or an entry has
        no name.
    """
    path = Path(path)
    d = read_json(path, "navigation file `{path}` does not exist",
                  "navigation file `{path}` is not valid JSON: {error}")
    local = None
    entries = d
    if isinstance(d, dict):
        local = d.get("local_frame") or (d.get("frame") if isinstance(d.get("frame"), dict) else None)
        entries = d.get("frames", d.get("entries", d))
    out: dict[str, dict] = {}
    defaults = {k: d[k] for k in _NAV_DEFAULTS if isinstance(d, dict) and k in d}
    if isinstance(entries, dict):
        for k, v in entries.items():
            if isinstance(v, dict) and k not in ("local_frame", "frame", "crs", "camera"):
                out[frame_name(k)] = {**defaults, **v}
    elif isinstance(entries, list):
        for v in entries:
            key = v.get("name") or v.get("frame") or v.get("image") or v.get("file")
            if key is None:
                raise DataFileError(f"navigation file `{path}`: an entry has no name/frame/image")
            out[frame_name(str(key))] = {**defaults, **v}
    else:
        raise DataFileError(f"navigation file `{path}` has no frame entries")
    return Navigation(path, out, local)
