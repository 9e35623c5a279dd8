"""``aerial-ldp paper sec4c``: Sec. IV.C, least-squares pruning fails where RANSAC/LD does not."""

from __future__ import annotations

import json

import click

from aerial_ldp.cli.options import json_opt


@click.command("sec4c", short_help="Sec. IV.C: an LDP where least-squares pruning keeps gross errors.")
@click.option("--seed", type=int, default=0, show_default=True,
              help="First seed of the search (seeds are tried upwards, as the paper searched).")
@click.option("--max-seeds", type=int, default=200, show_default=True,
              help="Give up after this many seeds.")
@click.option("--preset", type=click.Choice(["paper", "default"]), default="paper",
              show_default=True, help="RANSAC/LD options preset.")
@json_opt
def sec4c(seed: int, max_seeds: int, preset: str, as_json: bool) -> None:
    """Sec. IV.C: 20 landmarks, 5 gross errors; pruning keeps gross errors, RANSAC/LD does not.

    Prints the seed found and both outcomes (Fischler & Bolles 1981, Sec. IV.C).
    """
    from pipelines.paper_sec4 import format_sec4c, run_sec4c

    out = run_sec4c(seed=seed, max_seeds=max_seeds, options=preset)
    if as_json:
        click.echo(json.dumps({
            "seed": out.seed,
            "found": out.found,
            "prune_kept": int(out.prune.kept.sum()),
            "prune_gross_kept": out.prune_gross_kept,
            "prune_deleted": [int(i) for i in out.prune.deleted],
            "ld": out.ld.summary() | {"exact": out.ld_exact},
        }))
    else:
        click.echo(format_sec4c(out))
    if not out.found:
        raise click.ClickException(f"no seed in [{seed}, {seed + max_seeds}) reproduced Sec. IV.C")
