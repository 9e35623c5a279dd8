"""``aerial-ldp paper table1``: Table I (Sec. IV.D), RANSAC/LD on 50 synthetic LDPs."""

from __future__ import annotations

import json
from dataclasses import asdict

import click

from aerial_ldp.cli.options import json_opt, seed_opt


@click.command("table1")
@click.option("--problems", type=click.IntRange(2, None), default=50, show_default=True,
              help="Number of problems (half at w = 0.8, half at w = 0.6).")
@click.option("--points", type=click.IntRange(6, None), default=30, show_default=True,
              help="Correspondences per problem.")
@click.option("--preset", type=click.Choice(["paper", "default"]), default="paper",
              show_default=True, help="RANSAC/LD options preset.")
@click.option("--p3p", type=click.Choice(["auto", "closed", "iterative"]), default="auto",
              show_default=True,
              help="P3P solver; auto = the iterative A.3 solver in paper mode (as Sec. IV.D).")
@seed_opt
@json_opt
def table1(problems: int, points: int, preset: str, p3p: str, seed: int, as_json: bool) -> None:
    """Table I: good correspondences, final consensus, triples and camera positions considered.

    Checks the claim that no final consensus set contains a gross error
    (Fischler & Bolles 1981, Sec. IV.D).
    """
    from pipelines.paper_sec4 import _iterative_available, format_table1, run_table1

    if p3p == "auto":
        p3p = "iterative" if (preset == "paper" and _iterative_available()) else "closed"
    rows = run_table1(problems, seed=seed, n_points=points, options=preset, p3p=p3p)
    if as_json:
        click.echo(json.dumps([asdict(r) for r in rows]))
    else:
        click.echo(format_table1(rows, p3p=p3p))
    if any(r.gross_in_final for r in rows):
        raise click.ClickException("a final consensus set contains a gross error")
