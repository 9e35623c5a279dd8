"""``aerial-ldp georef``: georeference a batch of frames (resumable; local or Dask)."""

from __future__ import annotations

import json
import warnings

import click

from aerial_ldp.cli.options import (match_config_opt, match_resolution_opt, match_settings,
                                    similarity_opt)
from aerial_ldp.cli.progress import no_progress_opt, progress_mode, progress_opt
from aerial_ldp.errors import AerialLDPError, AerialLDPWarning


@click.command(short_help="Georeference frames: pose, footprint, GCPs, ortho, batch exports.")
@click.argument("frames", nargs=-1, required=True, type=click.Path(dir_okay=False))
@click.option("--landmarks", "landmarks", required=True, type=click.Path(dir_okay=False),
              help="Landmark database (NAME.gpkg with NAME.chips.npy, or NAME.geojson with NAME.chips.npz).")
@click.option("--camera", "camera", required=True, type=click.Path(dir_okay=False),
              help="Camera file: camera.json (pinhole, or COLMAP model + params, or OpenCV "
                   "camera_matrix + dist_coeffs), OpenCV calibration YAML/XML/JSON, COLMAP "
                   "cameras.txt, OpenSfM / ODM cameras.json or reconstruction.json, "
                   "Orthority interior parameters (YAML), or a frame (a DJI frame's factory "
                   "calibration from its XMP, else an approximate camera from its EXIF).")
@click.option("--camera-sigma", "camera_sigma", default=None,
              metavar="focal=PCT%,pp=PX,k1=S,k2=S,p=S",
              help="How well the camera is known (1 sigma), e.g. 'focal=0.5%,pp=6.8' (a term "
                   "not named is exact; 'exact': all). Each pose is adjusted with them and its "
                   "standard deviations carry them. focal in percent, pp in pixels. Default: "
                   "exact for a calibration; for DJI's factory calibration focal 0.5 % and pp "
                   "0.5 % of the larger side; for an approximate EXIF camera focal 3 %, pp 2 % "
                   "of the larger side, k1 and k2 0.1, p 0.002.")
@click.option("--nav", "nav", default=None, type=click.Path(dir_okay=False),
              help="Navigation priors: nav.json, ODM geo.txt, or a CSV with a header "
                   "(Orthority's: filename, x y z or latitude longitude altitude, omega phi "
                   "kappa or roll pitch yaw). Default: the frames' EXIF GPS and XMP attitude.")
@click.option("--nav-crs", default=None, metavar="CRS",
              help="CRS of a navigation CSV's x, y, z when no .prj lies beside it "
                   "(e.g. EPSG:32651).")
@click.option("--height-reference", default=None, metavar="ellipsoidal|EPSG:CODE",
              help="How navigation heights are to be read: 'ellipsoidal' or a vertical CRS "
                   "(e.g. EPSG:5773, EGM96). Required for EXIF altitudes above sea level.")
@click.option("--attitude", type=click.Choice(["gimbal", "body"]), default="gimbal",
              show_default=True, help="EXIF/XMP navigation: the gimbal's (camera's) or the "
                                      "airframe's attitude.")
@click.option("--nav-sigma-m", type=float, default=None,
              help="Prior position accuracy (m) where the navigation gives none.")
@click.option("--nav-sigma-deg", type=float, default=None,
              help="Prior attitude accuracy (deg) where the navigation gives none.")
@click.option("--nav-sigma-min-m", type=click.FloatRange(min=0), default=1.0, show_default=True,
              help="Prior position accuracy (m) at least: a smaller stated one (an RTK "
                   "receiver's 1-2 cm, which leaves out lever arm, trigger latency and the "
                   "reference's own error) is raised to it, and the result says so.")
@click.option("--out", "out", required=True, type=click.Path(file_okay=False),
              help="Output directory (created; a rerun resumes it).")
@click.option("--dem", type=click.Path(dir_okay=False), default=None,
              help="DEM GeoTIFF for footprints and orthos (default: the database's, if recorded).")
@click.option("--workers", type=click.IntRange(min=1), default=None,
              help="Dask LocalCluster worker processes (1 = in this process).  [default: 1]")
@click.option("--scheduler", metavar="ADDRESS", default=None,
              help="Address of a running Dask scheduler, e.g. tcp://10.0.0.5:8786.")
@click.option("--compare-colmap", is_flag=True,
              help="Also run pycolmap's resection on the same matches and tabulate.")
@click.option("--truth", type=click.Path(dir_okay=False), default=None,
              help="truth.json for the comparison (default: beside --nav, if present).")
@click.option("--crs", default=None, help="Output CRS if the nav file fixes none (default: the landmarks').")
@click.option("--ortho-gsd", type=float, default=None, help="Ortho cell size, m (default: the frame's GSD).")
@click.option("--no-ortho", is_flag=True, help="Skip the orthorectified GeoTIFFs.")
@click.option("--compress", type=click.Choice(["zstd", "deflate", "lzw", "none"]), default="zstd",
              show_default=True, help="GeoTIFF compression (zstd: level 1, the fastest to write).")
@click.option("--cog/--no-cog", default=True, show_default=True,
              help="Write the orthos as Cloud-Optimized GeoTIFFs (tiled, with overviews).")
@click.option("--gdal-threads", type=click.IntRange(min=1), default=1, show_default=True,
              help="GDAL threads compressing the GeoTIFFs (2: compression on a second core).")
@click.option("--fsync", is_flag=True,
              help="Fsync every file written: finished frames survive a crash of the machine.")
@match_config_opt
@similarity_opt
@match_resolution_opt
@click.option("--seed", type=int, default=0, show_default=True, help="RANSAC/LD seed.")
@click.option("--force", is_flag=True,
              help="Redo every frame given, even those finished with the same inputs.")
@click.option("--dem-nodata", type=float, default=None,
              help="DEM value meaning 'no height', for a DEM file that does not tag one.")
@click.option("--worker-timeout", type=click.FloatRange(min=0), default=60.0,
              show_default=True, help="Seconds to wait for a Dask worker while none is left.")
@progress_opt
@no_progress_opt
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON.")
def georef(frames, landmarks, camera, camera_sigma, nav, nav_crs, height_reference, attitude, nav_sigma_m, nav_sigma_deg,
           nav_sigma_min_m, out, dem, workers, scheduler, compare_colmap, truth, crs, ortho_gsd, no_ortho, compress,
           cog, gdal_threads, fsync, match_config, similarity, match_resolution, seed, force, dem_nodata,
           worker_timeout, progress, as_json):
    """Georeference FRAMES against the landmark database.

    Writes per frame (OUT/frames/): result JSON, footprint GeoJSON, GeoTIFF with
    the consensus as GCPs, orthorectified Cloud-Optimized GeoTIFF; per batch: manifest.json,
    cameras_opk.txt (Metashape OPK), gcp_list.txt (ODM), colmap/ (text model),
    footprints.geojson, all covering every frame finished in OUT. A rerun
    skips the frames finished with the same inputs and redoes the others,
    saying why. One run per OUT at a time. Exit status 1 if any frame failed
    (the manifest says which and why), 130 after Ctrl-C.
    """
    # before the engine is first imported, so its tqdm is the JSON one even if bound at import
    click.get_current_context().with_resource(progress_mode(progress))
    from aerial_ldp.georef import GeorefOptions, georef_batch
    from aerial_ldp.georef.batch import summary_dict

    if scheduler and workers not in (None, 1):
        raise click.UsageError("give either --workers N or --scheduler ADDRESS, not both")
    if dem is None:
        dem = _database_dem(landmarks)
    if scheduler or (workers or 1) > 1:
        _quiet_dask_logs()
    try:
        match_options = match_settings(match_config, similarity, match_resolution)
        options = GeorefOptions(seed=seed, crs=crs, ortho_gsd=ortho_gsd, write_ortho=not no_ortho,
                                compare_colmap=compare_colmap, height_reference=height_reference,
                                attitude=attitude, nav_crs=nav_crs, nav_sigma_m=nav_sigma_m,
                                nav_sigma_deg=nav_sigma_deg, nav_sigma_min_m=nav_sigma_min_m,
                                dem_nodata=dem_nodata,
                                camera_sigma=None if camera_sigma is None else
                                _camera_sigma(camera_sigma),
                                compress=compress, cog=cog, gdal_threads=gdal_threads,
                                fsync=fsync, match_options=match_options)
        summary = georef_batch(frames, landmarks=landmarks, camera=camera, nav=nav, out_dir=out,
                               dem=dem, options=options, workers=workers or 1,
                               scheduler=scheduler, truth=truth, progress=progress != "none",
                               force=force, worker_timeout=worker_timeout,
                               notify=lambda line: click.echo(line, err=True))
    except KeyboardInterrupt as stop:
        click.echo(str(stop) or "interrupted", err=True)
        raise SystemExit(130) from None
    except (AerialLDPError, ValueError, OSError) as error:
        raise click.ClickException(str(error)) from None
    if as_json:
        click.echo(json.dumps(summary_dict(summary), indent=2))
    else:
        redone = f", {len(summary.redone)} redone" if summary.redone else ""
        warned = f", {summary.warned} with warnings" if summary.warned else ""
        click.echo(f"{summary.done} of {summary.done + summary.failed} frames georeferenced "
                   f"({summary.skipped} already done{redone}{warned}), {summary.failed} "
                   f"failed; manifest: {summary.manifest}")
    for r in summary.records:
        if not r.ok:
            click.echo(f"  failed {r.frame}: {'; '.join([r.reason, *r.warnings])}", err=True)
        elif r.warnings:
            click.echo(f"  warning {r.frame}: {'; '.join(r.warnings)}", err=True)
    if summary.failed:
        raise SystemExit(1)


def _quiet_dask_logs() -> None:
    """Dask's INFO lines (scheduler and worker start/stop) only with ``-v``."""
    import logging

    import distributed  # noqa: F401 - its import sets its loggers' levels: set ours after

    if not logging.getLogger("aerial_ldp").isEnabledFor(logging.INFO):
        for name in ("distributed", "dask"):
            logging.getLogger(name).setLevel(logging.WARNING)


def _database_dem(landmarks):
    """The DEM the database was built from, if its metadata records one that exists."""
    from pathlib import Path

    from aerial_ldp.frontend.database import read_database_meta

    meta = read_database_meta(landmarks)
    # frontend.select_landmarks records the DEM it read as `source_dem`
    path = meta.get("source_dem")
    if not path:
        return None
    p = Path(path)
    if not p.is_absolute():  # a database of an older version recorded the path as typed
        p = Path(landmarks).parent / p
    if not p.exists():
        warnings.warn(f"the DEM the database `{landmarks}` was built from, `{path}`, does not "
                      "exist (moved?): give it as --dem", AerialLDPWarning, stacklevel=2)
        return None
    return str(p)


def _camera_sigma(text: str) -> dict:
    """``--camera-sigma``'s sigmas (``{}``: exact, the same as a calibration's)."""
    from aerial_ldp.camera import IntrinsicsPrior

    sigma = IntrinsicsPrior.from_text(text)
    return sigma.as_dict() if sigma else {}

