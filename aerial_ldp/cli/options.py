"""Options shared by several subcommands (as rasterio's ``rio/options.py``)."""

from __future__ import annotations

import click

seed_opt = click.option("--seed", type=int, default=0, show_default=True,
                        help="Seed for every random choice (results are reproducible).")
out_dir_arg = click.argument("out", type=click.Path(file_okay=False, writable=True))
json_opt = click.option("--json", "as_json", is_flag=True, help="Print machine-readable JSON.")

# the matcher's settings (aerial_ldp.frontend.MatchOptions): a config file, and the flags a
# user reaches for most, which override it
match_config_opt = click.option(
    "--match-config", type=click.Path(dir_okay=False), default=None, metavar="FILE",
    help="Matcher settings: a JSON object whose keys are MatchOptions fields, e.g. "
         '{"similarity": "cfog", "max_peaks": 3} (docs/inputs.md). An unknown key or a bad '
         "value is an error. --similarity and --match-resolution override it.")
similarity_opt = click.option(
    "--similarity", type=click.Choice(["auto", "ncc", "cfog"]), default=None,
    help="Similarity of the correlator: ncc (the paper's), cfog (gradient orientations, for a "
         "reference of another date or sensor), auto (NCC, then CFOG on a frame NCC mostly "
         "misses). Overrides --match-config.  [default: auto]")
match_resolution_opt = click.option(
    "--match-resolution/--no-match-resolution", default=None,
    help="Blur the sharper of frame and chips to the softer's effective resolution before "
         "correlating: always, or never. Overrides --match-config.  [default: auto, only "
         "where their blurs differ by more than resolution_tolerance_px (1 px); a matcher "
         "config sets either]")


def match_settings(config, similarity, match_resolution) -> dict:
    """The ``GeorefOptions.match_options`` of ``--match-config`` with the flags over it."""
    from aerial_ldp.frontend.match_config import match_options_dict, read_match_config

    settings = read_match_config(config) if config else {}
    flags = {"similarity": similarity, "match_resolution": match_resolution}
    given = {k: v for k, v in flags.items() if v is not None}
    if not given:
        return settings
    what = f"matcher config {config} with --similarity/--match-resolution" if config else \
        "--similarity/--match-resolution"
    return match_options_dict({**settings, **given}, what)
