"""Orthorectification of a frame on the DEM, in the DEM's CRS.

Each output cell (E, N) of a north-up grid takes its height h from the DEM,
(E, N, h) goes to local ENU, :meth:`Camera.project` gives the frame pixel,
and ``cv2.remap`` samples the frame there. The CRS -> ENU step is smooth
over a frame, so it is evaluated exactly (pyproj) on a coarse lattice of
nodes for h = 0 and its derivative in h, and interpolated between nodes;
the DEM heights themselves are sampled at every cell. No visibility test:
cells hidden behind relief take the colour of the terrain in front (a true
ortho needs a z-buffer; at aerial look angles over moderate relief the
difference is small).

References
----------
Fischler & Bolles (1981), Sec. IV.E: with the camera's location and attitude
known, every ground point maps to an image point.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from affine import Affine

from aerial_ldp.camera import Camera, Pose
from aerial_ldp.errors import InputError
from aerial_ldp.geo.dem import Dem
from aerial_ldp.geo.frame import LocalFrame

__all__ = ["Ortho", "ortho_grid", "orthorectify"]

# at most this many output cells between two exactly transformed nodes
_NODE_STEP = 32


@dataclass(frozen=True)
class Ortho:
    """An orthorectified frame.

    Attributes
    ----------
    image : (rows, cols) or (rows, cols, bands) array
        Same dtype as the frame; 0 where ``valid`` is False.
    valid : (rows, cols) bool array
        Cell seen by the frame and on the DEM.
    transform : affine.Affine
        Cell corners -> CRS (north-up).
    crs : pyproj.CRS
    """

    image: np.ndarray
    valid: np.ndarray
    transform: Affine
    crs: object

    @property
    def gsd(self) -> float:
        return float(self.transform.a)


def ortho_grid(bounds, gsd: float, max_cells: int = 16_000_000) -> tuple[Affine, int, int]:
    """North-up grid covering ``bounds`` (xmin, ymin, xmax, ymax) at ``gsd`` metres.

    Returns ``(transform, rows, cols)``; the origin snaps to a multiple of
    ``gsd`` so that orthos of neighbouring frames share cell edges.
    """
    if not gsd > 0:
        raise InputError(f"`gsd` must be positive, got {gsd!r}")
    xmin, ymin, xmax, ymax = (float(v) for v in bounds)
    if not (xmax > xmin and ymax > ymin):
        raise InputError(f"`bounds` must be (xmin, ymin, xmax, ymax) with positive size, got {bounds}")
    x0 = np.floor(xmin / gsd) * gsd
    y1 = np.ceil(ymax / gsd) * gsd
    cols = int(np.ceil((xmax - x0) / gsd))
    rows = int(np.ceil((y1 - ymin) / gsd))
    if rows * cols > max_cells:
        raise InputError(f"`gsd` {gsd} m gives {rows} x {cols} cells (> {max_cells}); use a coarser gsd")
    return Affine(gsd, 0.0, x0, 0.0, -gsd, y1), rows, cols


def _nodes(n: int, step: int) -> np.ndarray:
    k = int(np.ceil((n - 1) / step)) + 1 if n > 1 else 2
    return np.arange(k) * step


def orthorectify(image: np.ndarray, camera: Camera, pose: Pose, dem: Dem, frame: LocalFrame,
                 bounds, gsd: float) -> Ortho:
    """Orthorectify ``image`` (taken by ``camera`` at ``pose``) over ``bounds``.

    Parameters
    ----------
    image : (H, W) or (H, W, C) array
        The frame, H x W = ``camera.height`` x ``camera.width``.
    camera : Camera
    pose : Pose
        ``cam_from_world`` in ``frame``'s local ENU.
    dem : Dem
        Heights in ``frame``'s CRS.
    frame : LocalFrame
    bounds : (4,) sequence
        Output extent (xmin, ymin, xmax, ymax) in the CRS, e.g. the
        footprint's bounding box.
    gsd : float
        Output cell size, metres.

    Returns
    -------
    Ortho
    """
    img = np.asarray(image)
    if img.shape[:2] != (camera.height, camera.width):
        raise InputError(
            f"`image` is {img.shape[1]} x {img.shape[0]} px but the camera is "
            f"{camera.width} x {camera.height}"
        )
    if not frame.pyproj_crs.equals(dem.crs):
        raise InputError("`frame` and `dem` must share a CRS (reproject the DEM first)")
    transform, rows, cols = ortho_grid(bounds, gsd)
    gsd = transform.a
    # DEM heights at every cell centre, via a separable pixel map into the DEM
    inv = ~dem.transform
    xc = transform.c + (np.arange(cols) + 0.5) * gsd
    yc = transform.f - (np.arange(rows) + 0.5) * gsd
    dem_col = (inv.a * xc + inv.c - 0.5).astype(np.float32)
    dem_row = (inv.e * yc + inv.f - 0.5).astype(np.float32)
    map_c = np.broadcast_to(dem_col[None, :], (rows, cols))
    map_r = np.broadcast_to(dem_row[:, None], (rows, cols))
    heights = dem.heights.astype(np.float32)
    h = cv2.remap(heights, np.ascontiguousarray(map_c), np.ascontiguousarray(map_r),
                  cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=np.nan)
    # exact ENU on the node lattice (relative to the camera centre, for float32)
    jn, in_ = _nodes(cols, _NODE_STEP), _nodes(rows, _NODE_STEP)
    X, Y = np.meshgrid(transform.c + (jn + 0.5) * gsd, transform.f - (in_ + 0.5) * gsd)
    flat = np.column_stack([X.ravel(), Y.ravel(), np.zeros(X.size)])
    e0 = frame.enu_from_crs(flat)
    flat[:, 2] = 1.0
    dh = frame.enu_from_crs(flat) - e0
    e0 = e0 - pose.center
    lattice_c = (np.arange(cols, dtype=np.float32) / _NODE_STEP)[None, :]
    lattice_r = (np.arange(rows, dtype=np.float32) / _NODE_STEP)[:, None]
    lc = np.ascontiguousarray(np.broadcast_to(lattice_c, (rows, cols)))
    lr = np.ascontiguousarray(np.broadcast_to(lattice_r, (rows, cols)))

    def up(values: np.ndarray) -> np.ndarray:
        grid = values.reshape(len(in_), len(jn)).astype(np.float32)
        return cv2.remap(grid, lc, lr, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)

    # x_cam = R (X - C), with X - C = e0 + h * dh
    R = pose.R.astype(np.float32)
    rel = [up(e0[:, k]) + h * up(dh[:, k]) for k in range(3)]
    xc_, yc_, zc_ = (R[r, 0] * rel[0] + R[r, 1] * rel[1] + R[r, 2] * rel[2] for r in range(3))
    with np.errstate(divide="ignore", invalid="ignore"):
        u = camera.focal_px * xc_ / zc_ + camera.principal_point[0]
        v = camera.focal_px * yc_ / zc_ + camera.principal_point[1]
    valid = (zc_ > 0) & np.isfinite(h) & (u >= 0) & (u <= camera.width) & (v >= 0) & (v <= camera.height)
    # OpenCV samples with the centre of pixel (0, 0) at 0; ours is at 0.5
    mu = np.where(valid, u - 0.5, -1.0).astype(np.float32)
    mv = np.where(valid, v - 0.5, -1.0).astype(np.float32)
    out = cv2.remap(img, mu, mv, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    out[~valid] = 0
    return Ortho(out, valid, transform, dem.crs)
