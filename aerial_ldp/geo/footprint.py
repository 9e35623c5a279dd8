"""The ground footprint of a frame: its border rays intersected with the DEM.

References
----------
Fischler & Bolles (1981), Sec. IV.E: the pose that RANSAC/LD recovers fixes
every image ray; closing the border rays on the terrain gives the area the
frame covers.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from aerial_ldp.camera import Camera, Pose
from aerial_ldp.errors import InputError
from aerial_ldp.geo.dem import Dem
from aerial_ldp.geo.frame import LocalFrame

__all__ = ["Footprint", "border_pixels", "intersect_dem", "footprint"]


@dataclass(frozen=True)
class Footprint:
    """Ground polygon of a frame (closed implicitly: last vertex != first).

    Attributes
    ----------
    points_crs : (M, 3) array
        Vertices in the DEM's CRS (x, y, height), clockwise in the image
        starting at the top-left corner.
    points_enu : (M, 3) array
        The same vertices in local ENU metres.
    ok : bool
    reason : str
        Why the footprint failed (a border ray missed the DEM), or why it is
        approximate; "" for a footprint wholly on the DEM.
    missed : int
        Border rays that found no DEM height (closed on a plane instead;
        see :func:`footprint`'s ``close_missed``).
    """

    points_crs: np.ndarray
    points_enu: np.ndarray
    ok: bool = True
    reason: str = ""
    pixels: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    missed: int = 0

    def __bool__(self) -> bool:
        return self.ok

    @property
    def area_m2(self) -> float:
        """Planar area in local ENU (shoelace), square metres."""
        if not self.ok:
            return float("nan")
        x, y = self.points_enu[:, 0], self.points_enu[:, 1]
        return float(0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def border_pixels(camera: Camera, per_side: int = 8) -> np.ndarray:
    """(4 * per_side, 2) pixels along the image border, clockwise from (0, 0)."""
    if per_side < 1:
        raise InputError(f"`per_side` must be >= 1, got {per_side}")
    w, h = camera.width, camera.height
    s = np.linspace(0.0, 1.0, per_side, endpoint=False)
    top = np.column_stack([s * w, np.zeros_like(s)])
    right = np.column_stack([np.full_like(s, w), s * h])
    bottom = np.column_stack([(1 - s) * w, np.full_like(s, h)])
    left = np.column_stack([np.zeros_like(s), (1 - s) * h])
    return np.vstack([top, right, bottom, left])


def intersect_dem(origin_enu, directions_enu, dem: Dem, frame: LocalFrame, *,
                  samples: int = 96, iterations: int = 30) -> np.ndarray:
    """(R, 3) first intersections (local ENU) of rays with the DEM; NaN rows miss.

    A ray is marched at ``samples`` steps over the height band of the DEM
    (its heights taken in the DEM's vertical reference), the first step that
    passes below the terrain is bracketed, and the crossing is refined by
    bisection -- all rays at once.

    Parameters
    ----------
    origin_enu : (3,) array
        Ray origin (the centre of perspective), local ENU metres.
    directions_enu : (R, 3) array
        Ray directions (need not be unit), local ENU.
    dem : Dem
    frame : LocalFrame
        Links local ENU with ``dem.crs``; must use the same CRS.
    """
    o = np.asarray(origin_enu, dtype=float).reshape(3)
    d = np.asarray(directions_enu, dtype=float)
    if d.ndim != 2 or d.shape[1] != 3:
        raise InputError(f"`directions_enu` must have shape (R, 3), got {d.shape}")
    d = d / np.linalg.norm(d, axis=1, keepdims=True)
    if not frame.pyproj_crs.equals(dem.crs):
        raise InputError("`frame` and `dem` must share a CRS (reproject the DEM first)")
    hmin, hmax = np.nanmin(dem.heights), np.nanmax(dem.heights)
    o_crs = frame.crs_from_enu(o)[0]
    above = o_crs[2] - np.array([hmax, hmin])
    if above[1] <= 0:
        return np.full((len(d), 3), np.nan)
    down = -d[:, 2]
    out = np.full((len(d), 3), np.nan)
    going = down > 1e-6
    if not going.any():
        return out
    # slant range to the top and bottom of the terrain band, with a margin for
    # Earth curvature and the local vertical's tilt away from the ENU origin
    s0 = np.maximum(above[0], 0.0) / down[going]
    s1 = above[1] / down[going]
    span = s1 - s0
    s0 = np.maximum(s0 - 0.05 * span - 20.0, 0.0)
    s1 = s1 + 0.05 * span + 20.0
    dg = d[going]
    t = np.linspace(0.0, 1.0, samples)
    s = s0[:, None] + (s1 - s0)[:, None] * t[None, :]  # (R, S)

    pts = o + s[..., None] * dg[:, None, :]  # (R, S, 3)
    crs_pts = frame.crs_from_enu(pts.reshape(-1, 3)).reshape(pts.shape)
    gap = crs_pts[..., 2] - dem.height(crs_pts[..., 0], crs_pts[..., 1])  # NaN off-DEM
    below = gap <= 0
    hit = below.any(axis=1)
    first = np.argmax(below, axis=1)
    # the step before the first one below must be above the terrain (not off-DEM)
    prev = np.maximum(first - 1, 0)
    rows = np.arange(len(s))
    valid = hit & (first > 0) & np.isfinite(gap[rows, prev])
    lo, hi = s[rows, prev], s[rows, first]
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        p = o + mid[:, None] * dg
        c = frame.crs_from_enu(p)
        g = c[:, 2] - dem.height(c[:, 0], c[:, 1])
        under = ~(g > 0)  # NaN (off-DEM) counts as under: keep the bracket on the DEM
        hi = np.where(under, mid, hi)
        lo = np.where(under, lo, mid)
    res = o + (0.5 * (lo + hi))[:, None] * dg
    res[~valid] = np.nan
    out[going] = res
    return out


def footprint(camera: Camera, pose: Pose, dem: Dem, frame: LocalFrame, *,
              per_side: int = 8, close_missed: bool = False) -> Footprint:
    """Footprint of a frame with pose ``pose`` (cam_from_world, local ENU).

    Returns a falsy :class:`Footprint` with a reason if a border ray does not
    meet the DEM (horizon in view, the DEM does not cover the frame, or
    nodata cells on the ray's way). With ``close_missed``, the rays that miss
    are closed on the level plane at the median height of those that hit
    (a truthy, *approximate* footprint with ``missed > 0`` and the reason);
    it is still falsy if no ray hits or a missed ray does not point down.
    """
    uv = border_pixels(camera, per_side)
    rays_world = camera.bearings(uv) @ pose.R  # rows: R.T @ bearing
    enu = intersect_dem(pose.center, rays_world, dem, frame)
    missed = ~np.all(np.isfinite(enu), axis=1)
    n = int(missed.sum())
    reason = (f"{n} of {len(uv)} border rays miss the DEM (horizon in view, DEM too small "
              "or nodata on the way)")
    if n and close_missed and n < len(uv):
        d = rays_world[missed] / np.linalg.norm(rays_world[missed], axis=1, keepdims=True)
        plane_z = float(np.median(enu[~missed, 2]))
        if np.all(d[:, 2] < -1e-6):
            enu = enu.copy()
            enu[missed] = pose.center + ((plane_z - pose.center[2]) / d[:, 2])[:, None] * d
            closed = f"{reason}; closed on the plane at their neighbours' median height"
            return Footprint(frame.crs_from_enu(enu), enu, True, closed, uv, missed=n)
    if n:
        return Footprint(np.zeros((0, 3)), np.zeros((0, 3)), False, reason, uv, missed=n)
    return Footprint(frame.crs_from_enu(enu), enu, True, "", uv)
