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
    no_height : int
        Cells the frame would see (at the median DEM height) but that have
        no DEM height (off the DEM or nodata): masked, and worth a warning.
    """

    image: np.ndarray
    valid: np.ndarray
    transform: Affine
    crs: object
    no_height: int = 0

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
    # camera-frame coordinates are affine in h per cell: x_cam = R (e0 - C) + h R dh,
    # so the lattice carries R (e0 - C) and R dh and a cell needs 3 multiply-adds
    R = pose.R
    lat_a = ((e0 - pose.center) @ R.T).reshape(len(in_), len(jn), 3).astype(np.float32)
    lat_b = (dh @ R.T).reshape(len(in_), len(jn), 3).astype(np.float32)
    lattice_c = (np.arange(cols, dtype=np.float32) / _NODE_STEP)[None, :]
    lattice_r = (np.arange(rows, dtype=np.float32) / _NODE_STEP)[:, None]
    lc = np.ascontiguousarray(np.broadcast_to(lattice_c, (rows, cols)))
    lr = np.ascontiguousarray(np.broadcast_to(lattice_r, (rows, cols)))
    ca = cv2.remap(lat_a, lc, lr, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    cb = cv2.remap(lat_b, lc, lr, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    zc = cb[..., 2] * h
    zc += ca[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        if camera.model == "SIMPLE_PINHOLE":
            scale = np.float32(camera.focal_px) / zc
            u = cb[..., 0] * h
            u += ca[..., 0]
            u *= scale
            u += np.float32(camera.principal_point[0] - 0.5)  # OpenCV: pixel (0, 0) centre at 0
            v = cb[..., 1] * h
            v += ca[..., 1]
            v *= scale
            v += np.float32(camera.principal_point[1] - 0.5)
        else:
            # the real lens: each ground cell goes through the distortion model to its raw pixel
            x_cam = np.stack([cb[..., 0] * h + ca[..., 0], cb[..., 1] * h + ca[..., 1], zc], -1)
            uv = camera.project_camera(x_cam.reshape(-1, 3).astype(np.float64))
            u = (uv[:, 0] - 0.5).astype(np.float32).reshape(rows, cols)
            v = (uv[:, 1] - 0.5).astype(np.float32).reshape(rows, cols)
        valid = (zc > 0) & (u >= -0.5) & (u <= camera.width - 0.5) & (v >= -0.5) \
            & (v <= camera.height - 0.5)  # NaN heights compare False: off the DEM
    u[~valid] = -1.0
    v[~valid] = -1.0
    mu, mv = u, v
    out = cv2.remap(img, mu, mv, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    out[~valid] = 0
    return Ortho(out, valid, transform, dem.crs, _seen_without_height(h, ca, cb, camera, dem))


def _seen_without_height(h, ca, cb, camera: Camera, dem: Dem) -> int:
    """Cells without a height that the frame would see at the median DEM height."""
    r, c = np.nonzero(~np.isfinite(h))
    if not len(r):
        return 0
    known = h[np.isfinite(h)]
    level = np.float32(np.median(known) if known.size else np.nanmedian(dem.heights))
    a, b = ca[r, c], cb[r, c]
    cam = a + level * b
    with np.errstate(divide="ignore", invalid="ignore"):
        u = camera.focal_px * cam[:, 0] / cam[:, 2] + camera.principal_point[0]
        v = camera.focal_px * cam[:, 1] / cam[:, 2] + camera.principal_point[1]
        seen = (cam[:, 2] > 0) & (u >= 0) & (u <= camera.width) & (v >= 0) & (v <= camera.height)
    return int(seen.sum())
