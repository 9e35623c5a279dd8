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
@json_opt
def landmarks(ortho, dem, height, out, count, chip_px, search_radius_m, max_ambiguity, as_json):
    """Select textured, unambiguous landmarks in ORTHO and write a database.

    Heights come from --dem (bilinear), chips from ORTHO; the database keeps
    the ortho's CRS (docs/frontend.md).
    """
    from aerial_ldp.frontend import LandmarkOptions, select_landmarks
    from aerial_ldp.io.raster import read_raster

    if dem is None and height is None:
        raise click.UsageError("give --dem DEM or --height H")
    try:
        options = LandmarkOptions(count=count, chip_px=chip_px, search_radius_m=search_radius_m,
                                  max_ambiguity=max_ambiguity)
        ortho_r = read_raster(ortho, what="ortho")
        dem_r = read_raster(dem, what="DEM") if dem is not None else None
        db = select_landmarks(ortho_r, dem_r, height=height, options=options)
        path = db.save(out)
    except AerialLDPError as error:
        raise click.ClickException(str(error)) from error
    summary = {"database": str(path), "landmarks": len(db), "crs": db.crs.to_string(),
               "chip_px": db.chip_px}
    if as_json:
        click.echo(json.dumps(summary))
    else:
        click.echo(f"wrote {len(db)} landmarks ({db.crs.to_string()}, {db.chip_px} px chips) "
                   f"to {path}")
        if len(db) < count:
            click.echo(f"note: only {len(db)} of {count} candidates were textured and "
                       "unambiguous enough")
