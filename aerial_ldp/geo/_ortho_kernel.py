"""The orthorectifier's per-cell pass, compiled: DEM height, camera ray, frame pixel.

One loop over a block's cells (numba, ``cache=True`` like every kernel of the
package; ``make venv`` compiles it, :mod:`aerial_ldp.georef.warmup`): each
cell's height by bilinear DEM sampling (NaN where a neighbour is off the DEM,
as ``cv2.remap`` with a NaN border), its camera-frame coordinates
``x_cam = A + h B`` with ``A``, ``B`` interpolated bilinearly between the
exactly transformed nodes, and its frame pixel. Fused, it reads and writes
each cell once instead of the ~30 full-array passes of the numpy form.

A cell seen by the frame is clamped to the frame's pixel centres (a bilinear
sample within half a pixel of the edge is the edge pixel, as
``BORDER_REPLICATE`` gives it); a cell it does not see points well outside
the frame, so ``cv2.remap`` with ``BORDER_CONSTANT`` makes it 0 without a
mask pass over the sampled bands (the same ortho, bit for bit, at a third of
the sampling time).

References
----------
Fischler & Bolles (1981), Sec. IV.E: with the camera's location and attitude
known, every ground point maps to an image point.
"""

from __future__ import annotations

import numba
import numpy as np

_JIT = dict(cache=True, nogil=True, error_model="numpy")


@numba.njit(**_JIT)
def _node_interval(k: int, nodes: np.ndarray):
    """(interval index, fraction) of cell index ``k`` between the node indices ``nodes``."""
    n = nodes.shape[0]
    lo = 0
    while lo + 2 < n and nodes[lo + 1] <= k:
        lo += 1
    width = nodes[lo + 1] - nodes[lo]
    return lo, (k - nodes[lo]) / width if width > 0 else 0.0


OFF = -4.0  # a pixel position whose 2 x 2 neighbourhood is all outside the frame


@numba.njit(**_JIT)
def pixel_maps(heights, dem_ac, dem_ef, x_first, y_first, gsd, r0, c0, nr, nc, node_rows,
               node_cols, nodes_a, nodes_b, fx, fy, ppx, ppy, width, height, lens, level):
    """(u, v, valid, x_cam, no_height) frame pixel maps (OpenCV convention) of a block.

    ``u, v`` (nr, nc) float32: the OpenCV pixel (pixel 0's centre at 0) of
    every cell the frame sees, clamped to its pixel centres; :data:`OFF`
    elsewhere.

    Parameters
    ----------
    heights : (H, W) float32 DEM
    dem_ac, dem_ef : (2,) float64
        DEM column = a x + c, row = e y + f (north-up inverse transform).
    x_first, y_first : float
        CRS x of column 0's and y of row 0's cell centres (of the whole grid).
    gsd : float
    r0, c0, nr, nc : int
        The block: first row/column and size, in grid cells.
    node_rows, node_cols : (ni,), (nj,) int64
        Grid cell indices of the nodes.
    nodes_a, nodes_b : (ni, nj, 3) float64
        ``R (e0 - C)`` and ``R dh`` at the nodes.
    fx, fy, ppx, ppy, width, height : float
        Pinhole camera; ``ppx, ppy`` already in OpenCV's convention (pixel 0
        centre at 0).
    lens : bool
        The camera distorts: leave ``u, v`` to the caller and return every
        cell's camera-frame coordinates ``x_cam`` (3, nr, nc) (NaN where the
        cell is off the DEM or behind the camera); otherwise ``x_cam`` is
        (3, 1, 1) and unused.
    level : float
        A typical terrain height: ``no_height`` counts the cells without a DEM
        height (off the DEM, nodata) that the frame would see at that height.
    """
    u = np.full((nr, nc), OFF, np.float32)
    v = np.full((nr, nc), OFF, np.float32)
    valid = np.zeros((nr, nc), np.bool_)
    x_cam = np.full((3, nr, nc) if lens else (3, 1, 1), np.nan)
    no_height = 0
    umax, vmax = width - 1.0, height - 1.0
    H, W = heights.shape
    kc = np.empty(nc, np.int64)
    sc = np.empty(nc)
    dcol = np.empty(nc)
    for j in range(nc):
        kc[j], sc[j] = _node_interval(c0 + j, node_cols)
        dcol[j] = dem_ac[0] * (x_first + (c0 + j) * gsd) + dem_ac[1] - 0.5
    nj = node_cols.shape[0]
    row_a = np.empty((nj, 3))
    row_b = np.empty((nj, 3))
    for i in range(nr):
        ki, t = _node_interval(r0 + i, node_rows)
        # the nodes' values interpolated to this row once: per cell only the column weight is left
        for k in range(nj):
            for q in range(3):
                row_a[k, q] = (1 - t) * nodes_a[ki, k, q] + t * nodes_a[ki + 1, k, q]
                row_b[k, q] = (1 - t) * nodes_b[ki, k, q] + t * nodes_b[ki + 1, k, q]
        drow = dem_ef[0] * (y_first - (r0 + i) * gsd) + dem_ef[1] - 0.5
        r_lo = int(np.floor(drow))
        fr = drow - r_lo
        row_ok = r_lo >= 0 and r_lo + 1 <= H - 1
        for j in range(nc):
            h = np.nan
            c_lo = int(np.floor(dcol[j]))
            if row_ok and c_lo >= 0 and c_lo + 1 <= W - 1:
                fc = dcol[j] - c_lo
                h = ((1 - fr) * ((1 - fc) * heights[r_lo, c_lo] + fc * heights[r_lo, c_lo + 1])
                     + fr * ((1 - fc) * heights[r_lo + 1, c_lo]
                             + fc * heights[r_lo + 1, c_lo + 1]))
            missing = not np.isfinite(h)
            if missing:
                h = level
            kj = kc[j]
            s = sc[j]
            x = ((1 - s) * (row_a[kj, 0] + h * row_b[kj, 0])
                 + s * (row_a[kj + 1, 0] + h * row_b[kj + 1, 0]))
            y = ((1 - s) * (row_a[kj, 1] + h * row_b[kj, 1])
                 + s * (row_a[kj + 1, 1] + h * row_b[kj + 1, 1]))
            z = ((1 - s) * (row_a[kj, 2] + h * row_b[kj, 2])
                 + s * (row_a[kj + 1, 2] + h * row_b[kj + 1, 2]))
            if z <= 0:
                continue
            uu = fx * x / z + ppx
            vv = fy * y / z + ppy
            if missing:
                # a hole in the DEM the frame sees (pinhole at the typical height): counted
                if uu >= -0.5 and uu <= width - 0.5 and vv >= -0.5 and vv <= height - 0.5:
                    no_height += 1
                continue
            if lens:
                x_cam[0, i, j], x_cam[1, i, j], x_cam[2, i, j] = x, y, z
                continue
            if uu >= -0.5 and uu <= width - 0.5 and vv >= -0.5 and vv <= height - 0.5:
                u[i, j] = min(max(uu, 0.0), umax)
                v[i, j] = min(max(vv, 0.0), vmax)
                valid[i, j] = True
    return u, v, valid, x_cam, no_height
