"""The navigation records of a flight (:class:`Navigation`), whichever source they come from.

Per frame a position in the source's CRS, an attitude (heading, pitch, roll
in this package's convention, degrees) and accuracies where the source gives
them; :meth:`Navigation.entries` converts them into the solving frame
(``NavPrior.from_nav`` entries with the centre in the frame's CRS, heights
ellipsoidal unless that CRS is compound).

References
----------
Fischler & Bolles (1981), Sec. IV.E (a navigation prior of every frame).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pyproj import CRS

from aerial_ldp.errors import DataFileError, InputError
from aerial_ldp.geo.plausibility import check_geographic

__all__ = ["Navigation", "frame_name", "navigation_table"]


def frame_name(path: str | os.PathLike) -> str:
    """The key of a frame in a navigation source and in the outputs: its file stem."""
    return Path(path).stem


@dataclass(frozen=True)
class Navigation:
    """Navigation records of a flight, in the source's CRS.

    Attributes
    ----------
    source : str
        File (or directory of frames) the records come from, for messages.
    crs : pyproj.CRS
        CRS of ``xyz`` (compound when heights are orthometric).
    names : tuple of str
        Frame names (image file stems).
    xyz : (N, 3) array
        Positions, ``always_xy`` axis order; NaN height where none was given.
    hpr_deg : (N, 3) array
        Heading, pitch, roll (degrees, docs/conventions.md); NaN where absent.
    sigma_xy_m, sigma_z_m : (N,) array
        Horizontal / vertical 1-sigma (m); NaN where the source gives none.
    sigma_hpr_deg : (N, 3) array
        Attitude 1-sigma (degrees); NaN where none.
    attitude : str
        Where the attitude came from (``"nav.json"``, ``"geo.txt"``,
        ``"gimbal"``, ``"body"``, ``"Camera"``).
    local_frame : dict or None
        The solving frame the source fixes (a nav.json ``frame`` /
        ``local_frame``), else None.
    unread : dict
        Frames the source holds no usable record of, by name, with why (a
        frame whose own EXIF is unreadable or lacks a GPS position or an
        attitude): each fails alone, the batch goes on.
    files : dict
        The file each frame's record was read from, by name, where that is
        the frame itself (EXIF): messages about one frame name its file.
    """

    source: str
    crs: CRS
    names: tuple
    xyz: np.ndarray
    hpr_deg: np.ndarray
    sigma_xy_m: np.ndarray
    sigma_z_m: np.ndarray
    sigma_hpr_deg: np.ndarray
    attitude: str
    local_frame: dict | None = None
    unread: dict = field(default_factory=dict)
    files: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        if len(set(self.names)) != len(self.names):
            dupes = sorted({n for n in self.names if self.names.count(n) > 1})
            raise DataFileError(f"`{self.source}`: frames listed twice: {dupes}")
        check_geographic(self.crs, self.xyz[:, :2], where=f"`{self.source}`", names=self.names)

    def __len__(self) -> int:
        return len(self.names)

    def in_crs(self, target) -> np.ndarray:
        """(N, 3) positions in ``target`` (3-D; heights through the geoid if needed).

        Raises
        ------
        InputError
            A height conversion needs a geoid grid that PROJ does not have
            here: install it (``projsync`` / PROJ_DATA) or state ellipsoidal
            heights; the heights are never guessed.
        """
        from aerial_ldp.geo.crs import heights_transformer

        t = heights_transformer(self.crs, target, f"`{self.source}`", what="navigation heights")
        x, y, z = t.transform(*self.xyz.T)
        return np.column_stack([x, y, z])

    def entry(self, frame, frame_crs, **defaults) -> dict | None:
        """The :meth:`entries` entry of ``frame`` (a name or an image path), or None."""
        name = frame_name(frame)
        if name not in self.names:
            return None
        i = self.names.index(name)
        return self._row(i, self.in_crs(frame_crs)[i], **defaults)

    def entries(self, frame_crs, *, sigma_xy_m: float | None = None,
                sigma_z_m: float | None = None, sigma_hpr_deg: float | None = None,
                sigma_min_m: float | None = None, per_frame: bool = False) -> dict[str, dict]:
        """``NavPrior.from_nav`` entries by frame name, the centre in ``frame_crs``.

        Sigmas the source lacks come from the keyword defaults; a frame
        without an attitude, a height or a sigma (and no default) is an error
        naming the source and the frame. ``sigma_min_m``: position sigmas
        the source states below it are raised to it (the keyword defaults
        are not), the stated ones kept in the entry as
        ``sigma_center_stated_m`` (a receiver's own sigmas, an RTK fix's
        1-2 cm, say nothing of the camera's lever arm and trigger latency,
        nor of the reference map's own error). ``per_frame``: a frame without a
        usable record (:attr:`unread`, or a missing attitude, height or sigma)
        gets ``{"unread": why}`` instead of failing them all.
        """
        xyz = self.in_crs(frame_crs)
        kw = dict(sigma_xy_m=sigma_xy_m, sigma_z_m=sigma_z_m, sigma_hpr_deg=sigma_hpr_deg,
                  sigma_min_m=sigma_min_m)
        if not per_frame:
            return {name: self._row(i, xyz[i], **kw) for i, name in enumerate(self.names)}
        out: dict[str, dict] = {name: {"unread": why} for name, why in self.unread.items()}
        for i, name in enumerate(self.names):
            try:
                out[name] = self._row(i, xyz[i], **kw)
            except (DataFileError, InputError) as error:
                out[name] = {"unread": str(error)}
        return out

    def _row(self, i: int, xyz, *, sigma_xy_m=None, sigma_z_m=None, sigma_hpr_deg=None,
             sigma_min_m=None) -> dict:
        name = self.names[i]
        where = str(self.files.get(name, self.source))
        if not np.all(np.isfinite(self.hpr_deg[i])):
            hint = ("its XMP has no DJI gimbal or flight angles: give the navigation as --nav"
                    if name in self.files else "give one in the navigation file")
            raise InputError(f"`{where}`: frame `{name}` has no attitude (yaw pitch "
                             f"roll); the landmark search needs an attitude prior ({hint})")
        if not np.all(np.isfinite(xyz)):
            raise InputError(f"`{where}`: frame `{name}` has no height")
        sxy = _pick(self.sigma_xy_m[i], sigma_xy_m, where, name, "horizontal accuracy")
        sz = _pick(self.sigma_z_m[i], sigma_z_m, where, name, "vertical accuracy")
        sa = [_pick(s, sigma_hpr_deg, where, name, "attitude accuracy")
              for s in self.sigma_hpr_deg[i]]
        row = {"center_crs": np.asarray(xyz, float).tolist(), "hpr_deg": self.hpr_deg[i].tolist(),
               "sigma_center_m": [sxy, sxy, sz], "sigma_hpr_deg": sa}
        if sigma_min_m is not None:
            # only what the navigation states: a default given by the user is taken as given
            stated = np.isfinite([self.sigma_xy_m[i]] * 2 + [self.sigma_z_m[i]])
            used = [max(v, float(sigma_min_m)) if st else v
                    for st, v in zip(stated, row["sigma_center_m"])]
            if used != row["sigma_center_m"]:
                row["sigma_center_stated_m"], row["sigma_center_m"] = row["sigma_center_m"], used
        return row


def _pick(value, default, source, name, what) -> float:
    if np.isfinite(value):
        return float(value)
    if default is None:
        raise InputError(f"`{source}`: frame `{name}` has no {what} and no default was given")
    return float(default)


def navigation_table(source, crs, names, xyz, hpr, sxy=None, sz=None, shpr=None, attitude="",
           local_frame=None, unread=None, files=None) -> Navigation:
    """A :class:`Navigation` from per-frame lists (None sigmas: NaN, the source gives none)."""
    n = len(names)
    nan = np.full(n, np.nan)
    return Navigation(str(source), crs, tuple(names), np.asarray(xyz, float).reshape(n, 3),
                    np.asarray(hpr, float).reshape(n, 3),
                    nan if sxy is None else np.asarray(sxy, float),
                    nan if sz is None else np.asarray(sz, float),
                    np.full((n, 3), np.nan) if shpr is None else np.asarray(shpr, float),
                    attitude, local_frame, dict(unread or {}), dict(files or {}))
