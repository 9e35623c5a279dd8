"""``aerial-ldp paper appendix-b``: App. B.5's planar P4P next to the paper's numbers.

Two reproductions side by side: App. B run on the printed inputs (image
points rounded to 1 um, which moves the outputs in their 4th-5th digit), and
on unrounded inputs from the camera the example describes (tilt 50 deg, pan
-30 deg, image x axis along the vanishing line), which give the printed
digits.
"""

from __future__ import annotations

import json

import click
import numpy as np

from aerial_ldp.cli.options import json_opt

# (label, key in the paper's dict, getter on PlanarP4PSteps, decimals printed)
_INV_DECIMALS = ((2, 2, 1), (2, 2, 5), (4, 3, 5))
_ROWS = [
    *[(f"T'[{i}][{j}]", ("T'", i, j), lambda s, i=i, j=j: s.T.T[i, j], 6)
      for i in range(3) for j in range(3)],
    *[(f"inv(T)'[{i}][{j}]", ("inv(T)'", i, j), lambda s, i=i, j=j: s.inv_T.T[i, j],
       _INV_DECIMALS[i][j]) for i in range(3) for j in range(3)],
    *[(f"VLI[{i}]", ("VLI", i), lambda s, i=i: s.VLI[i], d) for i, d in enumerate((1, 5, 5))],
    ("DI", ("DI",), lambda s: s.DI, 6),
    ("tilt (rad)", ("tilt",), lambda s: s.tilt, 6),
    *[(f"VLO[{i}]", ("VLO", i), lambda s, i=i: s.VLO[i], 6) for i in range(3)],
    *[(f"PPO[{i}]", ("PPO", i), lambda s, i=i: s.PPO[i], d) for i, d in enumerate((4, 3, 5))],
    ("DO", ("DO",), lambda s: s.DO, 3),
    ("pan (rad)", ("pan",), lambda s: s.pan, 6),
    ("XSGN", ("XSGN",), lambda s: s.XSGN, 0),
    ("YSGN", ("YSGN",), lambda s: s.YSGN, 0),
    ("DCP", ("DCP",), lambda s: s.DCP, 4),
    ("XCP", ("XCP",), lambda s: s.centre[0], 3),
    ("YCP", ("YCP",), lambda s: s.centre[1], 3),
    ("ZCP", ("ZCP",), lambda s: s.centre[2], 3),
]


def _fmt(value, decimals):
    """The value to the paper's number of decimals (no "-0")."""
    text = f"{value:.{decimals}f}"
    return text[1:] if text.startswith("-") and float(text) == 0 else text


# Where the printed example disagrees with itself.
NOTES = {
    "inv(T)'[0][0]": ("printed 1117.14, a slipped digit: 1177.14 from the unrounded T "
                      "(inverting the 6-decimal printed T' gives 1182)"),
    "T'[2][2]": "printed 0.843879 here but 0.843880 as VLO[2], the same number",
    "PPO[0]": "B6 prints inv(T)' * [0,0,1]' (= VLI); the example's PPO is inv(T) * [0,0,1]'",
}


def _paper_value(paper, key):
    v = paper[key[0]]
    for i in key[1:]:
        v = v[i]
    return v


def appendix_b_summary() -> dict:
    from aerial_ldp.solvers import p4p_planar_steps
    from data_synth.paper_figures import APPENDIX_B_PRINTED as paper
    from data_synth.paper_figures import appendix_b_unrounded_images

    printed = p4p_planar_steps(paper["P"], paper["Q"], paper["f"])
    exact_P = appendix_b_unrounded_images()
    exact = p4p_planar_steps(exact_P, paper["Q"], paper["f"])
    rows = []
    for label, key, get, decimals in _ROWS:
        p = _paper_value(paper, key)
        a, b = float(get(printed)), float(get(exact))
        rows.append({"quantity": label, "paper": p, "printed_inputs": a, "unrounded_inputs": b,
                     "decimals": decimals,
                     "matches_printed_digits": _fmt(b, decimals) == _fmt(p, decimals),
                     "note": NOTES.get(label, "")})
    return {"rows": rows,
            "unrounded_inputs": exact_P.tolist(),
            "max_input_difference": float(np.max(np.abs(exact_P - np.array(paper["P"])))),
            "tilt_deg": [float(np.rad2deg(printed.tilt)), float(np.rad2deg(exact.tilt))],
            "pan_deg": [float(np.rad2deg(printed.pan)), float(np.rad2deg(exact.pan))]}


def format_appendix_b(summary: dict) -> str:
    out = ["App. B.5 example: planar P4P, f = 0.3048 m (12 in)", "",
           "  (1) App. B on the printed inputs P1..P4 (rounded to 1e-6 m)",
           "  (2) App. B on unrounded inputs: the camera the example describes (tilt 50 deg,",
           "      pan -30 deg, no swing, centre rounding to the printed CP); they differ from",
           f"      the printed P by at most {summary['max_input_difference']:.1e} m", ""]
    out.append(f"  {'quantity':15}{'paper':>14}{'(1) printed P':>16}{'(2) unrounded':>16}  same digits")
    for r in summary["rows"]:
        d = r["decimals"]
        cells = [_fmt(r[k], d) for k in ("paper", "printed_inputs", "unrounded_inputs")]
        mark = "yes" if r["matches_printed_digits"] else "no"
        note = f"  {r['note']}" if r["note"] else ""
        out.append(f"  {r['quantity']:15}{cells[0]:>14}{cells[1]:>16}{cells[2]:>16}  {mark:>5}{note}")
    t, p = summary["tilt_deg"], summary["pan_deg"]
    out += ["", f"  tilt: paper 50 deg, (1) {t[0]:.4f} deg, (2) {t[1]:.4f} deg;"
                f"  pan: paper -30 deg, (1) {p[0]:.4f} deg, (2) {p[1]:.4f} deg"]
    return "\n".join(out)


@click.command("appendix-b", short_help="App. B.5 example: planar P4P, every intermediate vs the paper.")
@json_opt
def appendix_b(as_json: bool) -> None:
    """App. B.5: T', inv(T)', VLI, DI, tilt, VLO, PPO, DO, pan, XSGN/YSGN, CP beside the paper's."""
    summary = appendix_b_summary()
    click.echo(json.dumps(summary, indent=2) if as_json else format_appendix_b(summary))
