"""``aerial-ldp paper appendix-b``: App. B.5 reproduced beside the paper's numbers."""

import json

from click.testing import CliRunner

from aerial_ldp.cli.main import cli

# rows where the printed example disagrees with itself (see NOTES in the module)
PAPER_SLIPS = {"inv(T)'[0][0]", "T'[2][2]"}


def test_paper_appendix_b_prints_table():
    result = CliRunner().invoke(cli, ["paper", "appendix-b"])
    assert result.exit_code == 0, result.output
    for text in ("0.255758", "711.196", "544.8081", "-400.202", "-300.117", "350.196"):
        assert text in result.output


def test_paper_appendix_b_unrounded_inputs_give_printed_digits():
    data = json.loads(CliRunner().invoke(cli, ["paper", "appendix-b", "--json"]).output)
    assert data["max_input_difference"] < 1e-6
    for row in data["rows"]:
        if row["quantity"] not in PAPER_SLIPS:
            assert row["matches_printed_digits"], row
    assert abs(data["tilt_deg"][1] - 50.0) < 1e-9 and abs(data["pan_deg"][1] + 30.0) < 1e-9


def test_paper_appendix_b_printed_inputs_close_to_paper():
    data = json.loads(CliRunner().invoke(cli, ["paper", "appendix-b", "--json"]).output)
    rows = {r["quantity"]: r for r in data["rows"]}
    # inputs rounded to 1 um: the centre moves by a few cm at 540 m
    for q in ("XCP", "YCP", "ZCP"):
        assert abs(rows[q]["printed_inputs"] - rows[q]["paper"]) < 0.05
    assert abs(data["tilt_deg"][0] - 50.0) < 0.01
