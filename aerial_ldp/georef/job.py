"""Per-frame georeferencing job: one frame in, its outputs and result JSON out.

Runs on a worker (this process or a Dask worker): decode -> navigation prior
-> cross correlation against the landmark database -> RANSAC/LD -> footprint
GeoJSON, frame GeoTIFF with the consensus as GCPs, orthorectified GeoTIFF,
and last the result JSON (its presence with ``status: ok`` proves the frame
is complete). The database and DEM are cached per worker process.

References
----------
Fischler & Bolles (1981), Sec. IV.A (RANSAC/LD) and IV.E (landmarks located
by cross correlation in an aerial frame).
"""

from __future__ import annotations

import json
import logging
import time
import traceback
import zlib
from dataclasses import fields
from functools import lru_cache
from pathlib import Path

import numpy as np

from aerial_ldp.errors import AerialLDPError, DiskFullError, InputError
from aerial_ldp.geo.crs import as_crs
from aerial_ldp.geo.frame import LocalFrame
from aerial_ldp.io.atomic import durable_writes
from aerial_ldp.io.result_json import (FrameRecord, build_record, failed_record, read_record,
                                       write_record)
from aerial_ldp.georef.context import BatchContext, GeorefOptions
from aerial_ldp.georef.directory import reuse
from aerial_ldp.georef.inputs import FRAMES_DIR, frame_name, outputs_for
from aerial_ldp.georef.nav_check import nav_offset

__all__ = ["run_frame", "load_database", "load_dem", "local_frame", "reusable_result",
           "warm_worker", "single_threaded_libraries"]

log = logging.getLogger("aerial_ldp.georef")


@lru_cache(maxsize=4)
def load_database(path: str, crs_wkt: str):
    """The landmark database in the output CRS, loaded once per worker process."""
    from aerial_ldp.frontend.database import LandmarkDatabase

    return LandmarkDatabase.load(path, crs=as_crs(crs_wkt))


@lru_cache(maxsize=4)
def _local_frame_cached(key: str) -> LocalFrame:
    return LocalFrame.from_dict(json.loads(key))


def local_frame(d: dict) -> LocalFrame:
    """The batch's solving frame, one instance per worker process.

    Its pyproj transformers are built on first use and kept: rebuilding them
    for every frame cost ~7 transformer set-ups per frame.
    """
    return _local_frame_cached(json.dumps(d, sort_keys=True))


def database_heights(landmarks) -> str:
    """The reference of a landmark database's heights: ``"ellipsoidal"`` or a vertical CRS
    (``"EPSG:5773"``), that of the DEM it was built from (older databases: ellipsoidal)."""
    from aerial_ldp.frontend.database import read_database_meta

    return read_database_meta(landmarks).get("height_reference") or "ellipsoidal"


@lru_cache(maxsize=4)
def load_dem(path: str, crs_wkt: str, nodata: float | None = None,
             heights: str = "ellipsoidal"):
    """The DEM in the output CRS (reprojected with rasterio if it is in another one), its
    heights in ``heights`` (:func:`database_heights`: the landmarks' own).

    ``nodata``: the value of cells without a height, for a file that tags none. A DEM
    whose heights are in another reference (a compound CRS's vertical one, or a 2-D
    CRS's ellipsoidal heights) is converted through PROJ, and refused when that needs a
    geoid grid PROJ does not have (:func:`aerial_ldp.geo.crs.heights_transformer`).
    """
    from aerial_ldp.geo.crs import (height_label, heights_transformer, require_metre_heights,
                                    vertical_of, with_vertical)
    from aerial_ldp.geo.dem import Dem

    dem = Dem.from_file(path, nodata)
    require_metre_heights(dem.crs, f"DEM `{path}`")
    own = vertical_of(dem.crs)
    horizontal = with_vertical(dem.crs, None).to_2d()
    if height_label(own) != heights:
        wanted = None if heights == "ellipsoidal" else as_crs(heights)
        t = heights_transformer(dem.crs, with_vertical(dem.crs, wanted), f"DEM `{path}`")
        h, w = dem.shape
        cols, rows = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)
        t_ = dem.transform
        x, y = t_.c + t_.a * cols + t_.b * rows, t_.f + t_.d * cols + t_.e * rows
        z = t.transform(x, y, np.nan_to_num(dem.heights))[2]
        # PROJ gives inf off a regional geoid's grid: no height there
        dem = Dem(np.where(np.isfinite(dem.heights) & np.isfinite(z), z, np.nan),
                  dem.transform, horizontal)
    elif own is not None:
        dem = Dem(dem.heights, dem.transform, horizontal)
    target = as_crs(crs_wkt)
    if dem.crs.equals(target):
        return dem
    return _reproject_dem(dem, target)


def _reproject_dem(dem, target):
    import rasterio.warp
    from rasterio.crs import CRS as RioCRS

    from aerial_ldp.geo.dem import Dem

    src_crs, dst_crs = RioCRS.from_wkt(dem.crs.to_wkt()), RioCRS.from_wkt(target.to_wkt())
    h, w = dem.shape
    transform, width, height = rasterio.warp.calculate_default_transform(
        src_crs, dst_crs, w, h, *dem.bounds)
    out = np.full((height, width), np.nan, dtype=np.float64)
    rasterio.warp.reproject(dem.heights, out, src_transform=dem.transform, src_crs=src_crs,
                            dst_transform=transform, dst_crs=dst_crs,
                            resampling=rasterio.warp.Resampling.bilinear,
                            src_nodata=np.nan, dst_nodata=np.nan)
    return Dem(out, transform, target)


def warm_worker(landmarks: str, local_frame: dict, dem: str | None = None) -> bool:
    """Import the pipeline and load the database (and DEM) into this process's caches.

    For ``client.run(warm_worker, ...)`` before timing a cluster: a real batch
    pays this once per worker, which a short benchmark would otherwise count.
    """
    crs_wkt = LocalFrame.from_dict(local_frame).pyproj_crs.to_wkt()
    load_database(str(landmarks), crs_wkt)
    if dem:
        load_dem(str(dem), crs_wkt, None, database_heights(landmarks))
    import aerial_ldp.frontend.match  # noqa: F401
    import aerial_ldp.ld  # noqa: F401
    return True


def single_threaded_libraries() -> int:
    """Make OpenCV single-threaded in this process; returns the previous thread count.

    Dask already sets OMP/MKL/OpenBLAS to one thread in its workers; OpenCV
    has its own pool, which would otherwise oversubscribe the cores when
    several workers share a machine.
    """
    import cv2

    previous = cv2.getNumThreads()
    cv2.setNumThreads(1)
    return previous


_BUILT_IN_MATCHER = next(f.default for f in fields(GeorefOptions) if f.name == "matcher")


def _matcher(spec: str):
    import importlib

    module, _, attr = spec.partition(":")
    return getattr(importlib.import_module(module), attr)


def _pose_prior(nav, locate_options: dict):
    """The frame's navigation prior for ``locate``: None when its options do not use one
    (``use_prior``, off in the paper preset) or a sigma is 0 (not a weighted observation)."""
    from aerial_ldp.georef.passes import pose_prior_of
    from aerial_ldp.ld import LDOptions

    base = locate_options.get("options") or "default"
    opts = LDOptions.preset(base) if isinstance(base, str) else base
    if not locate_options.get("use_prior", opts.use_prior) or np.any(nav.sigmas <= 0):
        return None
    return pose_prior_of(nav)


def run_frame(frame_path, context: BatchContext) -> FrameRecord:
    """Georeference one frame and write its outputs; never raises for a bad frame.

    The job a worker runs (:func:`aerial_ldp.georef.georef_frame` is the
    public entry point for one frame).

    Returns
    -------
    FrameRecord
        ``status == "ok"`` with the pose, or ``"failed"`` with the reason
        (missing/corrupt file, no navigation prior, wrong size, too few
        matches, RANSAC/LD failure...). Either way the result JSON is on disk.

    References
    ----------
    Fischler & Bolles (1981), Sec. IV.A, IV.E.
    """
    # every file of the frame, on whichever process runs it (GeorefOptions.fsync)
    with durable_writes(context.options.fsync):
        return _georeference(frame_path, context)


def _georeference(frame_path, context: BatchContext) -> FrameRecord:
    """:func:`run_frame`'s work."""
    from aerial_ldp.camera import IntrinsicsPrior
    from aerial_ldp.frontend.match_options import MatchOptions
    from aerial_ldp.georef.passes import PassOptions, match_and_locate
    from aerial_ldp.frontend.predict import NavPrior, landmarks_in_view
    from aerial_ldp.io.raster import read_frame_bands, to_gray

    frame_path = Path(frame_path)
    name = frame_name(frame_path)
    out = Path(context.out_dir)
    rel = outputs_for(name)
    fingerprint = context.fingerprints.get(name, {})
    done = reusable_result(out, name, fingerprint, context.force_since_ns)
    if done is not None:
        return done  # a retry of a frame whose worker died after finishing it
    timings: dict[str, float] = {}
    camera = context.camera
    local = local_frame(context.local_frame)
    crs_wkt = local.pyproj_crs.to_wkt()
    t_all = time.perf_counter()
    record: FrameRecord
    # what the inputs do not suit in this frame: said whether it is solved or not
    said: list[str] = []
    try:
        t = time.perf_counter()
        # the bands as stored (RGB, 16-bit) go to the outputs; the matcher correlates grey
        image = read_frame_bands(frame_path, camera)
        grey = to_gray(image)
        timings["decode"] = time.perf_counter() - t
        entry = context.nav.get(name)
        if entry is None:
            raise InputError(f"no navigation prior for frame `{name}` in the nav file")
        if "unread" in entry:  # Navigation.unread: this frame's record, not the batch
            raise InputError(entry["unread"])
        prior = NavPrior.from_nav(entry, local)
        t = time.perf_counter()
        whole = load_database(str(context.landmarks), crs_wkt)
        # only the landmarks the prior can see: a memory-mapped chip store is read for these only
        database = landmarks_in_view(whole, camera, prior, local)
        # a frame far finer or coarser than the landmarks were sized for
        said += [w for w in [_sizes_warning(camera, prior, database, local)] if w]
        opts = context.options
        options = MatchOptions(**opts.match_options) if opts.match_options else None
        rng = np.random.default_rng([int(context.options.seed), zlib.crc32(name.encode())])
        # match -> RANSAC/LD -> match again from the pose (georef.passes); one pass in the
        # paper preset and for a matcher of the user's (it may not size its windows by the prior)
        solved = match_and_locate(grey, camera, prior, database, local,
                                  matcher=_matcher(opts.matcher), match_options=options,
                                  locate_options=context.options.locate_options,
                                  pose_prior=_pose_prior(prior, context.options.locate_options),
                                  rng=rng, options=None if opts.matcher == _BUILT_IN_MATCHER
                                  else PassOptions.single(),
                                  camera_sigma=IntrinsicsPrior(**context.camera_sigma)
                                  if context.camera_sigma else None)
        matches, ld = solved.matches, solved.ld
        said += [w for w in [_density_warning(matches, whole)] if w]
        # the database's loading counts with the correlation, as before the passes
        timings["ransac_ld"] = solved.timings["ransac_ld"]
        timings["correlation"] = time.perf_counter() - t - timings["ransac_ld"]
        n = len(matches)
        stats = {"matches": n, "landmarks": len(database), "landmarks_in_database": len(whole),
                 "matcher": matches.diagnostics(), "passes": solved.passes}
        if "sigma_center_stated_m" in entry:  # GeorefOptions.nav_sigma_min_m
            stats["nav_sigma_raised"] = {"stated_m": entry["sigma_center_stated_m"],
                                         "used_m": entry["sigma_center_m"]}
        if ld is None:
            raise _Unsolved(f"only {n} landmarks matched (RANSAC/LD needs >= 4)", stats)
        stats.update(consensus=int(ld.num_consensus) if ld.ok else 0,
                     triples_considered=int(ld.triples_considered),
                     positions_considered=int(ld.positions_considered),
                     first_consensus=int(ld.first_consensus),
                     consensus_history=[int(c) for c in ld.consensus_history],
                     sigma0=float(ld.sigma0), weak=bool(ld.weak),
                     variance_factor=float(ld.variance_factor),
                     covariance_source=ld.covariance_source, prior_used=bool(ld.prior_used),
                     prior_gated=bool(ld.prior_gated),
                     profile_gain=float(ld.profile_gain), rival_sets=int(ld.rival_sets),
                     rival_probability=float(ld.rival_probability))
        if not ld.ok:
            raise _Unsolved(f"RANSAC/LD failed: {ld.reason}", stats)
        offset = nav_offset(prior, ld.pose, ld.covariance, prior_used=bool(ld.prior_used))
        stats["nav_offset"] = offset.as_dict()
        if solved.camera_fit is not None:
            stats["camera_fit"] = solved.camera_fit
        # the pose is that of the camera it was solved with: so are the residuals, footprint,
        # ortho (a camera adjusted with it, or the given one)
        camera = solved.camera or camera
        t = time.perf_counter()
        record = build_record(
            name, str(frame_path), camera, local, pose=ld.pose, ids=matches.ids,
            pixels=matches.pixels, points_enu=matches.points_world, consensus=ld.consensus,
            sigma_px=matches.sigma_px, score=matches.score, std=ld.std,
            covariance=ld.covariance, stats=stats)
        # what the centre's height means: the landmarks' reference (a DEM's EGM96, say)
        record.center["height_reference"] = context.height_reference
        _write_frame_outputs(record, image, context, out, rel, crs_wkt, timings, local, camera)
        if context.camera_caveat:
            record.warnings.append(f"camera: {context.camera_caveat}")
        record.warnings.extend(said)
        if not offset.agrees:
            record.warnings.append(f"navigation: {offset.warning()}")
        if "nav_sigma_raised" in stats:
            raised = stats["nav_sigma_raised"]
            record.warnings.append(
                "navigation position sigmas (E, N, up) "
                f"{', '.join(f'{v:g}' for v in raised['stated_m'])} m raised to "
                f"{', '.join(f'{v:g}' for v in raised['used_m'])} m (nav_sigma_min_m): a "
                "receiver's stated accuracy "
                "leaves out lever arm, trigger latency and the reference's own error")
        timings["outputs"] = time.perf_counter() - t
    except _Unsolved as failure:
        record = failed_record(name, str(frame_path), str(failure), stats=failure.stats,
                               warnings=said)
    except DiskFullError:
        raise  # the whole batch stops: every next frame would fail the same way
    except (AerialLDPError, ValueError, OSError) as error:
        record = failed_record(name, str(frame_path), str(error), warnings=said)
    except Exception as error:  # noqa: BLE001 - a bad frame must not stop the batch
        log.debug("frame %s crashed:\n%s", name, traceback.format_exc())
        record = failed_record(name, str(frame_path), f"{type(error).__name__}: {error}",
                               warnings=said)
    timings["total"] = time.perf_counter() - t_all
    record.timings = timings
    record.fingerprint = fingerprint
    record.outputs = {"result": rel["result"], **record.outputs}
    # the result JSON goes last: its presence with status ok proves the frame is complete
    (out / FRAMES_DIR).mkdir(parents=True, exist_ok=True)
    write_record(out / rel["result"], record)
    return record


def reusable_result(out: Path, name: str, fingerprint: dict,
                    force_since_ns: int | None = None) -> FrameRecord | None:
    """The frame's finished result in ``out`` if made from ``fingerprint``, else None."""
    path = Path(out) / outputs_for(name)["result"]
    if not fingerprint or not path.exists():
        return None
    try:
        record = read_record(path)
    except AerialLDPError:
        return None
    return reuse(out, record, fingerprint, force_since_ns=force_since_ns)[0]


class _Unsolved(Exception):
    def __init__(self, message: str, stats: dict):
        super().__init__(message)
        self.stats = stats


def _density_warning(matches, whole) -> str | None:
    """:func:`~aerial_ldp.frontend.reach.landmark_density_warning` for the frame's last pass."""
    from aerial_ldp.frontend.reach import landmark_density_warning

    inside = (len(set(matches.ids.tolist()))
              + int(np.sum(matches.rejected_reasons != "outside frame")))
    return landmark_density_warning(inside, len(whole))


def _sizes_warning(camera, prior, database, local) -> str | None:
    """:func:`~aerial_ldp.frontend.reach.landmark_sizes_warning` for the frame as the prior
    puts it over the landmarks it can see."""
    from aerial_ldp.frontend.reach import frame_gsd_m, landmark_sizes_warning

    if not len(database):
        return None
    ground = float(np.median(database.points_enu(local)[:, 2]))
    return landmark_sizes_warning(frame_gsd_m(camera, prior.pose, ground), database.meta)


def _write_frame_outputs(record: FrameRecord, image, context: BatchContext, out: Path,
                         rel: dict, crs_wkt: str, timings: dict | None = None,
                         local: LocalFrame | None = None, camera=None) -> None:
    from aerial_ldp.geo.footprint import footprint
    from aerial_ldp.geo.gcps import ground_control_points
    from aerial_ldp.geo.ortho import ortho_blocks, ortho_grid
    from aerial_ldp.io.geojson import footprint_feature, write_geojson
    from aerial_ldp.io.geotiff import write_frame_gcps, write_ortho_blocks

    (out / FRAMES_DIR).mkdir(parents=True, exist_ok=True)
    camera = camera or context.camera  # the adjusted one, when the pose is its (camera_fit)
    local = local or record.frame_model()
    opts = context.options
    pose = record.pose_enu()
    outputs: dict[str, str] = {}
    notes: list[str] = []
    warnings: list[str] = []
    timings = {} if timings is None else timings
    t = time.perf_counter()
    if context.options.write_gcps_tiff:
        cons = record.consensus_matches()
        gcps = ground_control_points([m.pixel for m in cons], [m.point_crs for m in cons],
                                     [m.id for m in cons])
        # a TIFF frame is copied with the GCPs added, not decoded and re-encoded
        write_frame_gcps(out / rel["gcps_tiff"], image, gcps, crs_wkt, compress=opts.compress,
                         source=record.image, threads=opts.gdal_threads)
        outputs["gcps_tiff"] = rel["gcps_tiff"]
        timings["gcps_tiff"] = time.perf_counter() - t
    if context.dem:
        dem = load_dem(str(context.dem), crs_wkt, context.options.dem_nodata,
                       context.height_reference)
        fp = footprint(camera, pose, dem, local, close_missed=True)
        if fp:
            if fp.missed:
                warnings.append(f"footprint approximate: {fp.reason}")
            props = {"status": "approximate" if fp.missed else "ok", "area_m2": fp.area_m2,
                     "center_crs": record.center["crs"]}
            write_geojson(out / rel["footprint"],
                          footprint_feature(record.frame, fp.points_crs, crs_wkt, props))
            outputs["footprint"] = rel["footprint"]
            record.stats["footprint_area_m2"] = fp.area_m2
            if context.options.write_ortho:
                xy = fp.points_crs[:, :2]
                gsd = context.options.ortho_gsd or float(
                    np.sqrt(fp.area_m2 / (camera.width * camera.height)))
                t = time.perf_counter()
                transform, rows, cols = ortho_grid((*xy.min(axis=0), *xy.max(axis=0)), gsd)
                rect, no_height = [0.0], [0]

                def timed(blocks):
                    # the ortho is made and written block by block (bounded memory at any size)
                    while True:
                        t0 = time.perf_counter()
                        item = next(blocks, None)
                        rect[0] += time.perf_counter() - t0
                        if item is None:
                            return
                        no_height[0] += item[4]
                        yield item[:4]

                write_ortho_blocks(out / rel["ortho"],
                                   timed(ortho_blocks(image, camera, pose, dem, local, transform,
                                                      rows, cols)),
                                   transform=transform, crs=dem.crs,
                                   shape=(rows, cols, *np.shape(image)[2:]),
                                   dtype=np.asarray(image).dtype, compress=opts.compress,
                                   cog=opts.cog, threads=opts.gdal_threads)
                timings["ortho"] = rect[0]
                timings["ortho_tiff"] = time.perf_counter() - t - rect[0]
                if no_height[0]:
                    warnings.append(f"ortho: {no_height[0]} cells the frame sees have no "
                                    "DEM height (masked)")
                outputs["ortho"] = rel["ortho"]
        else:
            warnings.append(f"no footprint and no ortho: {fp.reason}")
    else:
        notes.append("no DEM given: no footprint and no ortho")
    record.outputs.update(outputs)
    # what a rerun checks the files against (they are not fsynced: directory.complete)
    record.output_bytes = {k: (out / p).stat().st_size for k, p in outputs.items()}
    record.warnings = warnings
    if notes:
        record.stats["notes"] = notes

