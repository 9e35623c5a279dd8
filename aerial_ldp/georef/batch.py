"""Batch georeferencing: one frame on a laptop to thousands on a Dask cluster.

Per frame (:func:`aerial_ldp.georef.job.run_frame`, a pure function of its
inputs, run on a worker): decode -> navigation prior -> cross correlation against the
landmark database -> RANSAC/LD -> outputs (footprint GeoJSON, frame GeoTIFF
with the consensus as GCPs, orthorectified GeoTIFF, and last the result
JSON). Per batch (:func:`georef_batch`, on the client): the manifest, the OPK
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
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from aerial_ldp.camera import Camera
from aerial_ldp.errors import DataFileError, InputError
from aerial_ldp.geo.crs import as_crs, crs_label
from aerial_ldp.geo.frame import LocalFrame
from aerial_ldp.georef.context import BatchContext, GeorefOptions
from aerial_ldp.georef.exports import write_batch_outputs
from aerial_ldp.georef.inputs import MANIFEST, MANIFEST_SCHEMA, frame_name, outputs_for
from aerial_ldp.georef.job import load_database, load_dem, run_frame, single_threaded_libraries
from aerial_ldp.io.atomic import check_writable_dir, remove_leftovers, write_json
from aerial_ldp.geo.plausibility import check_extents_overlap
from aerial_ldp.io.camera_file import read_camera
from aerial_ldp.io.navigation import read_nav
from aerial_ldp.io.result_json import FrameRecord, failed_record, read_record, write_record

__all__ = ["BatchSummary", "georef_batch", "georef_frame", "local_cluster", "summary_dict"]

log = logging.getLogger("aerial_ldp.georef")


@dataclass
class BatchSummary:
    """Outcome of :func:`georef_batch`.

    Attributes
    ----------
    out_dir : Path
    manifest : Path
        ``out_dir/manifest.json``: every frame with its status, reason and outputs.
    done, failed, skipped : int
        Frames georeferenced (including those finished by an earlier run),
        frames that failed, and frames an earlier run had already finished.
    records : list of FrameRecord
        The result of every frame, in the order given.
    batch_outputs : dict
        ``{kind: path relative to out_dir}`` of the batch files written.
    """

    out_dir: Path
    manifest: Path
    done: int
    failed: int
    skipped: int
    records: list[FrameRecord]
    batch_outputs: dict

    @property
    def ok(self) -> bool:
        """True when no frame failed."""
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
            "reason": record.reason, "outputs": record.outputs, "skipped": skipped,
            "weak": bool(record.stats.get("weak", False))}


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
    from dask.distributed import Client

    if scheduler:
        client = Client(scheduler, timeout="30s")
        try:
            yield client
        finally:
            client.close()
        return
    cluster = local_cluster(workers)
    client = Client(cluster)
    try:
        yield client
    finally:
        client.close()
        cluster.close()


def _worker_config() -> dict:
    """Dask settings for the LocalCluster's worker processes (docs/georef.md, Speed).

    - No statistical profiler: it samples the task thread every 10 ms for
      the dashboard, taking the GIL and a core share from the frame job.
    - No ``MALLOC_TRIM_THRESHOLD_``: Dask sets it to 64 kB, which turns
      off glibc's adaptive mmap threshold, so every large temporary of the
      ortho and the GeoTIFF writers is a fresh mmap with page faults (2.3 x
      the minor faults of a plain process on the same frames). The other
      variables (one OpenMP/MKL/OpenBLAS thread) stay.
    """
    import dask
    import distributed  # noqa: F401 - loads the distributed.* defaults

    env = dict(dask.config.get("distributed.nanny.pre-spawn-environ"))
    env["MALLOC_TRIM_THRESHOLD_"] = None  # None: not set in the worker's environment
    return {"distributed.worker.profile.enabled": False,
            "distributed.nanny.pre-spawn-environ": env}


def local_cluster(workers: int):
    """A Dask ``LocalCluster`` of ``workers`` single-threaded processes set up for frames.

    The caller closes it. Worker settings: :func:`_worker_config`.
    """
    import dask
    from dask.distributed import LocalCluster

    with dask.config.set(_worker_config()):
        return LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                            dashboard_address=":0", silence_logs=logging.ERROR)


def _context(landmarks, camera, nav, frames, out: Path, dem, options: GeorefOptions
             ) -> BatchContext:
    """Read the batch-wide inputs once and check them (before any frame runs)."""
    cam = camera if isinstance(camera, Camera) else read_camera(camera)
    navigation = read_nav(nav, frames, height_reference=options.height_reference,
                          attitude=options.attitude)
    local = _make_local_frame(str(landmarks), navigation.local_frame, options.crs)
    # fail the batch early (not per frame) if the database or the DEM is unusable
    crs_wkt = LocalFrame.from_dict(local).pyproj_crs.to_wkt()
    entries = navigation.entries(crs_wkt, sigma_xy_m=options.nav_sigma_m,
                                 sigma_z_m=options.nav_sigma_m, sigma_hpr_deg=options.nav_sigma_deg)
    database = load_database(str(landmarks), crs_wkt)
    _check_overlap(entries, database, navigation.source, landmarks)
    if dem is not None:
        load_dem(str(dem), crs_wkt)
    return BatchContext(landmarks=str(landmarks), camera=cam, nav=entries,
                        local_frame=local, out_dir=str(out),
                        dem=None if dem is None else str(dem), options=options)


def _check_overlap(entries: dict, database, source: str, landmarks) -> None:
    """Priors that all miss the database: a wrong CRS or another site, said at once."""
    c = np.array([e["center_crs"] for e in entries.values()])
    if len(c) == 0 or len(database) == 0:
        return
    # a frame sees about its flying height around its centre (wider for obliques)
    margin = max(1000.0, 2.0 * float(np.max(c[:, 2] - np.median(database.xyz[:, 2]))))
    check_extents_overlap(c[:, :2], database.xyz[:, :2], margin_m=margin,
                          prior_what=f"navigation `{source}`",
                          database_what=f"the landmark database `{landmarks}`")


def georef_frame(frame, *, landmarks, camera, nav=None, out_dir, dem=None,
                 options: GeorefOptions | None = None) -> FrameRecord:
    """Georeference one frame in this process and write its outputs.

    The same job as one frame of :func:`georef_batch` (same seed stream, same
    files under ``out_dir/frames/``), without the manifest and the batch
    exports.

    Parameters
    ----------
    frame : path
        The frame image; its stem is its name in ``nav`` and in the outputs.
    landmarks : path
        Landmark database (``NAME.geojson`` with ``NAME.chips.npz``; must carry a CRS).
    camera : path or Camera
        Any camera file (:func:`aerial_ldp.io.camera_file.read_camera`) or a camera.
    nav : path, optional
        ``nav.json`` or ODM ``geo.txt`` (:func:`aerial_ldp.io.navigation.read_nav`);
        None: the frame's EXIF GPS and XMP attitude.
    out_dir : path
        Created if needed; the outputs go to ``out_dir/frames/NAME.*``.
    dem : path, optional
        DEM GeoTIFF for the footprint and the ortho.
    options : GeorefOptions, optional

    Returns
    -------
    FrameRecord
        ``ok`` with the pose ``cam_from_world`` (local ENU), its standard
        deviations and covariance, the matches and the consensus; or
        ``failed`` with the reason (a bad frame never raises). The same
        record is on disk as ``out_dir/frames/NAME.json``.

    Raises
    ------
    DataFileError, InputError
        Unusable camera, nav, landmark database or DEM, or an unwritable
        ``out_dir``.

    References
    ----------
    Fischler & Bolles (1981), Sec. IV.A (RANSAC/LD) and IV.E.
    """
    options = GeorefOptions() if options is None else options
    out = check_writable_dir(out_dir)
    context = _context(landmarks, camera, nav, [frame], out, dem, options)
    return run_frame(Path(frame), context)


def georef_batch(frames, *, landmarks, camera, nav=None, out_dir, dem=None,
                 options: GeorefOptions | None = None, workers: int = 1,
                 scheduler: str | None = None, truth=None, progress: bool = True
                 ) -> BatchSummary:
    """Georeference ``frames`` into ``out_dir``; resumable, local or on Dask.

    Parameters
    ----------
    frames : sequence of path
        Frame images; their stems are their names in ``nav`` and in the outputs.
    landmarks : path
        Landmark database (must carry a CRS; reprojected to the output CRS).
    camera : path or Camera
        Any camera file (:func:`aerial_ldp.io.camera_file.read_camera`) or a camera.
    nav : path, optional
        Navigation priors: ``nav.json`` or ODM ``geo.txt``
        (:func:`aerial_ldp.io.navigation.read_nav`); None: the frames' EXIF GPS
        and XMP attitude.
    out_dir : path
        Created if needed; a rerun skips the frames already finished there.
    dem : path, optional
        DEM GeoTIFF for footprints and orthos.
    options : GeorefOptions, optional
        Seed, output CRS, outputs, RANSAC/LD and matcher options.
    workers : int
        1: in this process; > 1: a Dask LocalCluster of that many processes.
    scheduler : str, optional
        Address of a running Dask scheduler (overrides ``workers``).
    truth : path, optional
        ``truth.json`` for the pycolmap comparison (default: beside ``nav``
        if there).
    progress : bool
        Show a tqdm progress bar.

    Returns
    -------
    BatchSummary

    Raises
    ------
    DataFileError, InputError
        For problems of the whole batch (unwritable ``out_dir``, unreadable
        camera/nav/landmarks, a landmark database without a CRS). Problems
        of one frame are recorded in the manifest instead.

    References
    ----------
    Fischler & Bolles (1981), Sec. IV.A (RANSAC/LD) and IV.E.
    """
    options = GeorefOptions() if options is None else options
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
    context = _context(landmarks, camera, nav, frames, out, dem, options)
    local = context.local_frame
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
             "landmarks": str(landmarks), "camera": context.camera.as_dict(), "dem": context.dem}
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
    if truth is None and nav is not None and (Path(nav).parent / "truth.json").exists():
        truth = Path(nav).parent / "truth.json"
    batch_outputs = write_batch_outputs(out, ordered, compare_colmap=options.compare_colmap,
                                        seed=options.seed, truth=truth)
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
            yield f, run_frame(f, context)
        return
    from dask.distributed import as_completed

    with _dask_client(workers, scheduler) as client:
        client.run(single_threaded_libraries)
        ctx = client.scatter(context, broadcast=True)
        futures = {client.submit(run_frame, str(f), ctx, pure=False,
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


def summary_dict(summary: BatchSummary) -> dict:
    """The summary as JSON-ready data (what ``aerial-ldp georef --json`` prints)."""
    return {"out_dir": str(summary.out_dir), "done": summary.done, "failed": summary.failed,
            "skipped": summary.skipped, "batch_outputs": summary.batch_outputs}
