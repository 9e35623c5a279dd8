"""The renderer's per-world surface model: ENU -> DEM grid polynomial and max pyramid.

Prepared once per world (cached weakly by the World): a quadratic map from
local ENU to (DEM column, DEM row, ellipsoidal height) fitted to pyproj
samples, max-filtered DEM copies that bound the terrain around a ray, and
the DEM's bilinear corner grids. See :mod:`data_synth.render`.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import maximum_filter

from data_synth._rasters import _bounds
from data_synth.world import World

__all__ = ["FitReport", "fit_report"]

_LEVELS = (1, 4, 16, 64, 256)  # max-filter radii, DEM cells


@dataclass(frozen=True)
class FitReport:
    """Quality of the quadratic ENU -> DEM-grid map of a world."""

    max_error_m: float
    n_samples: int


@dataclass
class _Prepared:
    dem: np.ndarray                 # (h, w) float32
    corners: list[np.ndarray]       # z[i, j], z[i, j+1], z[i+1, j], z[i+1, j+1] (edge-padded)
    maxmaps: list[np.ndarray]       # per level, (h, w) float32
    radii: np.ndarray               # (L,) cells
    lin: np.ndarray                 # (3, 3) b_k (rows: col, row, h), ENU in km
    quad: np.ndarray                # (3, 3, 3) Q_k, ENU in km
    const: np.ndarray               # (3,) a_k
    zmin: float
    zmax: float
    ortho_from_dem: np.ndarray      # (2, 3) ortho index from DEM index (affine)
    fit: FitReport
    blurred: dict


_CACHE: "weakref.WeakKeyDictionary[World, _Prepared]" = weakref.WeakKeyDictionary()


def _prepare(world: World) -> _Prepared:
    prep = _CACHE.get(world)
    if prep is not None:
        return prep
    dem = np.ascontiguousarray(world.dem, dtype=np.float32)
    h, w = dem.shape
    # conservative bounds: the bilinear surface within r cells of a point lies
    # under the max of the cells within r + 1 of its cell
    maxmaps = [maximum_filter(dem, size=2 * r + 3, mode="nearest") for r in _LEVELS]
    zmin, zmax = float(dem.min()), float(dem.max())
    # fit ENU -> (x, y, h) CRS on a lattice over the world, heights spanning the DEM
    l, b, r, t = _bounds(world.dem_transform, dem.shape)
    mx, my = 0.1 * (r - l), 0.1 * (t - b)
    gx, gy, gz = np.meshgrid(np.linspace(l - mx, r + mx, 13), np.linspace(b - my, t + my, 13),
                             np.linspace(zmin - 20.0, zmax + 20.0, 5), indexing="ij")
    crs_pts = np.column_stack([gx.ravel(), gy.ravel(), gz.ravel()])
    enu = world.frame.enu_from_crs(crs_pts)
    tr = world.dem_transform
    inv = ~tr
    target = np.column_stack([
        inv.a * crs_pts[:, 0] + inv.b * crs_pts[:, 1] + inv.c - 0.5,   # DEM column index
        inv.d * crs_pts[:, 0] + inv.e * crs_pts[:, 1] + inv.f - 0.5,   # DEM row index
        crs_pts[:, 2],
    ])
    M = _monomials(enu / 1000.0)
    coef, *_ = np.linalg.lstsq(M, target, rcond=None)
    resid = M @ coef - target
    err_m = float(np.max(np.abs(resid[:, :2])) * world.dem_cell_m)
    err_m = max(err_m, float(np.max(np.abs(resid[:, 2]))))
    const = coef[0]
    lin = coef[1:4].T  # (3 outputs, 3 inputs)
    quad = np.zeros((3, 3, 3))
    idx = [(0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)]
    for m, (i, j) in enumerate(idx):
        c = coef[4 + m]
        if i == j:
            quad[:, i, i] = c
        else:
            quad[:, i, j] = quad[:, j, i] = c / 2
    # ortho index from DEM index (both north-up in the same CRS)
    oi = ~world.ortho_transform
    A = np.array([[oi.a, oi.b, oi.c], [oi.d, oi.e, oi.f], [0, 0, 1]]) @ \
        np.array([[tr.a, tr.b, tr.c], [tr.d, tr.e, tr.f], [0, 0, 1]])
    # dem index (i + 0.5 is the pixel coordinate) -> ortho index (minus 0.5)
    shift_in = np.array([[1, 0, 0.5], [0, 1, 0.5], [0, 0, 1]])
    shift_out = np.array([[1, 0, -0.5], [0, 1, -0.5], [0, 0, 1]])
    ortho_from_dem = (shift_out @ A @ shift_in)[:2]
    pad = np.pad(dem, ((0, 1), (0, 1)), mode="edge")
    corners = [np.ascontiguousarray(c) for c in
               (pad[:-1, :-1], pad[:-1, 1:], pad[1:, :-1], pad[1:, 1:])]
    prep = _Prepared(dem, corners, maxmaps, np.asarray(_LEVELS, float), lin, quad, const, zmin, zmax,
                     ortho_from_dem, FitReport(err_m, len(M)), {})
    _CACHE[world] = prep
    return prep


def _monomials(P: np.ndarray) -> np.ndarray:
    e, n, u = P.T
    return np.column_stack([np.ones_like(e), e, n, u, e * e, e * n, e * u, n * n, n * u, u * u])


def fit_report(world: World) -> FitReport:
    """How well the renderer's ENU -> DEM-grid polynomial fits pyproj on ``world``."""
    return _prepare(world).fit
