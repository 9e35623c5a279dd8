"""Orthorectification of a frame on the DEM, in the DEM's CRS, block by block.

Each output cell (E, N) of a north-up grid takes its height h from the DEM,
(E, N, h) goes to local ENU, :meth:`Camera.project` gives the frame pixel,
and ``cv2.remap`` samples the frame there. The grid is made in blocks
(:func:`ortho_blocks`, 512 x 512 cells), so an ortho of any size is written
block by block in bounded memory (:func:`aerial_ldp.io.geotiff.write_ortho_blocks`).

The camera-frame coordinates are affine in h for every cell:
``x_cam = R (e0 - C) + h R dh``, with ``e0`` the ENU of (E, N, 0) and ``dh`` its
derivative in h. Both come from exact pyproj transforms at nodes every 128
cells (one pyproj call per ortho) and are interpolated bilinearly between
them; CRS -> ENU departs from bilinear over 128 cells by a fraction of a
millimetre (the earth's curvature, ``L^2 / 16 R``). The DEM heights are
sampled at every cell, so relief is exact. The per-cell pass (height, ray,
pixel) is one compiled loop (:mod:`aerial_ldp.geo._ortho_kernel`), then
``cv2.remap`` samples the frame, 0 where the frame does not see the cell
(the maps point outside it). ``tests/geo/test_ortho.py`` measures the maps
< 0.01 px from a per-cell exact projection. No visibility test: cells
hidden behind relief take the colour of the terrain in front (a true ortho
needs a z-buffer; at aerial look angles over moderate relief the difference
is small).

References
----------
Fischler & Bolles (1981), Sec. IV.E: with the camera's location and attitude
known, every ground point maps to an image point.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterator

import cv2
import numpy as np
from affine import Affine

from aerial_ldp.camera import Camera, Pose
from aerial_ldp.errors import InputError
from aerial_ldp.geo.dem import Dem
from aerial_ldp.geo._ortho_kernel import OFF, pixel_maps
from aerial_ldp.geo.frame import LocalFrame

__all__ = ["Ortho", "ortho_grid", "orthorectify", "ortho_blocks", "BLOCK"]

BLOCK = 512  # output cells per block side (also the GeoTIFF's tile size)
_NODE_STEP = 128  # cells between exactly transformed nodes (< 0.002 px off, tests/geo/test_ortho.py)
# a sanity limit only (a typo in the gsd), not a memory limit: blocks are written one by one
MAX_CELLS = 4_000_000_000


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


def ortho_grid(bounds, gsd: float, max_cells: int = MAX_CELLS) -> tuple[Affine, int, int]:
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


def _check(image: np.ndarray, camera: Camera, dem: Dem, frame: LocalFrame) -> np.ndarray:
    img = np.asarray(image)
    if img.shape[:2] != (camera.height, camera.width):
        raise InputError(
            f"`image` is {img.shape[1]} x {img.shape[0]} px but the camera is "
            f"{camera.width} x {camera.height}"
        )
    if not frame.pyproj_crs.equals(dem.crs):
        raise InputError("`frame` and `dem` must share a CRS (reproject the DEM first)")
    return img


def _node_index(n: int, step: int) -> np.ndarray:
    """Cell indices of the interpolation nodes along one axis: 0, step, ..., n - 1."""
    return np.unique(np.r_[np.arange(0, n, step), n - 1])


def ortho_blocks(image: np.ndarray, camera: Camera, pose: Pose, dem: Dem, frame: LocalFrame,
                 transform: Affine, rows: int, cols: int, block: int = BLOCK) -> Iterator:
    """Yield ``(row0, col0, image_block, valid_block, no_height)`` covering the grid, block by block.

    ``no_height``: the block's cells without a DEM height that the frame would
    see at the DEM's median height (masked; worth a warning).

    Parameters
    ----------
    image : (H, W) or (H, W, C) array
    camera : Camera
    pose : Pose
        ``cam_from_world`` in ``frame``'s local ENU.
    dem : Dem
        Heights in ``frame``'s CRS.
    frame : LocalFrame
    transform, rows, cols
        The output grid (:func:`ortho_grid`).
    block : int
        Block side, cells (a multiple of the 128-cell interpolation step).
    """
    # cv2.remap copies a non-contiguous image (rasterio's bands moved last) on every call
    img = np.ascontiguousarray(_check(image, camera, dem, frame))
    gsd = transform.a
    # exact ENU at the nodes (every _NODE_STEP cells), one pyproj call per ortho
    jn, in_ = _node_index(cols, _NODE_STEP), _node_index(rows, _NODE_STEP)
    X, Y = np.meshgrid(transform.c + (jn + 0.5) * gsd, transform.f - (in_ + 0.5) * gsd)
    flat = np.column_stack([X.ravel(), Y.ravel(), np.zeros(X.size)])
    e0 = frame.enu_from_crs(flat)
    flat[:, 2] = 1.0
    dh = frame.enu_from_crs(flat) - e0
    # camera-frame coordinates are affine in h per cell: x_cam = R (e0 - C) + h R dh
    nodes_a = ((e0 - pose.center) @ pose.R.T).reshape(len(in_), len(jn), 3)
    nodes_b = (dh @ pose.R.T).reshape(len(in_), len(jn), 3)
    maps = _Maps(np.asarray(dem.heights, dtype=np.float32), ~dem.transform, transform, camera,
                 jn, in_, nodes_a, nodes_b)
    for r0 in range(0, rows, block):
        for c0 in range(0, cols, block):
            nr, nc = min(block, rows - r0), min(block, cols - c0)
            u, v, valid, no_height = maps.block(r0, c0, nr, nc)
            # cells the frame does not see point outside it: 0 by the constant border (valid
            # cells are clamped to the pixel centres, which is BORDER_REPLICATE for them)
            out = cv2.remap(img, u, v, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                            borderValue=0)
            yield r0, c0, out, valid, no_height


class _Maps:
    """Frame pixel maps of ortho blocks from the exact node values (bilinear between nodes)."""

    def __init__(self, heights, inv, transform, camera, jn, in_, nodes_a, nodes_b):
        self.heights, self.inv, self.transform, self.camera = heights, inv, transform, camera
        self.jn, self.in_, self.a, self.b = jn, in_, nodes_a, nodes_b
        # a typical height (for counting DEM holes only): a strided sample of <= ~10^5 cells
        step = max(1, int(np.sqrt(heights.size / 1e5)))
        sample = heights[::step, ::step]
        finite = sample[np.isfinite(sample)]
        self.level = float(np.median(finite)) if finite.size else 0.0
        self.f = np.float32(camera.focal_px)
        self.pp = (np.float32(camera.principal_point[0] - 0.5),  # OpenCV: pixel (0, 0) centre at 0
                   np.float32(camera.principal_point[1] - 0.5))

    def block(self, r0: int, c0: int, nr: int, nc: int):
        """(u, v, valid, no_height) of cells ``[r0, r0 + nr) x [c0, c0 + nc)``.

        ``u, v``: OpenCV pixel of the cells seen, clamped to the frame's pixel
        centres, :data:`~aerial_ldp.geo._ortho_kernel.OFF` elsewhere.
        """
        t, inv, cam = self.transform, self.inv, self.camera
        lens = cam.model != "SIMPLE_PINHOLE"
        u, v, valid, x_cam, no_height = pixel_maps(
            self.heights, np.array([inv.a, inv.c]), np.array([inv.e, inv.f]), t.c + 0.5 * t.a,
            t.f - 0.5 * t.a, t.a, r0, c0, nr, nc, self.in_.astype(np.int64),
            self.jn.astype(np.int64), self.a, self.b, float(cam.focal_px),
            float(cam.focal_y or cam.focal_px), float(self.pp[0]), float(self.pp[1]),
            float(cam.width), float(cam.height), lens, self.level)
        if lens:
            # the real lens: each ground cell goes through the distortion model to its raw pixel
            uv = cam.project_camera(x_cam.reshape(3, -1).T)
            with np.errstate(invalid="ignore"):
                u = (uv[:, 0] - 0.5).astype(np.float32).reshape(nr, nc)
                v = (uv[:, 1] - 0.5).astype(np.float32).reshape(nr, nc)
                valid = (u >= -0.5) & (u <= cam.width - 0.5) & (v >= -0.5) \
                    & (v <= cam.height - 0.5)  # NaN (off the DEM, behind) compares False
            u = np.where(valid, np.clip(u, 0, cam.width - 1), np.float32(OFF))
            v = np.where(valid, np.clip(v, 0, cam.height - 1), np.float32(OFF))
        return u, v, valid, no_height


def orthorectify(image: np.ndarray, camera: Camera, pose: Pose, dem: Dem, frame: LocalFrame,
                 bounds, gsd: float) -> Ortho:
    """Orthorectify ``image`` (taken by ``camera`` at ``pose``) over ``bounds``, in memory.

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
        For orthos larger than memory, write :func:`ortho_blocks` with
        :func:`aerial_ldp.io.geotiff.write_ortho_blocks` instead.
    """
    img = _check(image, camera, dem, frame)
    transform, rows, cols = ortho_grid(bounds, gsd)
    out = np.zeros((rows, cols, *img.shape[2:]), img.dtype)
    valid = np.zeros((rows, cols), bool)
    no_height = 0
    for r0, c0, block, ok, missing in ortho_blocks(img, camera, pose, dem, frame, transform,
                                                  rows, cols):
        out[r0:r0 + block.shape[0], c0:c0 + block.shape[1]] = block
        valid[r0:r0 + ok.shape[0], c0:c0 + ok.shape[1]] = ok
        no_height += missing
    return Ortho(out, valid, transform, dem.crs, no_height)
