"""P4P (and PnP) for non-planar points by common P3P solutions (Sec. III).

"To solve for the location of the CP in the case of four nonplanar control
points, we can use the algorithm presented in Appendix A on two distinct
subsets of the control points taken three at a time; the solution(s) common
to both subsets locate the CP to within the ambiguity inherent in the given
information." -- :func:`p4p` does exactly that; :func:`common_solutions`
extends it to any number of points and subsets (P5P of Fig. 7).

A pose common to two triples that share two points reproduces all four
bearings, so the common set is the set of P4P solutions: two for the
configuration of Fig. 6 (``data_synth.paper_figures.fig6``).

References
----------
Fischler & Bolles (1981), Sec. III, Figs. 6 and 7.
"""

from __future__ import annotations

from itertools import combinations

import numpy as np

from aerial_ldp.errors import InputError
from aerial_ldp._validate import as_array, as_bearings
from aerial_ldp.solvers._checks import Solutions
from aerial_ldp.solvers.p3p import p3p

__all__ = ["p4p", "common_solutions"]


def _same(p, q, scale, tol):
    return (np.linalg.norm(p.center - q.center) <= tol * scale
            and np.linalg.norm(p.R - q.R) <= tol)


def common_solutions(bearings, points_world, triples=None, *, tol: float = 1e-6) -> Solutions:
    """Poses common to the P3P solution sets of several triples of points.

    Parameters
    ----------
    bearings : (n, 3) array
        Unit rays (camera frame) to the n >= 4 control points.
    points_world : (n, 3) array
        The control points.
    triples : sequence of 3-tuples, optional
        Index triples to intersect; default: every triple of the points.
    tol : float
        Two poses are the same when their rotations differ by at most
        ``tol`` (Frobenius) and their centres by ``tol`` times the size of
        the point set.

    Returns
    -------
    Solutions
        The common poses, as solved from the first triple; ``reason`` if
        there is none.
    """
    f = as_bearings(bearings, "bearings", (None, 3))
    X = as_array(points_world, "points_world", (None, 3))
    n = len(f)
    if len(X) != n:
        raise InputError(f"`points_world` has {len(X)} points but `bearings` has {n}")
    if n < 4:
        raise InputError(f"`points_world` needs at least 4 points, got {n}")
    triples = list(combinations(range(n), 3)) if triples is None else [tuple(t) for t in triples]
    if len(triples) < 2 or any(len(t) != 3 or len(set(t)) != 3 for t in triples):
        raise InputError("`triples` must be at least two triples of distinct indices")
    scale = float(np.max(np.linalg.norm(X - X.mean(axis=0), axis=1)))
    common = None
    reasons = []
    for t in triples:
        idx = list(t)
        sols = p3p(f[idx], X[idx])
        if not sols:
            reasons.append(sols.reason)
            continue
        common = list(sols) if common is None else [
            p for p in common if any(_same(p, q, scale, tol) for q in sols)]
        if not common:
            break
    if common is None:
        return Solutions([], reason="no triple has a solution: " + "; ".join(sorted(set(reasons))))
    return Solutions(common, reason=None if common else "the triples have no common solution")


def p4p(bearings, points_world, *, tol: float = 1e-6) -> Solutions:
    """Non-planar P4P: the solutions common to triples (A, B, C) and (A, B, D).

    ``bearings (4, 3)``, ``points_world (4, 3)``; returns a list of poses
    (``cam_from_world``) -- more than one when the data are ambiguous (Fig. 6).
    """
    f = as_bearings(bearings, "bearings", (4, 3))
    X = as_array(points_world, "points_world", (4, 3))
    return common_solutions(f, X, [(0, 1, 2), (0, 1, 3)], tol=tol)
