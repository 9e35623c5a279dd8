"""``aerial-ldp georef``: georeference a batch of frames (resumable; local or Dask)."""

from __future__ import annotations

import json

import click

from aerial_ldp.cli.progress import no_progress_opt, progress_mode, progress_opt
from aerial_ldp.errors import AerialLDPError


@click.command(short_help="Georeference frames: pose, footprint, GCPs, ortho, batch exports.")
@click.argument("frames", nargs=-1, required=True, type=click.Path(dir_okay=False))
@click.option("--landmarks", "landmarks", required=True, type=click.Path(dir_okay=False),
              help="Landmark database (NAME.geojson with NAME.chips.npz beside it).")
@click.option("--camera", "camera", required=True, type=click.Path(dir_okay=False),
              help="camera.json (width, height, focal_px [, principal_point]).")
@click.option("--nav", "nav", required=True, type=click.Path(dir_okay=False),
              help="nav.json: the navigation prior of every frame.")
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
@click.option("--seed", type=int, default=0, show_default=True, help="RANSAC/LD seed.")
@progress_opt
@no_progress_opt
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON.")
def georef(frames, landmarks, camera, nav, out, dem, workers, scheduler, compare_colmap, truth,
           crs, ortho_gsd, no_ortho, seed, progress, as_json):
    """Georeference FRAMES against the landmark database.

    Writes per frame (OUT/frames/): result JSON, footprint GeoJSON, GeoTIFF with
    the consensus as GCPs, orthorectified GeoTIFF; per batch: manifest.json,
    cameras_opk.txt (Metashape OPK), gcp_list.txt (ODM), colmap/ (text model),
    footprints.geojson. A rerun skips finished frames. Exit status 1 if any
    frame failed (the manifest says which and why).
    """
    # before the engine is first imported, so its tqdm is the JSON one even if bound at import
    click.get_current_context().with_resource(progress_mode(progress))
    from pipelines.georef import run_batch, summary_dict

    if scheduler and workers not in (None, 1):
        raise click.UsageError("give either --workers N or --scheduler ADDRESS, not both")
    if dem is None:
        dem = _database_dem(landmarks)
    try:
        summary = run_batch(frames, landmarks=landmarks, camera=camera, nav=nav, out_dir=out,
                            dem=dem, workers=workers or 1, scheduler=scheduler,
                            compare_colmap=compare_colmap, crs=crs, truth=truth,
                            progress=progress != "none", seed=seed, ortho_gsd=ortho_gsd,
                            write_ortho=not no_ortho)
    except (AerialLDPError, ValueError, OSError) as error:
        raise click.ClickException(str(error)) from error
    if as_json:
        click.echo(json.dumps(summary_dict(summary), indent=2))
    else:
        click.echo(f"{summary.done} of {summary.done + summary.failed} frames georeferenced "
                   f"({summary.skipped} already done), {summary.failed} failed; "
                   f"manifest: {summary.manifest}")
        for r in summary.records:
            if not r.ok:
                click.echo(f"  failed {r.frame}: {r.reason}", err=True)
    if summary.failed:
        raise SystemExit(1)


def _database_dem(landmarks):
    """The DEM the database was built from, if its metadata records one that exists."""
    from pathlib import Path

    try:
        meta = json.loads(Path(landmarks).read_text()).get("aerial_ldp", {})
    except (OSError, ValueError, AttributeError):
        return None
    # frontend.select_landmarks records the DEM it read as `source_dem`
    path = meta.get("source_dem") or meta.get("dem") or meta.get("dem_path")
    if not path:
        return None
    p = Path(path)
    if not p.is_absolute():
        p = Path(landmarks).parent / p
    return str(p) if p.exists() else None
