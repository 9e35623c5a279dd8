"""``aerial-ldp paper trials``: the E(k) table and figures of Sec. II.B-C."""

import json

from click.testing import CliRunner

from aerial_ldp.cli.main import cli


def _run(*args):
    result = CliRunner().invoke(cli, ["paper", "trials", *args])
    assert result.exit_code == 0, result.output
    return result.output


def test_paper_trials_prints_table_in_papers_layout():
    lines = _run().splitlines()
    header = next(line for line in lines if line.startswith("w "))
    assert header.split() == ["w", "n", "=", "1", "2", "3", "4", "5", "6"]
    rows = {line.split()[0]: line.split()[1:] for line in lines if line[:3] in {f"0.{d}" for d in range(2, 10)}}
    assert rows["0.9"] == ["1.1", "1.2", "1.4", "1.5", "1.7", "1.9"]
    assert rows["0.6"] == ["1.7", "2.8", "4.6", "7.7", "13", "21"]
    assert rows["0.4"] == ["2.5", "6.3", "16", "39", "98", "244"]
    assert rows["0.3"] == ["3.3", "11", "37", "123", "412", "\u2014"]       # empty cell stays empty
    assert rows["0.2"] == ["5.0", "25", "125", "625", "\u2014", "\u2014"]
    assert rows["0.8"][4] == "3.1"                                             # 0.8^-5 = 3.05


def test_paper_trials_prints_figures_beside_paper():
    out = _run()
    for line_start, computed, printed in [("SD(k)", "15.5", "15.5"), ("k = log(1 - z)", "35.7", "35.7"),
                                          ("k / E(k) for w^n << 1, z = .90", "2.3", "2.3"),
                                          ("k / E(k) for w^n << 1, z = .95", "3.0", "3.0"),
                                          ("t - n", "5", "5")]:
        line = next(ln for ln in out.splitlines() if ln.startswith(line_start))
        assert line.split()[-2:] == [computed, printed], line
    assert "MISMATCH" not in out
    assert "the paper prints 3.0" in out


def test_paper_trials_json():
    data = json.loads(_run("--json"))
    assert data["ek_table"]["0.5"] == ["2.0", "4.0", "8.0", "16", "32", "64"]
    assert data["ek_differences"] == [[0.8, 5]]
    assert all(f["computed"] == f["printed"] for f in data["figures"])
