"""Procedural and user-supplied worlds: :func:`make_world` and :func:`world_from_ortho`.

References
----------
Fischler & Bolles (1981), Sec. IV.E: the landmarks' 3-D coordinates and chips
come from such a world.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pyproj import CRS
from rasterio.transform import from_origin

from aerial_ldp.errors import DataFileError, InputError
from aerial_ldp.geo import LocalFrame
from aerial_ldp.geo.dem import bilinear
from data_synth._rasters import _bounds, _to_pixel, _to_utm, check_covers, read_raster
from data_synth._world import World
from data_synth.imagery import SceneOptions, burn_buildings, make_scene, paint_ortho
from data_synth.terrain import fractal_heights

__all__ = ["make_world", "world_from_ortho", "DEFAULT_CRS", "DEFAULT_CENTER"]

DEFAULT_CRS = "EPSG:32610"
DEFAULT_CENTER = (570000.0, 4145000.0)


def _scene_origin(ortho_tr, ortho_shape, dem, dem_tr, crs) -> LocalFrame:
    l, b, r, t = _bounds(ortho_tr, ortho_shape)
    cx, cy = (l + r) / 2, (b + t) / 2
    col, row = _to_pixel(dem_tr, np.array([cx]), np.array([cy]))
    hz = float(bilinear(dem, col - 0.5, row - 0.5)[0])
    return LocalFrame(crs, [cx, cy, hz])


@dataclasses.dataclass
class WorldParts:
    """What :func:`make_world` draws before painting: the random stream at that
    point (``rng``), terrain, water, vector content, grids."""

    rng: np.random.Generator
    terrain: np.ndarray
    water: np.ndarray
    content: object
    dem_tr: object
    ortho_tr: object
    shape: tuple[int, int]
    options: SceneOptions
    w_m: float
    h_m: float


def generate_parts(*, size_m, gsd_m, dem_cell_m, relief_m, center, base_height_m, scene,
                   seed) -> WorldParts:
    """Terrain and content of :func:`make_world` (same arguments), before the ortho is painted."""
    w_m, h_m = (float(v) for v in size_m)
    if not (w_m > 0 and h_m > 0):
        raise InputError(f"`size_m` must be positive, got {size_m!r}")
    if not gsd_m > 0 or not dem_cell_m >= gsd_m:
        raise InputError(f"`gsd_m` must be positive and `dem_cell_m` >= it, got {gsd_m}, {dem_cell_m}")
    ratio = dem_cell_m / gsd_m
    if abs(ratio - round(ratio)) > 1e-9:
        raise InputError(f"`dem_cell_m` must be a multiple of `gsd_m`, got {dem_cell_m}, {gsd_m}")
    rng = np.random.default_rng(seed)
    cols_d, rows_d = int(round(w_m / dem_cell_m)), int(round(h_m / dem_cell_m))
    w_m, h_m = cols_d * dem_cell_m, rows_d * dem_cell_m
    left = np.floor((center[0] - w_m / 2) / dem_cell_m) * dem_cell_m
    top = np.floor((center[1] + h_m / 2) / dem_cell_m) * dem_cell_m
    dem_tr = from_origin(left, top, dem_cell_m, dem_cell_m)
    ortho_tr = from_origin(left, top, gsd_m, gsd_m)
    shape = (int(round(h_m / gsd_m)), int(round(w_m / gsd_m)))

    opt = scene or SceneOptions()
    terrain = fractal_heights((rows_d, cols_d), dem_cell_m, relief_m, rng, base_m=base_height_m)
    water = np.zeros(terrain.shape, bool)
    if opt.water_fraction > 0 and relief_m > 0:
        level = float(np.quantile(terrain, opt.water_fraction))
        water = terrain <= level
        terrain = np.maximum(terrain, level).astype(np.float32)
    content = make_scene(w_m, h_m, rng, opt)
    # no buildings in the water
    keep = []
    for b in content.buildings:
        i, j = int(b.cy / dem_cell_m), int(b.cx / dem_cell_m)
        if 0 <= i < rows_d and 0 <= j < cols_d and not water[i, j]:
            keep.append(b)
    content.buildings = keep
    return WorldParts(rng, terrain, water, content, dem_tr, ortho_tr, shape, opt, w_m, h_m)


def make_world(
    out_dir=None,
    *,
    size_m: tuple[float, float] = (4500.0, 2000.0),
    gsd_m: float = 0.5,
    dem_cell_m: float = 2.0,
    relief_m: float = 150.0,
    center: tuple[float, float] = DEFAULT_CENTER,
    crs: str = DEFAULT_CRS,
    base_height_m: float = 30.0,
    sun_azimuth_deg: float = 160.0,
    sun_elevation_deg: float = 50.0,
    scene: SceneOptions | None = None,
    seed: int = 0,
) -> World:
    """A procedural world: fractal terrain, fields, roads, town, water, trees.

    Parameters
    ----------
    out_dir : path, optional
        Where to write the world (``world.json``, ``ortho.tif``, ``dem.tif``);
        None keeps it in memory only.
    size_m : (float, float)
        East-west and north-south extent, metres. The default (4.5 x 2 km) holds
        the default flight (6 frames from 4,000 ft, 60 % overlap, heading east).
    gsd_m : float
        Ortho ground sample distance, metres (<= 0.5 for the product).
    dem_cell_m : float
        DEM cell size, metres (a multiple of ``gsd_m``).
    relief_m : float
        Terrain height range (before buildings), metres.
    center : (float, float)
        Centre of the world in ``crs``.
    crs : str
        A projected CRS in metres.
    base_height_m : float
        Lowest terrain height, metres above the ellipsoid.
    sun_azimuth_deg, sun_elevation_deg : float
        The ortho's sun (shading and cast shadows); recorded in ``world.json``.
    scene : SceneOptions, optional
        Densities of the content layers.
    seed : int
        Everything random derives from it.

    Returns
    -------
    World
    """
    g = generate_parts(size_m=size_m, gsd_m=gsd_m, dem_cell_m=dem_cell_m, relief_m=relief_m,
                       center=center, base_height_m=base_height_m, scene=scene, seed=seed)
    rng, terrain, water, content = g.rng, g.terrain, g.water, g.content
    dem_tr, ortho_tr, shape, opt, w_m, h_m = g.dem_tr, g.ortho_tr, g.shape, g.options, g.w_m, g.h_m
    ortho = paint_ortho(content, terrain, dem_cell_m, gsd_m, shape, rng,
                        sun_azimuth_deg=sun_azimuth_deg, sun_elevation_deg=sun_elevation_deg,
                        water_mask=water)
    dem = burn_buildings(terrain, content.buildings, dem_cell_m).astype(np.float32)
    frame = _scene_origin(ortho_tr, shape, dem, dem_tr, crs)
    meta = {
        "sun": {"azimuth_deg": sun_azimuth_deg, "elevation_deg": sun_elevation_deg},
        "generator": {"name": "data_synth.make_world", "size_m": [w_m, h_m], "gsd_m": gsd_m,
                      "dem_cell_m": dem_cell_m, "relief_m": relief_m,
                      "base_height_m": base_height_m, "scene": dataclasses.asdict(opt),
                      "n_buildings": len(content.buildings), "n_trees": int(len(content.trees))},
    }
    world = World(ortho, ortho_tr, dem, dem_tr, crs, frame, None, int(seed), meta)
    return world.save(out_dir) if out_dir is not None else world


def world_from_ortho(
    out_dir,
    ortho_path,
    dem_path=None,
    *,
    height_m: float = 0.0,
    dem_cell_m: float | None = None,
) -> World:
    """A world from a user's own ortho (any CRS rasterio reads) and optional DEM.

    Parameters
    ----------
    out_dir : path or None
        Where to write the world directory; None keeps it in memory.
    ortho_path : path
        A georeferenced image (GeoTIFF or any GDAL raster with a CRS). Non-uint8
        data are stretched to uint8; 4+ bands keep the first three.
    dem_path : path, optional
        Heights (m, ellipsoidal) covering the ortho; reprojected onto the
        ortho's CRS if needed. None -> flat ground at ``height_m``.
    height_m : float
        Ground height when there is no DEM.
    dem_cell_m : float, optional
        DEM cell when reprojecting or making a flat DEM (default: 4 ortho pixels).

    Raises
    ------
    DataFileError
        The ortho has no CRS, a file is corrupt/truncated, or the DEM does not
        cover the ortho.
    """
    from rasterio.warp import Resampling, reproject

    ortho, otr, crs = read_raster(ortho_path, kind="ortho")
    source_crs = crs
    if not CRS.from_user_input(crs).is_projected:
        # solving and gross-error sizes need metres: go to the ortho's UTM zone
        ortho, otr, crs = _to_utm(ortho, otr, crs)
    oshape = ortho.shape[:2]
    if abs(otr.a + otr.e) > 1e-9 * abs(otr.a):
        raise DataFileError(f"{ortho_path}: non-square ortho pixels are not supported")
    cell = float(dem_cell_m or 4 * abs(otr.a))
    l, b, r, t = _bounds(otr, oshape)
    dshape = (int(np.ceil((t - b) / cell)), int(np.ceil((r - l) / cell)))
    dtr = from_origin(l, t, cell, cell)
    if dem_path is None:
        dem = np.full(dshape, float(height_m), np.float32)
    else:
        src_dem, src_tr, src_crs = read_raster(dem_path, kind="dem")
        if src_crs == crs:
            check_covers(src_tr, src_dem.shape, otr, oshape, dem_path)
        else:
            from rasterio.warp import transform_bounds
            dl, db, dr, dt = transform_bounds(crs, src_crs, l, b, r, t)
            sl, sb, sr, st = _bounds(src_tr, src_dem.shape)
            if dl < sl or db < sb or dr > sr or dt > st:
                raise DataFileError(f"{dem_path}: the DEM does not cover the ortho {ortho_path}")
        dem = np.full(dshape, np.nan, np.float32)
        reproject(src_dem, dem, src_transform=src_tr, src_crs=src_crs, dst_transform=dtr,
                  dst_crs=crs, resampling=Resampling.bilinear, dst_nodata=np.nan)
        if not np.all(np.isfinite(dem)):
            # cells at the very edge that fell outside: take the nearest valid height
            from scipy.ndimage import distance_transform_edt
            bad = ~np.isfinite(dem)
            if bad.all():
                raise DataFileError(f"{dem_path}: the DEM does not cover the ortho {ortho_path}")
            idx = distance_transform_edt(bad, return_distances=False, return_indices=True)
            dem = dem[tuple(idx)]
    frame = _scene_origin(otr, oshape, dem, dtr, crs)
    meta = {"sun": None, "generator": {"name": "data_synth.world_from_ortho",
                                       "ortho": str(ortho_path), "ortho_crs": source_crs,
                                       "dem": None if dem_path is None else str(dem_path),
                                       "height_m": None if dem_path else height_m}}
    world = World(ortho, otr, dem.astype(np.float32), dtr, crs, frame, None, None, meta)
    return world.save(out_dir) if out_dir is not None else world
