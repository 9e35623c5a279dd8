"""``aerial-ldp landmarks``: build a landmark database from an ortho + DEM (any size)."""

from __future__ import annotations

import contextlib
import json
from dataclasses import replace

import click

from aerial_ldp.cli.options import json_opt
from aerial_ldp.errors import AerialLDPError


class _BuildByDefault(click.Group):
    """``aerial-ldp landmarks ORTHO ...`` means ``aerial-ldp landmarks build ORTHO ...``."""

    def parse_args(self, ctx, args):
        if args and args[0] not in self.commands and args[0] not in ("-h", "--help"):
            args = ["build", *args]
        return super().parse_args(ctx, args)


@click.group(cls=_BuildByDefault,
             short_help="Build a landmark database from an ortho + DEM; convert databases.")
def landmarks():
    """Build a landmark database (aerial-ldp landmarks [build] ORTHO ...) or convert
    one (aerial-ldp landmarks convert SOURCE TARGET)."""


@landmarks.command("build")
@click.argument("ortho", type=click.Path(dir_okay=False))
@click.option("--dem", type=click.Path(dir_okay=False), default=None,
              help="DEM GeoTIFF (any CRS); without it, --height gives flat terrain.")
@click.option("--height", type=float, default=None,
              help="Terrain height (m) when there is no DEM.")
@click.option("--dem-nodata", type=float, default=None,
              help="DEM value meaning 'no height', for a DEM file that tags none.")
@click.option("--ortho-nodata", "ortho_nodata", metavar="VALUE|none", default=None,
              help="The ortho's value meaning no data (every band at it) in place of the "
                   "file's, e.g. 0 for a mosaic's black collar; 'none': every pixel is data. "
                   "An ortho that tags none and has no mask is refused when a collar of 0 or "
                   "255 surrounds its data.")
@click.option("--out", "out", required=True, type=click.Path(dir_okay=False),
              help="Database path: OUT.gpkg + OUT.chips.npy (default, and for a .gpkg name), "
                   "or OUT.geojson + OUT.chips.npz for a .geojson name.")
@click.option("--count", type=click.IntRange(min=1), default=100, show_default=True,
              help="Landmarks wanted.")
@click.option("--chip-px", type=click.IntRange(min=3), default=129, show_default=True,
              help="Chip side in ortho pixels (odd).")
@click.option("--feature-px", type=click.IntRange(min=3), default=41, show_default=True,
              help="Side of the patch tested for texture, uniqueness and relief (ortho pixels, "
                   "at most --chip-px).")
@click.option("--min-distance-px", type=click.IntRange(min=1), default=40, show_default=True,
              help="Minimum spacing of landmarks (ortho pixels).")
@click.option("--frame-gsd-m", type=click.FloatRange(min=0, min_open=True), default=None,
              help="The GSD the frames will have (m, at their centre): --chip-px, --feature-px "
                   "and --min-distance-px, stated for frames of the ortho's pixel, are scaled "
                   "by it over the ortho's pixel (a UAV frame finer than the ortho: smaller, "
                   "denser landmarks).  [default: the ortho's pixel]")
@click.option("--max-relief-m", type=click.FloatRange(min=0, min_open=True), default=None,
              help="Largest departure of the terrain from a plane over the feature patch "
                   "(roof edges, walls).  [default: 3 ortho pixels]")
@click.option("--relief-fill", type=click.FloatRange(min=1), default=1.0, show_default=True,
              help="When fewer than --count landmarks pass --max-relief-m, take the rest from "
                   "patches within this many times it (after every planar one; each weighs "
                   "less by its roughness). 1: none.")
@click.option("--ortho-sigma-m", type=click.FloatRange(min=0), default=0.0, show_default=True,
              help="The ortho's horizontal accuracy (standard deviation per axis, m): each "
                   "pose's standard deviations include it.")
@click.option("--dem-sigma-m", type=click.FloatRange(min=0), default=0.0, show_default=True,
              help="The DEM's vertical accuracy (m), on top of its roughness under each "
                   "feature, which every landmark's height sigma holds anyway.")
@click.option("--search-radius-m", type=click.FloatRange(min=0, min_open=True), default=None,
              help="Radius within which a landmark must be unambiguous (m on the ground).  "
                   "[default: 60 m, at most 256 ortho pixels]")
@click.option("--max-ambiguity", type=float, default=0.7, show_default=True,
              help="Largest second/best autocorrelation peak ratio accepted.")
@click.option("--permanent", is_flag=True, default=False,
              help="Keep only landmarks that look permanent: corners that survive a 4x coarser "
                   "scale, not mostly shadow nor (RGB orthos) vegetation.")
@click.option("--stable-against", "stable_against", type=click.Path(dir_okay=False), default=None,
              help="Another ortho of the place (other date, same CRS): keep the landmarks "
                   "found at their place in it.")
@click.option("--stable-against-nodata", "stable_nodata", metavar="VALUE|none", default=None,
              help="As --ortho-nodata, for the --stable-against ortho.")
@click.option("--tile-px", type=click.IntRange(min=64), default=2048, show_default=True,
              help="Tile side the ortho is processed in (rounded up to its blocks); bounds memory.")
@click.option("--workers", type=click.IntRange(min=1), default=None,
              help="Dask LocalCluster worker processes (1 = in this process).  [default: 1]")
@click.option("--scheduler", metavar="ADDRESS", default=None,
              help="Address of a running Dask scheduler, e.g. tcp://10.0.0.5:8786.")
@click.option("--progress/--no-progress", default=True, show_default=True,
              help="tqdm progress bars over the tiles (off with --json).")
@json_opt
def build(ortho, dem, height, dem_nodata, ortho_nodata, out, count, chip_px, feature_px, min_distance_px,
          frame_gsd_m, max_relief_m,
          relief_fill, ortho_sigma_m, dem_sigma_m, search_radius_m, max_ambiguity, permanent, stable_against,
          stable_nodata,
          tile_px, workers, scheduler, progress, as_json):
    """Select textured, unambiguous landmarks in ORTHO and write a database.

    The ortho is read tile by tile (memory does not grow with its size);
    heights come from --dem (bilinear, read by windows), chips from ORTHO; the
    database keeps the ortho's CRS (docs/frontend.md). A rerun after a kill
    resumes from the finished tiles (OUT.tiles/).
    """
    from pathlib import Path

    from aerial_ldp.frontend import LandmarkDatabase, LandmarkOptions
    from aerial_ldp.frontend.landmark_tiles import build_landmarks
    from aerial_ldp.frontend.ortho_source import OrthoSource
    from aerial_ldp.frontend.stability import stable_against as keep_stable
    from aerial_ldp.io.raster import open_windows

    if dem is None and height is None:
        raise click.UsageError("give --dem DEM or --height H")
    if frame_gsd_m is not None and not frame_gsd_m < float("inf"):
        # click's FloatRange lets nan and inf through
        raise click.BadParameter("must be a positive finite number of metres",
                                 param_hint="--frame-gsd-m")
    ortho_nodata = _nodata_value(ortho_nodata, "--ortho-nodata")
    stable_nodata = _nodata_value(stable_nodata, "--stable-against-nodata")
    if stable_nodata is not None and not stable_against:
        raise click.UsageError("--stable-against-nodata needs --stable-against")
    if scheduler and workers not in (None, 1):
        raise click.UsageError("give either --workers N or --scheduler ADDRESS, not both")
    path = Path(out)
    if path.suffix.lower() not in (".gpkg", ".geojson", ".json"):
        path = path.with_name(path.name + ".gpkg")
    try:
        # with --stable-against, twice the candidates: the other ortho drops some
        wanted = 2 * count if stable_against else count
        options = LandmarkOptions(count=wanted, chip_px=chip_px, feature_px=feature_px,
                                  min_distance_px=min_distance_px, frame_gsd_m=frame_gsd_m,
                                  max_relief_m=max_relief_m,
                                  relief_fill=relief_fill,
                                  search_radius_m=search_radius_m, max_ambiguity=max_ambiguity,
                                  permanent=permanent, tile_px=tile_px,
                                  ortho_sigma_m=ortho_sigma_m, dem_sigma_m=dem_sigma_m)
        if stable_against:
            # its collar refused as the ortho's, before the build rather than after it
            checked = OrthoSource.open(stable_against, nodata=stable_nodata,
                                       option="--stable-against-nodata", what="other ortho")
        with _tile_map(workers or 1, scheduler) as map_tiles:
            written, n = build_landmarks(ortho, path, dem=dem, height=height,
                                         dem_nodata=dem_nodata, ortho_nodata=ortho_nodata,
                                         options=options,
                                         map_tiles=map_tiles, progress=progress and not as_json)
        stable = None
        if stable_against:
            # only the windows around the landmarks are read from the other ortho
            with open_windows(stable_against, what="other ortho") as other:
                other.nodata = checked.nodata  # as the user says
                db, stable = keep_stable(LandmarkDatabase.load(written), other)
            db = db.subset(range(min(count, len(db))))
            written, n = db.save(written), len(db)
    except AerialLDPError as error:
        raise click.ClickException(str(error)) from error
    from pyproj import CRS

    from aerial_ldp.frontend.database import read_database_meta

    meta = read_database_meta(written)
    crs = CRS.from_wkt(meta["crs_wkt"]).to_string()
    # the sizes the builder used (scaled for --frame-gsd-m)
    sizes = meta.get("sizes") or {}
    used = replace(options, **{k: sizes[k] for k in ("chip_px", "feature_px", "min_distance_px")
                               if k in sizes}, frame_gsd_m=None)
    chip_px = used.chip_px
    summary = {"database": str(written), "landmarks": n, "crs": crs, "chip_px": chip_px,
               "candidates": meta.get("candidates")}
    if frame_gsd_m is not None:
        summary["sizes"] = sizes
    if stable is not None:
        summary["stable_against"] = stable
    note = (f"only {n} of {count} landmarks: " + _shortfall(meta.get("candidates") or {}, used,
                                                             frame_gsd_m)
            if n < count else None)
    if note:
        summary["note"] = note
    if as_json:
        click.echo(json.dumps(summary))
    else:
        scaled = (f", {used.feature_px} px patches {used.min_distance_px} px apart for frames "
                  f"of {frame_gsd_m:g} m" if frame_gsd_m is not None else "")
        click.echo(f"wrote {n} landmarks ({crs}, {chip_px} px chips{scaled}) to {written}")
        if stable is not None:
            click.echo(f"stable against {stable_against}: kept {stable['kept']} of "
                       f"{stable['tested']} (median offset {stable['median_offset_px']} px; "
                       f"dropped {stable['reasons']})")
        if note:
            click.echo(f"note: {note}")


def _nodata_value(text: str | None, hint: str) -> float | str | None:
    """A nodata option's value: a number, "none" (every pixel is data) or None (not given)."""
    if text is None:
        return None
    if text.strip().lower() == "none":
        return "none"
    try:
        return float(text)
    except ValueError:
        raise click.BadParameter(f"must be a number or 'none', got {text!r}",
                                 param_hint=hint) from None


# per rule of LandmarkOptions: what a user can change about it
_RULES = {"relief": "terrain off a plane by more than {relief} over the {feature_px} px patch "
                    "(--max-relief-m, --feature-px{fill})",
          "ambiguous": "a look-alike within {search_radius} (--max-ambiguity, "
                       "--search-radius-m)",
          "no DEM height": "no DEM height under the chip (a hole or the DEM's edge)",
          "impermanent": "not permanent-looking (--permanent)"}


def _shortfall(counts: dict, options, frame_gsd_m: float | None = None) -> str:
    """Why a database holds fewer landmarks than asked: the candidates' fate, largest first.

    ``options``: with the sizes the builder used; ``frame_gsd_m``: the frames' pixel
    they were scaled for (None: not given, and the note says what it would change)."""
    tested = counts.get("tested")
    if not tested:
        return ("no candidate corner: the ortho has too little texture, or no place where a "
                f"{options.chip_px} px chip fits in its data (--chip-px)")
    limit = counts.get("max_relief_m")
    relief = f"{limit:g} m" + (" (3 ortho pixels)" if options.max_relief_m is None else "")
    failed = sorted(counts.get("failed", {}).items(), key=lambda kv: -kv[1])
    radius = counts.get("search_radius_m", options.search_radius_m)
    # the default's cap, said where it applies (a fine ortho)
    capped = options.search_radius_m is None and radius is not None and radius < 60.0
    radius = (f"{radius:g} m" + (" (256 ortho pixels)" if capped else "")
              if radius is not None else "the search radius")
    fields = dict(relief=relief, feature_px=options.feature_px, search_radius=radius,
                  fill="; --relief-fill 2 fills with rougher ones" if options.relief_fill <= 1
                  else "")
    why = [f"{k} {_RULES[name].format(**fields)}" for name, k in failed if k]
    if counts.get("too close"):
        why.append(f"{counts['too close']} within {options.min_distance_px} px of a better one "
                   "(--min-distance-px)")
    fill = counts.get("relief fill")
    if fill:
        why.append(f"{fill['added']} added from patches within {fill['max_relief_m']:g} m of a "
                   "plane (--relief-fill)")
    # smaller patches pass the relief rule and closer spacing more often; they find more
    # look-alikes, so the hint is for a database short by those two rules
    failures = counts.get("failed", {})
    sized = max(failures.get("relief", 0), counts.get("too close", 0)) >= failures.get(
        "ambiguous", 0)
    sizes = ("" if frame_gsd_m is not None or not sized else
             "; for frames finer than the ortho (a UAV over a national ortho), --frame-gsd-m "
             "makes the chips, patches and spacing smaller")
    return (f"of {tested} candidate corners (textured, chips inside the data), "
            f"{counts.get('accepted', 0)} passed every rule; " + "; ".join(why)
            + " (a candidate may fail several rules)" + sizes)


@landmarks.command("convert")
@click.argument("source", type=click.Path(dir_okay=False))
@click.argument("target", type=click.Path(dir_okay=False))
def convert(source, target):
    """Rewrite the database SOURCE as TARGET (.gpkg or .geojson), e.g. GeoJSON -> GeoPackage."""
    from aerial_ldp.frontend.database import convert_database

    try:
        path = convert_database(source, target)
    except AerialLDPError as error:
        raise click.ClickException(str(error)) from error
    click.echo(f"wrote {path}")


@contextlib.contextmanager
def _tile_map(workers: int, scheduler: str | None):
    """``map_tiles`` for the builder: this process, or a Dask cluster as ``georef`` starts it."""
    if workers <= 1 and not scheduler:
        yield None
        return
    from dask.distributed import Client, as_completed

    from aerial_ldp.georef.cluster import local_cluster
    from aerial_ldp.georef.job import single_threaded_libraries

    cluster = None if scheduler else local_cluster(workers)
    client = Client(scheduler or cluster, timeout="30s")

    def map_tiles(fn, jobs):
        for future in as_completed(client.map(fn, list(jobs), pure=False)):
            yield future.result()

    try:
        client.run(single_threaded_libraries)
        yield map_tiles
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
