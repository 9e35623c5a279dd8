"""Vectorised kernels of the App. A P3P solver (structure of arrays).

Every quantity is a 1-D contiguous array over triples (length K) or over
candidate solutions (length n); there is no Python loop over either. The
public functions in :mod:`aerial_ldp.solvers.p3p` validate and reshape.
With ``near_real``, :func:`near_real_legs` adds the least-squares solutions
of A1-A3 started from near-real complex pairs of A18 (docs/solvers.md).
"""

from __future__ import annotations

import numpy as np

from aerial_ldp.solvers.quartic import newton_polish4, quartic_roots
from aerial_ldp.solvers._soa import cross3, dot3, split, unit3
from aerial_ldp.solvers.degeneracy import triples_ok

__all__ = ["solve_legs", "p3p_soa", "solve_batch", "poses_from_legs", "split"]

# A26 is used unless |m q' - m' q| <= A27_TOL * (1 + |m|) (1 + x^2 + K1 + K2); then A27.
A27_TOL = 1e-3
# A root of A18 whose imaginary part is below this (relative) is tried as real.
IMAG_TOL = 1e-5
# Relative residual of A1-A3 after polishing below which a candidate is a solution.
RESIDUAL_TOL = 1e-9
# A18 is solved for 1/x where |G4| < FLIP_RATIO |G0| (a root near infinity).
FLIP_RATIO = 0.01
# Newton steps on A18 and on A1-A3.
QUARTIC_ITERATIONS = 1
POLISH_ITERATIONS = 1
# Near-real candidates (``near_real=True``): a complex pair of A18 with
# IMAG_TOL < im / (1 + |re|) and im <= NEAR_REAL_TOL |re| is tried at its real
# part. With noisy bearings the true root of a triple near the danger
# cylinder often becomes such a pair: the exact system has no real solution
# there, only a nearest consistent one.
NEAR_REAL_TOL = 0.2
# Levenberg-Marquardt steps on A1-A3 (least squares) for those candidates.
NEAR_REAL_ITERATIONS = 10
# A polished near-real candidate is kept when no angle of the tetrahedron at L
# needs to change by more than this (rad) to make A1-A3 consistent: 2e-3 rad is
# 4 px at f = 2000 px, a few times the 1 px noise of the aerial scenario.
NEAR_REAL_ANGLE_TOL = 2e-3
# A near-real candidate whose legs are within this (relative) of another
# solution of its triple is the same solution (the merged copy is dropped).
NEAR_REAL_MERGE_TOL = 1e-4


def quartic_from_K(K1, K2, cab, cac, cbc):
    """G4..G0 of A18 exactly as A19-A23 (elementwise; common factors shared)."""
    k12 = K1 * K2
    u = k12 - K1 - K2                 # (K1 K2 - K1 - K2)
    v = k12 + K1 - K2                 # (K1 K2 + K1 - K2)
    w = k12 - K1 + K2                 # (K1 K2 - K1 + K2) = (K1 K2 + K2 - K1)
    cab2, cac2, cbc2 = cab * cab, cac * cac, cbc * cbc
    s = K2 * (1.0 - K1) * cab         # K2 (1 - K1) cos_ab
    G4 = u * u - 4.0 * k12 * cbc2                                          # A19
    G3 = 4.0 * (u * s + K1 * cbc * (w * cac + 2.0 * K2 * cab * cbc))       # A20
    G2 = (4.0 * s * s + 2.0 * v * u                                        # A21
          + 4.0 * K1 * ((K1 - K2) * cbc2 + (1.0 - K2) * K1 * cac2
                        - 2.0 * K2 * (1.0 + K1) * cab * cac * cbc))
    G1 = 4.0 * (v * s + K1 * (w * cac * cbc + 2.0 * k12 * cab * cac2))     # A22
    G0 = v * v - 4.0 * K1 * k12 * cac2                                     # A23
    return G4, G3, G2, G1, G0


def polish_legs(a, b, c, R2, cos, iterations=1):
    """Newton's method on A1-A3 for legs (n,); where the steps do not lower the
    residual, the starting legs are kept.

    Returns ``a, b, c`` and the final sum of |A1|+|A2|+|A3| residuals.
    """
    Rab2, Rac2, Rbc2 = R2
    cab, cac, cbc = cos

    def residual(a, b, c):
        F1 = a * a + b * b - 2.0 * a * b * cab - Rab2
        F2 = a * a + c * c - 2.0 * a * c * cac - Rac2
        F3 = b * b + c * c - 2.0 * b * c * cbc - Rbc2
        return F1, F2, F3, np.abs(F1) + np.abs(F2) + np.abs(F3)

    F1, F2, F3, size0 = residual(a, b, c)
    size = size0
    a0, b0, c0 = a, b, c
    for _ in range(iterations):
        # J / 2 = [[p1, q1, 0], [p2, 0, r2], [0, q3, r3]], solved by its adjugate
        p1, q1 = a - b * cab, b - a * cab
        p2, r2 = a - c * cac, c - a * cac
        q3, r3 = b - c * cbc, c - b * cbc
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            inv = -0.5 / (p1 * r2 * q3 + q1 * p2 * r3)
            a = a - (-r2 * q3 * F1 - q1 * r3 * F2 + q1 * r2 * F3) * inv
            b = b - (-p2 * r3 * F1 + p1 * r3 * F2 - p1 * r2 * F3) * inv
            c = c - (p2 * q3 * F1 - p1 * q3 * F2 - q1 * p2 * F3) * inv
            F1, F2, F3, size = residual(a, b, c)
    # Near a singular Jacobian (the danger cylinder) a step can overshoot:
    # keep the start where the steps did not help (NaN compares False).
    worse = ~(size <= size0)
    if worse.any():
        a, b, c, size = (np.where(worse, o, n) for o, n in ((a0, a), (b0, b), (c0, c), (size0, size)))
    return a, b, c, size


def solve_legs(R2, cos, near_real=False):
    """All positive real solutions of A1-A3 for K triples at once.

    ``R2 = (Rab^2, Rac^2, Rbc^2)`` and ``cos = (cos_ab, cos_ac, cos_bc)``,
    each (K,). Returns ``kk (n,)``, the triple of each solution (ascending),
    and the legs ``a, b, c`` (n,) each. With ``near_real``, the near-real
    complex pairs of A18 add their least-squares solutions of A1-A3
    (:func:`near_real_legs`).
    """
    Rab2, Rac2, Rbc2 = R2
    K1, K2 = K1t, K2t = Rbc2 / Rac2, Rbc2 / Rab2                         # A10
    G = quartic_from_K(K1, K2, *cos)                                     # A19-A23
    re, im = a18_roots(G)                                                   # A18
    cand = (im <= IMAG_TOL * (1.0 + np.abs(re))) & (re > 0)
    if near_real:
        # one candidate per pair (slots 0 and 2 hold the first of a pair)
        near = ~cand & (im <= NEAR_REAL_TOL * re)
        near[:, 1::2] = False
        near_idx = np.flatnonzero(near)
        near_x = re.ravel()[near_idx]
    # A pair whose imaginary part is rounding noise stands for two close real
    # roots (the centre near the danger cylinder): start one on each side.
    re[:, 0::2] -= im[:, 0::2]
    re[:, 1::2] += im[:, 1::2]
    idx = np.flatnonzero(cand)
    kk = idx >> 2
    x = newton_polish4(tuple(g[kk] for g in G), re.ravel()[idx], iterations=QUARTIC_ITERATIONS)
    R2k = tuple(v[kk] for v in R2)
    cab, cac, cbc = ck = tuple(v[kk] for v in cos)
    K1, K2 = K1[kk], K2[kk]
    with np.errstate(invalid="ignore", divide="ignore"):
        a = np.sqrt(R2k[0] / (x * x - 2.0 * x * cab + 1.0))             # A24
        b = a * x                                                        # A25
        m, p, q = 1.0 - K1, 2.0 * (K1 * cac - x * cbc), x * x - K1       # A11 = A13
        pp, qp = -2.0 * x * cbc, x * x * (1.0 - K2) + 2.0 * x * K2 * cab - K2  # A12, m' = 1
        den = m * qp - q
        y = (pp * q - p * qp) / den                                      # A26
        # A26 is 0/0 where m' q = m q'; its error grows like (terms) / |den|.
        # m vanishes when Rbc = Rac, so the test is against the size of the
        # terms, not of the two products.
        use27 = np.abs(den) <= A27_TOL * (1.0 + np.abs(m)) * (1.0 + x * x + K1 + K2)
        any27 = bool(use27.any())
        if any27:                                                        # A27: two values
            sq = np.sqrt(cac * cac + (R2k[1] - a * a) / (a * a))
            y = np.where(use27, cac + sq, y)
            e = np.nonzero(use27)[0]
            kk = np.concatenate([kk, kk[e]])
            a, b = np.concatenate([a, a[e]]), np.concatenate([b, b[e]])
            y = np.concatenate([y, (cac - sq)[e]])
            x = np.concatenate([x, x[e]])
            R2k = tuple(np.concatenate([v, v[e]]) for v in R2k)
            ck = tuple(np.concatenate([v, v[e]]) for v in ck)
        c = y * a                                                        # A28
    a, b, c, res = polish_legs(a, b, c, R2k, ck, iterations=POLISH_ITERATIONS)
    # The check against A3 (with A1, A2) that the paper demands of A27's values,
    # applied to every candidate after polishing.
    ok = (a > 0) & (b > 0) & (c > 0) & (res <= RESIDUAL_TOL * (R2k[0] + R2k[1] + R2k[2]))
    if near_real and not ok.all():
        # a real root whose Newton polish failed the check (a fold of A1-A3,
        # where the Jacobian is singular) gets the least-squares polish too
        near_k = np.concatenate([near_idx >> 2, kk[~ok]])
        near_x = np.concatenate([near_x, x[~ok]])
    elif near_real:
        near_k = near_idx >> 2
    kk, a, b, c = kk[ok], a[ok], b[ok], c[ok]
    if any27:
        order = np.argsort(kk, kind="stable")
        kk, a, b, c = kk[order], a[order], b[order], c[order]
    keep = unique_mask(kk, a, b, c)
    if not keep.all():
        kk, a, b, c = kk[keep], a[keep], b[keep], c[keep]
    if near_real and len(near_k):
        kk, a, b, c = _add_near_real(kk, a, b, c, near_k, near_x, R2, cos, K1t, K2t)
    return kk, a, b, c


def _add_near_real(kk, a, b, c, nk, x, R2, cos, K1, K2):
    """Append the near-real candidates (triples ``nk``, real parts ``x``) that
    polish to a consistent-enough configuration and are new; keep ``kk`` sorted."""
    R2n = tuple(v[nk] for v in R2)
    cn = tuple(v[nk] for v in cos)
    na, nb, nc, ok = near_real_legs(x, R2n, cn, K1[nk], K2[nk])
    nk, na, nb, nc = nk[ok], na[ok], nb[ok], nc[ok]
    if not len(nk):
        return kk, a, b, c
    kk2 = np.concatenate([kk, nk])
    a2, b2, c2 = np.concatenate([a, na]), np.concatenate([b, nb]), np.concatenate([c, nc])
    is_new = np.concatenate([np.zeros(len(kk), bool), np.ones(len(nk), bool)])
    order = np.lexsort((is_new, kk2))   # per triple: the exact solutions first
    kk2, a2, b2, c2, is_new = kk2[order], a2[order], b2[order], c2[order], is_new[order]
    keep = unique_mask(kk2, a2, b2, c2, tol=NEAR_REAL_MERGE_TOL, only=is_new)
    return kk2[keep], a2[keep], b2[keep], c2[keep]


def near_real_legs(x, R2, cos, K1, K2):
    """Legs from the real part ``x`` (n,) of a near-real pair of A18, polished to
    the least-squares solution of A1-A3.

    With noisy angles the exact system may have no real solution near the
    truth: the two roots of A18 that merge at the danger cylinder have become
    a complex pair. Their real part starts a (damped) Gauss-Newton descent of
    the sum of squares of A1-A3, whose minimum is the real configuration
    nearest to consistent. Returns ``a, b, c`` and ``ok`` (n,): legs positive
    and every angle at L within NEAR_REAL_ANGLE_TOL of consistent.
    """
    Rab2, Rac2 = R2[0], R2[1]
    cab, cac, cbc = cos
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        a = np.sqrt(Rab2 / (x * x - 2.0 * x * cab + 1.0))               # A24
        b = a * x                                                        # A25
        m, p, q = 1.0 - K1, 2.0 * (K1 * cac - x * cbc), x * x - K1
        pp, qp = -2.0 * x * cbc, x * x * (1.0 - K2) + 2.0 * x * K2 * cab - K2
        y = (pp * q - p * qp) / (m * qp - q)                             # A26
        # x is not an exact root, so A26 is only a start; where it is no
        # start at all, take c on the face LAC (A2) instead.
        y27 = cac + np.sqrt(np.maximum(cac * cac + (Rac2 - a * a) / (a * a), 0.0))
        y = np.where(np.isfinite(y) & (y > 0), y, y27)
        c = y * a                                                        # A28
    a, b, c = lm_legs(a, b, c, R2, cos, NEAR_REAL_ITERATIONS)
    with np.errstate(invalid="ignore", divide="ignore"):
        F1, F2, F3 = _residuals(a, b, c, R2, cos)
        # the change of each angle at L that makes its face consistent:
        # d(cos) = F / (2 legs), d(angle) = d(cos) / sin(angle)
        d1 = np.abs(F1) / (2.0 * a * b * np.sqrt(np.maximum(1.0 - cab * cab, 1e-300)))
        d2 = np.abs(F2) / (2.0 * a * c * np.sqrt(np.maximum(1.0 - cac * cac, 1e-300)))
        d3 = np.abs(F3) / (2.0 * b * c * np.sqrt(np.maximum(1.0 - cbc * cbc, 1e-300)))
    ok = (a > 0) & (b > 0) & (c > 0) & (np.maximum(np.maximum(d1, d2), d3) <= NEAR_REAL_ANGLE_TOL)
    return a, b, c, ok


def _residuals(a, b, c, R2, cos):
    """A1-A3 as residuals (n,) each."""
    return (a * a + b * b - 2.0 * a * b * cos[0] - R2[0],
            a * a + c * c - 2.0 * a * c * cos[1] - R2[1],
            b * b + c * c - 2.0 * b * c * cos[2] - R2[2])


def lm_legs(a, b, c, R2, cos, iterations):
    """Levenberg-Marquardt on the sum of squares of A1-A3 in (a, b, c), (n,) each.

    Plain Gauss-Newton is Newton's step for this square system and blows up
    where its minimum sits: at the fold where two real solutions merged, the
    Jacobian is nearly singular. The damping (Marquardt's diagonal scaling)
    keeps the steps short there; a step is taken only where it lowers the sum.
    """
    cab, cac, cbc = cos
    # Each residual divided by 2 legs sin(angle) at the start is the change of
    # its angle at L that makes the face consistent: the sum of squares is in
    # angles, the quantity the image noise perturbs.
    with np.errstate(divide="ignore", invalid="ignore"):
        w1 = 1.0 / (a * b * np.sqrt(np.maximum(1.0 - cab * cab, 1e-12)))
        w2 = 1.0 / (a * c * np.sqrt(np.maximum(1.0 - cac * cac, 1e-12)))
        w3 = 1.0 / (b * c * np.sqrt(np.maximum(1.0 - cbc * cbc, 1e-12)))

    def weighted(a, b, c):
        F1, F2, F3 = _residuals(a, b, c, R2, cos)
        return F1 * w1, F2 * w2, F3 * w3

    F = weighted(a, b, c)
    cost = F[0] * F[0] + F[1] * F[1] + F[2] * F[2]
    lam = np.full(len(a), 1e-3)
    for _ in range(iterations):
        # (W J) / 2 = [[p1, q1, 0], [p2, 0, r2], [0, q3, r3]]
        p1, q1 = (a - b * cab) * w1, (b - a * cab) * w1
        p2, r2 = (a - c * cac) * w2, (c - a * cac) * w2
        q3, r3 = (b - c * cbc) * w3, (c - b * cbc) * w3
        F1, F2, F3 = F
        # normal equations (J^T J / 4 + damping) d = -J^T F / 2
        A11, A22, A33 = p1 * p1 + p2 * p2, q1 * q1 + q3 * q3, r2 * r2 + r3 * r3
        A12, A13, A23 = p1 * q1, p2 * r2, q3 * r3
        g1, g2, g3 = p1 * F1 + p2 * F2, q1 * F1 + q3 * F3, r2 * F2 + r3 * F3
        D11, D22, D33 = A11 * (1.0 + lam), A22 * (1.0 + lam), A33 * (1.0 + lam)
        # symmetric 3x3 solve by the adjugate
        C11 = D22 * D33 - A23 * A23
        C12 = A13 * A23 - A12 * D33
        C13 = A12 * A23 - A13 * D22
        C22 = D11 * D33 - A13 * A13
        C23 = A12 * A13 - D11 * A23
        C33 = D11 * D22 - A12 * A12
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            inv = -0.5 / (D11 * C11 + A12 * C12 + A13 * C13)
            na = a + (C11 * g1 + C12 * g2 + C13 * g3) * inv
            nb = b + (C12 * g1 + C22 * g2 + C23 * g3) * inv
            nc = c + (C13 * g1 + C23 * g2 + C33 * g3) * inv
            nF = weighted(na, nb, nc)
            ncost = nF[0] * nF[0] + nF[1] * nF[1] + nF[2] * nF[2]
        better = ncost < cost                      # False for NaN
        a, b, c = np.where(better, na, a), np.where(better, nb, b), np.where(better, nc, c)
        F = tuple(np.where(better, n, o) for n, o in zip(nF, F))
        cost = np.where(better, ncost, cost)
        lam = np.where(better, lam * 0.1, lam * 10.0)
    return a, b, c


def a18_roots(G):
    """Roots of A18; where |G4| < FLIP_RATIO |G0| the quartic is solved for 1/x
    (a root near infinity ruins Ferrari's method; its reciprocal is harmless)."""
    flip = np.abs(G[0]) < FLIP_RATIO * np.abs(G[4])
    if not flip.any():
        return quartic_roots(*G)
    H = [np.where(flip, G[4 - k], G[k]) for k in range(5)]
    re, im = quartic_roots(*H)
    rows = np.nonzero(flip)[0]
    r, i = re[rows], im[rows]
    with np.errstate(divide="ignore", invalid="ignore"):
        n2 = 1.0 / (r * r + i * i)
    re[rows], im[rows] = r * n2, i * n2
    return re, im


def unique_mask(kk, a, b, c, tol=1e-7, only=None):
    """False for a solution equal (legs within ``tol``, relative) to an earlier
    one of the same triple.

    Repeats come from a double root of A18 (two roots polish to one solution)
    and from A27, which gives both values of y to each root of a double pair;
    with ``near_real``, from a near-real pair polishing onto a solution already
    found. ``kk`` ascending, at most 10 candidates per triple; ``only`` (n,)
    bool restricts which solutions may be dropped.
    """
    keep = np.ones(len(kk), dtype=bool)
    x = b / a
    for j in range(1, 10):
        if len(kk) <= j:
            break
        same = kk[j:] == kk[:-j]
        if not same.any():
            break
        same &= np.abs(x[j:] - x[:-j]) <= tol * x[j:]
        if only is not None:
            same &= only[j:]
        idx = np.nonzero(same)[0]
        if len(idx) == 0:
            continue
        i2 = idx + j
        d = np.maximum(np.abs(a[i2] - a[idx]), np.abs(c[i2] - c[idx]))
        keep[i2[d <= tol * np.maximum(a[i2], c[i2])]] = False
    return keep


def triad(A, B, C):
    """Orthonormal frame (u1, u2, u3) of triangles given as 3-tuples of arrays:
    ``u1`` along AB, ``u3`` along AB x AC."""
    e1 = (B[0] - A[0], B[1] - A[1], B[2] - A[2])
    e2 = (C[0] - A[0], C[1] - A[1], C[2] - A[2])
    u1 = unit3(*e1)
    u3 = unit3(*cross3(e1, e2))
    return u1, cross3(u3, u1), u3


def poses_from_legs(f, Xc, kk, legs):
    """``R (n,3,3)`` and ``t (n,3)`` from legs by the triads of both triangles.

    ``f`` and ``Xc`` are 3 x 3 nested tuples of (K,) arrays (``f[i][j]``:
    component j of the bearing of point i); ``Xc`` is centred on its centroid,
    so ``t`` is the centroid of the points in the camera frame. The world
    triads are computed per triple and gathered.
    """
    Fw = [[comp[kk] for comp in u] for u in triad(*Xc)]
    Y = [[legs[i] * f[i][j][kk] for j in range(3)] for i in range(3)]
    Fc = triad(*Y)
    # R = Fc Fw^T: R_ij = sum_k (u_k^cam)_i (u_k^world)_j
    R = np.empty((len(kk), 3, 3))
    for i in range(3):
        for j in range(3):
            R[:, i, j] = Fc[0][i] * Fw[0][j] + Fc[1][i] * Fw[1][j] + Fc[2][i] * Fw[2][j]
    t = np.empty((len(kk), 3))
    for i in range(3):
        t[:, i] = (Y[0][i] + Y[1][i] + Y[2][i]) * (1.0 / 3.0)
    return R, t


def p3p_soa(f, X, near_real=False):
    """All P3P poses of K triples; ``f`` (unit), ``X`` nested 3 x 3 tuples of (K,) arrays.

    The control points are centred on their centroid before solving (the
    legs depend only on differences; the translation is corrected after).
    Returns ``kk, R, t, (a, b, c)``.
    """
    o = [(X[0][j] + X[1][j] + X[2][j]) * (1.0 / 3.0) for j in range(3)]
    Xc = [[X[i][j] - o[j] for j in range(3)] for i in range(3)]

    def dist2(P, Q):
        return (P[0] - Q[0]) ** 2 + (P[1] - Q[1]) ** 2 + (P[2] - Q[2]) ** 2

    R2 = (dist2(Xc[0], Xc[1]), dist2(Xc[0], Xc[2]), dist2(Xc[1], Xc[2]))
    cos = (dot3(f[0], f[1]), dot3(f[0], f[2]), dot3(f[1], f[2]))
    kk, a, b, c = solve_legs(R2, cos, near_real)
    R, t = poses_from_legs(f, Xc, kk, (a, b, c))
    for i in range(3):
        t[:, i] -= R[:, i, 0] * o[0][kk] + R[:, i, 1] * o[1][kk] + R[:, i, 2] * o[2][kk]
    return kk, R, t, (a, b, c)


# Triples solved per pass: temporaries stay small (cache-resident, no
# mmap/munmap per array) while the per-pass Python overhead stays amortised.
CHUNK = 6144


def normalise(f):
    """Unit bearings from a nested tuple; ``None`` if one has zero length."""
    out = []
    for v in f:
        n2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2]
        if not np.all(n2 > 0):
            return None
        inv = 1.0 / np.sqrt(n2)
        out.append((v[0] * inv, v[1] * inv, v[2] * inv))
    return tuple(out)


def solve_batch(f_arr, X_arr, near_real=False):
    """P3P for (K,3,3) finite bearings and points, chunk by chunk.

    Returns ``kk, R, t`` or ``None`` when a bearing has zero length.
    """
    K = len(f_arr)
    parts = []
    for s in range(0, K, CHUNK):
        f = normalise(split(f_arr[s:s + CHUNK]))
        if f is None:
            return None
        X = split(X_arr[s:s + CHUNK])
        good = triples_ok(f, X)
        if good.all():
            kk, R, t, _ = p3p_soa(f, X, near_real)
        else:
            g = np.nonzero(good)[0]
            kk, R, t, _ = p3p_soa(*(tuple(tuple(c[g] for c in v) for v in P) for P in (f, X)),
                                  near_real)
            kk = g[kk]
        parts.append((kk + s, R, t))
    if len(parts) == 1:
        return parts[0]
    if not parts:
        return np.zeros(0, dtype=np.intp), np.zeros((0, 3, 3)), np.zeros((0, 3))
    return tuple(np.concatenate(p) for p in zip(*parts))
