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

from data_synth._world import FORMAT, World
from data_synth._world_gen import make_world, world_from_ortho

__all__ = ["World", "make_world", "world_from_ortho", "FORMAT"]
