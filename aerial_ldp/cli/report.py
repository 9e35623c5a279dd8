"""``aerial-ldp report``: one self-contained HTML page about a georeferenced batch."""

from __future__ import annotations

import click

from aerial_ldp.errors import AerialLDPError


@click.command(short_help="Write the HTML report of a georef output directory.")
@click.argument("directory", type=click.Path(file_okay=False))
@click.option("--output", "-o", type=click.Path(dir_okay=False), default=None,
              help="Where to write the page (default: DIRECTORY/report.html).")
def report(directory, output):
    """Write DIRECTORY/report.html: footprints over the orthos, residuals with
    error ellipses, consensus and standard deviations, the pycolmap comparison."""
    from aerial_ldp.georef.report import build_report

    try:
        path = build_report(directory, output)
    except (AerialLDPError, ValueError, OSError) as error:
        raise click.ClickException(str(error)) from error
    click.echo(str(path))
