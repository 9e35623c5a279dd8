"""``aerial-ldp landmarks``: build a landmark database from an ortho + DEM."""

from __future__ import annotations

import json

import click

from aerial_ldp.cli.options import json_opt
from aerial_ldp.errors import AerialLDPError


@click.command()
@click.argument("ortho", type=click.Path(dir_okay=False))
@click.option("--dem", type=click.Path(dir_okay=False), default=None,
              help="DEM GeoTIFF (any CRS); without it, --height gives flat terrain.")
@click.option("--height", type=float, default=None,
              help="Terrain height (m) when there is no DEM.")
@click.option("--out", "out", required=True, type=click.Path(dir_okay=False),
              help="Database path: writes OUT.geojson and OUT.chips.npz.")
@click.option("--count", type=click.IntRange(min=1), default=100, show_default=True,
              help="Landmarks wanted.")
@click.option("--chip-px", type=click.IntRange(min=3), default=129, show_default=True,
              help="Chip side in ortho pixels (odd).")
@click.option("--search-radius-m", type=float, default=60.0, show_default=True,
              help="Radius within which a landmark must be unambiguous.")
@click.option("--max-ambiguity", type=float, default=0.7, show_default=True,
              help="Largest second/best autocorrelation peak ratio accepted.")
@click.option("--permanent", is_flag=True, default=False,
              help="Keep only landmarks that look permanent: corners that survive a 4x coarser "
                   "scale, not mostly shadow nor (RGB orthos) vegetation.")
@click.option("--stable-against", "stable_against", type=click.Path(dir_okay=False), default=None,
              help="Another ortho of the place (other date, same CRS): keep the landmarks "
                   "found at their place in it.")
@json_opt
def landmarks(ortho, dem, height, out, count, chip_px, search_radius_m, max_ambiguity, permanent,
              stable_against, as_json):
    """Select textured, unambiguous landmarks in ORTHO and write a database.

    Heights come from --dem (bilinear), chips from ORTHO; the database keeps
    the ortho's CRS (docs/frontend.md).
    """
    from aerial_ldp.frontend import LandmarkOptions, select_landmarks
    from aerial_ldp.frontend.stability import stable_against as keep_stable
    from aerial_ldp.io.raster import read_bands, read_raster

    if dem is None and height is None:
        raise click.UsageError("give --dem DEM or --height H")
    try:
        # with --stable-against, twice the candidates: the other ortho drops some
        wanted = 2 * count if stable_against else count
        options = LandmarkOptions(count=wanted, chip_px=chip_px,
                                  search_radius_m=search_radius_m, max_ambiguity=max_ambiguity,
                                  permanent=permanent)
        ortho_r = read_raster(ortho, what="ortho")
        dem_r = read_raster(dem, what="DEM") if dem is not None else None
        colour = None
        if permanent:
            bands = read_bands(ortho, what="ortho", max_bands=3).bands
            colour = bands.transpose(1, 2, 0) if len(bands) == 3 else None
        db = select_landmarks(ortho_r, dem_r, height=height, options=options, colour=colour)
        stable = None
        if stable_against:
            db, stable = keep_stable(db, read_raster(stable_against, what="other ortho"))
            db = db.subset(range(min(count, len(db))))
        path = db.save(out)
    except AerialLDPError as error:
        raise click.ClickException(str(error)) from error
    summary = {"database": str(path), "landmarks": len(db), "crs": db.crs.to_string(),
               "chip_px": db.chip_px}
    if stable is not None:
        summary["stable_against"] = stable
    if as_json:
        click.echo(json.dumps(summary))
    else:
        click.echo(f"wrote {len(db)} landmarks ({db.crs.to_string()}, {db.chip_px} px chips) "
                   f"to {path}")
        if stable is not None:
            click.echo(f"stable against {stable_against}: kept {stable['kept']} of "
                       f"{stable['tested']} (median offset {stable['median_offset_px']} px; "
                       f"dropped {stable['reasons']})")
        if len(db) < count:
            click.echo(f"note: only {len(db)} of {count} candidates were textured and "
                       "unambiguous enough")
