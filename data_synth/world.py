"""Synthetic (or user-supplied) aerial worlds: an orthophoto over a surface model.

A world on disk is a directory::

    world.json   format, CRS, bounds, seed, scene origin, grids, sun, generator
    ortho.tif    GeoTIFF, uint8 RGB (3 bands) or gray (1 band), GSD <= 0.5 m
    dem.tif      GeoTIFF, float32 heights (m, ellipsoidal) of the visible surface
                 (terrain + buildings), same CRS, covering the ortho (2-5 m cells)

Both rasters are north-up grids in a projected CRS (default UTM zone 10N,
EPSG:32610, near Menlo Park). Raster values sit at cell centres (GDAL
"area" convention): the continuous pixel position of the centre of cell
(row i, col j) is (j + 0.5, i + 0.5), as for frame pixels (docs/conventions.md).

The solving frame of the world is :class:`aerial_ldp.geo.LocalFrame` at the
scene origin (the centre of the ortho at DEM height): every pose of a flight
is ``cam_from_world`` in that ENU frame.

References
----------
Fischler & Bolles (1981), Sec. IV.E: the landmarks' 3-D coordinates and chips
come from such a world.
"""

from __future__ import annotations

# the World record (with its directory I/O), the raster helpers and the
# generators live in their own modules; their names stay importable from here
from data_synth._rasters import (_bounds, _to_pixel, _to_uint8_image, _to_utm,  # noqa: F401
                                 bilinear, check_covers, read_raster)
from data_synth._world import FORMAT, World
from data_synth._world_gen import (DEFAULT_CENTER, DEFAULT_CRS, _scene_origin,  # noqa: F401
                                   make_world, world_from_ortho)

__all__ = ["World", "make_world", "world_from_ortho", "FORMAT"]
