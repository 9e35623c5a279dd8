"""``aerial-ldp paper``: reproductions of the paper's examples and tables."""

from __future__ import annotations

import click

from aerial_ldp.cli._lazy import LazyGroup

PAPER_COMMANDS = {
    "trials": "aerial_ldp.cli.paper.trials:trials",
    "fig1": "aerial_ldp.cli.paper.fig1:fig1",
    "appendix-a": "aerial_ldp.cli.paper.appendix_a:appendix_a",
    "appendix-b": "aerial_ldp.cli.paper.appendix_b:appendix_b",
    "sec4c": "aerial_ldp.cli.paper.sec4c:sec4c",
    "table1": "aerial_ldp.cli.paper.table1:table1",
    "sec4e": "aerial_ldp.cli.paper.sec4e:sec4e",
}


@click.group(cls=LazyGroup, lazy_commands=PAPER_COMMANDS)
def paper() -> None:
    """Reproduce the paper's examples, figures and tables."""
