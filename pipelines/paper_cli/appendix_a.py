"""``aerial-ldp paper appendix-a``: App. A.2's example next to the paper's numbers.

The tetrahedron of Fig. 5 (base 2 sqrt(3), cos(theta) = 20/32): the
coefficients of A18 (A19-A23), its roots, the table of (a, b, y, c), and the
four poses from the closed form (with both A.4 paths) and from A.3's
iterative method.
"""

from __future__ import annotations

import json

import click
import numpy as np

from aerial_ldp.cli.options import json_opt


def appendix_a_summary() -> dict:
    """The reproduction as plain data (also what ``--json`` prints)."""
    from aerial_ldp import solvers
    from aerial_ldp.solvers.quartic import quartic_roots
    from data_synth.paper_figures import APPENDIX_A_PRINTED as paper
    from data_synth.paper_figures import fig5

    s, c = paper["Rab"], paper["cos"]
    G = solvers.p3p_quartic(s, s, s, c, c, c)
    re, im = quartic_roots(G[None])
    order = {1.0: 0, 4.0: 1, 0.25: 2}       # the paper's order: [1, 1, 4, 0.25]
    roots = sorted(re[0].tolist(), key=lambda r: order.get(round(r, 6), 3))
    legs = solvers.p3p_legs(s, s, s, c, c, c)
    rows = []
    for root, a, b, y, cc in paper["table"]:
        match = [L for L in legs if np.allclose(L, (a, b, cc), atol=1e-9)]
        rows.append({"paper": [root, a, b, y, cc],
                     "ours": ([float(match[0][1] / match[0][0]), *map(float, match[0][:2]),
                               float(match[0][2] / match[0][0]), float(match[0][2])]
                              if match else None)})
    fig = fig5()
    poses = {}
    for name, sols in (
        ("closed form, triad", solvers.p3p(fig.bearings, fig.points_world)),
        ("closed form, A.4 plane construction", solvers.p3p(fig.bearings, fig.points_world,
                                                            method="paper")),
        ("closed form, absolute orientation", solvers.p3p(fig.bearings, fig.points_world,
                                                          method="kabsch")),
        ("iterative (A.3)", solvers.p3p_iterative(fig.bearings, fig.points_world)),
    ):
        err = [min(np.linalg.norm(p.R - q.R) + np.linalg.norm(p.t - q.t) for q in fig.solutions)
               for p in sols]
        poses[name] = {"solutions": len(sols),
                       "legs": sorted(np.linalg.norm(fig.points_world - p.center, axis=1)
                                      .round(9).tolist() for p in sols),
                       "max_pose_error": float(max(err)) if err else None}
    return {
        "coefficients": {"paper": paper["coefficients"], "ours": G.tolist()},
        "roots": {"paper": paper["roots"], "ours": roots,
                  "imaginary_parts": im[0].tolist()},
        "table": rows,
        "fig5_poses": poses,
    }


def format_appendix_a(summary: dict) -> str:
    out = ["App. A.2 example (Fig. 5): Rab = Rac = Rbc = 2 sqrt(3), cos(theta) = 20/32", ""]
    out.append("Coefficients G4..G0 of A18 (A19-A23)")
    out.append(f"  paper: {summary['coefficients']['paper']}")
    out.append("  ours:  [" + ", ".join(f"{g:.9g}" for g in summary["coefficients"]["ours"]) + "]")
    out.append("Roots of A18")
    out.append(f"  paper: {summary['roots']['paper']}")
    out.append("  ours:  [" + ", ".join(f"{r:.9g}" for r in summary["roots"]["ours"]) + "]"
               "   (Ferrari's method; 1 is a double root)")
    out.append("")
    out.append(f"  {'':6}{'Root':>8}{'a':>8}{'b':>8}{'y':>8}{'c':>8}")
    for row in summary["table"]:
        out.append(f"  {'paper':6}" + "".join(f"{v:>8g}" for v in row["paper"]))
        ours = row["ours"]
        out.append(f"  {'ours':6}" + ("".join(f"{v:>8.6g}" for v in ours) if ours else "  (missing)"))
    out.append("  (the two root-1 rows come from A27: m'q = mq', both values of y checked against A3)")
    out.append("")
    out.append("Fig. 5 poses recovered (legs |LA|, |LB|, |LC| of each; error vs the constructed poses)")
    for name, d in summary["fig5_poses"].items():
        legs = "; ".join(",".join(f"{v:g}" for v in L) for L in d["legs"])
        out.append(f"  {name:38} {d['solutions']} solutions  [{legs}]  max error {d['max_pose_error']:.1e}")
    return "\n".join(out)


@click.command("appendix-a", short_help="App. A.2 example: P3P quartic, roots, legs and Fig. 5 poses vs the paper.")
@json_opt
def appendix_a(as_json: bool) -> None:
    """App. A.2: the biquadratic's coefficients, roots and legs beside the paper's.

    Also the four P3P solutions of Fig. 5 by the closed form (triad, A.4's
    plane construction, absolute orientation) and by A.3's iterative method.
    """
    summary = appendix_a_summary()
    click.echo(json.dumps(summary, indent=2) if as_json else format_appendix_a(summary))
