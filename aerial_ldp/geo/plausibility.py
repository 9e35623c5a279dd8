"""Plausibility checks on georeferencing inputs: coordinates that cannot be, extents that miss.

A lon/lat file read as metres (or metres read as lon/lat) and a navigation
file of another site otherwise surface much later as "too few matches".
These checks fail at once and say what is wrong.
"""

from __future__ import annotations

import numpy as np
from pyproj import CRS

from aerial_ldp.errors import InputError

__all__ = ["check_geographic", "check_extents_overlap"]


def check_geographic(crs: CRS, xy, *, where: str, names=None) -> None:
    """Refuse impossible longitudes / latitudes in a geographic CRS.

    Parameters
    ----------
    crs : pyproj.CRS
        The CRS of ``xy``; nothing is checked unless it is geographic.
    xy : (N, 2) array
        Longitude, latitude (degrees, ``always_xy`` order).
    where : str
        The file or argument, for the message.
    names : sequence of str, optional
        Row names (frames) for the message.
    """
    if not crs.is_geographic:
        return
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    for col, limit, what in ((1, 90.0, "latitude"), (0, 360.0, "longitude")):
        bad = np.flatnonzero(np.abs(xy[:, col]) > limit)
        if bad.size:
            i = int(bad[0])
            label = f"frame `{names[i]}`" if names is not None else f"row {i + 1}"
            raise InputError(
                f"{where}: {label} has {what} {xy[i, col]:.6g}, beyond +-{limit:g} degrees, in "
                f"the geographic CRS {crs.name}: are these projected coordinates (metres) "
                "under a lon/lat CRS, or are the axes swapped?")


def check_extents_overlap(prior_xy, database_xy, *, margin_m: float, prior_what: str,
                          database_what: str) -> None:
    """Refuse navigation priors that all lie outside the landmark database's extent.

    Parameters
    ----------
    prior_xy : (N, 2) array
        Prior centres in the solving CRS (m).
    database_xy : (M, 2) array
        Landmark positions in the same CRS (m).
    margin_m : float
        How far outside the database's bounding box a frame centre may be
        and still see part of it (about one footprint).
    prior_what, database_what : str
        The two inputs, for the message.
    """
    p = np.asarray(prior_xy, dtype=float).reshape(-1, 2)
    d = np.asarray(database_xy, dtype=float).reshape(-1, 2)
    if len(p) == 0 or len(d) == 0:
        return
    lo, hi = d.min(axis=0) - margin_m, d.max(axis=0) + margin_m
    inside = np.all((p >= lo) & (p <= hi), axis=1)
    if inside.any():
        return
    centre = 0.5 * (d.min(axis=0) + d.max(axis=0))
    gap = float(np.min(np.linalg.norm(np.maximum(np.maximum(lo - p, p - hi), 0.0), axis=1)))
    raise InputError(
        f"{prior_what}: no prior centre lies within {margin_m:.0f} m of {database_what} "
        f"(its extent x {d[:, 0].min():.1f}..{d[:, 0].max():.1f}, y {d[:, 1].min():.1f}.."
        f"{d[:, 1].max():.1f}; the nearest prior is {gap:.0f} m beyond, the priors' centre "
        f"{np.median(p, axis=0).round(1).tolist()} vs {centre.round(1).tolist()}): wrong CRS, "
        "swapped axes or another site?")
