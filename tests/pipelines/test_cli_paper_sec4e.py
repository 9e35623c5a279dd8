"""``aerial-ldp paper sec4e`` on a small frame (same ground resolution, lower flight)."""

from __future__ import annotations

import json

from click.testing import CliRunner

from aerial_ldp.cli.main import cli


def test_paper_sec4e_small_frame_prints_the_table(tmp_path):
    result = CliRunner().invoke(cli, ["paper", "sec4e", "--frame-px", "400", "--count", "25", "--gross", "3", "--seed", "1",
                                      "--work", str(tmp_path)])
    assert result.exit_code == 0, result.output
    for word in ("consensus", "std (paper)", "true error", "heading (deg)", "6.40"):
        assert word in result.output


def test_paper_sec4e_json_recovers_the_pose(tmp_path):
    result = CliRunner().invoke(cli, ["paper", "sec4e", "--frame-px", "400", "--count", "25", "--gross", "3", "--seed", "1",
                                      "--work", str(tmp_path), "--json"])
    assert result.exit_code == 0, result.output
    out = json.loads(result.output)
    assert out["ld"]["ok"]
    assert out["ld"]["consensus"] >= 6
    # the pose is right to a few feet and a fraction of a degree at 800 ft
    assert all(abs(out["true_errors_ft_deg"][k]) < 15 for k in ("X", "Y", "Z"))
    assert all(abs(out["true_errors_ft_deg"][k]) < 1.0 for k in ("heading", "pitch", "roll"))
    assert set(out["paper_std_ft_deg"]) == {"X", "Y", "Z", "heading", "pitch", "roll"}
