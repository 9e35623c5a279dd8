"""``aerial-ldp paper fig1``: Fig. 1, least-squares pruning keeps the gross error, RANSAC does not."""

from __future__ import annotations

import json

import click

from aerial_ldp.cli.options import json_opt


@click.command("fig1", short_help="Fig. 1: least-squares pruning vs RANSAC on the seven points.")
@json_opt
def fig1(as_json: bool) -> None:
    """Fig. 1 / Sec. II.D: the heuristic's four fits and residuals beside the paper's,
    then RANSAC over all 21 pairs (tolerance 0.8) finding the six valid points.
    """
    from pipelines.paper_sec2 import fig1_summary, format_fig1

    click.echo(json.dumps(fig1_summary()) if as_json else format_fig1())
