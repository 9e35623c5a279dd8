"""``aerial-ldp paper sec4c`` through click's CliRunner."""

from __future__ import annotations

import json

from click.testing import CliRunner

from aerial_ldp.cli.main import cli


def test_paper_sec4c_prints_both_outcomes():
    result = CliRunner().invoke(cli, ["paper", "sec4c", "--seed", "30", "--max-seeds", "10"])
    assert result.exit_code == 0, result.output
    assert "Least-squares pruning heuristic" in result.output
    assert "exactly the good ones: True" in result.output
    assert "Reproduced: True" in result.output


def test_paper_sec4c_json():
    result = CliRunner().invoke(cli, ["paper", "sec4c", "--seed", "38", "--max-seeds", "1", "--json"])
    assert result.exit_code == 0, result.output
    out = json.loads(result.output)
    assert out["found"] and out["prune_gross_kept"] > 0 and out["ld"]["exact"]
