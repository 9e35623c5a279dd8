"""A click group whose subcommands load on demand, from a registry or entry points.

As rasterio's ``rio``: a subcommand (built-in or plugin) that fails to import
shows up as a broken command that explains the failure, and never breaks the
rest of the CLI.
"""

from __future__ import annotations

import importlib
import traceback
from importlib.metadata import entry_points

import click


def _broken_command(name: str, error: BaseException) -> click.Command:
    details = "".join(traceback.format_exception_only(type(error), error)).strip()

    @click.command(name=name, help=f"(failed to load) {details}",
                   context_settings={"ignore_unknown_options": True})
    @click.argument("args", nargs=-1, type=click.UNPROCESSED)
    def broken(args):
        raise click.ClickException(
            f"subcommand {name!r} failed to load: {details}"
        )

    broken.short_help = "\u2020 failed to load: " + details[:60]
    return broken


def _load(spec: str) -> click.Command:
    module_name, _, attr = spec.partition(":")
    command = getattr(importlib.import_module(module_name), attr)
    if not isinstance(command, click.Command):
        raise TypeError(f"{spec} is not a click command")
    return command


class LazyGroup(click.Group):
    """Group whose built-in commands are ``"module:attr"`` specs, plus plugins."""

    def __init__(self, *args, lazy_commands: dict[str, str] | None = None,
                 plugin_group: str | None = None, **kwargs):
        super().__init__(*args, **kwargs)
        self._lazy = dict(lazy_commands or {})
        self._plugin_group = plugin_group

    def _plugins(self) -> dict:
        if not self._plugin_group:
            return {}
        return {ep.name: ep for ep in entry_points(group=self._plugin_group)}

    def list_commands(self, ctx):
        names = set(super().list_commands(ctx)) | set(self._lazy) | set(self._plugins())
        return sorted(names)

    def get_command(self, ctx, name):
        command = super().get_command(ctx, name)
        if command is not None:
            return command
        try:
            if name in self._lazy:
                command = _load(self._lazy[name])
            else:
                plugin = self._plugins().get(name)
                if plugin is None:
                    return None
                command = plugin.load()
                if not isinstance(command, click.Command):
                    raise TypeError(f"plugin {plugin.value} is not a click command")
        except Exception as error:  # noqa: BLE001 - any failure becomes a broken command
            command = _broken_command(name, error)
        self.add_command(command, name)
        return command
