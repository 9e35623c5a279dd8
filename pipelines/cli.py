"""``aerial-ldp paper ...`` and ``aerial-ldp demo``: the pipelines' subcommands.

They plug into the ``aerial-ldp`` command through the entry-point group
``aerial_ldp.plugins`` (pyproject.toml), exactly as a third party's would;
the library never imports this package.
"""

from __future__ import annotations

import click

from pipelines.paper_cli.appendix_a import appendix_a
from pipelines.paper_cli.appendix_b import appendix_b
from pipelines.paper_cli.fig1 import fig1
from pipelines.paper_cli.sec4c import sec4c
from pipelines.paper_cli.sec4e import sec4e
from pipelines.paper_cli.table1 import table1
from pipelines.paper_cli.trials import trials

__all__ = ["paper", "demo"]


@click.group()
def paper() -> None:
    """Reproduce the paper's examples, figures and tables."""


for _command in (trials, fig1, appendix_a, appendix_b, sec4c, table1, sec4e):
    paper.add_command(_command)


@click.command(short_help="The README's whole run on built-in data (world, flight, georef, report).")
@click.option("--out", default="demo_out", show_default=True, type=click.Path(file_okay=False),
              help="Output directory (a rerun resumes it).")
@click.option("--workers", type=click.IntRange(min=1), default=2, show_default=True,
              help="Dask workers for the georeferencing.")
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of the world and flight.")
def demo(out: str, workers: int, seed: int) -> None:
    """Build a synthetic world and a landmark database, render a flight line of 8
    frames, georeference them on Dask with the pycolmap comparison, and write the
    HTML report (what ``make demo`` runs)."""
    from pipelines.demo import run_demo

    raise SystemExit(run_demo(out, workers=workers, seed=seed))
