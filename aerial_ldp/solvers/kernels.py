"""Compiled (numba) kernels of the space resection, shared with RANSAC/LD.

* :func:`pixel_rows` -- the pinhole projection's pose Jacobian of one point,
  the one closed form every Jacobian of the package is computed with
  (:func:`aerial_ldp.solvers.resection.projection_jacobian`, the
  Levenberg-Marquardt normal equations here, RANSAC/LD's steps (3)-(5) in
  :mod:`aerial_ldp.ld._kernels`);
* :func:`lu6`, :func:`lu6_solve`, :func:`lu6_inverse` -- 6x6 LU with partial
  pivoting, its substitution and the inverse (the damped normal equations here, the candidate factors and
  covariances of RANSAC/LD);
* :func:`lm_collinearity` -- the Levenberg-Marquardt iteration of
  :func:`aerial_ldp.solvers.resection.resection` and of RANSAC/LD's
  local optimisation (its numpy reference is in ``tests/ld/_reference.py``).

Parameters and conventions are those of :mod:`aerial_ldp.solvers.resection`:
pose parameters (X, Y, Z, theta); pixel Jacobians in the closed form ``-D R``
and ``-D [x_cam]_x`` with ``D = f/z [[1, 0, -x/z], [0, 1, -y/z]]``.

References
----------
Fischler & Bolles (1981), Sec. IV.A step (5).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from aerial_ldp.solvers._so3 import exp_so3


__all__ = ["lm_collinearity", "lm_fit", "lm_outcome", "lu6", "lu6_inverse", "lu6_solve",
           "pixel_rows", "project_jacobian_batch"]

# At the LDP's sizes (tens to a thousand points) a numpy iteration's cost is
# its ~20 small array calls per step, not its arithmetic: hence kernels.

_JIT = dict(cache=True, nogil=True, error_model="numpy")

# Outcome codes of the kernel (message, converged).
LM_MAX_ITERATIONS, LM_STEP, LM_NO_DECREASE, LM_DIVERGED, LM_NONFINITE = 0, 1, 2, 3, 4


@numba.njit(**_JIT)
def pixel_rows(R, xn, yn, fz, f, ju, jv):
    """The two rows d(u, v)/d(C, theta) of one point (``fz`` = f / z) into ``ju, jv`` (6,)."""
    for k in range(3):
        ju[k] = -fz * (R[0, k] - xn * R[2, k])
        jv[k] = -fz * (R[1, k] - yn * R[2, k])
    ju[3] = -f * xn * yn
    ju[4] = f * (1.0 + xn * xn)
    ju[5] = -f * yn
    jv[3] = -f * (1.0 + yn * yn)
    jv[4] = f * xn * yn
    jv[5] = f * xn


@numba.njit(**_JIT)
def project_jacobian_batch(R, t, X, f, ppx, ppy):
    """Pixels (B, N, 2), depths (B, N) and Jacobians (B, N, 2, 6) of N points under B poses."""
    B, N = R.shape[0], X.shape[0]
    uv = np.empty((B, N, 2))
    z = np.empty((B, N))
    J = np.empty((B, N, 2, 6))
    for b in range(B):
        Rb = R[b]
        for j in range(N):
            xc = Rb[0, 0] * X[j, 0] + Rb[0, 1] * X[j, 1] + Rb[0, 2] * X[j, 2] + t[b, 0]
            yc = Rb[1, 0] * X[j, 0] + Rb[1, 1] * X[j, 1] + Rb[1, 2] * X[j, 2] + t[b, 1]
            zc = Rb[2, 0] * X[j, 0] + Rb[2, 1] * X[j, 1] + Rb[2, 2] * X[j, 2] + t[b, 2]
            iz = 1.0 / zc
            xn, yn = xc * iz, yc * iz
            uv[b, j, 0] = f * xn + ppx
            uv[b, j, 1] = f * yn + ppy
            z[b, j] = zc
            pixel_rows(Rb, xn, yn, f * iz, f, J[b, j, 0], J[b, j, 1])
    return uv, z, J


@numba.njit(**_JIT)
def lu6(A, perm):
    """In-place LU with partial pivoting of a 6x6 matrix (LAPACK getrf's
    algorithm, ``P A = L U``); returns the determinant (0.0 for an exactly
    singular A, where ``np.linalg.solve`` / ``inv`` raise)."""
    n = 6
    det = 1.0
    for k in range(n):
        perm[k] = k
    for k in range(n):
        p = k
        big = abs(A[k, k])
        for i in range(k + 1, n):
            if abs(A[i, k]) > big:
                big, p = abs(A[i, k]), i
        if p != k:
            for j in range(n):
                A[k, j], A[p, j] = A[p, j], A[k, j]
            perm[k], perm[p] = perm[p], perm[k]
            det = -det
        piv = A[k, k]
        det *= piv
        if piv == 0.0:
            return 0.0
        for i in range(k + 1, n):
            A[i, k] /= piv
            m = A[i, k]
            for j in range(k + 1, n):
                A[i, j] -= m * A[k, j]
    return det


@numba.njit(**_JIT)
def lu6_solve(A, perm, b, x):
    """``x = M^-1 b`` from :func:`lu6`'s in-place factors of M."""
    for i in range(6):
        x[i] = b[perm[i]]
    for i in range(6):
        for k in range(i):
            x[i] -= A[i, k] * x[k]
    for i in range(5, -1, -1):
        for k in range(i + 1, 6):
            x[i] -= A[i, k] * x[k]
        x[i] /= A[i, i]


@numba.njit(**_JIT)
def lu6_inverse(A, perm, out):
    """``out = M^-1`` column by column from :func:`lu6`'s in-place factors of M."""
    x = np.empty(6)
    e = np.zeros(6)
    for j in range(6):
        e[j] = 1.0
        lu6_solve(A, perm, e, x)
        e[j] = 0.0
        for i in range(6):
            out[i, j] = x[i]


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
        pixel_rows(R, xn, yn, fz, f, ju, jv)
        for k in range(6):
            ju[k] *= wi
            jv[k] *= wi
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
    perm = np.empty(6, np.int64)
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
            lu6(A, perm)
            # An exactly zero pivot (where LAPACK's gesv raises), not det == 0,
            # which a product of six tiny pivots could underflow to.
            singular = False
            for a in range(6):
                if A[a, a] == 0.0:
                    singular = True
            if singular:
                lam *= 10.0
                continue
            lu6_solve(A, perm, g, delta)
            for a in range(6):
                delta[a] = -delta[a]
            for k in range(3):
                C_new[k] = C[k] + delta[k]
            exp_so3(delta[3], delta[4], delta[5], dR)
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
