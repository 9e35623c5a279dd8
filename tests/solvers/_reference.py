"""Numpy references of compiled solver kernels, kept to check the kernels against.

The App. A P3P solver (:func:`p3p_batch_reference`): the vectorised numpy
form (structure of arrays, chunks of CHUNK triples) of
:mod:`aerial_ldp.solvers.p3p_kernels`, step for step, with its Ferrari
quartic (:func:`quartic_roots`). Same constants (``p3p_core``), same
solutions of the same triples in the same order, to the last bits of
``cbrt``, ``arccos`` and ``cos``.
"""

from __future__ import annotations

import numpy as np

from aerial_ldp._validate import as_triples
from aerial_ldp.camera import R_CAM_FROM_BODY, R_NED_FROM_ENU, Pose
from aerial_ldp.solvers._so3 import exp_so3_axes
from aerial_ldp.solvers._soa import dot3
from aerial_ldp.solvers.degeneracy import triples_ok
from aerial_ldp.solvers.p3p_core import (
    A27_TOL, FLIP_RATIO, IMAG_TOL, NEAR_REAL_ANGLE_TOL, NEAR_REAL_ITERATIONS,
    NEAR_REAL_MERGE_TOL, NEAR_REAL_TOL, RESIDUAL_TOL, normalise, poses_from_legs,
    quartic_from_K, split, unique_mask,
)

# Newton steps on A18 and on A1-A3 (the kernel takes exactly one of each).
QUARTIC_ITERATIONS = 1
POLISH_ITERATIONS = 1


def _hpr_of(R_cam_from_world: np.ndarray) -> np.ndarray:
    """(..., 3) heading, pitch, roll of (..., 3, 3) rotations; same as
    :func:`aerial_ldp.camera.heading_pitch_roll` (intrinsic ZYX of the body in
    NED), written out so that it vectorises."""
    M = R_NED_FROM_ENU @ np.swapaxes(R_cam_from_world, -1, -2) @ R_CAM_FROM_BODY
    heading = np.arctan2(M[..., 1, 0], M[..., 0, 0])
    pitch = -np.arcsin(np.clip(M[..., 2, 0], -1.0, 1.0))
    roll = np.arctan2(M[..., 2, 1], M[..., 2, 2])
    return np.stack([heading, pitch, roll], axis=-1)


def hpr_jacobian(pose: Pose, h: float = 1e-6) -> np.ndarray:
    """:func:`aerial_ldp.solvers.pose_uncertainty.hpr_jacobian` in numpy."""
    hpr = _hpr_of(exp_so3_axes(h) @ pose.R)
    diff = np.angle(np.exp(1j * (hpr[:3] - hpr[3:])))
    return diff.T / (2 * h)


# --- P3P (App. A): Ferrari's quartic, vectorised -------------------------------------

# Newton steps on the resolvent cubic (its closed-form root is polished later
# through the quartic and A1-A3 anyway)
NEWTON_CUBIC = 0


def _largest_cubic_root(A, B, C):
    """Largest real root of ``m**3 + A m**2 + B m + C`` (elementwise)."""
    P = B - A * A * (1.0 / 3.0)
    Q = (2.0 * A * A * A - 9.0 * A * B) * (1.0 / 27.0) + C
    disc = 0.25 * Q * Q + P * P * P * (1.0 / 27.0)
    one = disc > 0
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        # one real root: Cardano, written to avoid cancellation (u != 0 there)
        u = np.cbrt(-0.5 * Q - np.copysign(np.sqrt(np.maximum(disc, 0.0)), Q))
        z1 = u - P / (3.0 * u)
        # three real roots: the trigonometric form, k = 0 gives the largest
        rad = np.sqrt(np.minimum(P, 0.0) * (-1.0 / 3.0))
        arg = -0.5 * Q / np.maximum(rad * rad * rad, 1e-300)
        z3 = 2.0 * rad * np.cos(np.arccos(np.clip(arg, -1.0, 1.0)) * (1.0 / 3.0))
    m = np.where(one, z1, z3) - A * (1.0 / 3.0)
    f = ((m + A) * m + B) * m + C
    for _ in range(NEWTON_CUBIC):  # Newton on the cubic, a step kept only if |f| drops
        df = (3.0 * m + 2.0 * A) * m + B
        with np.errstate(divide="ignore", invalid="ignore"):
            m_new = m - f / df
        f_new = ((m_new + A) * m_new + B) * m_new + C
        better = np.abs(f_new) < np.abs(f)
        m = np.where(better, m_new, m)
        f = np.where(better, f_new, f)
    return m


def _quadratic(B, C):
    """Roots of ``y**2 + B y + C``: (re1, re2, im) with im >= 0 for a complex pair."""
    D = B * B - 4.0 * C
    real = D >= 0
    sq = np.sqrt(np.abs(D))
    half = -0.5 * B
    y1 = half - 0.5 * np.copysign(sq, B) * real        # the real part when D < 0
    with np.errstate(divide="ignore", invalid="ignore"):
        y2 = np.where(real & (y1 != 0), C / y1, half)
    return y1, y2, 0.5 * sq * ~real


def quartic_roots(G4, G3, G2, G1, G0):
    """Roots of ``G4 x^4 + G3 x^3 + G2 x^2 + G1 x + G0`` (elementwise, 1-D arrays).

    Returns
    -------
    re : (K, 4) array
        Real parts. A complex-conjugate pair appears in slots (0, 1) or
        (2, 3) with the same real part.
    im : (K, 4) array
        Imaginary magnitudes (0 for a real root).
    """
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / G4
    a, b, c, d = G3 * inv, G2 * inv, G1 * inv, G0 * inv
    a2 = a * a
    p = b - 0.375 * a2
    q = c - 0.5 * a * b + 0.125 * a2 * a
    r = d - 0.25 * a * c + 0.0625 * a2 * b - 0.01171875 * a2 * a2
    # y^4 + p y^2 + q y + r = (y^2 + m)^2 - (s y - q / (2 s))^2 with s^2 = 2m - p
    # when m is a root of the resolvent m^3 - p/2 m^2 - r m + (p r / 2 - q^2 / 8);
    # its largest root has 2m - p >= 0 (the cubic is -q^2/8 <= 0 at m = p/2).
    m = _largest_cubic_root(-0.5 * p, -r, 0.5 * p * r - 0.125 * q * q)
    s = np.sqrt(np.maximum(2.0 * m - p, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        h = np.where(s > 0, 0.5 * q / s, 0.0)
    re = np.empty((len(a), 4))
    im = np.empty((len(a), 4))
    shift = 0.25 * a
    for k, (B, C) in enumerate(((s, m - h), (-s, m + h))):
        r1, r2, i12 = _quadratic(B, C)
        re[:, 2 * k] = r1 - shift
        re[:, 2 * k + 1] = r2 - shift
        im[:, 2 * k] = i12
        im[:, 2 * k + 1] = i12
    return re, im


def polyval4(G, x):
    """Value and derivative of the quartics ``G = (G4, .., G0)`` at ``x``."""
    G4, G3, G2, G1, G0 = G
    f = (((G4 * x + G3) * x + G2) * x + G1) * x + G0
    df = ((4.0 * G4 * x + 3.0 * G3) * x + 2.0 * G2) * x + G1
    return f, df


def newton_polish4(G, x, iterations: int = 2):
    """Newton steps on the quartic; where they do not lower ``|f|``, ``x`` is kept."""
    f0, df = polyval4(G, x)
    x0, f = x, f0
    for _ in range(iterations):
        with np.errstate(divide="ignore", invalid="ignore"):
            x = x - f / df
        f, df = polyval4(G, x)
    better = np.abs(f) < np.abs(f0)          # False for NaN
    return x if better.all() else np.where(better, x, x0)


# --- P3P (App. A): legs and poses, vectorised ----------------------------------------

# Triples solved per pass: temporaries stay small (cache-resident, no
# mmap/munmap per array) while the per-pass Python overhead stays amortised.
CHUNK = 6144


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


def p3p_batch_reference(bearings, points_world, near_real=False):
    """:func:`aerial_ldp.solvers.p3p_batch` in numpy: ``kk (M,)``, ``R (M,3,3)``, ``t (M,3)``."""
    f, X = as_triples(bearings, points_world)
    out = solve_batch(f, X, bool(near_real))
    if out is None:
        raise ValueError("`bearings` contains a zero-length bearing")
    return out
