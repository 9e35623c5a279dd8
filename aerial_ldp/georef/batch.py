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
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from aerial_ldp.camera import Camera
from aerial_ldp.errors import DataFileError, InputError
from aerial_ldp.geo.crs import as_crs, crs_label
from aerial_ldp.geo.frame import LocalFrame
from aerial_ldp.io.atomic import check_writable_dir, remove_leftovers, write_json
from aerial_ldp.io.result_json import FrameRecord, failed_record, read_record, write_record
# the per-frame job, its inputs and the batch exports live in their own modules;
# their public names stay importable from here
from pipelines._georef_exports import write_batch_outputs
from pipelines._georef_inputs import (  # noqa: F401
    FRAMES_DIR, MANIFEST, MANIFEST_SCHEMA, BatchContext, frame_name, load_camera, load_nav,
    outputs_for)
from pipelines._georef_job import (_database, _dem, georef_frame,  # noqa: F401
                                   single_threaded_libraries, warm_worker)

__all__ = ["BatchContext", "BatchSummary", "georef_frame", "run_batch", "local_cluster", "load_nav",
           "load_camera", "frame_name", "outputs_for", "MANIFEST", "write_batch_outputs"]

log = logging.getLogger("aerial_ldp.georef")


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


def summary_dict(summary: BatchSummary) -> dict:
    return {"out_dir": str(summary.out_dir), "done": summary.done, "failed": summary.failed,
            "skipped": summary.skipped, "batch_outputs": summary.batch_outputs}
