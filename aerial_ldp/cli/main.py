"""``aerial-ldp``: the top-level click group."""

from __future__ import annotations

import contextlib
import logging
import warnings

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


@contextlib.contextmanager
def one_line_warnings():
    """The library's warnings to the user as one line each, ``warning: ...`` on stderr
    (not Python's file, line and source line); other warnings as Python shows them."""
    from aerial_ldp.errors import AerialLDPWarning

    shown = warnings.showwarning

    def show(message, category, filename, lineno, file=None, line=None):
        if issubclass(category, AerialLDPWarning):
            click.echo(f"warning: {message}", err=True)
        else:
            shown(message, category, filename, lineno, file, line)

    warnings.showwarning = show
    try:
        yield
    finally:
        warnings.showwarning = shown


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
    ctx.with_resource(one_line_warnings())
    ctx.ensure_object(dict)
    ctx.obj["verbosity"] = verbosity
    level = {-2: logging.ERROR, -1: logging.WARNING, 0: logging.WARNING,
             1: logging.INFO}.get(verbosity, logging.DEBUG if verbosity > 1 else logging.CRITICAL)
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    logging.getLogger("aerial_ldp").setLevel(level)
