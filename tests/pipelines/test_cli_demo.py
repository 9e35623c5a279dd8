"""``aerial-ldp demo``: the plugin command passes its options to the demo pipeline."""

from click.testing import CliRunner

from aerial_ldp.cli.main import cli


def test_cli_demo_help_lists_its_options():
    result = CliRunner().invoke(cli, ["demo", "--help"])
    assert result.exit_code == 0, result.output
    for option in ("--out", "--workers", "--seed"):
        assert option in result.output


def test_cli_demo_runs_the_demo_with_the_given_options(monkeypatch, tmp_path):
    import pipelines.demo

    calls = []

    def fake_run_demo(out, *, workers, seed):
        calls.append((out, workers, seed))
        return 3

    monkeypatch.setattr(pipelines.demo, "run_demo", fake_run_demo)
    result = CliRunner().invoke(cli, ["demo", "--out", str(tmp_path), "--workers", "1",
                                      "--seed", "7"])
    assert calls == [(str(tmp_path), 1, 7)]
    assert result.exit_code == 3  # the georef step's status is the command's


def test_cli_demo_rejects_zero_workers():
    result = CliRunner().invoke(cli, ["demo", "--workers", "0"])
    assert result.exit_code == 2 and "--workers" in result.output
