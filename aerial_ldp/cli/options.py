"""Options shared by several subcommands (as rasterio's ``rio/options.py``)."""

from __future__ import annotations

import click

seed_opt = click.option("--seed", type=int, default=0, show_default=True,
                        help="Seed for every random choice (results are reproducible).")
out_dir_arg = click.argument("out", type=click.Path(file_okay=False, writable=True))
json_opt = click.option("--json", "as_json", is_flag=True, help="Print machine-readable JSON.")
