"""``aerial-ldp paper table1`` through click's CliRunner (a small run)."""

from __future__ import annotations

import json

from click.testing import CliRunner

from aerial_ldp.cli.main import cli


def test_paper_table1_small_run_prints_the_table():
    result = CliRunner().invoke(cli, ["paper", "table1", "--problems", "4"])
    assert result.exit_code == 0, result.output
    assert "w = 0.8" in result.output and "w = 0.6" in result.output
    assert "paper: good" in result.output
    assert "claim 'no gross error in any final consensus set': holds" in result.output


def test_paper_table1_json_rows():
    result = CliRunner().invoke(cli, ["paper", "table1", "--problems", "4", "--json",
                                      "--preset", "default"])
    assert result.exit_code == 0, result.output
    rows = json.loads(result.output)
    assert len(rows) == 4 and {r["w"] for r in rows} == {0.8, 0.6}
    assert all(r["gross_in_final"] == 0 for r in rows)
