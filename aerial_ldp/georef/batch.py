"""Batch georeferencing: one frame on a laptop to thousands on a Dask cluster.

Per frame (:func:`aerial_ldp.georef.job.run_frame`, a pure function of its
inputs, run on a worker): decode -> navigation prior -> cross correlation against the
landmark database -> RANSAC/LD -> outputs (footprint GeoJSON, frame GeoTIFF
with the consensus as GCPs, orthorectified GeoTIFF, and last the result
JSON). Per batch (:func:`georef_batch`, on the client): the manifest, the OPK
text, ODM's gcp_list.txt, the COLMAP text model, all footprints, and
optionally the pycolmap comparison.

Resume and kill safety (docs/georef.md): one run per output directory (its
lock); every file is written atomically (temporary file + ``os.replace``)
and a frame's result JSON is written *after* its other outputs, so a result
JSON with ``status: ok`` proves the frame is complete. It also holds the
frame's fingerprint (what it was made from). A rerun keeps the frames whose
fingerprint is unchanged, redoes the others (saying why), retries failed or
missing ones, and rebuilds the manifest and the batch files from every
result JSON in the directory -- so a kill at any instant loses no finished
frame and duplicates nothing.

Distribution: ``workers == 1`` runs in this process; ``workers > 1`` starts
a Dask ``LocalCluster`` of that many single-threaded worker processes
(:mod:`aerial_ldp.georef.cluster`); ``scheduler=ADDRESS`` connects to a
running Dask scheduler. Dask does the scheduling (and the retries after lost
workers, :mod:`aerial_ldp.georef.scheduling`); there is no hand-made process
pool. The execution loop is :mod:`aerial_ldp.georef.execute`, Ctrl-C
:mod:`aerial_ldp.georef.interrupt`, the manifest
:mod:`aerial_ldp.georef.manifest`. The client keeps a small
:class:`~aerial_ldp.georef.directory.ResultEntry` per frame, never its record,
and the batch exports are streamed from the result JSONs: its memory does not
grow with the batch.

References
----------
Fischler & Bolles (1981), Sec. IV.A (RANSAC/LD) and IV.E (landmarks located
by cross correlation in an aerial frame).
"""

from __future__ import annotations

import contextlib
import logging
import os
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from aerial_ldp import __version__
from aerial_ldp.camera import Camera
from aerial_ldp.errors import AerialLDPWarning, BatchInterrupted, DataFileError, InputError
from aerial_ldp.geo.crs import as_crs, crs_label, with_vertical
from aerial_ldp.geo.frame import LocalFrame
from aerial_ldp.georef.context import BatchContext, GeorefOptions
from aerial_ldp.georef.directory import (RecordsOnDisk, ResultEntry, check_same_local_frame,
                                         claim, complete, read_results, reuse)
from aerial_ldp.georef.execute import execute, frame_context
from aerial_ldp.georef.exports import write_batch_outputs
from aerial_ldp.georef.fingerprint import batch_fingerprint, frame_fingerprint
from aerial_ldp.georef.inputs import frame_name
from aerial_ldp.georef.interrupt import Interrupt, sigint_noted
from aerial_ldp.georef.job import database_heights, load_database, load_dem, run_frame
from aerial_ldp.georef.manifest import Manifest, manifest_entry
from aerial_ldp.geo.plausibility import check_extents_overlap
from aerial_ldp.io.atomic import LOCK_NAME, durable_writes
from aerial_ldp.io.camera_file import camera_caveat, camera_sigma_of, read_camera_file
from aerial_ldp.io.navigation import read_nav
from aerial_ldp.io.odm import check_image_name
from aerial_ldp.io.result_json import FrameRecord

__all__ = ["BatchSummary", "georef_batch", "georef_frame", "summary_dict"]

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
        Frames of this run georeferenced (including those finished by an
        earlier run), frames that failed, and frames an earlier run had
        already finished with the same inputs.
    records : sequence of FrameRecord
        The result of every frame, in the order given, read from its result
        JSON when accessed (the batch does not hold them).
    batch_outputs : dict
        ``{kind: path relative to out_dir}`` of the batch files written
        (they cover every frame finished in ``out_dir``).
    warned : int
        Frames done with warnings (solved, but some output could not be
        made: their ``records`` say why).
    redone : dict
        ``{frame: [what changed, ...]}`` for the frames done again.
    """

    out_dir: Path
    manifest: Path
    done: int
    failed: int
    skipped: int
    records: Sequence[FrameRecord]
    batch_outputs: dict
    warned: int = 0
    redone: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        """True when no frame failed."""
        return self.failed == 0


def _utm_hint(db) -> str:
    """The WGS 84 UTM zone of a geographic database's median landmark, as a hint to the user."""
    from pyproj import Transformer
    from pyproj.aoi import AreaOfInterest
    from pyproj.database import query_utm_crs_info

    lonlat = Transformer.from_crs(db.crs, "EPSG:4326", always_xy=True).transform(*db.xyz[:, :2].T)
    lon, lat = np.median(np.column_stack(lonlat), axis=0)
    found = query_utm_crs_info(datum_name="WGS 84",
                               area_of_interest=AreaOfInterest(lon, lat, lon, lat))
    return f", e.g. `--crs {found[0].auth_name}:{found[0].code}` (the UTM zone of its landmarks)" \
        if found else ""


def _make_local_frame(landmarks: str, nav_frame: dict | None, crs=None) -> dict:
    """The solving frame: the nav file's, else ENU at the landmarks' centre."""
    if nav_frame:
        return LocalFrame.from_dict(nav_frame).as_dict()
    from aerial_ldp.frontend.database import LandmarkDatabase

    db = LandmarkDatabase.load(landmarks)
    target = as_crs(crs) if crs is not None else db.crs
    if len(db) == 0:
        raise DataFileError(f"landmark database `{landmarks}` is empty")
    if not target.is_projected and crs is None:
        raise InputError(f"landmark database `{landmarks}` is in a geographic CRS "
                         f"({db.crs.name}): give a projected output CRS{_utm_hint(db)}")
    db = db.reprojected(target) if not db.crs.equals(target) else db
    origin = np.median(db.xyz, axis=0)
    return LocalFrame(target, origin).as_dict()


def _absolute(path) -> Path:
    """``path`` made absolute in this process's directory (workers have their own)."""
    return Path(os.path.abspath(os.fspath(path)))


def _chips_file(landmarks: Path) -> Path:
    """The chip file beside a database: ``.chips.npy`` for a GeoPackage, else ``.chips.npz``."""
    suffix = ".chips.npy" if landmarks.suffix.lower() == ".gpkg" else ".chips.npz"
    return landmarks.with_name(landmarks.stem + suffix)


def _inputs(landmarks, camera, nav, frames, dem, options: GeorefOptions):
    """Read the batch-wide inputs once and check them (before any frame runs).

    Returns ``(landmarks, camera, nav entries by frame name, dem, local_frame,
    extras)``, paths absolute; ``extras``, the :class:`BatchContext` fields
    ``camera_caveat`` (``""`` for a calibration of the flight:
    :func:`aerial_ldp.io.camera_file.camera_caveat`), ``camera_sigma``
    (``options.camera_sigma``, else the camera file's,
    :func:`aerial_ldp.io.camera_file.camera_sigma_of`; ``{}`` exact) and
    ``height_reference`` (the landmarks', :func:`aerial_ldp.georef.job.database_heights`:
    the navigation's heights and the DEM's are brought into it).
    """
    landmarks = _absolute(landmarks)
    nav = None if nav is None else _absolute(nav)
    dem = None if dem is None else _absolute(dem)
    caveat = ""
    if isinstance(camera, Camera):  # a Camera object: exact unless the options say otherwise
        cam, sigma = camera, dict(options.camera_sigma or {})
    else:
        source = read_camera_file(_absolute(camera))
        sigma = camera_sigma_of(source) if options.camera_sigma is None else \
            dict(options.camera_sigma)
        cam, caveat = source.camera, camera_caveat(source, sigma)
        if caveat:  # on the console once, and in every frame's result (BatchContext)
            warnings.warn(f"camera `{_absolute(camera)}`: {caveat}", AerialLDPWarning,
                          stacklevel=3)
    navigation = read_nav(nav, frames, height_reference=options.height_reference,
                          attitude=options.attitude, crs=options.nav_crs)
    local = _make_local_frame(str(landmarks), navigation.local_frame, options.crs)
    # fail the batch early (not per frame) if the database or the DEM is unusable
    crs_wkt = LocalFrame.from_dict(local).pyproj_crs.to_wkt()
    # the navigation's heights in the landmarks' reference (a DEM's EGM96, say), or refused
    heights = database_heights(landmarks)
    nav_crs = crs_wkt if heights == "ellipsoidal" else with_vertical(crs_wkt, as_crs(heights))
    # a frame without a usable record fails alone; when none has one, the batch at once
    entries = navigation.entries(nav_crs, sigma_xy_m=options.nav_sigma_m,
                                 sigma_z_m=options.nav_sigma_m, sigma_hpr_deg=options.nav_sigma_deg,
                                 sigma_min_m=options.nav_sigma_min_m, per_frame=True)
    unread = [e["unread"] for e in entries.values() if "unread" in e]
    if unread and len(unread) == len(entries):
        raise InputError(unread[0] if len(unread) == 1 else
                         f"no frame has a usable navigation record ({len(unread)} frames); "
                         f"the first: {unread[0]}")
    database = load_database(str(landmarks), crs_wkt)
    _check_overlap(entries, database, navigation.source, landmarks)
    if dem is not None:
        load_dem(str(dem), crs_wkt, options.dem_nodata, heights)
    if dem is None:
        warnings.warn("no DEM (--dem, or the one the database was built from): the frames get "
                      "no footprint and no ortho", AerialLDPWarning, stacklevel=3)
    return landmarks, cam, entries, dem, local, {"camera_caveat": caveat, "camera_sigma": sigma,
                                                 "height_reference": heights}


def _check_overlap(entries: dict, database, source: str, landmarks) -> None:
    """Priors that all miss the database: a wrong CRS or another site, said at once."""
    c = np.array([e["center_crs"] for e in entries.values() if "center_crs" in e])
    if len(c) == 0 or len(database) == 0:
        return
    # a frame sees about its flying height around its centre (wider for obliques)
    margin = max(1000.0, 2.0 * float(np.max(c[:, 2] - np.median(database.xyz[:, 2]))))
    check_extents_overlap(c[:, :2], database.xyz[:, :2], margin_m=margin,
                          prior_what=f"navigation `{source}`",
                          database_what=f"the landmark database `{landmarks}`")


def _fingerprint_options(options: GeorefOptions) -> dict:
    """The options that change a frame's outputs (seed and DEM nodata are parts of their own)."""
    return {"ortho_gsd": options.ortho_gsd, "write_ortho": options.write_ortho,
            "write_gcps_tiff": options.write_gcps_tiff, "locate": options.locate_options,
            "match": options.match_options, "matcher": options.matcher}


def _prepare(out: Path, landmarks: Path, cam: Camera, dem, local: dict, options: GeorefOptions,
             force: bool, extras: dict | None = None) -> tuple[BatchContext, dict]:
    """The context of a run in ``out`` (whose lock is held) and its shared fingerprint;
    ``extras``: more :class:`BatchContext` fields (:func:`_inputs`)."""
    force_since = (out / LOCK_NAME).stat().st_mtime_ns if force else None
    extras = dict(extras or {})
    sigma = extras.get("camera_sigma", {})
    context = BatchContext(landmarks=str(landmarks), camera=cam, nav={}, local_frame=local,
                           out_dir=str(out), dem=None if dem is None else str(dem),
                           options=options, force_since_ns=force_since, **extras)
    shared = batch_fingerprint(
        camera=dict(cam.as_dict(), **({'sigma': sigma} if sigma else {})), landmarks=[landmarks, _chips_file(landmarks)],
        dem=dem,
        dem_nodata=options.dem_nodata, options=_fingerprint_options(options), seed=options.seed,
        local_frame=local, version=__version__)
    return context, shared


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
    frame = _absolute(frame)
    landmarks, cam, nav_entries, dem, local, extras = _inputs(landmarks, camera, nav, [frame],
                                                              dem, options)
    with claim(_absolute(out_dir)) as out:
        check_same_local_frame(out, read_results(out).values(), local)
        context, shared = _prepare(out, landmarks, cam, dem, local, options, force=True,
                                   extras=extras)
        name = frame_name(frame)
        fingerprints = {name: frame_fingerprint(shared, frame, nav_entries.get(name))}
        return run_frame(frame, frame_context(context, name, fingerprints, nav_entries))


def georef_batch(frames, *, landmarks, camera, nav=None, out_dir, dem=None,
                 options: GeorefOptions | None = None, workers: int = 1,
                 scheduler: str | None = None, truth=None, progress: bool = True,
                 force: bool = False, worker_timeout: float = 60.0, notify=None
                 ) -> BatchSummary:
    """Georeference ``frames`` into ``out_dir``; resumable, local or on Dask.

    Parameters
    ----------
    frames : sequence of path
        Frame images; their stems are their names in ``nav`` and in the outputs.
        A name with a blank is refused (the ODM and COLMAP readers split on them).
    landmarks : path
        Landmark database (must carry a CRS; reprojected to the output CRS).
    camera : path or Camera
        Any camera file (:func:`aerial_ldp.io.camera_file.read_camera`) or a camera.
    nav : path, optional
        Navigation priors: ``nav.json`` or ODM ``geo.txt``
        (:func:`aerial_ldp.io.navigation.read_nav`); None: the frames' EXIF GPS
        and XMP attitude.
    out_dir : path
        Created if needed; one run at a time (its lock). A frame finished
        there with the same inputs (its fingerprint) is kept, the others are
        (re)done; the batch exports cover every frame finished in it.
    dem : path, optional
        DEM GeoTIFF for footprints and orthos.
    options : GeorefOptions, optional
        Seed, output CRS, outputs, DEM nodata, RANSAC/LD and matcher options.
    workers : int
        1: in this process; > 1: a Dask LocalCluster of that many processes.
    scheduler : str, optional
        Address of a running Dask scheduler (overrides ``workers``).
    truth : path, optional
        ``truth.json`` for the pycolmap comparison (default: beside ``nav``
        if there).
    progress : bool
        Show a tqdm progress bar.
    force : bool
        Redo every frame of ``frames``, finished or not.
    worker_timeout : float
        Seconds to wait for a Dask worker while the cluster has none.
    notify : callable, optional
        ``notify(line)`` for what the user should read as it happens (the
        frames redone and why); default: the log.

    Returns
    -------
    BatchSummary

    Raises
    ------
    DataFileError, InputError
        For problems of the whole batch (unwritable or locked ``out_dir``,
        unreadable camera/nav/landmarks/DEM, a name with a blank, frames of
        another local frame in ``out_dir``, a full disk). Problems of one
        frame are recorded in the manifest instead.
    ClusterError
        No Dask worker left for ``worker_timeout`` seconds.
    BatchInterrupted
        Ctrl-C; the finished frames are kept (the message says how many).

    References
    ----------
    Fischler & Bolles (1981), Sec. IV.A (RANSAC/LD) and IV.E.
    """
    options = GeorefOptions() if options is None else options
    notify = notify or log.info
    frames = [_absolute(f) for f in frames]
    if not frames:
        raise InputError("`frames` is empty")
    names = [frame_name(f) for f in frames]
    dupes = sorted({n for n in names if names.count(n) > 1})
    if dupes:
        raise InputError(f"`frames` has several files with the same name: {dupes}")
    for f in frames:
        check_image_name(f.name, "the batch exports (ODM gcp_list.txt, COLMAP images.txt)")
    landmarks, cam, nav_entries, dem, local, extras = _inputs(landmarks, camera, nav, frames,
                                                              dem, options)
    if truth is None and nav is not None and (_absolute(nav).parent / "truth.json").exists():
        truth = _absolute(nav).parent / "truth.json"
    with claim(_absolute(out_dir)) as out:
        found = read_results(out)
        check_same_local_frame(out, found.values(), local)
        context, shared = _prepare(out, landmarks, cam, dem, local, options, force,
                                   extras=extras)
        with durable_writes(options.fsync):  # the manifest and the batch files too
            return _run(frames, names, found, context, shared, nav_entries, out,
                        workers=workers, scheduler=scheduler, truth=truth, progress=progress,
                        worker_timeout=worker_timeout, notify=notify)


def _run(frames, names, found, context, shared, nav_entries, out, *, workers, scheduler,
         truth, progress, worker_timeout, notify) -> BatchSummary:
    options = context.options
    extra = {"crs": crs_label(LocalFrame.from_dict(context.local_frame).pyproj_crs),
             "local_frame": context.local_frame, "landmarks": context.landmarks,
             "camera": context.camera.as_dict(), "dem": context.dem}
    manifest = Manifest(out, extra)
    results: dict[str, ResultEntry] = {}  # this run's frames, done or reused
    todo: list[Path] = []
    fingerprints: dict[str, dict] = {}
    redone: dict[str, list[str]] = {}
    for r in found.values():  # frames of other runs: listed, not touched
        if r.frame not in names:
            manifest.set(r.frame, manifest_entry(r.image, r, skipped=True))
    for f, name in zip(frames, names):
        fingerprints[name] = frame_fingerprint(shared, f, nav_entries.get(name))
        result, why = reuse(out, found.get(name), fingerprints[name],
                            force_since_ns=context.force_since_ns)
        if result is not None:
            manifest.set(name, manifest_entry(f, result, skipped=True))
            results[name] = result
            continue
        manifest.set(name, manifest_entry(f, None))
        todo.append(f)
        if why:
            redone[name] = why
            notify(f"redo {name}: {', '.join(why)}")
    skipped = len(frames) - len(todo)
    manifest.write()
    bar = _progress(len(frames), skipped, progress)
    interrupt = Interrupt()
    try:
        with sigint_noted(interrupt):
            for f, result in execute(todo, context, fingerprints, nav_entries, workers,
                                     scheduler, worker_timeout, bar):
                manifest.set(result.frame, manifest_entry(f, result))
                results[result.frame] = result
                manifest.write_soon()
                bar.update(1)
                # no forced redraw per frame: tqdm redraws at its own pace
                bar.set_postfix_str(f"{result.frame}: {result.status}", refresh=False)
                if interrupt.requested:  # a Ctrl-C that something swallowed
                    raise KeyboardInterrupt
            if interrupt.requested:
                raise KeyboardInterrupt
    except KeyboardInterrupt:
        # frames finished on a worker whose result had not come back yet count too
        on_disk = read_results(out)
        for f, name in zip(frames, names):
            if manifest.status(name) == "pending":
                result = reuse(out, on_disk.get(name), fingerprints[name],
                               force_since_ns=context.force_since_ns)[0]
                if result is not None:
                    manifest.set(name, manifest_entry(f, result))
        manifest.write()
        n = sum(manifest.status(name).startswith("done") for name in names)
        raise BatchInterrupted(f"interrupted: {n} of {len(frames)} frames done, kept in "
                               f"`{out}`; rerun the same command to resume") from None
    except BaseException:
        # stopped by an error (no worker left, a full disk): the manifest says what was done
        with contextlib.suppress(Exception):
            manifest.write()
        raise
    finally:
        bar.close()
    # the exports cover every finished frame in the directory, whichever run made it
    every = {**found, **results}  # read at the start, under this run's lock
    finished = [every[n] for n in sorted(every) if complete(out, every[n])]
    batch_outputs = write_batch_outputs(out, RecordsOnDisk(out, finished),
                                        compare_colmap=options.compare_colmap,
                                        seed=options.seed, truth=truth)
    extra["batch_outputs"] = batch_outputs
    manifest_path = manifest.write()
    mine = [results[n] for n in names if n in results]
    failed = sum(not r.ok for r in mine)
    return BatchSummary(out, manifest_path, len(frames) - failed, failed, skipped,
                        RecordsOnDisk(out, mine), batch_outputs,
                        warned=sum(bool(r.ok and r.warnings) for r in mine), redone=redone)


def _progress(total: int, initial: int, enabled: bool):
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, unit="frame", desc="georef",
                disable=not enabled, dynamic_ncols=True)


def summary_dict(summary: BatchSummary) -> dict:
    """The summary as JSON-ready data (what ``aerial-ldp georef --json`` prints)."""
    return {"out_dir": str(summary.out_dir), "done": summary.done, "failed": summary.failed,
            "skipped": summary.skipped, "done_with_warnings": summary.warned,
            "redone": summary.redone, "batch_outputs": summary.batch_outputs}
