"""Landmarks from an orthophoto of any size: tiled reads, bounded memory, resumable.

The ortho is never read whole. It is cut into tiles aligned to its own
blocks (``LandmarkOptions.tile_px``, rounded up to whole blocks); each tile
is read through a rasterio window with a halo (the feature half-side + the
uniqueness search radius, :func:`~aerial_ldp.frontend.landmarks.select_halo_px`)
so that the corner response, the local-maximum test and the uniqueness NCC
of every candidate see exactly the pixels the whole ortho would give them.

1. **Detect** (per tile, in parallel): candidates of the ``min_distance_px``
   cells the tile owns (a cell belongs to the tile holding its top-left
   pixel), their uniqueness and their terrain (heights and slope from a DEM
   window read for the tile). Written atomically to ``OUT.tiles/``.
2. **Choose** (client): the global rules across tile borders --
   quality against the strongest candidate of the whole ortho, the
   strongest per spread cell, spread order, minimum distance
   (:func:`~aerial_ldp.frontend.landmarks.choose_landmarks`). Exactly the
   landmarks of the untiled selection (``tests/frontend/test_landmark_tiles.py``).
3. **Chips** (per tile holding landmarks, in parallel): cut from a window
   of the tile + a half chip, written atomically, then copied into the
   chip store.

A rerun with the same ortho, DEM and options skips every tile whose result
file exists (a killed run resumes); other inputs start afresh. Work runs in
this process or on Dask (``map_tiles``: the CLI passes a Dask client's map,
with ``--workers`` / ``--scheduler`` as ``georef``).

References
----------
Fischler & Bolles (1981), Sec. IV.E (landmarks located by cross correlation).
"""

from __future__ import annotations

import json
import os
import shutil
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable, Iterable, Iterator

import numpy as np
from affine import Affine
from pyproj import CRS, Transformer

from aerial_ldp.errors import DataFileError, InputError
from aerial_ldp.frontend import landmarks as sel
from aerial_ldp.frontend import terrain
from aerial_ldp.frontend.database import LandmarkDatabase
from aerial_ldp.frontend.resolution import blur_sigma_px
from aerial_ldp.geo.crs import require_metre_heights
from aerial_ldp.geo.dem import check_dem_nodata
from aerial_ldp.io.raster import Raster, read_info, read_window, read_window_mask
from aerial_ldp.io.atomic import atomic_path, remove_leftovers, write_json
from aerial_ldp.frontend.ortho_source import OrthoSource

__all__ = ["OrthoSource", "Tile", "plan_tiles", "build_landmarks", "serial_map"]



@dataclass(frozen=True)
class Tile:
    """Tile ``(i, j)``: ortho rows ``[r0, r1)``, columns ``[c0, c1)``."""

    i: int
    j: int
    r0: int
    r1: int
    c0: int
    c1: int

    @property
    def name(self) -> str:
        return f"r{self.i:04d}_c{self.j:04d}"


def plan_tiles(shape: tuple[int, int], block: tuple[int, int], tile_px: int) -> list[Tile]:
    """Tiles of about ``tile_px`` covering ``shape``, with edges on the file's block edges."""
    H, W = shape
    th = -(-max(int(tile_px), 1) // block[0]) * block[0]
    tw = -(-max(int(tile_px), 1) // block[1]) * block[1]
    return [Tile(i, j, r, min(r + th, H), c, min(c + tw, W))
            for i, r in enumerate(range(0, H, th)) for j, c in enumerate(range(0, W, tw))]


def _owned(tile: Tile, d: int, shape: tuple[int, int]) -> tuple[int, int, int, int]:
    """Pixel extent of the ``d``-cells whose top-left pixel lies in the tile."""
    def up(v: int) -> int:
        return -(-v // d) * d
    return (up(tile.r0), min(up(tile.r1), shape[0]), up(tile.c0), min(up(tile.c1), shape[1]))


@dataclass(frozen=True)
class TileJob:
    """One tile's work, picklable for a Dask worker."""

    source: OrthoSource
    tile: Tile
    dem: str | None
    height: float | None
    options: sel.LandmarkOptions
    work_dir: str
    dem_nodata: float | None = None


def _dem_window(path: str, x: np.ndarray, y: np.ndarray, crs: CRS, pad_m: float,
                nodata: float | None = None) -> Raster | None:
    """The DEM cells under points ``x, y`` (in ``crs``) +- ``pad_m``, two cells of margin;
    ``nodata``: the value of cells without a height where the file tags none."""
    info = read_info(path, what="DEM")
    xs = np.r_[x - pad_m, x + pad_m, x - pad_m, x + pad_m]
    ys = np.r_[y - pad_m, y - pad_m, y + pad_m, y + pad_m]
    if not info.crs.equals(crs):
        xs, ys = Transformer.from_crs(crs, info.crs, always_xy=True).transform(xs, ys)
    inv = ~info.transform
    cols = inv.a * xs + inv.b * ys + inv.c
    rows = inv.d * xs + inv.e * ys + inv.f
    H, W = info.shape
    c0 = max(int(np.floor(np.nanmin(cols))) - 2, 0)
    c1 = min(int(np.ceil(np.nanmax(cols))) + 3, W)
    r0 = max(int(np.floor(np.nanmin(rows))) - 2, 0)
    r1 = min(int(np.ceil(np.nanmax(rows))) + 3, H)
    if c1 - c0 < 2 or r1 - r0 < 2:
        return None
    data = read_window(path, (r0, r1), (c0, c1), what="DEM")[0]
    mask = read_window_mask(path, (r0, r1), (c0, c1), what="DEM") if info.masked else None
    return Raster(data, info.transform @ Affine.translation(c0, r0), info.crs, path,
                  info.nodata if info.nodata is not None else nodata, mask)


def tile_file(job: TileJob, kind: str) -> Path:
    """The work file of one tile's ``kind`` pass (``detect``, ``deeper``, ``chips``)."""
    return Path(job.work_dir) / f"{kind}_{job.tile.name}.npz"


def _run_pass(fn: Callable, jobs: list, kind: str, desc: str, progress: bool,
              map_tiles: Callable) -> None:
    """``fn`` over the ``jobs`` (each a TileJob or a tuple led by one) whose ``kind`` file
    is not written yet, a progress bar over all of them (a resumed run skips the rest)."""
    from tqdm import tqdm

    job_of = lambda j: j if isinstance(j, TileJob) else j[0]  # noqa: E731
    pending = [j for j in jobs if not tile_file(job_of(j), kind).exists()]
    with tqdm(total=len(jobs), initial=len(jobs) - len(pending), unit="tile", desc=desc,
              disable=not progress or not jobs, dynamic_ncols=True) as bar:
        for _ in map_tiles(fn, pending):
            bar.update(1)


def _jobs_by_tile(jobs: list, tile_of: np.ndarray, index: np.ndarray, cols: np.ndarray,
                  rows: np.ndarray) -> list:
    """One ``(job, index, cols, rows)`` per tile holding some of the points ``index``
    (``tile_of``: their tiles), for :func:`score_tile` and :func:`chip_tile`."""
    out = []
    for k in np.unique(tile_of):
        idx = index[tile_of == k]
        out.append((jobs[k], idx, cols[idx], rows[idx]))
    return out


def detect_tile(job: TileJob) -> str:
    """Detect, score and place one tile's candidates; writes ``detect_<tile>.npz``.

    Returns the file name (relative to the work directory).
    """
    src, tile, opt = job.source, job.tile, job.options
    target = tile_file(job, "detect")
    name = target.name
    if target.exists():  # a resumed run: this tile's pass is done
        return name
    shape = src.shape
    owned = _owned(tile, sel.nms_cell_px(opt), shape)
    dropped: dict = {}
    blur = np.nan
    if owned[1] <= owned[0] or owned[3] <= owned[2]:  # a sliver narrower than a cell
        found = {**sel.no_candidates(), **sel.unscored(0, opt), "scored": np.zeros(0, bool)}
    else:
        (r0, r1, c0, c1) = _halo_window(src, owned, opt)
        window, valid, colour = src.read(r0, r1, c0, c1, with_bands=True)
        found = sel.detect_window(window, (r0, c0), owned, shape, opt, valid)
        n = len(found["col"])
        found.update(sel.unscored(n, opt))
        # the first round here (this tile's strongest per cell: a superset of the
        # ortho's); the deeper one once every tile's candidates are known
        todo = sel.to_score(found, np.zeros(n, bool), shape, opt, src.gsd_m)
        scores, dropped = sel.candidate_scores(window, (r0, c0), found["col"][todo],
                                               found["row"][todo], src.gsd_m, opt, colour)
        for k, v in scores.items():
            found[k][todo] = v
        found["scored"] = todo
        # the ortho's blur: this tile's estimate (the database keeps the median over tiles)
        inner = (slice(owned[0] - r0, owned[1] - r0), slice(owned[2] - c0, owned[3] - c0))
        blur = blur_sigma_px(window[inner], mask=None if valid is None else valid[inner])
        del window, valid, colour
    crs = src.crs
    dem = None
    if job.dem is not None and len(found["col"]):
        t = src.transform
        x = t.a * (found["col"] + 0.5) + t.b * (found["row"] + 0.5) + t.c
        y = t.d * (found["col"] + 0.5) + t.e * (found["row"] + 0.5) + t.f
        dem = _dem_window(job.dem, x, y, crs, 0.75 * opt.chip_px * src.gsd, job.dem_nodata)
    if job.dem is not None and dem is None:
        n = len(found["col"])
        found.update({k: np.full(n, np.nan) for k in ("x", "y", "z", "zx", "zy", "relief",
                                                    "roughness")})
    else:
        found.update(terrain.candidate_terrain(found["col"], found["row"], src.transform, crs,
                                               src.gsd, dem, job.height, opt,
                                               ground_gsd_m=src.gsd_m))
    with atomic_path(target) as tmp, open(tmp, "wb") as fh:
        np.savez(fh, **found, _blur=np.float64(blur), _dropped=np.array(json.dumps(dropped)))
    return name


def _halo_window(src: OrthoSource, owned: tuple[int, int, int, int],
                 opt: sel.LandmarkOptions) -> tuple[int, int, int, int]:
    """Rows and columns ``(r0, r1, c0, c1)`` a tile reads: its cells and the halo
    the detection and the look-alike test need (:func:`select_halo_px`)."""
    halo = sel.select_halo_px(opt, src.gsd_m)
    return (max(owned[0] - halo, 0), min(owned[1] + halo, src.shape[0]),
            max(owned[2] - halo, 0), min(owned[3] + halo, src.shape[1]))


def score_tile(job: TileJob, index: np.ndarray, cols: np.ndarray, rows: np.ndarray) -> str:
    """The deeper round's scores of one tile's candidates; writes ``deeper_<tile>.npz``."""
    src, tile, opt = job.source, job.tile, job.options
    target = tile_file(job, "deeper")
    name = target.name
    if target.exists():  # a resumed run: this tile's pass is done
        return name
    r0, r1, c0, c1 = _halo_window(src, _owned(tile, sel.nms_cell_px(opt), src.shape), opt)
    window, _, colour = src.read(r0, r1, c0, c1, with_bands=True)
    scores, dropped = sel.candidate_scores(window, (r0, c0), cols, rows, src.gsd_m, opt, colour)
    with atomic_path(target) as tmp, open(tmp, "wb") as fh:
        np.savez(fh, index=index, **scores, _dropped=np.array(json.dumps(dropped)))
    return name


def chip_tile(job: TileJob, index: np.ndarray, cols: np.ndarray, rows: np.ndarray) -> str:
    """Cut the chips of the landmarks in one tile; writes ``chips_<tile>.npz``."""
    src, tile, opt = job.source, job.tile, job.options
    target = tile_file(job, "chips")
    name = target.name
    if target.exists():  # a resumed run: this tile's pass is done
        return name
    half = opt.chip_px // 2
    r0, r1 = int(rows.min()) - half, int(rows.max()) + half + 1
    c0, c1 = int(cols.min()) - half, int(cols.max()) + half + 1
    window = src.read(r0, r1, c0, c1)
    chips = sel.cut_chips(window, (r0, c0), cols, rows, opt.chip_px)
    with atomic_path(target) as tmp, open(tmp, "wb") as fh:
        np.savez(fh, index=index, chips=chips)
    return name


def serial_map(fn: Callable, jobs: Iterable) -> Iterator:
    """Run ``fn`` over ``jobs`` in this process (the default ``map_tiles``)."""
    for job in jobs:
        yield fn(job)


def _fingerprint(src: OrthoSource, dem, height, options: sel.LandmarkOptions) -> dict:
    def stamp(p):
        if p is None:
            return None
        st = os.stat(p)
        return [os.path.abspath(p), st.st_size, st.st_mtime_ns]
    return {"ortho": stamp(src.path), "dem": stamp(dem), "height": height,
            "options": asdict(options)}


def _work_dir(out: Path, fingerprint: dict) -> Path:
    work = out.with_name(out.name + ".tiles")
    plan = work / "plan.json"
    if work.exists():
        try:
            same = json.loads(plan.read_text()) == json.loads(json.dumps(fingerprint))
        except (OSError, ValueError):
            same = False
        if not same:
            shutil.rmtree(work)
    work.mkdir(parents=True, exist_ok=True)
    remove_leftovers([work])
    if not plan.exists():
        write_json(plan, fingerprint)
    return work


def build_landmarks(ortho, out, *, dem=None, height: float | None = None,
                    dem_nodata: float | None = None,
                    ortho_nodata: float | str | None = None,
                    options: sel.LandmarkOptions | None = None,
                    map_tiles: Callable[[Callable, list], Iterable] | None = None,
                    progress: bool = True) -> tuple[Path, int]:
    """Select landmarks from an ortho file tile by tile and write the database at ``out``.

    Parameters
    ----------
    ortho : path
        Ortho GeoTIFF (any size; tiled files are read block by block).
    out : path
        Database path (``.gpkg`` or ``.geojson``, see :class:`LandmarkDatabase`).
    dem : path, optional
        DEM GeoTIFF (any CRS), read by windows per tile.
    height : float, optional
        Flat terrain height when there is no DEM.
    dem_nodata : float, optional
        The DEM value meaning "no height", for a DEM file that tags none (a
        file that tags none and holds -9999, -32768, -32767 or float32's
        lowest is refused without it: those would be taken for heights).
    ortho_nodata : float, "none" or None
        The ortho's value meaning no data in place of the file's; "none": every
        pixel is data by its value. None: the file's, and an untagged file
        whose data a collar of 0 or 255 surrounds is refused
        (:meth:`OrthoSource.open`).
    options : LandmarkOptions
        With ``frame_gsd_m``, its sizes are scaled for those frames first
        (:meth:`LandmarkOptions.for_frames`).
    map_tiles : callable, optional
        ``map_tiles(fn, jobs)`` yields ``fn(job)`` for every job, in any
        order (default: in this process).
    progress : bool
        tqdm progress bars over the tiles.

    Returns
    -------
    (path, n)
        The database path written and its number of landmarks.

    Raises
    ------
    DataFileError, InputError
        Unreadable ortho or DEM, an ortho without a CRS, an untagged collar, a
        DEM covering none of the ortho, neither DEM nor height.
    """

    options = options or sel.LandmarkOptions()
    if dem is None and height is None:
        raise InputError("give a `dem` or a flat `height`")
    if dem is not None and not os.path.exists(dem):
        raise DataFileError(f"DEM file {os.fspath(dem)!r} does not exist")
    dem_info = None if dem is None else read_info(dem, what="DEM")
    if dem is not None:
        check_dem_nodata(dem, dem_nodata, info=dem_info)
        require_metre_heights(dem_info.crs, f"DEM `{dem}`")
    map_tiles = map_tiles or serial_map
    src = OrthoSource.open(ortho, nodata=ortho_nodata)
    frame_gsd_m, options = options.sized_for(src.gsd_m), options.for_frames(src.gsd_m)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    work = _work_dir(out, {**_fingerprint(src, dem, height, options), "dem_nodata": dem_nodata,
                           "ortho_nodata": None if src.nodata is None else repr(src.nodata)})
    tiles = plan_tiles(src.shape, src.block, options.tile_px)
    jobs = [TileJob(src, t, None if dem is None else os.fspath(dem), height, options, str(work),
                    dem_nodata) for t in tiles]
    _run_pass(detect_tile, jobs, "detect", "landmarks: detecting", progress, map_tiles)
    parts, blurs, dropped = [], [], {}
    for j in jobs:
        with np.load(tile_file(j, "detect")) as z:
            parts.append({k: z[k] for k in z.files if not k.startswith("_")})
            blurs.append(float(z["_blur"]))
            dropped = sel.add_counts(dropped, json.loads(str(z["_dropped"])))
    found = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    terrain.check_dem_covers(found, dem, src.path)  # before the deeper round's work
    # the deeper round: the cells whose strongest candidates all failed, tile by tile
    todo = sel.to_score(found, found.pop("scored"), src.shape, options, src.gsd_m)
    tile_of = np.repeat(np.arange(len(tiles)), [len(p["col"]) for p in parts])
    deep = np.flatnonzero(todo)
    deep_jobs = _jobs_by_tile(jobs, tile_of[deep], deep, found["col"], found["row"])
    _run_pass(_score_tile_args, deep_jobs, "deeper", "landmarks: deeper cells", progress,
              map_tiles)
    for j in deep_jobs:
        with np.load(tile_file(j[0], "deeper")) as z:
            for k in z.files:
                if not k.startswith("_") and k != "index":
                    found[k][z["index"]] = z[k]
            dropped = sel.add_counts(dropped, json.loads(str(z["_dropped"])))
    if dem is not None:
        terrain.warn_coarse_dem(dem, dem_info.transform, dem_info.crs, dem_info.shape,
                                src.gsd_m, options)
    counts: dict = {}
    pick = sel.choose_landmarks(found, src.shape, options, src.gsd_m, counts)
    chosen = {k: v[pick] for k, v in found.items()}
    n = len(pick)
    # chips, tile by tile: the landmarks of each tile in one window read
    chip_jobs = _jobs_by_tile(jobs, _tile_index(chosen["row"], chosen["col"], tiles),
                              np.arange(n), chosen["col"], chosen["row"])
    _run_pass(_chip_tile_args, chip_jobs, "chips", "landmarks: cutting chips", progress,
              map_tiles)
    chips = np.lib.format.open_memmap(work / "chips.npy", mode="w+", dtype=np.uint8,
                                      shape=(n, options.chip_px, options.chip_px))
    for j in chip_jobs:
        with np.load(tile_file(j[0], "chips")) as z:
            chips[z["index"]] = z["chips"]
    chips.flush()
    db = LandmarkDatabase(
        np.array([f"L{k:04d}" for k in range(n)]),
        np.column_stack([chosen["x"], chosen["y"], chosen["z"]]), src.crs, chips,
        terrain.build_chip_affine(src.transform, chosen["x"], chosen["y"], chosen["z"],
                                  chosen["zx"], chosen["zy"], options.chip_px),
        np.full(n, src.gsd), chosen["texture"], chosen["uniqueness"],
        sel.database_meta(src.path, dem, options,
                          float(np.nanmedian(blurs)) if np.isfinite(blurs).any() else np.nan,
                          dropped, counts,
                          dem_crs=None if dem is None else dem_info.crs, gsd_m=src.gsd_m,
                          frame_gsd_m=frame_gsd_m),
        sel.height_sigma_of(chosen, options))
    path = db.save(out)
    del db, chips
    shutil.rmtree(work)
    return path, n


def _chip_tile_args(args) -> str:
    return chip_tile(*args)


def _score_tile_args(args) -> str:
    return score_tile(*args)


def _tile_index(rows: np.ndarray, cols: np.ndarray, tiles: list[Tile]) -> np.ndarray:
    """Index into ``tiles`` of the tile holding each pixel."""
    r_edges = np.array(sorted({t.r0 for t in tiles}))
    c_edges = np.array(sorted({t.c0 for t in tiles}))
    i = np.searchsorted(r_edges, rows, side="right") - 1
    j = np.searchsorted(c_edges, cols, side="right") - 1
    return i * len(c_edges) + j
