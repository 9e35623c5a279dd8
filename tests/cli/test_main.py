"""The click group: --version, verbosity, plugins that fail to load."""

from importlib.metadata import EntryPoint

import click
from click.testing import CliRunner

from aerial_ldp import __version__
from aerial_ldp.cli import main as cli_main


def test_cli_version():
    result = CliRunner().invoke(cli_main.cli, ["--version"])
    assert result.exit_code == 0
    assert __version__ in result.output


def test_cli_help_lists_builtin_commands():
    result = CliRunner().invoke(cli_main.cli, ["--help"])
    assert result.exit_code == 0
    for name in ("paper", "synth", "demo", "georef", "report", "landmarks"):
        assert name in result.output


def test_cli_synth_paper_and_demo_are_plugins_not_builtins():
    # the library's CLI knows only its own commands; the project's other packages
    # plug in through the entry-point group, as a third party would
    assert {"synth", "paper", "demo"}.isdisjoint(cli_main.BUILTIN_COMMANDS)
    assert not any(spec.startswith(("data_synth", "pipelines"))
                   for spec in cli_main.BUILTIN_COMMANDS.values())
    from importlib.metadata import entry_points

    plugins = {ep.name: ep.value for ep in entry_points(group=cli_main.PLUGIN_GROUP)}
    assert plugins["synth"] == "data_synth.cli:synth"
    assert plugins["paper"] == "pipelines.cli:paper"
    assert plugins["demo"] == "pipelines.cli:demo"


def _fake_entry_points(monkeypatch, *eps):
    from aerial_ldp.cli import _lazy

    def fake(group):
        return list(eps) if group == cli_main.PLUGIN_GROUP else []

    monkeypatch.setattr(_lazy, "entry_points", fake)


@click.command()
def hello():
    """Say hello."""
    click.echo("hello from plugin")


def test_cli_plugin_loads_and_runs(monkeypatch):
    ep = EntryPoint(name="hello", value="tests.cli.test_main:hello", group=cli_main.PLUGIN_GROUP)
    _fake_entry_points(monkeypatch, ep)
    result = CliRunner().invoke(cli_main.cli, ["hello"])
    assert result.exit_code == 0, result.output
    assert "hello from plugin" in result.output


def test_cli_broken_plugin_is_an_error_command(monkeypatch):
    ep = EntryPoint(name="broken", value="no_such_module_xyz:cmd", group=cli_main.PLUGIN_GROUP)
    _fake_entry_points(monkeypatch, ep)
    listing = CliRunner().invoke(cli_main.cli, ["--help"])
    assert listing.exit_code == 0
    assert "broken" in listing.output and "failed to load" in listing.output
    run = CliRunner().invoke(cli_main.cli, ["broken"])
    assert run.exit_code != 0
    assert "no_such_module_xyz" in run.output
    # the rest of the CLI still works
    assert CliRunner().invoke(cli_main.cli, ["--version"]).exit_code == 0
