"""Ground control points (rasterio ``GroundControlPoint``) from the consensus set.

References
----------
Fischler & Bolles (1981), Sec. IV.A: the consensus set of RANSAC/LD -- the
landmark-to-pixel correspondences consistent with the recovered pose -- is
exactly a set of verified control points.
"""

from __future__ import annotations

from rasterio.control import GroundControlPoint

from aerial_ldp._validate import as_array
from aerial_ldp.errors import InputError

__all__ = ["ground_control_points"]


def ground_control_points(pixels, points_crs, ids=None) -> list[GroundControlPoint]:
    """One GCP per correspondence.

    Parameters
    ----------
    pixels : (N, 2) array
        Image positions (x right, y down; the top-left pixel's centre is
        (0.5, 0.5), GDAL's own convention, so no shift).
    points_crs : (N, 3) array
        Ground coordinates (x, y, height) in the output CRS.
    ids : sequence of N, optional
        Landmark ids, written as the GCP ids.
    """
    uv = as_array(pixels, "pixels", (None, 2), finite=False)
    xyz = as_array(points_crs, "points_crs", (len(uv), 3), finite=False)
    ids = [str(i) for i in (ids if ids is not None else range(len(uv)))]
    if len(ids) != len(uv):
        raise InputError(f"`ids` must have {len(uv)} entries, got {len(ids)}")
    return [
        GroundControlPoint(row=float(p[1]), col=float(p[0]), x=float(g[0]), y=float(g[1]),
                           z=float(g[2]), id=i, info="aerial_ldp consensus")
        for p, g, i in zip(uv, xyz, ids, strict=True)
    ]
