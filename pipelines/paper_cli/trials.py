"""``aerial-ldp paper trials``: the E(k) table and trial counts of Sec. II.B-C."""

from __future__ import annotations

import json

import click

from aerial_ldp.cli.options import json_opt


@click.command("trials", short_help="Sec. II.B-C: the E(k) table, SD(k), k for z = .9.")
@json_opt
def trials(as_json: bool) -> None:
    """Sec. II.B-C: E(k) = w^-n as printed, SD(k), k for z = .9, 2.3/3.0 E(k), t - n = 5.

    Every computed figure is printed beside the paper's (Fischler & Bolles 1981).
    """
    from pipelines.paper_sec2 import format_trials, trials_summary

    click.echo(json.dumps(trials_summary()) if as_json else format_trials())
