"""Reproductions of Sec. II: the E(k) table (II.B), t - n (II.C) and Fig. 1 (II.D).

``aerial-ldp paper trials`` prints :func:`format_trials`, ``aerial-ldp paper
fig1`` prints :func:`format_fig1`; the tests check the same numbers.

References
----------
Fischler & Bolles (1981), Sec. I (Fig. 1), Sec. II.B-D.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from decimal import ROUND_HALF_UP, Decimal

import numpy as np

from aerial_ldp import baselines, ransac

# ---------------------------------------------------------------------------
# Sec. II.B: the E(k) table, as printed (None = a cell the paper leaves empty)
# ---------------------------------------------------------------------------

EK_W = (0.9, 0.8, 0.7, 0.6, 0.5, 0.4, 0.3, 0.2)
EK_N = (1, 2, 3, 4, 5, 6)
EK_PRINTED = {
    0.9: ("1.1", "1.2", "1.4", "1.5", "1.7", "1.9"),
    0.8: ("1.3", "1.6", "2.0", "2.4", "3.0", "3.8"),
    0.7: ("1.4", "2.0", "2.9", "4.2", "5.9", "8.5"),
    0.6: ("1.7", "2.8", "4.6", "7.7", "13", "21"),
    0.5: ("2.0", "4.0", "8.0", "16", "32", "64"),
    0.4: ("2.5", "6.3", "16", "39", "98", "244"),
    0.3: ("3.3", "11", "37", "123", "412", None),
    0.2: ("5.0", "25", "125", "625", None, None),
}
EMPTY_CELL = "\u2014"   # the paper's dash


def _half_up(value: float, places: int) -> Decimal:
    # 1 / 0.8 is 1.2499999... in binary; the paper rounds the exact 1.25 up.
    exact = Decimal(repr(round(float(value), 9)))
    return exact.quantize(Decimal(1).scaleb(-places), rounding=ROUND_HALF_UP)


def format_ek(value: float) -> str:
    """The paper's style: one decimal below 10, whole numbers from 10 up."""
    return str(_half_up(value, 1 if value < 10 else 0))


def ek_table() -> dict[float, tuple[str | None, ...]]:
    """E(k) = w**-n for the paper's cells, formatted as printed; empty cells stay None."""
    return {w: tuple(None if printed is None else format_ek(ransac.expected_trials(w, n))
                     for n, printed in zip(EK_N, EK_PRINTED[w], strict=True))
            for w in EK_W}


def ek_differences() -> list[tuple[float, int]]:
    """Cells ``(w, n)`` where the computed E(k) differs from the printed one.

    One: 0.8**-5 = 3.0518, which rounds to 3.1; the paper prints 3.0.
    """
    table = ek_table()
    return [(w, n) for w in EK_W
            for n, printed, mine in zip(EK_N, EK_PRINTED[w], table[w], strict=True)
            if printed is not None and printed != mine]


@dataclass(frozen=True)
class Figure:
    """One quoted number: what the paper prints and what the code gives."""

    what: str
    computed: str
    printed: str

    @property
    def matches(self) -> bool:
        return self.computed == self.printed


def trials_figures() -> list[Figure]:
    """SD(k), k for z = .9, the 2.3 E(k) / 3.0 E(k) approximations, t - n = 5."""
    w, n = 0.5, 4
    t = ransac.min_consensus_size(n, y=0.5, confidence=0.95)
    return [
        Figure("E(k), w = .5, n = 4", f"{ransac.expected_trials(w, n):.0f}", "16"),
        Figure("SD(k) = sqrt(1 - w^n) / w^n, w = .5, n = 4", f"{ransac.trials_sd(w, n):.1f}", "15.5"),
        Figure("k = log(1 - z) / log(1 - w^n), w = .5, n = 4, z = .90",
               f"{ransac.required_trials(w, n, 0.90):.1f}", "35.7"),
        Figure("k / E(k) for w^n << 1, z = .90", f"{-math.log1p(-0.90):.1f}", "2.3"),
        Figure("k / E(k) for w^n << 1, z = .95", f"{-math.log1p(-0.95):.1f}", "3.0"),
        Figure("t - n for y < .5 and 95 percent (II.C)", f"{t - n}", "5"),
    ]


def format_trials() -> str:
    """The E(k) table in the paper's layout, then the other Sec. II.B-C figures."""
    table = ek_table()
    width = 7
    lines = ["E(k) = w^-n, the expected number of trials (Sec. II.B)", "",
             "w".ljust(6) + "".join((f"n = {n}" if n == 1 else str(n)).rjust(width) for n in EK_N)]
    for w in EK_W:
        cells = (EMPTY_CELL if v is None else v for v in table[w])
        lines.append(f"{w:<6}" + "".join(c.rjust(width) for c in cells))
    differ = ek_differences()
    filled = sum(v is not None for w in EK_W for v in EK_PRINTED[w])
    lines += ["", f"{filled - len(differ)} of the {filled} printed cells reproduced exactly; "
                  f"the paper's {len(EK_W) * len(EK_N) - filled} empty cells left empty."]
    for w, n in differ:
        lines.append(f"  w = {w}, n = {n}: {w}^-{n} = {ransac.expected_trials(w, n):.4f} -> "
                     f"{table[w][n - 1]}; the paper prints {EK_PRINTED[w][n - 1]}")
    lines.append("")
    figures = trials_figures()
    label = max(len(f.what) for f in figures)
    lines.append(f"{'':<{label}}  {'computed':>8}  {'paper':>6}")
    for f in figures:
        lines.append(f"{f.what:<{label}}  {f.computed:>8}  {f.printed:>6}" + ("" if f.matches else "  MISMATCH"))
    return "\n".join(lines)


# ---------------------------------------------------------------------------
# Fig. 1: the seven points, reconstructed
# ---------------------------------------------------------------------------

FIG1_POINTS = np.array([(0, 0), (1, 1), (2, 2), (3, 2), (3, 3), (4, 4), (10, 2)], dtype=float)
"""The seven (x, y) pairs of Fig. 1, numbered 1-7 as in its tables.

Fig. 1 plots the points but does not print them. They were recovered from its
tables (docs/ransac.md has the derivation): every printed residual is
``y_i - (a_k + b_k x_i)`` for the least-squares line of iteration k, and each
line is the least-squares fit of its data set, so the 14 coordinates were
solved by nonlinear least squares against the 22 printed residuals and the 8
printed coefficients. The only near-exact solution (in the print's rounding)
comes when the residual of point 3 in iteration 1, printed "-0.20", is left
out: it lands on the integers above, for which the fit gives +0.203 -- the
printed value has lost its sign (the iteration-1 residuals must sum to zero;
with -0.20 they sum to -0.39). Every other printed digit is reproduced, and
point 7 is the caption's "gross error at (10,2)".
"""

FIG1_TOLERANCE = 0.8
FIG1_GROSS_ERROR = 6                      # index of (10, 2): point 7

FIG1_PRINTED_LINES = ("1.48 + .16x", "1.25 + .13x", "0.96 + .14x", "1.51 + .06x")
FIG1_PRINTED_SETS = ((1, 2, 3, 4, 5, 6, 7), (1, 2, 3, 4, 5, 7), (1, 2, 3, 4, 7), (2, 3, 4, 7))
FIG1_PRINTED_RESIDUALS = (               # rows: points 1-7; columns: iterations 1-4
    ("-1.48", "-1.25", "-.96", None),
    ("-0.64", "-0.38", "-.10", "-.57"),
    ("-0.20", "0.49", ".76", ".37"),
    ("0.05", "0.36", ".63", ".31"),
    ("1.05", "1.36", None, None),
    ("1.89", None, None, None),
    ("-1.06", "-0.57", "-.33", "-.11"),
)
FIG1_MISPRINTS = {(2, 0): "0.20"}         # (point index, iteration index) -> what the data give


def _two_places(value: float) -> Decimal:
    return _half_up(value, 2)


def same_number(computed: float, printed: str) -> bool:
    """Does ``computed``, rounded half-up to the printed places, equal ``printed``?"""
    places = len(printed.split(".")[1]) if "." in printed else 0
    return _half_up(computed, places) == Decimal(printed)


def fig1_heuristic(points=FIG1_POINTS, tolerance=FIG1_TOLERANCE):
    """The "throwing out the worst residual" iterations and their residual table.

    Returns the iterations of :func:`aerial_ldp.baselines.lsq_prune_line` and a
    (7, k) array of residuals ``y - (a + b x)`` (NaN for deleted points).
    """
    iterations = baselines.lsq_prune_line(points, tolerance)
    residuals = np.full((len(points), len(iterations)), np.nan)
    for k, it in enumerate(iterations):
        residuals[it.kept, k] = points[it.kept, 1] - (it.a + it.b * points[it.kept, 0])
    return iterations, residuals


def fig1_ransac(points=FIG1_POINTS, tolerance=FIG1_TOLERANCE, rng=0):
    """Sec. II.D: all 21 pairs, tolerance 0.8, no smoothing of the final consensus.

    A consensus of all seven is wanted (t = 7); it cannot be found, so the
    largest consensus is used ("we will terminate with the largest set").
    """
    return ransac.ransac(points, ransac.LineModel, 2, tolerance, rng=rng,
                         sampler=ransac.ExhaustiveSampler(shuffle=False),
                         stopping=ransac.FixedTrials(), accept_consensus=len(points),
                         on_no_consensus="largest", refine=False)


def reconstruct_fig1(leave_out=((2, 0),), starts: int = 40, rng=0):
    """Solve for the seven points from Fig. 1's printed lines and residuals.

    Unknowns: the 14 coordinates. Equations, each scaled by the print's
    rounding (0.005): the least-squares refit of every printed data set equals
    the printed line, and every printed residual ``y_i - (a_k + b_k x_i)``
    equals its refit value -- except the (point, iteration) entries in
    ``leave_out`` (0-based). Levenberg-Marquardt from ``starts`` random starts.

    Returns
    -------
    points : (7, 2) array
        The best solution.
    cost : float
        Its ``0.5 * sum(scaled misfit**2)``: about 1 when the table is
        consistent to its rounding, in the thousands otherwise.
    """
    from scipy.optimize import least_squares

    sets = [np.array(s) - 1 for s in FIG1_PRINTED_SETS]
    lines = [tuple(float(v) for v in line.replace("x", "").split(" + ")) for line in FIG1_PRINTED_LINES]
    printed = [(i, k, float(v)) for i, row in enumerate(FIG1_PRINTED_RESIDUALS)
               for k, v in enumerate(row) if v is not None and (i, k) not in set(leave_out)]

    def misfit(v):
        pts = v.reshape(7, 2)
        fits = [np.polyfit(pts[s, 0], pts[s, 1], 1)[::-1] for s in sets]       # (a, b)
        out = [fits[k][j] - lines[k][j] for k in range(len(sets)) for j in (0, 1)]
        out += [pts[i, 1] - fits[k][0] - fits[k][1] * pts[i, 0] - r for i, k, r in printed]
        return np.asarray(out) / 0.005

    gen = np.random.default_rng(rng)
    best = None
    for _ in range(starts):
        start = np.column_stack([gen.uniform(0, 10, 7), gen.uniform(0, 5, 7)]).ravel()
        sol = least_squares(misfit, start, method="lm")
        if best is None or sol.cost < best.cost:
            best = sol
    return best.x.reshape(7, 2), float(best.cost)


def _line(a: float, b: float) -> str:
    return f"{a:.2f} + {b:.2f}x"


def format_fig1() -> str:
    """Fig. 1 reproduced: the heuristic's four fits and residuals, then RANSAC."""
    pts = FIG1_POINTS
    out = ["Fig. 1: seven (x, y) pairs; no valid datum deviates from the line by more than 0.8",
           "points (reconstructed from the figure's tables, see docs/ransac.md):",
           "  " + "  ".join(f"{i + 1}:({x:g},{y:g})" for i, (x, y) in enumerate(pts)), "",
           "Least squares, throwing out the worst residual (Sec. I)",
           f"{'iteration':<10}{'data set':<22}{'fitting line':<16}{'paper':<14}"]
    iterations, res = fig1_heuristic()
    for k, it in enumerate(iterations):
        data_set = ", ".join(str(i + 1) for i in it.kept)
        out.append(f"{k + 1:<10}{data_set:<22}{_line(it.a, it.b):<16}{FIG1_PRINTED_LINES[k]:<14}")
    out += ["", "residuals y - (a + b x), computed / paper (* = deleted next)",
            "point " + "".join(f"{'iteration ' + str(k + 1):>18}" for k in range(len(iterations)))]
    for i in range(len(pts)):
        cells = []
        for k in range(len(iterations)):
            printed = FIG1_PRINTED_RESIDUALS[i][k]
            if np.isnan(res[i, k]):
                cells.append(f"{EMPTY_CELL:>8} / {EMPTY_CELL:<7}")
                continue
            star = "*" if k + 1 < len(iterations) and i not in iterations[k + 1].kept else " "
            mark = "!" if (i, k) in FIG1_MISPRINTS else ""
            cells.append(f"{res[i, k]:>7.2f}{star} / {printed + mark:<7}")
        out.append(f"{i + 1:<6}" + "".join(f"{c:>18}" for c in cells))
    final = iterations[-1]
    out += ["  ! the paper prints -0.20; the data give +0.20 (the iteration-1 residuals "
            "must sum to zero, and -0.20 makes them sum to -0.39)",
            f"The heuristic stops after {len(iterations)} iterations with points "
            f"{', '.join(str(i + 1) for i in final.kept)}: the gross error (10, 2) is kept.", ""]
    result = fig1_ransac()
    st = result.stats
    consensus = np.flatnonzero(result.inliers) + 1
    a, b = baselines.lsq_prune_line(pts[result.inliers], FIG1_TOLERANCE)[0][1:]
    out += ["RANSAC (Sec. II.D): lines through pairs, perpendicular tolerance 0.8, t = 7",
            f"pairs tried: {st.trials} (all C(7, 2) = {math.comb(7, 2)}), degenerate: {st.degenerate}, "
            f"stop: {st.stop_reason} (no consensus of 7: the largest is used)",
            f"largest consensus: {st.best_consensus} points {', '.join(map(str, consensus))} "
            f"(first at pair {st.best_trial}); the gross error 7 is left out",
            f"the line they imply (least squares on the consensus): y = {_line(a, b)}",
            f"with w = .85 the paper expects success within two or three trials: "
            f"E(k) = {ransac.expected_trials(0.85, 2):.1f}, k(z = .95) = {ransac.required_trials(0.85, 2, 0.95):.1f}"]
    return "\n".join(out)


def trials_summary() -> dict:
    """Machine-readable :func:`format_trials` (``--json``)."""
    return {
        "ek_table": {str(w): list(v) for w, v in ek_table().items()},
        "ek_printed": {str(w): list(v) for w, v in EK_PRINTED.items()},
        "ek_differences": [[w, n] for w, n in ek_differences()],
        "figures": [{"what": f.what, "computed": f.computed, "printed": f.printed} for f in trials_figures()],
    }


def fig1_summary() -> dict:
    """Machine-readable :func:`format_fig1` (``--json``)."""
    iterations, res = fig1_heuristic()
    result = fig1_ransac()
    return {
        "points": FIG1_POINTS.tolist(),
        "heuristic": [{"data_set": [int(i) + 1 for i in it.kept], "a": it.a, "b": it.b,
                       "residuals": [None if np.isnan(r) else float(r) for r in res[:, k]]}
                      for k, it in enumerate(iterations)],
        "ransac": {"consensus": [int(i) + 1 for i in np.flatnonzero(result.inliers)],
                   "trials": result.stats.trials, "best_trial": result.stats.best_trial,
                   "stop_reason": str(result.stats.stop_reason),
                   "line_normal_offset": result.model.params.tolist()},
    }
