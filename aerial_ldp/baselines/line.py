"""Fig. 1's heuristic: least squares on a line, "throw out the worst residual", refit.

The Sec. IV.C variant for the LDP is :mod:`aerial_ldp.baselines.pose`.

References
----------
Fischler & Bolles (1981), Sec. I and Fig. 1.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from aerial_ldp._validate import as_array
from aerial_ldp.errors import InputError

__all__ = ["PruneIteration", "lsq_prune_line"]


class PruneIteration(NamedTuple):
    """One least-squares fit of the heuristic: the data used and the line."""

    kept: np.ndarray      # (m,) indices into the input points, ascending
    a: float              # intercept of y = a + b x
    b: float              # slope


def _fit_line(x: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    design = np.column_stack([np.ones_like(x), x])
    (a, b), *_ = np.linalg.lstsq(design, y, rcond=None)
    return float(a), float(b)


def lsq_prune_line(points, tolerance: float, *, min_points: int = 3) -> list[PruneIteration]:
    """"Throw out the worst residual": least squares, delete the farthest datum, refit.

    Residuals are vertical, ``y - (a + b x)``, as in Fig. 1's tables. The loop
    ends when the largest absolute residual of the data kept is at most
    ``tolerance``, or when deleting another datum would leave fewer than
    ``min_points`` (the heuristic has "no longer sufficient data to proceed").

    Parameters
    ----------
    points : (N, 2) array
        ``(x, y)`` pairs, N >= 2, not all with the same x.
    tolerance : float > 0
        The maximum deviation accepted for valid data (0.8 in Fig. 1).
    min_points : int >= 2
        Fewest data a fit may use.

    Returns
    -------
    list of PruneIteration
        ``(kept, a, b)`` for every fit, in order; the last is the answer.

    Examples
    --------
    >>> pts = [(0, 0), (1, 1), (2, 2), (3, 2), (3, 3), (4, 4), (10, 2)]
    >>> [(len(it.kept), round(it.a, 2), round(it.b, 2)) for it in lsq_prune_line(pts, 0.8)]
    [(7, 1.48, 0.16), (6, 1.25, 0.13), (5, 0.96, 0.14), (4, 1.51, 0.06)]
    """
    pts = as_array(points, "points", (None, 2))
    if not (np.isfinite(tolerance) and tolerance > 0):
        raise InputError(f"`tolerance` must be a positive finite number, got {tolerance!r}")
    if int(min_points) != min_points or min_points < 2:
        raise InputError(f"`min_points` must be an integer >= 2, got {min_points!r}")
    if len(pts) < min_points:
        raise InputError(f"`points` has {len(pts)} rows, fewer than `min_points` = {min_points}")
    x, y = pts[:, 0], pts[:, 1]
    if np.ptp(x) == 0:
        raise InputError("`points` all have the same x: y = a + b x is undefined")
    kept = np.arange(len(pts))
    iterations = []
    while True:
        a, b = _fit_line(x[kept], y[kept])
        iterations.append(PruneIteration(kept.copy(), a, b))
        deviation = np.abs(y[kept] - (a + b * x[kept]))
        worst = int(np.argmax(deviation))
        if deviation[worst] <= tolerance or len(kept) - 1 < min_points:
            return iterations
        remaining = np.delete(kept, worst)
        if np.ptp(x[remaining]) == 0:              # the next fit would be vertical
            return iterations
        kept = remaining
