"""``--progress json``: tqdm bars as one JSON event per line on stderr."""

from __future__ import annotations

import json

import click
import tqdm
from click.testing import CliRunner

from aerial_ldp.cli.progress import json_progress, no_progress_opt, progress_mode, progress_opt


def _events(text: str) -> list[dict]:
    return [json.loads(line) for line in text.splitlines() if line.startswith("{")]


def test_json_progress_turns_a_tqdm_bar_into_events(capsys):
    original = tqdm.tqdm
    with json_progress():
        # looked up at call time, as the engines do (`from tqdm import tqdm` in the function)
        from tqdm import tqdm as bar_class

        bar = bar_class(total=3, initial=1, desc="georef", unit="frame")
        bar.update(1)
        bar.set_postfix_str("frame_001: ok")
        bar.update(1)
        bar.set_postfix_str("frame: 2: failed")
        bar.close()
        bar.close()
    assert tqdm.tqdm is original
    captured = capsys.readouterr()
    assert captured.out == ""
    assert _events(captured.err) == [
        {"event": "start", "desc": "georef", "done": 1, "total": 3, "unit": "frame"},
        {"event": "progress", "desc": "georef", "done": 2, "total": 3},
        {"event": "item", "desc": "georef", "done": 2, "total": 3, "item": "frame_001",
         "status": "ok"},
        {"event": "progress", "desc": "georef", "done": 3, "total": 3},
        {"event": "item", "desc": "georef", "done": 3, "total": 3, "item": "frame: 2",
         "status": "failed"},
        {"event": "end", "desc": "georef", "done": 3, "total": 3},
    ]
    assert len(captured.err.splitlines()) == 6     # no bar drawn besides the events


def test_json_progress_reports_even_a_bar_the_engine_disabled(capsys):
    with json_progress():
        bar = tqdm.tqdm(total=2, disable=True)
        bar.update(2)
        bar.close()
    assert [e["event"] for e in _events(capsys.readouterr().err)] == ["start", "progress", "end"]


def test_progress_modes_outside_json_leave_tqdm_alone():
    original = tqdm.tqdm
    for mode in ("bar", "none"):
        with progress_mode(mode):
            assert tqdm.tqdm is original


@click.command()
@progress_opt
@no_progress_opt
@click.argument("frames", nargs=-1)
def _command(progress, frames):
    click.echo(f"{progress} {' '.join(frames)}")


def test_progress_option_values_and_the_old_no_progress_flag():
    runner = CliRunner()
    cases = {(): "bar", ("a.tif",): "bar", ("--progress", "json", "a.tif"): "json",
             ("a.tif", "--progress"): "bar", ("--no-progress", "a.tif"): "none",
             ("a.tif", "--no-progress"): "none", ("--progress", "none"): "none",
             ("--no-progress", "--progress", "json"): "json"}
    for args, mode in cases.items():
        result = runner.invoke(_command, list(args))
        assert result.exit_code == 0, (args, result.output)
        assert result.output.split(" ")[0] == mode, args
    bad = runner.invoke(_command, ["--progress", "xml"])
    assert bad.exit_code == 2
    assert "'xml' is not one of 'bar', 'json', 'none'" in bad.output
