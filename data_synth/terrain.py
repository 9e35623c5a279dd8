"""Procedural terrain heights for the synthetic worlds.

Rolling fractal relief (a band-limited power-law spectrum, the usual model of
natural terrain) with a lake basin flattened at its water level. Buildings are
burnt into the same grid by :mod:`data_synth.imagery`, so the ``dem.tif`` of a
world is a *surface* model: terrain plus buildings (trees are paint only).

Heights are metres above the ellipsoid (the worlds write ellipsoidal heights;
``aerial_ldp.geo.LocalFrame`` treats the third CRS coordinate as such).

References
----------
Fischler & Bolles (1981), Sec. IV.E: landmarks carry known 3-D ground
coordinates; these grids give them.
"""

from __future__ import annotations

import numpy as np

from aerial_ldp.errors import InputError

__all__ = ["fractal_heights", "hillshade", "slope_lipschitz"]


def fractal_heights(
    shape: tuple[int, int],
    cell_m: float,
    relief_m: float,
    rng,
    *,
    base_m: float = 30.0,
    beta: float = 2.2,
    shortest_m: float = 40.0,
    longest_m: float = 4000.0,
) -> np.ndarray:
    """(H, W) float32 heights, ``base_m`` to ``base_m + relief_m``.

    Parameters
    ----------
    shape : (int, int)
        Grid rows and columns.
    cell_m : float
        Grid spacing, metres.
    relief_m : float
        Height range (max - min), metres; 0 gives flat ground at ``base_m``.
    rng : seed or Generator
    beta : float
        Spectral exponent of the amplitude (power ~ 1 / f**(2 beta)).
    shortest_m, longest_m : float
        Wavelength band kept; shorter detail would alias into the 2-5 m grid.
    """
    if relief_m < 0:
        raise InputError(f"`relief_m` must be >= 0, got {relief_m!r}")
    rng = np.random.default_rng(rng)
    h, w = shape
    if relief_m == 0:
        return np.full(shape, base_m, dtype=np.float32)
    fy = np.fft.fftfreq(h, d=cell_m)[:, None]
    fx = np.fft.rfftfreq(w, d=cell_m)[None, :]
    f = np.hypot(fx, fy)
    band = (f >= 1.0 / longest_m) & (f <= 1.0 / shortest_m)
    amp = np.where(band, np.maximum(f, 1e-12) ** -beta, 0.0)
    spectrum = amp * (rng.standard_normal(amp.shape) + 1j * rng.standard_normal(amp.shape))
    z = np.fft.irfft2(spectrum, s=(h, w))
    z -= z.min()
    peak = z.max()
    z = z / peak * relief_m if peak > 0 else z
    return (z + base_m).astype(np.float32)


def hillshade(dem: np.ndarray, cell_m: float, azimuth_deg: float,
              elevation_deg: float) -> np.ndarray:
    """(H, W) float32 Lambertian shading in [0, 1] of a north-up height grid.

    ``azimuth_deg`` is clockwise from north (the direction the sun is in),
    ``elevation_deg`` above the horizon. Rows run south (north-up raster).
    """
    dz_drow, dz_dcol = np.gradient(dem.astype(np.float64), cell_m)
    # east = +col, north = -row
    nx, ny = -dz_dcol, dz_drow
    norm = np.sqrt(nx * nx + ny * ny + 1.0)
    az, el = np.radians(azimuth_deg), np.radians(elevation_deg)
    sun = np.array([np.sin(az) * np.cos(el), np.cos(az) * np.cos(el), np.sin(el)])
    shade = (nx * sun[0] + ny * sun[1] + sun[2]) / norm
    return np.clip(shade, 0.0, 1.0).astype(np.float32)


def slope_lipschitz(dem: np.ndarray, cell_m: float) -> float:
    """Largest height change per metre between neighbouring cells."""
    d = max(np.abs(np.diff(dem, axis=0)).max(initial=0.0),
            np.abs(np.diff(dem, axis=1)).max(initial=0.0))
    return float(d) / cell_m
