"""``--progress json``: the progress bars as JSON lines on stderr, for programs.

A front end that runs ``aerial-ldp georef`` in a subprocess (the QGIS plugin,
a workflow engine) reads one JSON object per line from stderr::

    {"event": "start", "desc": "georef", "done": 0, "total": 8, "unit": "frame"}
    {"event": "progress", "desc": "georef", "done": 1, "total": 8}
    {"event": "item", "desc": "georef", "done": 1, "total": 8, "item": "frame_000",
     "status": "ok"}
    {"event": "end", "desc": "georef", "done": 8, "total": 8}

Lines that do not start with ``{`` are ordinary messages (logging, the
one-line ``Error: ...`` of a failed command). The events come from the tqdm
bars the commands already draw: while :func:`json_progress` is active,
``tqdm.tqdm`` is a subclass that prints events instead of a bar, so the
engines need no progress callback of their own.
"""

from __future__ import annotations

import contextlib
import io
import json
import sys
from collections.abc import Iterator

import click

PROGRESS_MODES = ("bar", "json", "none")

_NO_PROGRESS = "aerial_ldp.no_progress"


def _no_progress(ctx: click.Context, param, value):
    if value:
        ctx.meta[_NO_PROGRESS] = True


def _resolve_progress(ctx: click.Context, param, value):
    # --no-progress (eager, so seen first) turns the default off; an explicit --progress wins
    if ctx.get_parameter_source(param.name) is click.core.ParameterSource.DEFAULT \
            and ctx.meta.get(_NO_PROGRESS):
        return "none"
    return value


progress_opt = click.option(
    "--progress", "progress", type=click.Choice(PROGRESS_MODES), default="bar",
    is_flag=False, flag_value="bar", show_default=True, callback=_resolve_progress,
    help="Progress on stderr: a tqdm bar, JSON lines (one event per line, for programs) or none.")
no_progress_opt = click.option("--no-progress", is_flag=True, is_eager=True, expose_value=False,
                               callback=_no_progress, help="Same as --progress none.")

def emit(event: str, **fields) -> None:
    """Write one progress event as a JSON line on stderr (flushed at once)."""
    sys.stderr.write(json.dumps({"event": event, **fields}) + "\n")
    sys.stderr.flush()


@contextlib.contextmanager
def json_progress() -> Iterator[None]:
    """Within this block every new ``tqdm.tqdm`` bar reports as JSON events."""
    import tqdm

    base = tqdm.tqdm

    class JsonBar(base):
        # the bar itself is drawn into a throw-away buffer; only the events reach stderr
        def __init__(self, *args, **kwargs):
            kwargs.update(file=io.StringIO(), disable=False)
            super().__init__(*args, **kwargs)
            emit("start", desc=self.desc, done=self.n, total=self.total, unit=self.unit)

        def update(self, n=1):
            shown = super().update(n)
            emit("progress", desc=self.desc, done=self.n, total=self.total)
            return shown

        def set_postfix_str(self, s="", refresh=True):
            super().set_postfix_str(s, refresh)
            # the engines' postfix is "ITEM: STATUS" for the item just finished
            item, sep, status = str(s).rpartition(": ")
            if sep:
                emit("item", desc=self.desc, done=self.n, total=self.total, item=item,
                     status=status)

        def close(self):
            if not self.disable:
                emit("end", desc=self.desc, done=self.n, total=self.total)
            super().close()

    tqdm.tqdm = JsonBar
    try:
        yield
    finally:
        tqdm.tqdm = base


def progress_mode(mode: str) -> contextlib.AbstractContextManager:
    """The context a command runs its engine in for ``--progress MODE``."""
    return json_progress() if mode == "json" else contextlib.nullcontext()
