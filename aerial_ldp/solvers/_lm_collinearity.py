"""The Levenberg-Marquardt iteration of the space resection, compiled (numba).

One kernel, :func:`lm_collinearity`, serves :func:`aerial_ldp.solvers.resection`
and RANSAC/LD's search (``aerial_ldp._ld_lsq``, which keeps the numpy version
of the same iteration as the reference it is tested against). Parameters and
conventions are those of :mod:`aerial_ldp.solvers.resection`.

References
----------
Fischler & Bolles (1981), Sec. IV.A step (5).
"""

from __future__ import annotations

import math

import numba
import numpy as np


__all__ = ["lm_collinearity", "lm_fit", "lm_outcome"]

# The Levenberg-Marquardt iteration, compiled. One kernel serves
# :func:`resection` and the search's least squares (aerial_ldp._ld_lsq);
# at the LDP's sizes (tens to a thousand points) the numpy version's cost is
# its ~20 small array calls per step, not its arithmetic.

_JIT = dict(cache=True, nogil=True, error_model="numpy")

# Outcome codes of the kernel (message, converged).
LM_MAX_ITERATIONS, LM_STEP, LM_NO_DECREASE, LM_DIVERGED, LM_NONFINITE = 0, 1, 2, 3, 4


@numba.njit(**_JIT)
def _exp_so3_nb(w0, w1, w2, out):
    theta = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
    K = np.array([[0.0, -w2, w1], [w2, 0.0, -w0], [-w1, w0, 0.0]])
    KK = K @ K
    if theta < 1e-8:
        a, b = 1.0, 0.5
    else:
        a, b = math.sin(theta) / theta, (1.0 - math.cos(theta)) / (theta * theta)
    for i in range(3):
        for j in range(3):
            out[i, j] = (1.0 if i == j else 0.0) + a * K[i, j] + b * KK[i, j]


@numba.njit(**_JIT)
def _lm_evaluate(R, C, X, uo, vo, w, f, ppx, ppy, H, g):
    """Weighted cost, normal matrix H = J^T J and gradient g = J^T r at (R, C).

    Returns (cost, all depths > 0, H finite, residuals finite)."""
    for a in range(6):
        g[a] = 0.0
        for b in range(6):
            H[a, b] = 0.0
    cost = 0.0
    front = True
    finite_r = True
    ju = np.empty(6)
    jv = np.empty(6)
    for i in range(X.shape[0]):
        dx, dy, dz = X[i, 0] - C[0], X[i, 1] - C[1], X[i, 2] - C[2]
        xc = R[0, 0] * dx + R[0, 1] * dy + R[0, 2] * dz
        yc = R[1, 0] * dx + R[1, 1] * dy + R[1, 2] * dz
        zc = R[2, 0] * dx + R[2, 1] * dy + R[2, 2] * dz
        if not zc > 0:
            front = False
        iz = 1.0 / zc
        xn, yn = xc * iz, yc * iz
        fz = f * iz
        wi = w[i]
        ru = (f * xn + ppx - uo[i]) * wi
        rv = (f * yn + ppy - vo[i]) * wi
        if not (math.isfinite(ru) and math.isfinite(rv)):
            finite_r = False
        # -D R and -D [x_cam]_x in closed form, D = f/z [[1, 0, -x/z], [0, 1, -y/z]].
        for k in range(3):
            ju[k] = -fz * (R[0, k] - xn * R[2, k]) * wi
            jv[k] = -fz * (R[1, k] - yn * R[2, k]) * wi
        ju[3] = -f * xn * yn * wi
        ju[4] = f * (1.0 + xn * xn) * wi
        ju[5] = -f * yn * wi
        jv[3] = -f * (1.0 + yn * yn) * wi
        jv[4] = f * xn * yn * wi
        jv[5] = f * xn * wi
        cost += ru * ru + rv * rv
        for a in range(6):
            g[a] += ju[a] * ru + jv[a] * rv
            for b in range(a, 6):
                H[a, b] += ju[a] * ju[b] + jv[a] * jv[b]
    finite_h = True
    for a in range(6):
        for b in range(a, 6):
            H[b, a] = H[a, b]
            if not math.isfinite(H[a, b]):
                finite_h = False
    return cost, front, finite_h, finite_r


@numba.njit(**_JIT)
def _solve6(A, b, x):
    """x = A^-1 b by Gaussian elimination with partial pivoting (LAPACK gesv's
    algorithm); False for an exactly singular A (gesv's LinAlgError)."""
    n = 6
    M = A.copy()
    y = b.copy()
    for k in range(n):
        p = k
        big = abs(M[k, k])
        for i in range(k + 1, n):
            if abs(M[i, k]) > big:
                big, p = abs(M[i, k]), i
        if big == 0.0:
            return False
        if p != k:
            for j in range(n):
                M[k, j], M[p, j] = M[p, j], M[k, j]
            y[k], y[p] = y[p], y[k]
        for i in range(k + 1, n):
            m = M[i, k] / M[k, k]
            for j in range(k + 1, n):
                M[i, j] -= m * M[k, j]
            y[i] -= m * y[k]
    for k in range(n - 1, -1, -1):
        s = y[k]
        for j in range(k + 1, n):
            s -= M[k, j] * x[j]
        x[k] = s / M[k, k]
    return True


@numba.njit(**_JIT)
def lm_collinearity(X, uo, vo, w, f, ppx, ppy, R0, C0, max_iterations, xtol, lambda0):
    """Levenberg-Marquardt on the collinearity equations (module docstring).

    Returns ``(R, C, H, cost, code, iterations, res_u, res_v)``: the last
    accepted rotation (orthonormalised by SVD) and centre, ``H = J^T J``
    there (weighted), the weighted cost, an ``LM_*`` code, the iterations,
    and the observed-minus-predicted pixels."""
    R = R0.copy()
    C = C0.copy()
    H = np.empty((6, 6))
    g = np.empty(6)
    Hn = np.empty((6, 6))
    gn = np.empty(6)
    A = np.empty((6, 6))
    delta = np.empty(6)
    dR = np.empty((3, 3))
    C_new = np.empty(3)
    cost, front, finite_h, finite_r = _lm_evaluate(R, C, X, uo, vo, w, f, ppx, ppy, H, g)
    if not finite_r:
        cost = np.inf
    lam = lambda0
    code = LM_MAX_ITERATIONS
    it = 0
    for it in range(1, max_iterations + 1):
        if not finite_h:
            code = LM_NONFINITE
            break
        accepted = False
        cost_new = np.inf
        front_new = False
        finite_h_new = False
        for _ in range(30):
            for a in range(6):
                for b in range(6):
                    A[a, b] = H[a, b]
                A[a, a] += lam * max(H[a, a], 1e-12)
            if not _solve6(A, g, delta):
                lam *= 10.0
                continue
            for a in range(6):
                delta[a] = -delta[a]
            for k in range(3):
                C_new[k] = C[k] + delta[k]
            _exp_so3_nb(delta[3], delta[4], delta[5], dR)
            R_new = dR @ R
            cost_new, front_new, finite_h_new, finite_r_new = _lm_evaluate(
                R_new, C_new, X, uo, vo, w, f, ppx, ppy, Hn, gn)
            if not finite_r_new:
                cost_new = np.inf
            if cost_new <= cost and front_new:
                accepted = True
                break
            lam *= 10.0
        if not accepted:
            # No descent direction left: at a minimum to machine precision.
            code = LM_NO_DECREASE if (front and math.isfinite(cost)) else LM_DIVERGED
            break
        normC = math.sqrt(C[0] * C[0] + C[1] * C[1] + C[2] * C[2])
        step = math.sqrt(delta[0] ** 2 + delta[1] ** 2 + delta[2] ** 2) + math.sqrt(
            delta[3] ** 2 + delta[4] ** 2 + delta[5] ** 2) * (1.0 + normC)
        R = R_new
        C[:] = C_new
        H[:, :] = Hn
        g[:] = gn
        cost, front, finite_h = cost_new, front_new, finite_h_new
        lam = max(lam / 10.0, 1e-12)
        normC = math.sqrt(C[0] * C[0] + C[1] * C[1] + C[2] * C[2])
        if step < xtol * (1.0 + normC):
            code = LM_STEP
            break
    if np.all(np.isfinite(R)):
        # Orthonormalise against drift accumulated over the updates.
        U, _, Vt = np.linalg.svd(R)
        R = U @ Vt
    n = X.shape[0]
    res_u = np.empty(n)
    res_v = np.empty(n)
    for i in range(n):
        dx, dy, dz = X[i, 0] - C[0], X[i, 1] - C[1], X[i, 2] - C[2]
        xc = R[0, 0] * dx + R[0, 1] * dy + R[0, 2] * dz
        yc = R[1, 0] * dx + R[1, 1] * dy + R[1, 2] * dz
        zc = R[2, 0] * dx + R[2, 1] * dy + R[2, 2] * dz
        res_u[i] = uo[i] - (f * (xc / zc) + ppx)
        res_v[i] = vo[i] - (f * (yc / zc) + ppy)
    return R, C, H, cost, code, it, res_u, res_v


_LM_MESSAGES = {
    LM_STEP: "step below xtol",
    LM_NO_DECREASE: "no further decrease",
    LM_DIVERGED: "diverged",
    LM_NONFINITE: "non-finite Jacobian (points at the camera centre?)",
}


def lm_outcome(code: int, max_iterations: int) -> tuple[bool, str]:
    """``(converged, message)`` of a :func:`lm_collinearity` outcome code."""
    return (code in (LM_STEP, LM_NO_DECREASE),
            _LM_MESSAGES.get(code, f"max_iterations={max_iterations} reached"))


def lm_fit(points_world, pixels, sigma, focal_px: float, principal_point, R0, C0, *,
           max_iterations: int = 50, xtol: float = 1e-8, lambda0: float = 1e-3):
    """Levenberg-Marquardt on the collinearity equations, from ``(R0, C0)``.

    Parameters
    ----------
    points_world : (N, 3) array
    pixels : (N, 2) array
    sigma : (N,) array
        Expected image errors, pixels (weights ``1 / sigma``).
    focal_px : float
    principal_point : (2,) array
    R0 : (3, 3) array
        ``cam_from_world`` rotation of the start.
    C0 : (3,) array
        Centre of the start, metres.
    max_iterations, xtol, lambda0
        As :func:`resection`.

    Returns
    -------
    tuple
        ``(R (3, 3) orthonormalised, C (3,), H (6, 6) = J^T J weighted,
        cost, converged, iterations, message, residuals (N, 2))``, residuals
        observed minus predicted pixels. No input checks (callers check).

    References
    ----------
    Fischler & Bolles (1981), Sec. IV.A step (5).
    """
    X = np.ascontiguousarray(points_world, dtype=float)
    uv = np.asarray(pixels, dtype=float)
    pp = np.asarray(principal_point, dtype=float)
    R, C, H, cost, code, it, ru, rv = lm_collinearity(
        X, np.ascontiguousarray(uv[:, 0]), np.ascontiguousarray(uv[:, 1]),
        1.0 / np.ascontiguousarray(sigma, dtype=float), float(focal_px), float(pp[0]),
        float(pp[1]), np.ascontiguousarray(R0, dtype=float), np.ascontiguousarray(C0, dtype=float),
        int(max_iterations), float(xtol), float(lambda0))
    converged, message = lm_outcome(code, max_iterations)
    return (R, C, H, float(cost), converged, int(it), message,
            np.column_stack([ru, rv]))
