"""Batch georeferencing: one frame on a laptop to thousands on a Dask cluster.

Per frame (:func:`georef_frame`, a pure function of its inputs, run on a
worker): decode -> navigation prior -> cross correlation against the
landmark database -> RANSAC/LD -> outputs (footprint GeoJSON, frame GeoTIFF
with the consensus as GCPs, orthorectified GeoTIFF, and last the result
JSON). Per batch (:func:`run_batch`, on the client): the manifest, the OPK
text, ODM's gcp_list.txt, the COLMAP text model, all footprints, and
optionally the pycolmap comparison.

Resume and kill safety (docs/georef.md): every file is written atomically
(temporary file + ``os.replace``) and a frame's result JSON is written
*after* its other outputs, so a result JSON with ``status: ok`` proves the
frame is complete. A rerun skips those frames, retries failed or missing
ones, and rebuilds the manifest and the batch files from the result JSONs --
so a kill at any instant loses no finished frame and duplicates nothing.

Distribution: ``workers == 1`` runs in this process; ``workers > 1`` starts
a Dask ``LocalCluster`` of that many single-threaded worker processes;
``scheduler=ADDRESS`` connects to a running Dask scheduler. Dask does the
scheduling; there is no hand-made process pool.

References
----------
Fischler & Bolles (1981), Sec. IV.A (RANSAC/LD) and IV.E (landmarks located
by cross correlation in an aerial frame).
"""

from __future__ import annotations

import contextlib
import logging
import time
import traceback
import zlib
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np

from aerial_ldp._jsonfile import read_json
from aerial_ldp.camera import Camera
from aerial_ldp.errors import AerialLDPError, DataFileError, InputError
from aerial_ldp.geo.crs import as_crs, crs_label
from aerial_ldp.geo.frame import LocalFrame
from aerial_ldp.io.atomic import check_writable_dir, remove_leftovers, write_json
from aerial_ldp.io.result_json import FrameRecord, build_record, failed_record, read_record, write_record

__all__ = ["BatchContext", "BatchSummary", "georef_frame", "run_batch", "load_nav",
           "load_camera", "frame_name", "outputs_for", "MANIFEST", "write_batch_outputs"]

log = logging.getLogger("aerial_ldp.georef")

MANIFEST = "manifest.json"
MANIFEST_SCHEMA = "aerial_ldp.manifest/1"
FRAMES_DIR = "frames"


# ---------------------------------------------------------------------------- inputs
def frame_name(path) -> str:
    """The key of a frame in nav.json and in the outputs: its file stem."""
    return Path(path).stem


def load_camera(path) -> Camera:
    """Camera from a ``camera.json`` (``Camera.as_dict`` keys, or focal_mm/pixel_pitch_um)."""
    path = Path(path)
    d = read_json(path, "camera file `{path}` does not exist",
                  "camera file `{path}` is not valid JSON: {error}")
    try:
        return Camera.from_dict(d.get("camera", d))
    except (KeyError, TypeError) as error:
        raise DataFileError(f"camera file `{path}` lacks {error}") from error


_NAV_DEFAULTS = ("sigma_center_m", "sigma_xy_m", "sigma_z_m", "sigma_hpr_deg", "sigma_hpr_rad",
                 "sigma_attitude_deg")


def load_nav(path) -> tuple[dict[str, dict], dict | None]:
    """Navigation priors by frame name, and the local frame they refer to (if given).

    Accepted layouts: ``{"frames": [{"name"|"frame"|"image": ..., ...}, ...]}``,
    ``{"frames": {name: entry}}``, a bare list of entries, or ``{name: entry}``;
    a top-level ``"local_frame"`` / ``"frame"`` ({crs, origin}) gives the ENU
    frame that ``center_enu`` entries are in. Entries keyed by an image file
    name are matched by stem.
    """
    path = Path(path)
    d = read_json(path, "navigation file `{path}` does not exist",
                  "navigation file `{path}` is not valid JSON: {error}")
    local = None
    entries = d
    if isinstance(d, dict):
        local = d.get("local_frame") or (d.get("frame") if isinstance(d.get("frame"), dict) else None)
        entries = d.get("frames", d.get("entries", d))
    out: dict[str, dict] = {}
    # batch-wide sigmas (as data_synth writes them) are defaults for every entry
    defaults = {k: d[k] for k in _NAV_DEFAULTS if isinstance(d, dict) and k in d}
    if isinstance(entries, dict):
        for k, v in entries.items():
            if isinstance(v, dict) and k not in ("local_frame", "frame", "crs", "camera"):
                out[frame_name(k)] = {**defaults, **v}
    elif isinstance(entries, list):
        for v in entries:
            key = v.get("name") or v.get("frame") or v.get("image") or v.get("file")
            if key is None:
                raise DataFileError(f"navigation file `{path}`: an entry has no name/frame/image")
            out[frame_name(str(key))] = {**defaults, **v}
    else:
        raise DataFileError(f"navigation file `{path}` has no frame entries")
    return out, local


@dataclass(frozen=True)
class BatchContext:
    """Everything a worker needs for one frame (picklable; files by path).

    Parameters
    ----------
    landmarks : str
        Landmark database path (``NAME.geojson`` + ``NAME.chips.npz``).
    camera : Camera
    nav : dict
        Navigation entries by frame name (``NavPrior.from_nav`` keys).
    local_frame : dict
        ``LocalFrame.as_dict()`` of the solving frame; its CRS is the output CRS.
    out_dir : str
    dem : str or None
        DEM GeoTIFF for the footprint and the ortho (in any CRS; reprojected
        to the output CRS by rasterio if needed). None: no footprint/ortho.
    ortho_gsd : float or None
        Ortho cell size (m); None: the frame's mean ground sampling distance.
    write_ortho, write_gcps_tiff : bool
    seed : int
        RANSAC/LD seed; each frame draws from ``[seed, crc32(name)]``.
    locate_options : dict
        Keyword overrides for :func:`aerial_ldp.locate`.
    match_options : dict
        Fields of :class:`aerial_ldp.frontend.MatchOptions`.
    matcher : str
        ``"module:function"`` with ``match_frame``'s signature (tests swap it).
    """

    landmarks: str
    camera: Camera
    nav: dict
    local_frame: dict
    out_dir: str
    dem: str | None = None
    ortho_gsd: float | None = None
    write_ortho: bool = True
    write_gcps_tiff: bool = True
    seed: int = 0
    locate_options: dict = field(default_factory=dict)
    match_options: dict = field(default_factory=dict)
    matcher: str = "aerial_ldp.frontend.match:match_frame"


def outputs_for(name: str) -> dict[str, str]:
    """Per-frame output file names, relative to the output directory."""
    base = f"{FRAMES_DIR}/{name}"
    return {"result": f"{base}.json", "footprint": f"{base}.footprint.geojson",
            "gcps_tiff": f"{base}.gcps.tif", "ortho": f"{base}.ortho.tif"}


# ---------------------------------------------------------------------------- worker side
@lru_cache(maxsize=4)
def _database(path: str, crs_wkt: str):
    """The landmark database in the output CRS, loaded once per worker process."""
    from aerial_ldp.frontend.database import LandmarkDatabase

    return LandmarkDatabase.load(path, crs=as_crs(crs_wkt))


@lru_cache(maxsize=4)
def _dem(path: str, crs_wkt: str):
    """The DEM in the output CRS (reprojected with rasterio if it is in another one)."""
    from aerial_ldp.geo.dem import Dem

    dem = Dem.from_file(path)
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
    _database(str(landmarks), crs_wkt)
    if dem:
        _dem(str(dem), crs_wkt)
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


def _matcher(spec: str):
    import importlib

    module, _, attr = spec.partition(":")
    return getattr(importlib.import_module(module), attr)


def georef_frame(frame_path, context: BatchContext) -> FrameRecord:
    """Georeference one frame and write its outputs; never raises for a bad frame.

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
    from aerial_ldp import locate
    from aerial_ldp.frontend.match import MatchOptions
    from aerial_ldp.frontend.predict import NavPrior
    from aerial_ldp.frontend.rasters import read_frame

    frame_path = Path(frame_path)
    name = frame_name(frame_path)
    out = Path(context.out_dir)
    rel = outputs_for(name)
    timings: dict[str, float] = {}
    camera = context.camera
    local = LocalFrame.from_dict(context.local_frame)
    crs_wkt = local.pyproj_crs.to_wkt()
    t_all = time.perf_counter()
    record: FrameRecord
    try:
        t = time.perf_counter()
        image = read_frame(frame_path, camera)
        timings["decode"] = time.perf_counter() - t
        entry = context.nav.get(name)
        if entry is None:
            raise InputError(f"no navigation prior for frame `{name}` in the nav file")
        prior = NavPrior.from_nav(entry, local)
        database = _database(str(context.landmarks), crs_wkt)
        t = time.perf_counter()
        options = MatchOptions(**context.match_options) if context.match_options else None
        matches = _matcher(context.matcher)(image, camera, prior, database, local, options=options)
        timings["correlation"] = time.perf_counter() - t
        t = time.perf_counter()
        rng = np.random.default_rng([int(context.seed), zlib.crc32(name.encode())])
        n = len(matches)
        stats = {"matches": n, "landmarks": len(database)}
        if n < 6:
            raise _Unsolved(f"only {n} landmarks matched (RANSAC/LD needs >= 6)", stats)
        ld = locate(matches.points_world, matches.pixels, camera, sigma=matches.sigma_px,
                    scores=matches.score, rng=rng, **context.locate_options)
        timings["ransac_ld"] = time.perf_counter() - t
        stats.update(consensus=int(ld.num_consensus) if ld.ok else 0,
                     triples_considered=int(ld.triples_considered),
                     positions_considered=int(ld.positions_considered),
                     first_consensus=int(ld.first_consensus),
                     consensus_history=[int(c) for c in ld.consensus_history],
                     sigma0=float(ld.sigma0))
        if not ld.ok:
            raise _Unsolved(f"RANSAC/LD failed: {ld.reason}", stats)
        t = time.perf_counter()
        record = build_record(
            name, str(frame_path), camera, local, pose=ld.pose, ids=matches.ids,
            pixels=matches.pixels, points_enu=matches.points_world, consensus=ld.consensus,
            sigma_px=matches.sigma_px, score=matches.score, std=ld.std,
            covariance=ld.covariance, stats=stats)
        _write_frame_outputs(record, image, context, out, rel, crs_wkt)
        timings["outputs"] = time.perf_counter() - t
    except _Unsolved as failure:
        record = failed_record(name, str(frame_path), str(failure), stats=failure.stats)
    except (AerialLDPError, ValueError, OSError) as error:
        record = failed_record(name, str(frame_path), str(error))
    except Exception as error:  # noqa: BLE001 - a bad frame must not stop the batch
        log.debug("frame %s crashed:\n%s", name, traceback.format_exc())
        record = failed_record(name, str(frame_path), f"{type(error).__name__}: {error}")
    timings["total"] = time.perf_counter() - t_all
    record.timings = timings
    record.outputs = {"result": rel["result"], **record.outputs}
    # the result JSON goes last: its presence with status ok proves the frame is complete
    (out / FRAMES_DIR).mkdir(parents=True, exist_ok=True)
    write_record(out / rel["result"], record)
    return record


class _Unsolved(Exception):
    def __init__(self, message: str, stats: dict):
        super().__init__(message)
        self.stats = stats


def _write_frame_outputs(record: FrameRecord, image, context: BatchContext, out: Path,
                         rel: dict, crs_wkt: str) -> None:
    from aerial_ldp.geo.footprint import footprint
    from aerial_ldp.geo.gcps import ground_control_points
    from aerial_ldp.geo.ortho import orthorectify
    from aerial_ldp.io.geojson import footprint_feature, write_geojson
    from aerial_ldp.io.geotiff import write_frame_gcps, write_ortho

    (out / FRAMES_DIR).mkdir(parents=True, exist_ok=True)
    camera = context.camera
    local = record.frame_model()
    pose = record.pose_enu()
    outputs: dict[str, str] = {}
    notes: list[str] = []
    if context.write_gcps_tiff:
        cons = record.consensus_matches()
        gcps = ground_control_points([m.pixel for m in cons], [m.point_crs for m in cons],
                                     [m.id for m in cons])
        write_frame_gcps(out / rel["gcps_tiff"], image, gcps, crs_wkt)
        outputs["gcps_tiff"] = rel["gcps_tiff"]
    if context.dem:
        dem = _dem(str(context.dem), crs_wkt)
        fp = footprint(camera, pose, dem, local)
        if fp:
            props = {"status": "ok", "area_m2": fp.area_m2,
                     "center_crs": record.center["crs"]}
            write_geojson(out / rel["footprint"],
                          footprint_feature(record.frame, fp.points_crs, crs_wkt, props))
            outputs["footprint"] = rel["footprint"]
            record.stats["footprint_area_m2"] = fp.area_m2
            if context.write_ortho:
                xy = fp.points_crs[:, :2]
                gsd = context.ortho_gsd or float(np.sqrt(fp.area_m2 / (camera.width * camera.height)))
                ortho = orthorectify(image, camera, pose, dem, local,
                                     (*xy.min(axis=0), *xy.max(axis=0)), gsd)
                write_ortho(out / rel["ortho"], ortho)
                outputs["ortho"] = rel["ortho"]
        else:
            notes.append(f"footprint: {fp.reason}")
    else:
        notes.append("no DEM given: no footprint and no ortho")
    record.outputs.update(outputs)
    if notes:
        record.stats["notes"] = notes


# ---------------------------------------------------------------------------- client side
@dataclass
class BatchSummary:
    """Outcome of :func:`run_batch`."""

    out_dir: Path
    manifest: Path
    done: int
    failed: int
    skipped: int
    records: list[FrameRecord]
    batch_outputs: dict

    @property
    def ok(self) -> bool:
        return self.failed == 0


def _make_local_frame(landmarks: str, nav_frame: dict | None, crs=None) -> dict:
    """The solving frame: the nav file's, else ENU at the landmarks' centre."""
    if nav_frame:
        return LocalFrame.from_dict(nav_frame).as_dict()
    from aerial_ldp.frontend.database import LandmarkDatabase

    db = LandmarkDatabase.load(landmarks)
    target = as_crs(crs) if crs is not None else db.crs
    if not target.is_projected and crs is None:
        raise InputError("`landmarks` are in a geographic CRS; give an output `crs` (projected)")
    db = db.reprojected(target) if not db.crs.equals(target) else db
    if len(db) == 0:
        raise DataFileError(f"landmark database `{landmarks}` is empty")
    origin = np.median(db.xyz, axis=0)
    return LocalFrame(target, origin).as_dict()


def _manifest_entry(path: Path, record: FrameRecord | None, skipped: bool = False) -> dict:
    if record is None:
        return {"frame": frame_name(path), "image": str(path), "status": "pending",
                "reason": "", "outputs": {}}
    return {"frame": record.frame, "image": str(path), "status": "done" if record.ok else "failed",
            "reason": record.reason, "outputs": record.outputs, "skipped": skipped}


def _write_manifest(out: Path, entries: dict, extra: dict) -> Path:
    items = list(entries.values())
    counts = {s: sum(e["status"] == s for e in items) for s in ("done", "failed", "pending")}
    return write_json(out / MANIFEST, {"schema": MANIFEST_SCHEMA, **extra, "counts": counts,
                                       "frames": items})


def _finished(out: Path, name: str) -> FrameRecord | None:
    path = out / outputs_for(name)["result"]
    if not path.exists():
        return None
    try:
        record = read_record(path)
    except DataFileError:
        return None  # unreadable leftovers are redone
    if not record.ok:
        return None
    if any(not (out / p).exists() for p in record.outputs.values()):
        return None
    return record


@contextlib.contextmanager
def _dask_client(workers: int, scheduler: str | None):
    from dask.distributed import Client, LocalCluster

    if scheduler:
        client = Client(scheduler, timeout="30s")
        try:
            yield client
        finally:
            client.close()
        return
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                           dashboard_address=":0", silence_logs=logging.ERROR)
    client = Client(cluster)
    try:
        yield client
    finally:
        client.close()
        cluster.close()


def run_batch(frames, *, landmarks, camera, nav, out_dir, dem=None, workers: int = 1,
              scheduler: str | None = None, compare_colmap: bool = False, crs=None,
              truth=None, progress: bool = True, **context_options) -> BatchSummary:
    """Georeference ``frames`` into ``out_dir``; resumable, local or on Dask.

    Parameters
    ----------
    frames : sequence of path
        Frame images; their stems are their names in ``nav`` and in the outputs.
    landmarks : path
        Landmark database (must carry a CRS; reprojected to the output CRS).
    camera : path or Camera
    nav : path
        Navigation priors (see :func:`load_nav`).
    out_dir : path
    dem : path, optional
        DEM GeoTIFF for footprints and orthos.
    workers : int
        1: in this process; > 1: a Dask LocalCluster of that many processes.
    scheduler : str, optional
        Address of a running Dask scheduler (overrides ``workers``).
    compare_colmap : bool
        Also run pycolmap on the same matches (``compare_colmap.json``).
    truth : path, optional
        ``truth.json`` for the comparison (default: beside ``nav`` if there).
    crs : CRS-like, optional
        Output CRS when the nav file does not fix the local frame
        (default: the landmarks' CRS).
    **context_options
        Further :class:`BatchContext` fields (seed, ortho_gsd, locate_options...).

    Raises
    ------
    DataFileError, InputError
        For problems of the whole batch (unwritable ``out_dir``, unreadable
        camera/nav/landmarks, a landmark database without a CRS). Problems
        of one frame are recorded in the manifest instead.
    """
    out = check_writable_dir(out_dir)
    frames = [Path(f) for f in frames]
    if not frames:
        raise InputError("`frames` is empty")
    names = [frame_name(f) for f in frames]
    dupes = sorted({n for n in names if names.count(n) > 1})
    if dupes:
        raise InputError(f"`frames` has several files with the same name: {dupes}")
    leftovers = remove_leftovers(out)
    if leftovers:
        log.info("removed %d partial files of an interrupted run", len(leftovers))
    cam = camera if isinstance(camera, Camera) else load_camera(camera)
    nav_entries, nav_frame = load_nav(nav)
    local = _make_local_frame(str(landmarks), nav_frame, crs)
    # fail the batch early (not per frame) if the database or the DEM is unusable
    crs_wkt = LocalFrame.from_dict(local).pyproj_crs.to_wkt()
    _database(str(landmarks), crs_wkt)
    if dem is not None:
        _dem(str(dem), crs_wkt)
    context = BatchContext(landmarks=str(landmarks), camera=cam, nav=nav_entries,
                           local_frame=local, out_dir=str(out),
                           dem=None if dem is None else str(dem), **context_options)
    entries: dict[str, dict] = {}
    todo: list[Path] = []
    records: dict[str, FrameRecord] = {}
    for f in frames:
        done = _finished(out, frame_name(f))
        if done is not None:
            entries[done.frame] = _manifest_entry(f, done, skipped=True)
            records[done.frame] = done
        else:
            entries[frame_name(f)] = _manifest_entry(f, None)
            todo.append(f)
    skipped = len(frames) - len(todo)
    extra = {"crs": crs_label(LocalFrame.from_dict(local).pyproj_crs), "local_frame": local,
             "landmarks": str(landmarks), "camera": cam.as_dict(), "dem": context.dem}
    _write_manifest(out, entries, extra)
    bar = _progress(len(frames), skipped, progress)
    try:
        for f, record in _execute(todo, context, workers, scheduler):
            entries[record.frame] = _manifest_entry(f, record)
            records[record.frame] = record
            _write_manifest(out, entries, extra)
            bar.update(1)
            bar.set_postfix_str(f"{record.frame}: {record.status}")
    finally:
        bar.close()
    ordered = [records[n] for n in names if n in records]
    if truth is None and (Path(nav).parent / "truth.json").exists():
        truth = Path(nav).parent / "truth.json"
    batch_outputs = write_batch_outputs(out, ordered, compare_colmap=compare_colmap,
                                        seed=context.seed, truth=truth)
    extra["batch_outputs"] = batch_outputs
    manifest = _write_manifest(out, entries, extra)
    failed = sum(e["status"] == "failed" for e in entries.values())
    return BatchSummary(out, manifest, len(frames) - failed, failed, skipped, ordered,
                        batch_outputs)


def _progress(total: int, initial: int, enabled: bool):
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, unit="frame", desc="georef",
                disable=not enabled, dynamic_ncols=True)


def _execute(todo: list[Path], context: BatchContext, workers: int, scheduler: str | None):
    """Yield ``(path, record)`` as frames finish, in this process or on Dask."""
    if not todo:
        return
    if workers <= 1 and not scheduler:
        for f in todo:
            yield f, georef_frame(f, context)
        return
    from dask.distributed import as_completed

    with _dask_client(workers, scheduler) as client:
        client.run(single_threaded_libraries)
        ctx = client.scatter(context, broadcast=True)
        futures = {client.submit(georef_frame, str(f), ctx, pure=False,
                                 key=f"georef-{frame_name(f)}-{time.time_ns()}"): f for f in todo}
        for future in as_completed(futures):
            f = futures[future]
            try:
                record = future.result()
            except Exception as error:  # noqa: BLE001 - a lost worker fails one frame
                record = failed_record(frame_name(f), str(f), f"worker error: {error}")
                record.outputs = {"result": outputs_for(record.frame)["result"]}
                write_record(Path(context.out_dir) / record.outputs["result"], record)
            yield f, record


def write_batch_outputs(out: Path, records: list[FrameRecord], *, compare_colmap: bool = False,
                        seed: int = 0, truth=None) -> dict:
    """OPK text, gcp_list.txt, COLMAP model, footprints and (optionally) the
    pycolmap comparison, all rebuilt from the result records."""
    from aerial_ldp.io.colmap_text import write_colmap_text
    from aerial_ldp.io.geojson import feature_collection, read_geojson, write_geojson
    from aerial_ldp.io.odm import write_gcp_list
    from aerial_ldp.io.opk import write_opk

    out = Path(out)
    ok = [r for r in records if r.ok]
    written = {}
    if not ok:
        return written
    write_opk(out / "cameras_opk.txt", ok)
    written["opk"] = "cameras_opk.txt"
    write_gcp_list(out / "gcp_list.txt", ok)
    written["odm_gcp_list"] = "gcp_list.txt"
    write_colmap_text(out / "colmap", ok)
    written["colmap"] = "colmap"
    feats = [read_geojson(out / r.outputs["footprint"]) for r in ok if "footprint" in r.outputs]
    if feats:
        write_geojson(out / "footprints.geojson", feature_collection(feats))
        written["footprints"] = "footprints.geojson"
    if compare_colmap:
        from pipelines.compare_colmap import compare_records, write_comparison

        from pipelines.compare_colmap import load_truth

        truth_poses = load_truth(truth) if truth is not None and Path(truth).exists() else None
        rows = compare_records(records, truth=truth_poses, seed=seed)
        write_comparison(out / "compare_colmap.json", rows)
        written["compare_colmap"] = "compare_colmap.json"
    return written


def summary_dict(summary: BatchSummary) -> dict:
    return {"out_dir": str(summary.out_dir), "done": summary.done, "failed": summary.failed,
            "skipped": summary.skipped, "batch_outputs": summary.batch_outputs}
