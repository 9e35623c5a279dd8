"""``aerial-ldp paper fig1``: the heuristic beside the paper, then RANSAC."""

import json

from click.testing import CliRunner

from aerial_ldp.cli.main import cli


def _run(*args):
    result = CliRunner().invoke(cli, ["paper", "fig1", *args])
    assert result.exit_code == 0, result.output
    return result.output


def test_paper_fig1_shows_four_iterations_beside_paper():
    out = _run()
    for ours, paper in [("1.48 + 0.16x", "1.48 + .16x"), ("1.25 + 0.13x", "1.25 + .13x"),
                        ("0.96 + 0.14x", "0.96 + .14x"), ("1.51 + 0.06x", "1.51 + .06x")]:
        assert any(ours in line and paper in line for line in out.splitlines()), ours
    assert "points 2, 3, 4, 7: the gross error (10, 2) is kept" in out


def test_paper_fig1_shows_residuals_beside_paper():
    out = _run()
    row7 = next(line for line in out.splitlines() if line.startswith("7 "))
    assert row7.split() == ["7", "-1.06", "/", "-1.06", "-0.57", "/", "-0.57", "-0.33", "/", "-.33",
                            "-0.11", "/", "-.11"]
    row6 = next(line for line in out.splitlines() if line.startswith("6 "))
    assert row6.split()[:4] == ["6", "1.89*", "/", "1.89"]


def test_paper_fig1_ransac_finds_six_valid_points():
    out = _run()
    assert "pairs tried: 21" in out
    assert "largest consensus: 6 points 1, 2, 3, 4, 5, 6" in out


def test_paper_fig1_json():
    data = json.loads(_run("--json"))
    assert [it["data_set"] for it in data["heuristic"]][-1] == [2, 3, 4, 7]
    assert data["ransac"]["consensus"] == [1, 2, 3, 4, 5, 6] and data["ransac"]["trials"] == 21
