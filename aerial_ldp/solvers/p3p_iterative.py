"""The iterative P3P of App. A.3 (Fig. 8), an independent solver.

Slide vertex A down its leg: at a distance ``a`` from L, the points of leg LB
at distance Rab from A are ``b = a cos_ab +- sqrt(Rab^2 - a^2 sin_ab^2)``
(B1, B2 of Fig. 8), and likewise ``c = a cos_ac +- sqrt(Rac^2 - a^2
sin_ac^2)`` (C1, C2): four triangles with two sides of the right lengths.
The third side varies with ``a``; a solution is an ``a`` where it has the
length Rbc, i.e. a zero of::

    g(a) = b(a)^2 + c(a)^2 - 2 b(a) c(a) cos_bc - Rbc^2

on one of the four branches. Each branch is sampled on ``0 < a <= a_max``
(``a_max = min(Rab / sin_ab, Rac / sin_ac)``, where a leg stops reaching)
with ``a = a_max sin(phi)``, phi uniform, which resolves the square-root fold
at ``a_max``; every sign change is refined by the Illinois variant of regula
falsi (the paper's "iteratively repositioning A"). The legs then give the
pose through A.4 (:mod:`aerial_ldp.solvers.orientation`).

Unlike the closed form it can miss two roots closer together than one
sample interval -- a centre near the danger cylinder, where two solutions
merge; ``samples`` sets the resolution. Sec. IV.D (Table I) used this
method in RANSAC/LD.

References
----------
Fischler & Bolles (1981), App. A.3 and Fig. 8; Sec. IV.D.
"""

from __future__ import annotations

import numpy as np

from aerial_ldp.errors import InputError
from aerial_ldp._validate import as_array, as_bearings, as_triples
from aerial_ldp.solvers._checks import Solutions
from aerial_ldp.solvers.p3p_core import normalise, poses_from_legs, split, unique_mask
from aerial_ldp.solvers.degeneracy import triple_reason, triples_ok
from aerial_ldp.solvers.orientation import pose_from_legs
from aerial_ldp.solvers.p3p import P3PBatch

__all__ = ["p3p_iterative", "p3p_iterative_batch", "iterative_legs"]

_BRANCHES = ((1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0))
_REFINE_DEPTH = 3
_REFINE_SAMPLES = 17


def _branch(a, Rab2, Rac2, Rbc2, cab, cac, cbc, sab2, sac2, sB, sC):
    b = a * cab + sB * np.sqrt(np.maximum(Rab2 - a * a * sab2, 0.0))
    c = a * cac + sC * np.sqrt(np.maximum(Rac2 - a * a * sac2, 0.0))
    return b * b + c * c - 2.0 * b * c * cbc - Rbc2, b, c


def _brackets(a, k, data, sB, sC, depth=0):
    """Sign changes of g on the sample rows ``a (n, m)`` of triples ``k (n,)``.

    Where |g| has a local minimum without a sign change, two roots may hide
    between samples (a near-tangency): those cells are resampled, up to
    ``_REFINE_DEPTH`` times, ``_REFINE_SAMPLES`` points each.
    Returns ``k, lo, hi, g(lo), g(hi)``.
    """
    d = tuple(v[k] for v in data)
    g, _, _ = _branch(a, *d, sB, sC)
    i, j = np.nonzero(np.signbit(g[:, :-1]) != np.signbit(g[:, 1:]))
    out = [(k[i], a[i, j], a[i, j + 1], g[i, j], g[i, j + 1])]
    if depth < _REFINE_DEPTH and a.shape[1] >= 3:
        ag = np.abs(g)
        mid = ag[:, 1:-1]
        same = (np.signbit(g[:, :-2]) == np.signbit(g[:, 1:-1])) & (
            np.signbit(g[:, 1:-1]) == np.signbit(g[:, 2:]))
        i, j = np.nonzero(same & (mid < ag[:, :-2]) & (mid < ag[:, 2:]))
        if len(i):
            t = np.linspace(0.0, 1.0, _REFINE_SAMPLES)[None, :]
            sub = a[i, j, None] + (a[i, j + 2] - a[i, j])[:, None] * t
            out.append(_brackets(sub, k[i], data, sB, sC, depth + 1))
    return tuple(np.concatenate(parts) for parts in zip(*out, strict=True))


def iterative_legs(R2, cos, samples: int = 96, iterations: int = 60):
    """Legs of K tetrahedra by A.3's sliding vertex; (K,3) ``R2``, ``cos``.

    Returns ``kk (n,)`` (ascending) and legs ``(n, 3)`` with positive entries.
    """
    R2 = np.asarray(R2, dtype=float)
    cos = np.asarray(cos, dtype=float)
    Rab2, Rac2, Rbc2 = (R2[:, i, None] for i in range(3))
    cab, cac, cbc = (cos[:, i, None] for i in range(3))
    sab2, sac2 = 1.0 - cab * cab, 1.0 - cac * cac
    with np.errstate(divide="ignore"):
        a_max = np.minimum(np.sqrt(Rab2 / sab2), np.sqrt(Rac2 / sac2))
    phi = np.linspace(0.0, 0.5 * np.pi, samples + 1)
    a = a_max * np.sin(phi)[None, :]
    found_k, found_legs = [], []
    data = (Rab2, Rac2, Rbc2, cab, cac, cbc, sab2, sac2)
    for sB, sC in _BRANCHES:
        k, lo, hi, glo, ghi = _brackets(a, np.arange(len(a)), data, sB, sC)
        if len(k) == 0:
            continue
        d = tuple(v[k, 0] for v in data)
        mid = lo
        for _ in range(iterations):             # Illinois regula falsi
            prev = mid
            with np.errstate(divide="ignore", invalid="ignore"):
                mid = (lo * ghi - hi * glo) / (ghi - glo)
            mid = np.where(np.isfinite(mid) & (mid > lo) & (mid < hi), mid, 0.5 * (lo + hi))
            gm, _, _ = _branch(mid, *d, sB, sC)
            left = np.signbit(gm) == np.signbit(glo)     # the root is in [mid, hi]
            # move the end on the root's far side; halve the value kept at the
            # other end (Illinois), which stops regula falsi from stalling
            lo, glo, ghi = np.where(left, mid, lo), np.where(left, gm, glo), np.where(left, 0.5 * ghi, ghi)
            hi, ghi, glo = np.where(left, hi, mid), np.where(left, ghi, gm), np.where(left, glo, 0.5 * glo)
            if np.all((hi - lo <= 4e-16 * hi) | (np.abs(mid - prev) <= 4e-16 * mid)):
                break
        root = mid
        _, b, c = _branch(root, *d, sB, sC)
        keep = (b > 0) & (c > 0)
        found_k.append(k[keep])
        found_legs.append(np.column_stack([root, b, c])[keep])
    if not found_k:
        return np.zeros(0, dtype=np.intp), np.zeros((0, 3))
    kk = np.concatenate(found_k)
    legs = np.concatenate(found_legs)
    order = np.argsort(kk, kind="stable")
    kk, legs = kk[order], legs[order]
    keep = unique_mask(kk, legs[:, 0], legs[:, 1], legs[:, 2])
    return kk[keep], legs[keep]


def _triple_data(f, X):
    d = np.stack([X[:, 0] - X[:, 1], X[:, 0] - X[:, 2], X[:, 1] - X[:, 2]], axis=1)
    R2 = np.einsum("kij,kij->ki", d, d)
    cos = np.stack([np.einsum("ki,ki->k", f[:, i], f[:, j]) for i, j in ((0, 1), (0, 2), (1, 2))],
                   axis=1)
    return R2, cos


def p3p_iterative_batch(bearings, points_world, *, samples: int = 96) -> P3PBatch:
    """A.3's iterative P3P for K triples at once; the interface of ``p3p_batch``.

    Parameters
    ----------
    bearings : (K, 3, 3) array
        Directions to the three points of each triple, camera frame.
    points_world : (K, 3, 3) array
        The points, world frame.
    samples : int
        Positions of vertex A sampled on its leg before refinement.

    Returns
    -------
    P3PBatch
        ``R (M,3,3)``, ``t (M,3)`` (``cam_from_world``), ``triple_index (M,)``.
    """
    f, X = as_triples(bearings, points_world)
    if int(samples) != samples or samples < 2:
        raise InputError(f"`samples` must be an integer >= 2, got {samples!r}")
    fs = normalise(split(f))
    if fs is None:
        raise InputError("`bearings` contains a zero-length bearing")
    f = np.moveaxis(np.array(fs), -1, 0)
    good = np.nonzero(triples_ok(fs, split(X)))[0]
    f, X = f[good], X[good]
    origin = X.mean(axis=1, keepdims=True)
    Xc = X - origin
    kk, legs = iterative_legs(*_triple_data(f, Xc), samples=int(samples))
    R, t = poses_from_legs(split(f), split(Xc), kk, tuple(legs.T))
    t -= np.einsum("mij,mj->mi", R, origin[kk, 0])
    return P3PBatch(R, t, good[kk])


def p3p_iterative(bearings, points_world, *, samples: int = 96, method: str = "paper") -> Solutions:
    """A.3's iterative P3P for one triple; the interface of :func:`p3p`.

    ``method`` turns legs into a pose as in :func:`~aerial_ldp.solvers.p3p`;
    the default is the paper's A.4 construction.
    """
    f = as_bearings(bearings, "bearings", (3, 3))
    X = as_array(points_world, "points_world", (3, 3))
    if method not in ("triad", "kabsch", "paper"):
        raise InputError(f"`method` must be 'triad', 'kabsch' or 'paper', got {method!r}")
    if int(samples) != samples or samples < 2:
        raise InputError(f"`samples` must be an integer >= 2, got {samples!r}")
    reason = triple_reason(f, X)
    if reason:
        return Solutions([], reason=reason)
    origin = X.mean(axis=0)
    _, legs = iterative_legs(*_triple_data(f[None], (X - origin)[None]), samples=int(samples))
    return Solutions([pose_from_legs(X, f, L, method=method) for L in legs])
