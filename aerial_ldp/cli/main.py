"""``aerial-ldp``: the top-level click group."""

from __future__ import annotations

import logging

import click

from aerial_ldp import __version__
from aerial_ldp.cli._lazy import LazyGroup

# the library's own commands; `synth` (data_synth), `paper` and `demo` (pipelines)
# plug in through PLUGIN_GROUP, as a third party's would
BUILTIN_COMMANDS = {
    "landmarks": "aerial_ldp.cli.landmarks:landmarks",
    "georef": "aerial_ldp.cli.georef:georef",
    "report": "aerial_ldp.cli.report:report",
}

PLUGIN_GROUP = "aerial_ldp.plugins"


@click.group(
    cls=LazyGroup,
    lazy_commands=BUILTIN_COMMANDS,
    plugin_group=PLUGIN_GROUP,
    context_settings={"help_option_names": ["-h", "--help"]},
)
@click.version_option(__version__, "--version", prog_name="aerial-ldp")
@click.option("-v", "--verbose", count=True, help="More log output (repeatable).")
@click.option("-q", "--quiet", count=True, help="Less log output (repeatable).")
@click.pass_context
def cli(ctx: click.Context, verbose: int, quiet: int) -> None:
    """Georeference aerial frames by RANSAC location determination
    (Fischler & Bolles 1981)."""
    verbosity = verbose - quiet
    ctx.ensure_object(dict)
    ctx.obj["verbosity"] = verbosity
    level = {-2: logging.ERROR, -1: logging.WARNING, 0: logging.WARNING,
             1: logging.INFO}.get(verbosity, logging.DEBUG if verbosity > 1 else logging.CRITICAL)
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    logging.getLogger("aerial_ldp").setLevel(level)
