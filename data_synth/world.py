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

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import rasterio
from pyproj import CRS
from rasterio.transform import Affine, from_origin

from aerial_ldp._jsonfile import read_json
from aerial_ldp.errors import DataFileError, InputError
from aerial_ldp.geo import LocalFrame
from data_synth.imagery import SceneOptions, burn_buildings, make_scene, paint_ortho
from data_synth.terrain import fractal_heights

__all__ = ["World", "make_world", "world_from_ortho", "FORMAT"]

FORMAT = "aerial_ldp.world/1"
DEFAULT_CRS = "EPSG:32610"
DEFAULT_CENTER = (570000.0, 4145000.0)


@dataclass(frozen=True, eq=False)
class World:
    """An ortho over a surface model, in a projected CRS, with its solving frame.

    Attributes
    ----------
    ortho : (H, W) or (H, W, 3) uint8 array
        The orthophoto (gray or RGB), north-up.
    ortho_transform : Affine
        Pixel-corner -> CRS transform of the ortho (rasterio convention).
    dem : (h, w) float32 array
        Surface heights, metres above the ellipsoid, at cell centres.
    dem_transform : Affine
        Pixel-corner -> CRS transform of the DEM.
    crs : str
        The CRS (as ``pyproj.CRS.to_string()``).
    frame : aerial_ldp.geo.LocalFrame
        The local ENU solving frame at the scene origin.
    root : Path or None
        The directory the world was loaded from / saved to.
    seed : int or None
        The generator seed (None for a user's ortho).
    meta : dict
        Everything else in ``world.json`` (sun, generator options, ...).
    """

    ortho: np.ndarray
    ortho_transform: Affine
    dem: np.ndarray
    dem_transform: Affine
    crs: str
    frame: LocalFrame
    root: Path | None = None
    seed: int | None = None
    meta: dict = field(default_factory=dict)

    # ------------------------------------------------------------------ paths
    @property
    def ortho_path(self) -> Path | None:
        return None if self.root is None else self.root / "ortho.tif"

    @property
    def dem_path(self) -> Path | None:
        return None if self.root is None else self.root / "dem.tif"

    @property
    def json_path(self) -> Path | None:
        return None if self.root is None else self.root / "world.json"

    # --------------------------------------------------------------- geometry
    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(left, bottom, right, top) of the ortho, CRS units."""
        return _bounds(self.ortho_transform, self.ortho.shape[:2])

    @property
    def gsd_m(self) -> float:
        return float(abs(self.ortho_transform.a))

    @property
    def dem_cell_m(self) -> float:
        return float(abs(self.dem_transform.a))

    @property
    def origin(self) -> np.ndarray:
        """(3,) scene origin in CRS coordinates (x, y, ellipsoidal height)."""
        return self.frame.origin

    def height_at(self, xy) -> np.ndarray:
        """(N,) bilinear surface heights at (N, 2) CRS positions (edge-clamped)."""
        xy = np.atleast_2d(np.asarray(xy, dtype=float))
        if xy.ndim != 2 or xy.shape[1] < 2:
            raise InputError(f"`xy` must have shape (N, 2), got {xy.shape}")
        col, row = _to_pixel(self.dem_transform, xy[:, 0], xy[:, 1])
        return bilinear(self.dem, col - 0.5, row - 0.5)

    def ground_enu(self, xy) -> np.ndarray:
        """(N, 3) local ENU of CRS positions (N, 2) lifted onto the surface."""
        xy = np.atleast_2d(np.asarray(xy, dtype=float))[:, :2]
        pts = np.column_stack([xy, self.height_at(xy)])
        return self.frame.enu_from_crs(pts)

    def ortho_pixel(self, xy) -> np.ndarray:
        """(N, 2) continuous ortho pixel positions (col, row) of CRS positions."""
        xy = np.atleast_2d(np.asarray(xy, dtype=float))
        return np.column_stack(_to_pixel(self.ortho_transform, xy[:, 0], xy[:, 1]))

    def crs_of_ortho_pixel(self, pixels) -> np.ndarray:
        """(N, 2) CRS positions of continuous ortho pixel positions (col, row)."""
        p = np.atleast_2d(np.asarray(pixels, dtype=float))
        a = self.ortho_transform
        return np.column_stack([a.c + a.a * p[:, 0] + a.b * p[:, 1],
                                a.f + a.d * p[:, 0] + a.e * p[:, 1]])

    def replace(self, **changes) -> "World":
        """A copy with some fields changed (e.g. a modified ``ortho`` / ``dem``)."""
        return dataclasses.replace(self, **changes)

    # --------------------------------------------------------------------- io
    def save(self, out_dir) -> "World":
        """Write ``world.json``, ``ortho.tif`` and ``dem.tif`` into ``out_dir``."""
        root = Path(out_dir)
        root.mkdir(parents=True, exist_ok=True)
        bands = 1 if self.ortho.ndim == 2 else self.ortho.shape[2]
        h, w = self.ortho.shape[:2]
        profile = dict(driver="GTiff", width=w, height=h, count=bands, dtype="uint8",
                       crs=self.crs, transform=self.ortho_transform, tiled=True,
                       blockxsize=256, blockysize=256, compress="deflate", zlevel=1)
        if bands == 3:
            profile["photometric"] = "RGB"
        with rasterio.open(root / "ortho.tif", "w", **profile) as dst:
            data = self.ortho[None] if bands == 1 else np.moveaxis(self.ortho, 2, 0)
            dst.write(data)
        dh, dw = self.dem.shape
        with rasterio.open(root / "dem.tif", "w", driver="GTiff", width=dw, height=dh, count=1,
                           dtype="float32", crs=self.crs, transform=self.dem_transform,
                           compress="deflate", zlevel=1, predictor=3) as dst:
            dst.write(self.dem.astype(np.float32)[None])
        doc = {
            "format": FORMAT,
            "crs": self.crs,
            "bounds": list(self.bounds),
            "seed": self.seed,
            "origin": self.frame.origin.tolist(),
            "frame": self.frame.as_dict(),
            "ortho": {"file": "ortho.tif", "gsd_m": self.gsd_m, "shape": list(self.ortho.shape)},
            "dem": {"file": "dem.tif", "cell_m": self.dem_cell_m, "shape": list(self.dem.shape),
                    "heights": "ellipsoidal metres, surface (terrain + buildings)"},
            **self.meta,
        }
        (root / "world.json").write_text(json.dumps(doc, indent=2))
        return self.replace(root=root)

    @classmethod
    def load(cls, world_dir) -> "World":
        """Read a world directory written by :meth:`save` (rasterio).

        Raises
        ------
        DataFileError
            A missing, corrupt or inconsistent file (the message names it).
        """
        root = Path(world_dir)
        jpath = root / "world.json"
        doc = read_json(jpath, "{path}: no world here (missing world.json)",
                        "{path}: unreadable world description ({error})")
        if doc.get("format") != FORMAT:
            raise DataFileError(f"{jpath}: format {doc.get('format')!r}, expected {FORMAT!r}")
        ortho, otr, ocrs = read_raster(root / doc["ortho"]["file"], kind="ortho")
        dem, dtr, dcrs = read_raster(root / doc["dem"]["file"], kind="dem")
        if ocrs != dcrs:
            raise DataFileError(f"{root / 'dem.tif'}: CRS {dcrs} differs from the ortho's {ocrs}")
        check_covers(dtr, dem.shape, otr, ortho.shape[:2], root / doc["dem"]["file"])
        meta = {k: v for k, v in doc.items()
                if k not in ("format", "crs", "bounds", "seed", "origin", "frame", "ortho", "dem")}
        return cls(ortho, otr, dem, dtr, ocrs, LocalFrame(ocrs, doc["origin"]), root,
                   doc.get("seed"), meta)


# ------------------------------------------------------------------ helpers
def _bounds(transform: Affine, shape) -> tuple[float, float, float, float]:
    h, w = shape
    x0, y0 = transform @ (0, 0)
    x1, y1 = transform @ (w, h)
    return (min(x0, x1), min(y0, y1), max(x0, x1), max(y0, y1))


def _to_pixel(transform: Affine, x, y) -> tuple[np.ndarray, np.ndarray]:
    inv = ~transform
    x, y = np.asarray(x, float), np.asarray(y, float)
    return inv.a * x + inv.b * y + inv.c, inv.d * x + inv.e * y + inv.f


def bilinear(grid: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Bilinear samples of ``grid`` at array-index positions (x = col, y = row), edge-clamped."""
    h, w = grid.shape
    x = np.clip(np.asarray(x, dtype=np.float64), 0.0, w - 1.0)
    y = np.clip(np.asarray(y, dtype=np.float64), 0.0, h - 1.0)
    x0 = np.minimum(np.floor(x).astype(np.intp), max(w - 2, 0))
    y0 = np.minimum(np.floor(y).astype(np.intp), max(h - 2, 0))
    fx, fy = x - x0, y - y0
    x1, y1 = np.minimum(x0 + 1, w - 1), np.minimum(y0 + 1, h - 1)
    g = grid
    top = g[y0, x0] * (1 - fx) + g[y0, x1] * fx
    bot = g[y1, x0] * (1 - fx) + g[y1, x1] * fx
    return top * (1 - fy) + bot * fy


def read_raster(path, *, kind: str) -> tuple[np.ndarray, Affine, str]:
    """Read an ortho (uint8 gray/RGB) or a DEM (float32) GeoTIFF, checking it.

    ``kind='ortho'`` converts other dtypes/band counts to uint8 gray or RGB;
    ``kind='dem'`` returns band 1 as float32 and rejects nodata cells.
    Raises DataFileError naming ``path`` for a missing, corrupt, truncated or
    CRS-less file.
    """
    path = Path(path)
    try:
        with rasterio.open(path) as src:
            if src.crs is None:
                raise DataFileError(f"{path}: the {kind} has no CRS (georeference it first)")
            if src.transform.b != 0 or src.transform.d != 0:
                raise DataFileError(f"{path}: the {kind} is rotated; a north-up grid is needed")
            crs = src.crs.to_string()
            transform = src.transform
            if kind == "dem":
                data = src.read(1, masked=True)
                if np.ma.is_masked(data) and data.mask.any():
                    raise DataFileError(
                        f"{path}: the DEM has {int(data.mask.sum())} nodata cells; fill them first")
                arr = np.asarray(data, dtype=np.float32)
            else:
                arr = _to_uint8_image(src.read(list(range(1, min(src.count, 3) + 1)))
                                      if src.count >= 3 else src.read(1)[None])
    except DataFileError:
        raise
    except rasterio.errors.RasterioIOError as error:
        raise DataFileError(f"{path}: cannot read the {kind} ({error})") from error
    except Exception as error:  # GDAL read errors on truncated files surface as several types
        raise DataFileError(f"{path}: corrupt or truncated {kind} ({error})") from error
    if kind == "dem" and not np.all(np.isfinite(arr)):
        raise DataFileError(f"{path}: the DEM has non-finite heights")
    return arr, transform, crs


def _to_uint8_image(bands: np.ndarray) -> np.ndarray:
    """(B, H, W) -> (H, W) or (H, W, 3) uint8, stretching other dtypes by percentiles."""
    if bands.dtype != np.uint8:
        lo, hi = np.percentile(bands, [0.5, 99.5])
        bands = np.clip((bands.astype(np.float64) - lo) / max(hi - lo, 1e-9) * 255, 0, 255)
        bands = bands.astype(np.uint8)
    return bands[0] if bands.shape[0] == 1 else np.ascontiguousarray(np.moveaxis(bands, 0, 2))


def check_covers(dem_tr: Affine, dem_shape, ortho_tr: Affine, ortho_shape, dem_path) -> None:
    """Raise DataFileError unless the DEM's extent contains the ortho's."""
    dl, db, dr, dt = _bounds(dem_tr, dem_shape)
    ol, ob, orr, ot = _bounds(ortho_tr, ortho_shape)
    tol = 1e-6 * max(abs(dem_tr.a), 1.0)
    if dl > ol + tol or db > ob + tol or dr < orr - tol or dt < ot - tol:
        raise DataFileError(
            f"{dem_path}: the DEM {dl:.1f},{db:.1f},{dr:.1f},{dt:.1f} does not cover the "
            f"ortho {ol:.1f},{ob:.1f},{orr:.1f},{ot:.1f} (left, bottom, right, top)")


def _to_utm(ortho: np.ndarray, transform: Affine, crs: str):
    """Reproject a (geographic-CRS) ortho onto the WGS 84 UTM zone of its centre."""
    from rasterio.warp import Resampling, calculate_default_transform, reproject
    from rasterio.warp import transform as warp_points

    h, w = ortho.shape[:2]
    l, b, r, t = _bounds(transform, (h, w))
    lon, lat = warp_points(crs, "EPSG:4326", [(l + r) / 2], [(b + t) / 2])
    zone = int((lon[0] + 180.0) // 6.0) % 60 + 1
    utm = f"EPSG:{(32600 if lat[0] >= 0 else 32700) + zone}"
    dst_tr, dw, dh = calculate_default_transform(crs, utm, w, h, l, b, r, t)
    src = ortho[None] if ortho.ndim == 2 else np.moveaxis(ortho, 2, 0)
    out = np.zeros((src.shape[0], dh, dw), np.uint8)
    reproject(src, out, src_transform=transform, src_crs=crs, dst_transform=dst_tr, dst_crs=utm,
              resampling=Resampling.bilinear, dst_nodata=0)
    return (out[0] if ortho.ndim == 2 else np.ascontiguousarray(np.moveaxis(out, 0, 2))), dst_tr, utm


def _scene_origin(ortho_tr, ortho_shape, dem, dem_tr, crs) -> LocalFrame:
    l, b, r, t = _bounds(ortho_tr, ortho_shape)
    cx, cy = (l + r) / 2, (b + t) / 2
    col, row = _to_pixel(dem_tr, np.array([cx]), np.array([cy]))
    hz = float(bilinear(dem, col - 0.5, row - 0.5)[0])
    return LocalFrame(crs, [cx, cy, hz])


# --------------------------------------------------------------- generators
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
