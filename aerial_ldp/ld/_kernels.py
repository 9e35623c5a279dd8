"""Compiled kernels of RANSAC/LD steps (1), (3)-(5): spread test, candidate factors,
error ellipses, the local optimisation round.

Called by :mod:`aerial_ldp.ld.consensus`, :mod:`aerial_ldp.ld.refine` and
:mod:`aerial_ldp.ld.search`: one loop over candidates and points instead of a
dozen array calls per test (at N = 25-100 those calls, not their arithmetic,
would cost most of a ``locate``). Their vectorised numpy references are in
``tests/ld/_reference.py``; they differ only by the order of floating-point
sums (``tests/ld/test_numba.py`` checks the two agree to rounding). The pixel
Jacobian, the 6x6 LU and the Levenberg-Marquardt iteration are those of
:mod:`aerial_ldp.solvers.kernels`; :func:`lo_round` chains the latter with
the extension test.

References
----------
Fischler & Bolles (1981), Sec. IV.A steps (1), (3)-(5).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from aerial_ldp.solvers.kernels import lm_collinearity, lu6, lu6_inverse, pixel_rows

__all__ = ["ellipse_analytic", "ellipse_d2", "extension_d2", "factor_analytic", "image_cells",
           "isotropic_base",
           "lo_round", "near_counts", "spread_ok"]

_JIT = dict(cache=True, nogil=True, error_model="numpy")


@numba.njit(**_JIT)
def _factor_one(Rm, tm, X3m, s3m, f, out, J, A, perm, ju, jv, col):
    """``out = J_p^-1 diag(sigma)`` of one candidate; False (out untouched)
    when it is degenerate. J, A, perm, ju, jv, col: work arrays."""
    for i in range(3):
        x = Rm[0, 0] * X3m[i, 0] + Rm[0, 1] * X3m[i, 1] + Rm[0, 2] * X3m[i, 2] + tm[0]
        y = Rm[1, 0] * X3m[i, 0] + Rm[1, 1] * X3m[i, 1] + Rm[1, 2] * X3m[i, 2] + tm[1]
        z = Rm[2, 0] * X3m[i, 0] + Rm[2, 1] * X3m[i, 1] + Rm[2, 2] * X3m[i, 2] + tm[2]
        pixel_rows(Rm, x / z, y / z, f / z, f, ju, jv)
        for k in range(6):
            J[2 * i, k] = ju[k]
            J[2 * i + 1, k] = jv[k]
            if not (math.isfinite(ju[k]) and math.isfinite(jv[k])):
                return False
    # Scale-free conditioning test: columns (metres vs radians) normalised first.
    for k in range(6):
        s = 0.0
        for i in range(6):
            s += J[i, k] * J[i, k]
        col[k] = math.sqrt(s) if s > 0 else 1.0
    for i in range(6):
        for k in range(6):
            A[i, k] = J[i, k] / col[k]
    det = lu6(A, perm)
    if not (math.isfinite(det) and abs(det) > 1e-9):
        return False
    for i in range(6):
        for k in range(6):
            A[i, k] = J[i, k]
    lu6(A, perm)
    # J^-1 (P J = L U), then column j scaled by sigma_j.
    lu6_inverse(A, perm, out)
    for j in range(6):
        sj = s3m[j // 2]
        for i in range(6):
            out[i, j] *= sj
    return True


@numba.njit(**_JIT)
def _factors_into(R, t, X3, sigma3, f, L, live):
    """The factor of every ``live`` candidate into ``L``; ``live[m]`` turns False
    for a degenerate one (its rows stay as they were)."""
    J = np.empty((6, 6))
    A = np.empty((6, 6))
    perm = np.empty(6, np.int64)
    ju = np.empty(6)
    jv = np.empty(6)
    col = np.empty(6)
    for m in range(R.shape[0]):
        if live[m]:
            live[m] = _factor_one(R[m], t[m], X3[m], sigma3[m], f, L[m], J, A, perm, ju, jv,
                                  col) and np.isfinite(L[m]).all()


@numba.njit(**_JIT)
def factor_analytic(R, t, X3, sigma3, f):
    """(M, 6, 6) ``L = J_p^-1 diag(sigma)`` of P3P candidates; ``inf`` rows for a
    degenerate one (as :func:`aerial_ldp.ld.consensus.candidate_factor_analytic`).

    R (M, 3, 3), t (M, 3), X3 (M, 3, 3) the candidates' triples, sigma3 (M, 3)."""
    M = R.shape[0]
    L = np.full((M, 6, 6), np.inf)
    _factors_into(R, t, X3, sigma3, f, L, np.ones(M, np.bool_))
    return L


@numba.njit(**_JIT)
def ellipse_analytic(R, t, X3, sigma3, X, uv, s2, f, ppx, ppy, chi2, cap, min_near):
    """Step (4) with the analytic step (3) in one call: the pre-test counts
    (with a cap, ``cap >= 0``, and ``min_near > 0``), the factor of each live
    candidate, and the (M, N) distances of :func:`ellipse_d2`."""
    M = R.shape[0]
    live = np.ones(M, np.bool_)
    if cap >= 0 and min_near > 0:
        live = near_counts(R, t, X, uv, s2, f, ppx, ppy, chi2, cap) >= min_near
    L = np.full((M, 6, 6), np.inf)
    _factors_into(R, t, X3, sigma3, f, L, live)
    return ellipse_d2(R, t, L, live, X, uv, s2, f, ppx, ppy, chi2, cap)


@numba.njit(**_JIT)
def near_counts(R, t, X, uv, s2, f, ppx, ppy, chi2, cap):
    """(M,) points in front within ``sqrt(chi2 (cap^2 + sigma^2))`` px of each candidate."""
    M, N = R.shape[0], X.shape[0]
    out = np.zeros(M, np.int64)
    cap2 = cap * cap
    for m in range(M):
        Rm = R[m]
        n = 0
        for j in range(N):
            xc = Rm[0, 0] * X[j, 0] + Rm[0, 1] * X[j, 1] + Rm[0, 2] * X[j, 2] + t[m, 0]
            yc = Rm[1, 0] * X[j, 0] + Rm[1, 1] * X[j, 1] + Rm[1, 2] * X[j, 2] + t[m, 1]
            zc = Rm[2, 0] * X[j, 0] + Rm[2, 1] * X[j, 1] + Rm[2, 2] * X[j, 2] + t[m, 2]
            iz = 1.0 / zc
            r0 = uv[j, 0] - (f * (xc * iz) + ppx)
            r1 = uv[j, 1] - (f * (yc * iz) + ppy)
            if zc > 0 and r0 * r0 + r1 * r1 <= chi2 * (cap2 + s2[j]):
                n += 1
        out[m] = n
    return out


@numba.njit(**_JIT)
def ellipse_d2(R, t, L, usable, X, uv, s2, f, ppx, ppy, chi2, cap):
    """(M, N) squared Mahalanobis distances of step (4) (``inf`` where
    :func:`aerial_ldp.ld.consensus.ellipse_test` leaves ``inf``).

    ``L`` (M, 6, 6) factors, ``usable`` (M,) candidates to test; ``cap`` the
    uncertainty cap in pixels, negative for none."""
    M, N = R.shape[0], X.shape[0]
    d2 = np.full((M, N), np.inf)
    use_cap = cap >= 0
    cap2 = cap * cap
    ju = np.empty(6)
    jv = np.empty(6)
    for m in range(M):
        if not usable[m]:
            continue
        Rm = R[m]
        Lm = L[m]
        for j in range(N):
            xc = Rm[0, 0] * X[j, 0] + Rm[0, 1] * X[j, 1] + Rm[0, 2] * X[j, 2] + t[m, 0]
            yc = Rm[1, 0] * X[j, 0] + Rm[1, 1] * X[j, 1] + Rm[1, 2] * X[j, 2] + t[m, 1]
            zc = Rm[2, 0] * X[j, 0] + Rm[2, 1] * X[j, 1] + Rm[2, 2] * X[j, 2] + t[m, 2]
            if not zc > 0:
                continue
            iz = 1.0 / zc
            xn, yn = xc * iz, yc * iz
            ru = uv[j, 0] - (f * xn + ppx)
            rv = uv[j, 1] - (f * yn + ppy)
            if use_cap and not (ru * ru + rv * rv <= chi2 * (cap2 + s2[j])):
                continue
            pixel_rows(Rm, xn, yn, f / zc, f, ju, jv)
            am = 0.0
            bm = 0.0
            cm = 0.0
            for k in range(6):  # B = J_j L, J_j Cov J_j^T = B B^T
                b0 = 0.0
                b1 = 0.0
                for i in range(6):
                    b0 += ju[i] * Lm[i, k]
                    b1 += jv[i] * Lm[i, k]
                am += b0 * b0
                bm += b0 * b1
                cm += b1 * b1
            a, c = am + s2[j], cm + s2[j]
            q = (c * ru * ru - 2 * bm * ru * rv + a * rv * rv) / (a * c - bm * bm)
            if use_cap:
                lam = 0.5 * (am + cm) + math.sqrt(0.25 * (am - cm) ** 2 + bm * bm)
                if not lam <= cap2:
                    continue
            if math.isfinite(q):
                d2[m, j] = q
    return d2


@numba.njit(**_JIT)
def extension_d2(R, C, cov, X, uv, base, f, ppx, ppy):
    """(N,) squared Mahalanobis distances of the least-squares extension test
    (:func:`aerial_ldp.ld.refine.extension_inside`), ``inf`` behind the camera.

    ``base`` (N, 3): each point's own image covariance ``(s_uu, s_uv, s_vv)``
    (``(sigma^2, 0, sigma^2)`` for an isotropic expected error)."""
    N = X.shape[0]
    q = np.full(N, np.inf)
    ju = np.empty(6)
    jv = np.empty(6)
    for j in range(N):
        dx, dy, dz = X[j, 0] - C[0], X[j, 1] - C[1], X[j, 2] - C[2]
        xc = R[0, 0] * dx + R[0, 1] * dy + R[0, 2] * dz
        yc = R[1, 0] * dx + R[1, 1] * dy + R[1, 2] * dz
        zc = R[2, 0] * dx + R[2, 1] * dy + R[2, 2] * dz
        if not zc > 0:
            continue
        iz = 1.0 / zc
        xn, yn = xc * iz, yc * iz
        pixel_rows(R, xn, yn, f * iz, f, ju, jv)
        a = 0.0
        b = 0.0
        c = 0.0
        for i in range(6):
            pu = 0.0
            pv = 0.0
            for k in range(6):
                pu += ju[k] * cov[k, i]
                pv += jv[k] * cov[k, i]
            a += pu * ju[i]
            b += pu * jv[i]
            c += pv * jv[i]
        a += base[j, 0]
        b += base[j, 1]
        c += base[j, 2]
        ru = uv[j, 0] - (f * xn + ppx)
        rv = uv[j, 1] - (f * yn + ppy)
        v = (c * ru * ru - 2 * b * ru * rv + a * rv * rv) / (a * c - b * b)
        if math.isfinite(v):
            q[j] = v
    return q


@numba.njit(**_JIT)
def isotropic_base(sigma):
    """(N, 3) ``(sigma^2, 0, sigma^2)``: :func:`extension_d2`'s ``base`` of isotropic errors."""
    out = np.zeros((sigma.shape[0], 3))
    for j in range(sigma.shape[0]):
        out[j, 0] = out[j, 2] = sigma[j] * sigma[j]
    return out


@numba.njit(**_JIT)
def _inverse6(H, out):
    """``out = H^-1`` through :func:`~aerial_ldp.solvers.kernels.lu6`; False for an
    exactly singular H (where ``np.linalg.inv`` raises)."""
    A = H.copy()
    perm = np.empty(6, np.int64)
    if lu6(A, perm) == 0.0:
        return False
    lu6_inverse(A, perm, out)
    return True


@numba.njit(**_JIT)
def lo_round(X, uv, sigma, mask, f, ppx, ppy, R0, C0, max_iterations, xtol, lambda0, chi2):
    """One round of the search's local optimisation: Levenberg-Marquardt on
    the points in ``mask``, the a-priori covariance ``H^-1``, and the
    extension test of every point with it.

    Returns ``(R, C, H, cost, code, iterations, res_u, res_v, cov, inside)``
    as :func:`aerial_ldp.solvers.kernels.lm_collinearity` plus the (6, 6)
    covariance (``inf`` for a singular H, where nobody is a
    member) and the (N,) extension mask."""
    idx = np.flatnonzero(mask)
    n = idx.shape[0]
    Xs = np.empty((n, 3))
    uo = np.empty(n)
    vo = np.empty(n)
    w = np.empty(n)
    for a in range(n):
        i = idx[a]
        Xs[a, 0], Xs[a, 1], Xs[a, 2] = X[i, 0], X[i, 1], X[i, 2]
        uo[a], vo[a] = uv[i, 0], uv[i, 1]
        w[a] = 1.0 / sigma[i]
    R, C, H, cost, code, it, res_u, res_v = lm_collinearity(
        Xs, uo, vo, w, f, ppx, ppy, R0, C0, max_iterations, xtol, lambda0)
    cov = np.full((6, 6), np.inf)
    inside = np.zeros(X.shape[0], np.bool_)
    if _inverse6(H, cov) and np.isfinite(cov).all():
        inside = extension_d2(R, C, cov, X, uv, isotropic_base(sigma), f, ppx, ppy) <= chi2
    return R, C, H, cost, code, it, res_u, res_v, cov, inside


@numba.njit(**_JIT)
def spread_ok(pixels, samples, min_area, min_shape):
    """(K,) the spread criterion of step (1) for K triples (``samples`` (K, 3)),
    the operations of :func:`aerial_ldp.ld.search.spread_accept` in the same
    order (no sum is reordered, so the decisions are bit-identical)."""
    K = samples.shape[0]
    out = np.empty(K, np.bool_)
    q = 4.0 * math.sqrt(3.0)
    for k in range(K):
        a, b, c = samples[k, 0], samples[k, 1], samples[k, 2]
        e1x, e1y = pixels[b, 0] - pixels[a, 0], pixels[b, 1] - pixels[a, 1]
        e2x, e2y = pixels[c, 0] - pixels[a, 0], pixels[c, 1] - pixels[a, 1]
        e3x, e3y = pixels[c, 0] - pixels[b, 0], pixels[c, 1] - pixels[b, 1]
        area = 0.5 * abs(e1x * e2y - e1y * e2x)
        sides = (e1x * e1x + e1y * e1y) + (e2x * e2x + e2y * e2y) + (e3x * e3x + e3y * e3y)
        shape = q * area / max(sides, 1e-300)
        out[k] = (area >= min_area) and (shape >= min_shape)
    return out


@numba.njit(**_JIT)
def image_cells(pixels, width, height, grid):
    """(N,) image-grid cell of each pixel for the strata of step (1): the
    arithmetic of :func:`aerial_ldp.ld.search.image_strata` (``p / size * grid``,
    truncated, clipped to the grid) in one loop."""
    N = pixels.shape[0]
    out = np.empty(N, np.int64)
    top = grid - 1
    for i in range(N):
        cx = min(max(np.int64(pixels[i, 0] / width * grid), 0), top)
        cy = min(max(np.int64(pixels[i, 1] / height * grid), 0), top)
        out[i] = cy * grid + cx
    return out
