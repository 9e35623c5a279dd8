"""The App. A P3P solver (numba): the library's one implementation, one loop over triples.

Per triple: the degeneracy tests, the quartic A18 with coefficients A19-A23
(solved for 1/x where |G4| < FLIP_RATIO |G0|), Ferrari's roots, the
candidate and near-real selection, one Newton step on A18, a and b from
A24-A25, y from A26 or both values of A27, one Newton step on A1-A3 with the
A3 check, the removal of repeats, the near-real Levenberg-Marquardt polish,
and the triad poses. :mod:`aerial_ldp.solvers.p3p` validates and calls it;
the vectorised numpy reference it is tested against lives in
``tests/solvers/_reference.py``.

The tuning constants (:mod:`aerial_ldp.solvers.p3p_core`) are passed in
(``params``), not frozen into the cached machine code, so a change there
cannot leave a stale cache.

References
----------
Fischler & Bolles (1981), App. A.1-A.2 (A1-A28) and A.4; Ferrari's method,
e.g. E. Dehn, *Algebraic Equations* (1960) -- the paper's ref. [5].
"""

from __future__ import annotations

import math

import numba
import numpy as np

from aerial_ldp.errors import InputError
from aerial_ldp.solvers import p3p_core as core
from aerial_ldp.solvers import degeneracy
from aerial_ldp.solvers.quartic import _fmax, _polyval4, _roots
from aerial_ldp._validate import as_triples

__all__ = ["solve", "solve_batch", "legs", "PARAMS", "warm_up"]

PARAMS = np.array([
    core.A27_TOL, core.IMAG_TOL, core.RESIDUAL_TOL, core.FLIP_RATIO,
    core.NEAR_REAL_TOL, float(core.NEAR_REAL_ITERATIONS), core.NEAR_REAL_ANGLE_TOL,
    core.NEAR_REAL_MERGE_TOL, degeneracy.COLLINEAR_TOL**2, degeneracy.COPLANAR_TOL,
])
# candidates per triple: 4 roots + 4 A27 twins; near-real: 2 pairs + 8 failed
_MAX_EXACT = 8
_MAX_ALL = 18
# kernel return codes other than a count
_ZERO_BEARING, _OVERFLOW, _BAD_BEARINGS, _BAD_POINTS = -1, -2, -3, -4
_ERRORS = {_ZERO_BEARING: "`bearings` contains a zero-length bearing",
           _BAD_BEARINGS: "`bearings` contains NaN or infinite values",
           _BAD_POINTS: "`points_world` contains NaN or infinite values"}
_JIT = dict(cache=True, nogil=True, error_model="numpy")
# rows of the per-triple scratch: roots of A18, exact candidates (legs, x),
# A27 twins, solutions, near-real starts. One 2-D array indexed by constant
# rows, not 14 array views: each view passed on costs reference counting.
_RE, _IM, _EA, _EB, _EC, _EX, _TA, _TB, _TC, _TX, _LA, _LB, _LC, _NX = range(14)
_ROWS = 14


@numba.njit(**_JIT)
def _residual(a, b, c, Rab2, Rac2, Rbc2, cab, cac, cbc):
    F1 = a * a + b * b - 2.0 * a * b * cab - Rab2
    F2 = a * a + c * c - 2.0 * a * c * cac - Rac2
    F3 = b * b + c * c - 2.0 * b * c * cbc - Rbc2
    return F1, F2, F3


@numba.njit(**_JIT)
def _polish(a, b, c, Rab2, Rac2, Rbc2, cab, cac, cbc):
    """One Newton step on A1-A3, kept only if it does not raise the residual."""
    F1, F2, F3 = _residual(a, b, c, Rab2, Rac2, Rbc2, cab, cac, cbc)
    size0 = abs(F1) + abs(F2) + abs(F3)
    p1, q1 = a - b * cab, b - a * cab
    p2, r2 = a - c * cac, c - a * cac
    q3, r3 = b - c * cbc, c - b * cbc
    inv = -0.5 / (p1 * r2 * q3 + q1 * p2 * r3)
    na = a - (-r2 * q3 * F1 - q1 * r3 * F2 + q1 * r2 * F3) * inv
    nb = b - (-p2 * r3 * F1 + p1 * r3 * F2 - p1 * r2 * F3) * inv
    nc = c - (p2 * q3 * F1 - p1 * q3 * F2 - q1 * p2 * F3) * inv
    F1, F2, F3 = _residual(na, nb, nc, Rab2, Rac2, Rbc2, cab, cac, cbc)
    size = abs(F1) + abs(F2) + abs(F3)
    if not (size <= size0):
        return a, b, c, size0
    return na, nb, nc, size


@numba.njit(**_JIT)
def _weighted(a, b, c, Rab2, Rac2, Rbc2, cab, cac, cbc, w1, w2, w3):
    F1, F2, F3 = _residual(a, b, c, Rab2, Rac2, Rbc2, cab, cac, cbc)
    return F1 * w1, F2 * w2, F3 * w3


@numba.njit(**_JIT)
def _near_real_legs(x, Rab2, Rac2, Rbc2, cab, cac, cbc, K1, K2, iterations, angle_tol):
    """Legs from the real part ``x`` of a near-real pair of A18, polished by
    Levenberg-Marquardt to the least-squares solution of A1-A3: a, b, c, ok
    (legs positive, every angle at L within ``angle_tol`` of consistent)."""
    a = math.sqrt(Rab2 / (x * x - 2.0 * x * cab + 1.0))               # A24
    b = a * x                                                          # A25
    m, p, q = 1.0 - K1, 2.0 * (K1 * cac - x * cbc), x * x - K1
    pp, qp = -2.0 * x * cbc, x * x * (1.0 - K2) + 2.0 * x * K2 * cab - K2
    y = (pp * q - p * qp) / (m * qp - q)                               # A26
    y27 = cac + math.sqrt(_fmax(cac * cac + (Rac2 - a * a) / (a * a), 0.0))
    if not (math.isfinite(y) and y > 0):
        y = y27
    c = y * a                                                          # A28
    # Levenberg-Marquardt on the angle-weighted sum of squares of A1-A3
    w1 = 1.0 / (a * b * math.sqrt(_fmax(1.0 - cab * cab, 1e-12)))
    w2 = 1.0 / (a * c * math.sqrt(_fmax(1.0 - cac * cac, 1e-12)))
    w3 = 1.0 / (b * c * math.sqrt(_fmax(1.0 - cbc * cbc, 1e-12)))
    F1, F2, F3 = _weighted(a, b, c, Rab2, Rac2, Rbc2, cab, cac, cbc, w1, w2, w3)
    cost = F1 * F1 + F2 * F2 + F3 * F3
    lam = 1e-3
    for _ in range(iterations):
        p1, q1 = (a - b * cab) * w1, (b - a * cab) * w1
        p2, r2 = (a - c * cac) * w2, (c - a * cac) * w2
        q3, r3 = (b - c * cbc) * w3, (c - b * cbc) * w3
        A11, A22, A33 = p1 * p1 + p2 * p2, q1 * q1 + q3 * q3, r2 * r2 + r3 * r3
        A12, A13, A23 = p1 * q1, p2 * r2, q3 * r3
        g1, g2, g3 = p1 * F1 + p2 * F2, q1 * F1 + q3 * F3, r2 * F2 + r3 * F3
        D11, D22, D33 = A11 * (1.0 + lam), A22 * (1.0 + lam), A33 * (1.0 + lam)
        C11 = D22 * D33 - A23 * A23
        C12 = A13 * A23 - A12 * D33
        C13 = A12 * A23 - A13 * D22
        C22 = D11 * D33 - A13 * A13
        C23 = A12 * A13 - D11 * A23
        C33 = D11 * D22 - A12 * A12
        inv = -0.5 / (D11 * C11 + A12 * C12 + A13 * C13)
        na = a + (C11 * g1 + C12 * g2 + C13 * g3) * inv
        nb = b + (C12 * g1 + C22 * g2 + C23 * g3) * inv
        nc = c + (C13 * g1 + C23 * g2 + C33 * g3) * inv
        n1, n2, n3 = _weighted(na, nb, nc, Rab2, Rac2, Rbc2, cab, cac, cbc, w1, w2, w3)
        ncost = n1 * n1 + n2 * n2 + n3 * n3
        if ncost < cost:
            a, b, c, F1, F2, F3, cost = na, nb, nc, n1, n2, n3, ncost
            lam = lam * 0.1
        else:
            lam = lam * 10.0
    F1, F2, F3 = _residual(a, b, c, Rab2, Rac2, Rbc2, cab, cac, cbc)
    d1 = abs(F1) / (2.0 * a * b * math.sqrt(_fmax(1.0 - cab * cab, 1e-300)))
    d2 = abs(F2) / (2.0 * a * c * math.sqrt(_fmax(1.0 - cac * cac, 1e-300)))
    d3 = abs(F3) / (2.0 * b * c * math.sqrt(_fmax(1.0 - cbc * cbc, 1e-300)))
    ok = a > 0 and b > 0 and c > 0 and _fmax(_fmax(d1, d2), d3) <= angle_tol
    return a, b, c, ok


@numba.njit(**_JIT)
def _unique(S, n, tol, start, keep):
    """Repeats in one triple's list (as ``p3p_core.unique_mask``): ``keep[i]`` False when
    solution i (i >= ``start``) equals one of the 9 before it (kept or not)."""
    for i in range(n):
        keep[i] = True
    for i in range(start, n):
        xi = S[_LB, i] / S[_LA, i]
        for j in range(max(0, i - 9), i):
            if not (abs(xi - S[_LB, j] / S[_LA, j]) <= tol * xi):
                continue
            d = _fmax(abs(S[_LA, i] - S[_LA, j]), abs(S[_LC, i] - S[_LC, j]))
            if d <= tol * _fmax(S[_LA, i], S[_LC, i]):
                keep[i] = False
                break


@numba.njit(**_JIT)
def _unit3(x, y, z):
    inv = 1.0 / math.sqrt(x * x + y * y + z * z)
    return x * inv, y * inv, z * inv


@numba.njit(**_JIT)
def _triad(A0, A1, A2, B0, B1, B2, C0, C1, C2):
    """u1 along AB, u2 = u3 x u1, u3 along AB x AC (as ``p3p_core.triad``), 9 scalars."""
    e10, e11, e12 = B0 - A0, B1 - A1, B2 - A2
    e20, e21, e22 = C0 - A0, C1 - A1, C2 - A2
    u10, u11, u12 = _unit3(e10, e11, e12)
    u30, u31, u32 = _unit3(e11 * e22 - e12 * e21, e12 * e20 - e10 * e22, e10 * e21 - e11 * e20)
    return (u10, u11, u12,
            u31 * u12 - u32 * u11, u32 * u10 - u30 * u12, u30 * u11 - u31 * u10,
            u30, u31, u32)


# inlined into solve_batch at numba's IR level: no call per triple
@numba.njit(inline="always", **_JIT)
def _legs(Rab2, Rac2, Rbc2, cab, cac, cbc, near_real, A27_TOL, IMAG_TOL, RESIDUAL_TOL,
          FLIP_RATIO, NEAR_REAL_TOL, NEAR_ITER, ANGLE_TOL, MERGE_TOL, S, keep):
    """Every positive real solution of A1-A3 for one triple, into rows _LA, _LB,
    _LC of the scratch ``S`` (_ROWS, _MAX_ALL).

    ``Rab2, Rac2, Rbc2``: squared sides; ``cab, cac, cbc``: cosines of the
    angles at L. The other rows of ``S`` hold roots and candidates. Returns the
    number of solutions: the exact ones in root order (A27 twins last), then
    the near-real ones.
    """
    K1, K2 = Rbc2 / Rac2, Rbc2 / Rab2                                  # A10
    # A19-A23 (p3p_core.quartic_from_K)
    k12 = K1 * K2
    qu = k12 - K1 - K2
    qv = k12 + K1 - K2
    qw = k12 - K1 + K2
    cac2, cbc2 = cac * cac, cbc * cbc
    s = K2 * (1.0 - K1) * cab
    G4 = qu * qu - 4.0 * k12 * cbc2
    G3 = 4.0 * (qu * s + K1 * cbc * (qw * cac + 2.0 * K2 * cab * cbc))
    G2 = (4.0 * s * s + 2.0 * qv * qu
          + 4.0 * K1 * ((K1 - K2) * cbc2 + (1.0 - K2) * K1 * cac2
                        - 2.0 * K2 * (1.0 + K1) * cab * cac * cbc))
    G1 = 4.0 * (qv * s + K1 * (qw * cac * cbc + 2.0 * k12 * cab * cac2))
    G0 = qv * qv - 4.0 * K1 * k12 * cac2
    _roots(G4, G3, G2, G1, G0, FLIP_RATIO, S, _RE, _IM)                  # A18
    n_near = 0
    n_e = 0
    n_twin = 0
    for slot in range(4):
        r, v = S[_RE, slot], S[_IM, slot]
        cand = v <= IMAG_TOL * (1.0 + abs(r)) and r > 0
        if near_real and slot % 2 == 0 and not cand and v <= NEAR_REAL_TOL * r:
            S[_NX, n_near] = r
            n_near += 1
        if not cand:
            continue
        # a pair of close real roots turned complex by rounding: one start on each side
        x = r - v if slot % 2 == 0 else r + v
        f0, df = _polyval4(G4, G3, G2, G1, G0, x)
        x1 = x - f0 / df
        f1, _ = _polyval4(G4, G3, G2, G1, G0, x1)
        if abs(f1) < abs(f0):
            x = x1
        a = math.sqrt(Rab2 / (x * x - 2.0 * x * cab + 1.0))          # A24
        b = a * x                                                    # A25
        m, p, q = 1.0 - K1, 2.0 * (K1 * cac - x * cbc), x * x - K1    # A11 = A13
        pp, qp = -2.0 * x * cbc, x * x * (1.0 - K2) + 2.0 * x * K2 * cab - K2  # A12
        den = m * qp - q
        y = (pp * q - p * qp) / den                                  # A26
        # A26 is 0/0 where m' q = m q': both values of A27 (the twin goes last)
        if abs(den) <= A27_TOL * (1.0 + abs(m)) * (1.0 + x * x + K1 + K2):
            sq = math.sqrt(cac * cac + (Rac2 - a * a) / (a * a))
            y = cac + sq
            S[_TA, n_twin], S[_TB, n_twin], S[_TC, n_twin], S[_TX, n_twin] = a, b, (cac - sq) * a, x
            n_twin += 1
        S[_EA, n_e], S[_EB, n_e], S[_EC, n_e], S[_EX, n_e] = a, b, y * a, x           # A28
        n_e += 1
    # the A27 twins after the roots, in root order (the reference's order)
    for i in range(n_twin):
        S[_EA, n_e], S[_EB, n_e], S[_EC, n_e], S[_EX, n_e] = S[_TA, i], S[_TB, i], S[_TC, i], S[_TX, i]
        n_e += 1
    # Newton on A1-A3 and the check against A3 the paper demands of A27
    n_ok = 0
    tol_res = RESIDUAL_TOL * (Rab2 + Rac2 + Rbc2)
    for i in range(n_e):
        a, b, c, res = _polish(S[_EA, i], S[_EB, i], S[_EC, i], Rab2, Rac2, Rbc2, cab, cac, cbc)
        if a > 0 and b > 0 and c > 0 and res <= tol_res:
            S[_LA, n_ok], S[_LB, n_ok], S[_LC, n_ok] = a, b, c
            n_ok += 1
        elif near_real:
            S[_NX, n_near] = S[_EX, i]
            n_near += 1
    _unique(S, n_ok, 1e-7, 0, keep)
    n_sol = 0
    for i in range(n_ok):
        if keep[i]:
            S[_LA, n_sol], S[_LB, n_sol], S[_LC, n_sol] = S[_LA, i], S[_LB, i], S[_LC, i]
            n_sol += 1
    if near_real and n_near:
        n_exact = n_sol
        for i in range(n_near):
            a, b, c, ok = _near_real_legs(S[_NX, i], Rab2, Rac2, Rbc2, cab, cac, cbc,
                                          K1, K2, NEAR_ITER, ANGLE_TOL)
            if ok:
                S[_LA, n_sol], S[_LB, n_sol], S[_LC, n_sol] = a, b, c
                n_sol += 1
        if n_sol > n_exact:
            _unique(S, n_sol, MERGE_TOL, n_exact, keep)
            n_keep = 0
            for i in range(n_sol):
                if keep[i]:
                    S[_LA, n_keep], S[_LB, n_keep], S[_LC, n_keep] = S[_LA, i], S[_LB, i], S[_LC, i]
                    n_keep += 1
            n_sol = n_keep
    return n_sol


@numba.njit(**_JIT)
def solve_batch(f_in, X_in, near_real, params, R_out, t_out, k_out):
    """P3P for (K,3,3) finite bearings and points; solutions into the outputs.

    Returns the number of solutions written, or a negative code: -1 a
    bearing of zero length, -2 the outputs are too short (call again with
    more room), -3 / -4 a NaN or infinite value in the bearings / points
    (checked in this order first, as the reference's argument checks).
    """
    A27_TOL, IMAG_TOL, RESIDUAL_TOL, FLIP_RATIO = params[0], params[1], params[2], params[3]
    NEAR_REAL_TOL, NEAR_ITER, ANGLE_TOL = params[4], int(params[5]), params[6]
    MERGE_TOL, COLLINEAR_TOL2, COPLANAR_TOL = params[7], params[8], params[9]
    cap = R_out.shape[0]
    # scratch in three allocations (each costs ~0.1 us, a large share of a
    # small call): per-triple unit bearings, centred points, centroid; the
    # candidate lists (rows of S)
    work = np.empty(9 + 9 + 3)
    f = work[0:9].reshape((3, 3))
    Xc = work[9:18].reshape((3, 3))
    o = work[18:21]
    S = np.empty((_ROWS, _MAX_ALL))
    keep = np.empty(_MAX_ALL, dtype=np.bool_)
    n_out = 0
    K = f_in.shape[0]
    for k in range(K):
        for i in range(3):
            for j in range(3):
                if not math.isfinite(f_in[k, i, j]):
                    return -3
    for k in range(K):
        for i in range(3):
            for j in range(3):
                if not math.isfinite(X_in[k, i, j]):
                    return -4
    for k in range(K):
        for i in range(3):
            n2 = f_in[k, i, 0] * f_in[k, i, 0] + f_in[k, i, 1] * f_in[k, i, 1] + f_in[k, i, 2] * f_in[k, i, 2]
            if not (n2 > 0):
                return -1
            inv = 1.0 / math.sqrt(n2)
            for j in range(3):
                f[i, j] = f_in[k, i, j] * inv
        # degenerate triples (degeneracy.triples_ok): collinear points, centre in their plane
        u0, u1, u2 = X_in[k, 1, 0] - X_in[k, 0, 0], X_in[k, 1, 1] - X_in[k, 0, 1], X_in[k, 1, 2] - X_in[k, 0, 2]
        v0, v1, v2 = X_in[k, 2, 0] - X_in[k, 0, 0], X_in[k, 2, 1] - X_in[k, 0, 1], X_in[k, 2, 2] - X_in[k, 0, 2]
        w0, w1, w2 = u1 * v2 - u2 * v1, u2 * v0 - u0 * v2, u0 * v1 - u1 * v0
        d0, d1, d2 = u0 - v0, u1 - v1, u2 - v2
        longest2 = _fmax(_fmax(u0 * u0 + u1 * u1 + u2 * u2, v0 * v0 + v1 * v1 + v2 * v2),
                         d0 * d0 + d1 * d1 + d2 * d2)
        if w0 * w0 + w1 * w1 + w2 * w2 <= COLLINEAR_TOL2 * longest2 * longest2:
            continue
        det = (f[0, 0] * (f[1, 1] * f[2, 2] - f[1, 2] * f[2, 1])
               + f[0, 1] * (f[1, 2] * f[2, 0] - f[1, 0] * f[2, 2])
               + f[0, 2] * (f[1, 0] * f[2, 1] - f[1, 1] * f[2, 0]))
        if abs(det) <= COPLANAR_TOL:
            continue
        for j in range(3):
            o[j] = (X_in[k, 0, j] + X_in[k, 1, j] + X_in[k, 2, j]) * (1.0 / 3.0)
        for i in range(3):
            for j in range(3):
                Xc[i, j] = X_in[k, i, j] - o[j]
        Rab2 = (Xc[0, 0] - Xc[1, 0]) ** 2 + (Xc[0, 1] - Xc[1, 1]) ** 2 + (Xc[0, 2] - Xc[1, 2]) ** 2
        Rac2 = (Xc[0, 0] - Xc[2, 0]) ** 2 + (Xc[0, 1] - Xc[2, 1]) ** 2 + (Xc[0, 2] - Xc[2, 2]) ** 2
        Rbc2 = (Xc[1, 0] - Xc[2, 0]) ** 2 + (Xc[1, 1] - Xc[2, 1]) ** 2 + (Xc[1, 2] - Xc[2, 2]) ** 2
        cab = f[0, 0] * f[1, 0] + f[0, 1] * f[1, 1] + f[0, 2] * f[1, 2]
        cac = f[0, 0] * f[2, 0] + f[0, 1] * f[2, 1] + f[0, 2] * f[2, 2]
        cbc = f[1, 0] * f[2, 0] + f[1, 1] * f[2, 1] + f[1, 2] * f[2, 2]
        n_sol = _legs(Rab2, Rac2, Rbc2, cab, cac, cbc, near_real, A27_TOL, IMAG_TOL,
                      RESIDUAL_TOL, FLIP_RATIO, NEAR_REAL_TOL, NEAR_ITER, ANGLE_TOL, MERGE_TOL,
                      S, keep)
        if n_sol == 0:
            continue
        if n_out + n_sol > cap:
            return -2
        # legs -> pose by the triads of both triangles (as p3p_core.poses_from_legs);
        # R = Fc Fw^T: R_ij = sum_m (u_m^cam)_i (u_m^world)_j
        w00, w01, w02, w10, w11, w12, w20, w21, w22 = _triad(
            Xc[0, 0], Xc[0, 1], Xc[0, 2], Xc[1, 0], Xc[1, 1], Xc[1, 2], Xc[2, 0], Xc[2, 1], Xc[2, 2])
        o0, o1, o2 = o[0], o[1], o[2]
        for s_i in range(n_sol):
            a, b, c = S[_LA, s_i], S[_LB, s_i], S[_LC, s_i]
            y00, y01, y02 = a * f[0, 0], a * f[0, 1], a * f[0, 2]
            y10, y11, y12 = b * f[1, 0], b * f[1, 1], b * f[1, 2]
            y20, y21, y22 = c * f[2, 0], c * f[2, 1], c * f[2, 2]
            c00, c01, c02, c10, c11, c12, c20, c21, c22 = _triad(
                y00, y01, y02, y10, y11, y12, y20, y21, y22)
            r00 = c00 * w00 + c10 * w10 + c20 * w20
            r01 = c00 * w01 + c10 * w11 + c20 * w21
            r02 = c00 * w02 + c10 * w12 + c20 * w22
            r10 = c01 * w00 + c11 * w10 + c21 * w20
            r11 = c01 * w01 + c11 * w11 + c21 * w21
            r12 = c01 * w02 + c11 * w12 + c21 * w22
            r20 = c02 * w00 + c12 * w10 + c22 * w20
            r21 = c02 * w01 + c12 * w11 + c22 * w21
            r22 = c02 * w02 + c12 * w12 + c22 * w22
            R_out[n_out, 0, 0], R_out[n_out, 0, 1], R_out[n_out, 0, 2] = r00, r01, r02
            R_out[n_out, 1, 0], R_out[n_out, 1, 1], R_out[n_out, 1, 2] = r10, r11, r12
            R_out[n_out, 2, 0], R_out[n_out, 2, 1], R_out[n_out, 2, 2] = r20, r21, r22
            t_out[n_out, 0] = (y00 + y10 + y20) * (1.0 / 3.0) - (r00 * o0 + r01 * o1 + r02 * o2)
            t_out[n_out, 1] = (y01 + y11 + y21) * (1.0 / 3.0) - (r10 * o0 + r11 * o1 + r12 * o2)
            t_out[n_out, 2] = (y02 + y12 + y22) * (1.0 / 3.0) - (r20 * o0 + r21 * o1 + r22 * o2)
            k_out[n_out] = k
            n_out += 1
    return n_out


_F8 = np.dtype(np.float64)


def _fast_arrays(bearings, points_world):
    """The two arguments as they are when they need no conversion: writeable
    C-contiguous float64 (K,3,3) arrays of equal length (finiteness is checked
    in the kernel). Any other layout would compile another specialisation."""
    if bearings.__class__ is not np.ndarray or points_world.__class__ is not np.ndarray:
        return None
    if (bearings.dtype is not _F8 or points_world.dtype is not _F8
            or bearings.shape[1:] != (3, 3) or points_world.shape != bearings.shape):
        return None
    fb, fp = bearings.flags, points_world.flags
    if fb.c_contiguous and fp.c_contiguous and fb.writeable and fp.writeable:
        return bearings, points_world
    return None


def solve(bearings, points_world, near_real=False):
    """``kk, R, t`` of every solution of (K,3,3) bearings and points.

    Validates as :func:`aerial_ldp.solvers.p3p.p3p_batch` does (the same
    errors, naming the same argument); arrays already in the kernel's layout
    are passed straight through and checked for finiteness in the kernel.
    """
    fast = _fast_arrays(bearings, points_world)
    if fast is None:
        f, X = as_triples(bearings, points_world)
        f, X = np.array(f, order="C"), np.array(X, order="C")
    else:
        f, X = fast
    K = len(f)
    cap = 4 * K
    while True:
        R = np.empty((cap, 3, 3))
        t = np.empty((cap, 3))
        kk = np.empty(cap, dtype=np.intp)
        n = solve_batch(f, X, near_real, PARAMS, R, t, kk)
        if n >= 0:
            # views: the untouched tail of a large buffer is never paged in
            return kk[:n], R[:n], t[:n]
        if n != _OVERFLOW:
            raise InputError(_ERRORS[n])
        cap = _MAX_ALL * K


@numba.njit(**_JIT)
def _legs_one(R2, cos, near_real, params, out):
    """:func:`_legs` with its own scratch; the legs into ``out`` (_MAX_ALL, 3)."""
    S = np.empty((_ROWS, _MAX_ALL))
    keep = np.empty(_MAX_ALL, dtype=np.bool_)
    n = _legs(R2[0], R2[1], R2[2], cos[0], cos[1], cos[2], near_real, params[0], params[1],
              params[2], params[3], params[4], int(params[5]), params[6], params[7], S, keep)
    for i in range(n):
        out[i, 0], out[i, 1], out[i, 2] = S[_LA, i], S[_LB, i], S[_LC, i]
    return n


def legs(R2, cos, near_real=False):
    """Legs ``(k, 3)`` (a, b, c) of one triple from ``R2 = (Rab^2, Rac^2, Rbc^2)``
    and ``cos = (cos_ab, cos_ac, cos_bc)`` (checked by the caller)."""
    out = np.empty((_MAX_ALL, 3))
    n = _legs_one(np.asarray(R2, dtype=np.float64), np.asarray(cos, dtype=np.float64),
                  bool(near_real), PARAMS, out)
    return out[:n].copy()


def warm_up():
    """Compile (or load from the cache) the kernel for float64 inputs."""
    f = np.eye(3)[None]
    X = np.array([[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]]) + [0.0, 0.0, 5.0]
    for near_real in (False, True):
        solve(f, X, near_real)
