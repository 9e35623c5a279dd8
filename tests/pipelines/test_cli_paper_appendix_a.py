"""``aerial-ldp paper appendix-a``: App. A.2 reproduced beside the paper's numbers."""

import json

from click.testing import CliRunner

from aerial_ldp.cli.main import cli


def test_paper_appendix_a_prints_paper_and_ours():
    result = CliRunner().invoke(cli, ["paper", "appendix-a"])
    assert result.exit_code == 0, result.output
    assert "[-0.5625, 3.515625, -5.90625, 3.515625, -0.5625]" in result.output
    assert result.output.count("paper") >= 6 and "ours" in result.output
    assert "4 solutions" in result.output and "missing" not in result.output


def test_paper_appendix_a_json_matches_paper():
    result = CliRunner().invoke(cli, ["paper", "appendix-a", "--json"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.output)
    for got, want in zip(data["coefficients"]["ours"], data["coefficients"]["paper"]):
        assert abs(got - want) < 1e-12
    for got, want in zip(data["roots"]["ours"], data["roots"]["paper"]):
        assert abs(got - want) < 1e-7
    for row in data["table"]:
        assert row["ours"] is not None
        assert max(abs(g - w) for g, w in zip(row["ours"], row["paper"])) < 1e-9
    for name, d in data["fig5_poses"].items():
        assert d["solutions"] == 4, name
        assert d["max_pose_error"] < 1e-9, name
