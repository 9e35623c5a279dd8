"""A landmark's terrain: its height, the plane its chip is warped by, its relief.

Heights come from the DEM by bilinear sampling (any CRS). The matcher warps a
chip as one plane, so each landmark carries the least-squares terrain plane
under its chip (or, across a ridge or valley, under its feature patch), and
the planarity rule of the selection measures how far the terrain under the
feature patch departs from a plane.

References
----------
Fischler & Bolles (1981), Sec. IV.E (landmarks located by cross correlation).
"""

from __future__ import annotations

import numpy as np

from aerial_ldp.errors import DataFileError
from aerial_ldp.geo.dem import sample_dem
from aerial_ldp.io.raster import Raster

__all__ = ["candidate_terrain", "max_relief_of", "build_chip_affine", "check_dem_covers",
           "warn_coarse_dem"]


def _terrain_plane(dem: Raster, x: np.ndarray, y: np.ndarray, crs, half_m: float, n: int = 5):
    """The least-squares terrain plane over a square around each point.

    Returns (offset, dz/dx, dz/dy, max |residual| from the plane, samples,
    RMS residual) per point, ``samples`` (N, n * n) the DEM heights on the
    square's grid (:func:`_square`); NaN where the square leaves the DEM.
    """
    gx, gy = _square(half_m, n)
    zs = sample_dem(dem, (x[:, None] + gx).ravel(), (y[:, None] + gy).ravel(), crs)
    zs = zs.reshape(len(x), n * n)
    design = np.column_stack([np.ones(n * n), gx, gy])
    coef = zs @ np.linalg.pinv(design).T  # (N, 3): offset, slope x, slope y
    off = zs - coef @ design.T
    relief = np.max(np.abs(off), axis=1)
    # the plane's 3 parameters are fitted to the n * n samples: RMS with n * n - 3 dof
    rms = np.sqrt(np.sum(off * off, axis=1) / (n * n - 3))
    return coef[:, 0], coef[:, 1], coef[:, 2], relief, zs, rms


def _square(half_m: float, n: int = 5) -> tuple[np.ndarray, np.ndarray]:
    """(n * n,) x and y offsets of an n x n grid over a square of half-side ``half_m``."""
    g = np.linspace(-half_m, half_m, n)
    return tuple(a.ravel() for a in np.meshgrid(g, g))


def candidate_terrain(cols: np.ndarray, rows: np.ndarray, transform, crs, gsd: float,
                      dem: Raster | None, height: float | None,
                      options, *, ground_gsd_m: float | None = None) -> dict[str, np.ndarray]:
    """CRS ``x, y``, DEM height ``z``, terrain slope ``zx, zy``, ``relief`` and
    ``roughness`` per candidate.

    ``relief``: the largest departure of the DEM from the feature patch's
    plane (the relief rule's quantity); ``roughness``: its RMS, how far the
    DEM's height at the feature may be from the surface the ortho shows (a
    roof edge, a tree, a wall in a DSM), the landmark's height uncertainty
    (:mod:`aerial_ldp.frontend.control`).

    ``gsd``: the ortho's pixel in CRS units (the chip's and the patch's squares);
    ``ground_gsd_m``: in metres (the relief rule's default limit), default ``gsd``.
    ``options``: the :class:`~aerial_ldp.frontend.landmarks.LandmarkOptions`
    (``chip_px``, ``feature_px``, ``max_relief_m``; not imported here: the
    options' module imports this one).
    """
    centre_c, centre_r = cols + 0.5, rows + 0.5  # continuous pixel centres
    t = transform
    x = t.a * centre_c + t.b * centre_r + t.c
    y = t.d * centre_c + t.e * centre_r + t.f
    if dem is not None:
        z = sample_dem(dem, x, y, crs)
        _, zx, zy, _, _, _ = _terrain_plane(dem, x, y, crs, 0.5 * options.chip_px * gsd)
        _, fx, fy, relief, zs, rough = _terrain_plane(dem, x, y, crs,
                                                      0.5 * options.feature_px * gsd)
        # the chip is warped as one plane and matched by templates about a feature patch
        # wide: the chip's plane (more DEM samples, less of the DEM's noise) where it fits
        # the terrain under the patch as well as the relief rule asks, else the patch's own
        gx, gy = _square(0.5 * options.feature_px * gsd)
        off_chip = zs - zx[:, None] * gx - zy[:, None] * gy  # the chip plane's residuals + offset
        # a patch wholly off the DEM has no mean (NaN, and no warning for the user)
        seen = np.isfinite(off_chip)
        n_seen = seen.sum(axis=1, keepdims=True)
        mean = np.where(seen, off_chip, 0.0).sum(axis=1, keepdims=True) / np.maximum(n_seen, 1)
        mean[n_seen == 0] = np.nan
        misfit = np.max(np.abs(off_chip - mean), axis=1)
        # a chip across a ridge, not a rough DEM: the patch's plane must also fit it
        # markedly better (with half the misfit at most)
        limit = max_relief_of(options, gsd if ground_gsd_m is None else ground_gsd_m)
        local = (misfit > limit) & (relief <= 0.5 * misfit)
        zx, zy = np.where(local, fx, zx), np.where(local, fy, zy)
    else:
        z = np.full(len(x), float(height))
        zx = zy = relief = rough = np.zeros(len(x))
    return {"x": x, "y": y, "z": z, "zx": zx, "zy": zy, "relief": relief, "roughness": rough}


def max_relief_of(options, gsd: float) -> float:
    """The relief rule's limit, m: ``max_relief_m``, or 3 ortho pixels."""
    return 3.0 * gsd if options.max_relief_m is None else float(options.max_relief_m)


def build_chip_affine(transform, x, y, z, zx, zy, chip_px: int) -> np.ndarray:
    """(N, 3, 3) chip pixel -> CRS (x, y, height) on each landmark's terrain plane."""
    t = transform
    n = len(x)
    c = chip_px / 2.0
    a_u = np.tile([t.a, t.d, 0.0], (n, 1))
    a_v = np.tile([t.b, t.e, 0.0], (n, 1))
    a_u[:, 2] = zx * a_u[:, 0] + zy * a_u[:, 1]
    a_v[:, 2] = zx * a_v[:, 0] + zy * a_v[:, 1]
    b = np.column_stack([x, y, z]) - c * a_u - c * a_v
    return np.stack([a_u, a_v, b], axis=2)


def check_dem_covers(found: dict[str, np.ndarray], dem, ortho_path) -> None:
    """A DEM under none of the candidates is a :class:`DataFileError` naming it."""
    if dem is not None and len(found["z"]) and np.all(np.isnan(found["z"])):
        path = getattr(dem, "path", dem)
        raise DataFileError(f"DEM {str(path)!r} does not cover the ortho {str(ortho_path)!r}")


def warn_coarse_dem(path, transform, crs, shape, ortho_gsd_m: float, options) -> None:
    """Warn (:class:`~aerial_ldp.errors.AerialLDPWarning`) when the DEM's cells are wider
    than the feature patch the relief rule tests: the relief within a cell (a roof, a
    wall, a tree) is then in neither the landmarks' heights nor the rule."""
    import warnings

    from aerial_ldp.errors import AerialLDPWarning
    from aerial_ldp.geo.crs import ground_pixel_m

    cell = ground_pixel_m(transform, crs, shape)
    patch = options.feature_px * ortho_gsd_m
    if cell > patch:
        warnings.warn(
            f"DEM `{path}` has {cell:.3g} m cells, wider than the {patch:.3g} m feature patch "
            f"the relief rule tests ({options.feature_px} ortho pixels of {ortho_gsd_m:.3g} "
            "m): the relief within a cell (roofs, walls, trees) is not in the landmarks' "
            "heights, and poses may be off by about a metre; a DSM of about the ortho's "
            "resolution avoids it", AerialLDPWarning, stacklevel=3)

