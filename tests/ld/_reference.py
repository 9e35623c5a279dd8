"""Numpy references of the compiled RANSAC/LD kernels (Sec. IV.A steps 1, 3-5).

The library runs only the compiled kernels of :mod:`aerial_ldp.ld._kernels`;
these are the same formulas written as vectorised numpy, kept here to check
the kernels against (``tests/ld/test_numba.py``, ``tests/ld/test_speed_paths.py``).
Signatures are those of the library functions of the same name.
"""

from __future__ import annotations

import math

import numpy as np

from aerial_ldp.ld.refine import LsqFit
from aerial_ldp.solvers._so3 import exp_so3 as exp_so3_into

def candidate_factor_analytic(R, t, X3, sigma3, focal_px, principal_point):
    """(M, 6, 6) ``J_p^-1 diag(sigma)``; ``inf`` rows for a degenerate candidate."""
    R = np.asarray(R, dtype=float)
    M = len(R)
    # One call per triple point keeps the (M, 3) layout: points differ per candidate.
    J = np.empty((M, 6, 6))
    for i in range(3):
        x_cam = np.einsum("mij,mj->mi", R, X3[:, i]) + t
        J[:, 2 * i : 2 * i + 2] = _point_jacobian(R, x_cam, focal_px)
    s = np.repeat(np.asarray(sigma3, dtype=float), 2, axis=1)  # (M, 6): u1 v1 u2 v2 u3 v3
    # Scale-free conditioning test: columns (metres vs radians) normalised first.
    col = np.linalg.norm(J, axis=1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        det = np.linalg.det(J / np.where(col > 0, col, 1.0))
    good = np.isfinite(det) & (np.abs(det) > 1e-9) & np.all(np.isfinite(J), axis=(1, 2))
    L = np.full((M, 6, 6), np.inf)
    if np.any(good):
        L[good] = np.linalg.inv(J[good]) * s[good, None, :]
    return L


def _point_jacobian(R, x_cam, focal_px):
    """(M, 2, 6) Jacobian of one point's pixel per candidate (x_cam: (M, 3))."""
    z = x_cam[:, 2]
    fz = focal_px / z
    xn, yn = x_cam[:, 0] / z, x_cam[:, 1] / z
    D = np.zeros((len(z), 2, 3))
    D[:, 0, 0] = fz
    D[:, 0, 2] = -fz * xn
    D[:, 1, 1] = fz
    D[:, 1, 2] = -fz * yn
    S = np.zeros((len(z), 3, 3))
    S[:, 0, 1], S[:, 0, 2] = -x_cam[:, 2], x_cam[:, 1]
    S[:, 1, 0], S[:, 1, 2] = x_cam[:, 2], -x_cam[:, 0]
    S[:, 2, 0], S[:, 2, 1] = -x_cam[:, 1], x_cam[:, 0]
    out = np.empty((len(z), 2, 6))
    out[:, :, :3] = -D @ R
    out[:, :, 3:] = -D @ S
    return out


def _project_planes(R, t, points_world, focal_px, principal_point):
    """Camera coordinates and pixels of N points under M poses, as (M, N) planes.

    (M, 3, 3) x (3, N) products land in contiguous (M, N) planes; measured
    faster than (M, N, 3) layouts, and than one (3M, 3) x (3, N) BLAS call,
    which goes multi-threaded and stalls on a busy machine.
    """
    P = np.matmul(np.asarray(R, dtype=float), np.ascontiguousarray(points_world.T))
    P += t[:, :, None]
    xc, yc, zc = P[:, 0], P[:, 1], P[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        inv_z = 1.0 / zc
        xn, yn = xc * inv_z, yc * inv_z
    return xc, yc, zc, xn, yn


def near_counts(R, t, points_world, pixels, sigma, focal_px, principal_point, chi2,
                max_model_px):
    """(M,) points in front within ``sqrt(chi2 (cap^2 + sigma^2))`` px of each candidate."""
    X = np.asarray(points_world, dtype=float)
    s2 = np.asarray(sigma, dtype=float) ** 2
    _, _, zc, xn, yn = _project_planes(R, t, X, focal_px, principal_point)
    r0 = pixels[:, 0] - (focal_px * xn + principal_point[0])
    r1 = pixels[:, 1] - (focal_px * yn + principal_point[1])
    with np.errstate(invalid="ignore"):
        near = (zc > 0) & (r0 * r0 + r1 * r1 <= chi2 * (max_model_px**2 + s2))
    return near.sum(axis=1)


def _times_factor(J, L, cand):
    """(K, 2, 6) ``J_k @ L[cand_k]`` for pairs sorted by candidate.

    Many pairs per candidate (large N): one BLAS product per candidate on
    its contiguous block beats gathering a (K, 6, 6) copy of the factors for
    a batched product of tiny matrices; few pairs per candidate: the batched
    product.
    """
    K = len(cand)
    starts = np.flatnonzero(np.r_[True, cand[1:] != cand[:-1]])
    if K < 16 * len(starts):
        return J @ L[cand]
    B = np.empty_like(J)
    ends = np.r_[starts[1:], K]
    for a, b in zip(starts.tolist(), ends.tolist(), strict=True):
        B[a:b] = (J[a:b].reshape(-1, 6) @ L[cand[a]]).reshape(-1, 2, 6)
    return B


def ellipse_test(R, t, L, points_world, pixels, sigma, focal_px, principal_point, chi2,
                 max_model_px=None, min_near: int = 0):
    """Step (4): ``(inside (M, N), d2 (M, N))``, as :func:`aerial_ldp.ld.consensus.ellipse_test`."""
    R = np.asarray(R, dtype=float)
    X = np.asarray(points_world, dtype=float)
    s2 = np.asarray(sigma, dtype=float) ** 2
    _, _, zc, xn, yn = _project_planes(R, t, X, focal_px, principal_point)
    r0 = pixels[:, 0] - (focal_px * xn + principal_point[0])  # (M, N)
    r1 = pixels[:, 1] - (focal_px * yn + principal_point[1])
    d2 = np.full(zc.shape, np.inf)
    front = zc > 0
    if max_model_px is not None:
        # Only pairs that can be inside at all: |r|^2 <= chi2 (cap^2 + sigma^2).
        with np.errstate(invalid="ignore"):
            near = front & (r0 * r0 + r1 * r1 <= chi2 * (max_model_px**2 + s2))
    else:
        near = front
    M = len(R)
    live = np.ones(M, bool)
    if max_model_px is not None and min_near > 0:
        live = near.sum(axis=1) >= min_near
    if callable(L):
        Lfull = np.full((M, 6, 6), np.inf)
        if np.any(live):
            Lfull[live] = L(live)
        L = Lfull
    usable = live & np.all(np.isfinite(L), axis=(1, 2))
    near = near & usable[:, None]
    mi, ni = np.nonzero(near)
    if len(mi):
        fz = focal_px / zc[mi, ni]
        xv, yv = xn[mi, ni], yn[mi, ni]
        Rm = R[mi]
        # Rows of J_j = d uv / d(C, theta), closed forms of -D R and -D [x_cam]_x
        # with D = f/z [[1, 0, -x/z], [0, 1, -y/z]].
        J = np.empty((len(mi), 2, 6))
        J[:, 0, :3] = -fz[:, None] * (Rm[:, 0] - xv[:, None] * Rm[:, 2])
        J[:, 1, :3] = -fz[:, None] * (Rm[:, 1] - yv[:, None] * Rm[:, 2])
        J[:, 0, 3] = -focal_px * xv * yv
        J[:, 0, 4] = focal_px * (1.0 + xv * xv)
        J[:, 0, 5] = -focal_px * yv
        J[:, 1, 3] = -focal_px * (1.0 + yv * yv)
        J[:, 1, 4] = focal_px * xv * yv
        J[:, 1, 5] = focal_px * xv
        B = _times_factor(J, L, mi)  # J_j L, so J_j Cov J_j^T = B B^T
        am = np.einsum("kj,kj->k", B[:, 0], B[:, 0])
        bm = np.einsum("kj,kj->k", B[:, 0], B[:, 1])
        cm = np.einsum("kj,kj->k", B[:, 1], B[:, 1])
        a, c = am + s2[ni], cm + s2[ni]
        ru, rv = r0[mi, ni], r1[mi, ni]
        with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
            det = a * c - bm * bm
            q = (c * ru**2 - 2 * bm * ru * rv + a * rv**2) / det
            if max_model_px is not None:
                lam = 0.5 * (am + cm) + np.sqrt(0.25 * (am - cm) ** 2 + bm * bm)
                q = np.where(lam <= max_model_px**2, q, np.inf)
        d2[mi, ni] = np.where(np.isfinite(q), q, np.inf)
    # Pairs the prefilter skipped keep d2 = inf: outside, full MSAC cost.
    return d2 <= chi2, d2


def ellipse_test_analytic(R, t, X3, sigma3, points_world, pixels, sigma, focal_px,
                          principal_point, chi2, max_model_px=None, min_near: int = 0):
    """:func:`ellipse_test` with the analytic factors of :func:`candidate_factor_analytic`."""
    def factor(sel):
        return candidate_factor_analytic(R[sel], t[sel], X3[sel], sigma3[sel], focal_px,
                                         principal_point)
    return ellipse_test(R, t, factor, points_world, pixels, sigma, focal_px, principal_point,
                        chi2, max_model_px, min_near)


def _project(R, C, X, f, pp):
    """Pixels, depths and the (2, n, 6) Jacobian d(u, v)/d(C, theta) of n points."""
    xc = (X - C) @ R.T
    z = xc[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        iz = 1.0 / z
    xn, yn = xc[:, 0] * iz, xc[:, 1] * iz
    fz = f * iz
    J = np.empty((2, len(X), 6))
    # -D R and -D [x_cam]_x in closed form, D = f/z [[1, 0, -x/z], [0, 1, -y/z]].
    J[0, :, :3] = -fz[:, None] * (R[0] - xn[:, None] * R[2])
    J[1, :, :3] = -fz[:, None] * (R[1] - yn[:, None] * R[2])
    J[0, :, 3] = -f * xn * yn
    J[0, :, 4] = f * (1.0 + xn * xn)
    J[0, :, 5] = -f * yn
    J[1, :, 3] = -f * (1.0 + yn * yn)
    J[1, :, 4] = f * xn * yn
    J[1, :, 5] = f * xn
    u = f * xn + pp[0]
    v = f * yn + pp[1]
    return u, v, z, J


def fit_collinearity(pixels, points_world, sigma, focal_px, principal_point, R0, C0, *,
                     max_iterations: int = 50, xtol: float = 1e-8,
                     lambda0: float = 1e-3) -> LsqFit:
    """Levenberg-Marquardt on the collinearity equations, the kernel's iteration in numpy."""
    X = np.asarray(points_world, dtype=float)
    w = 1.0 / np.asarray(sigma, dtype=float)
    uo, vo = pixels[:, 0], pixels[:, 1]
    f, pp = float(focal_px), principal_point

    def evaluate(R, C):
        u, v, z, J = _project(R, C, X, f, pp)
        r = np.concatenate([(u - uo) * w, (v - vo) * w])
        J *= w[None, :, None]
        return r, z, J.reshape(-1, 6)

    R = np.array(R0, dtype=float)
    C = np.array(C0, dtype=float)
    r, z, J = evaluate(R, C)
    cost = float(r @ r) if np.all(np.isfinite(r)) else math.inf
    lam = lambda0
    converged = False
    message = ""
    it = 0
    for it in range(1, max_iterations + 1):
        H = J.T @ J
        g = J.T @ r
        if not np.all(np.isfinite(H)):
            message = "non-finite Jacobian (points at the camera centre?)"
            break
        accepted = False
        dH = np.maximum(np.diag(H), 1e-12)
        for _ in range(30):
            A = H.copy()
            A[np.diag_indices(6)] += lam * dH
            try:
                delta = -np.linalg.solve(A, g)
            except np.linalg.LinAlgError:
                lam *= 10.0
                continue
            C_new = C + delta[:3]
            dR = np.empty((3, 3))
            exp_so3_into(*(float(v) for v in delta[3:]), dR)
            R_new = dR @ R
            r_new, z_new, J_new = evaluate(R_new, C_new)
            cost_new = float(r_new @ r_new) if np.all(np.isfinite(r_new)) else math.inf
            if cost_new <= cost and np.all(z_new > 0):
                accepted = True
                break
            lam *= 10.0
        if not accepted:
            converged = bool(np.all(z > 0) and math.isfinite(cost))
            message = "no further decrease" if converged else "diverged"
            break
        normC = math.sqrt(float(C_new @ C_new))
        step = math.sqrt(float(delta[:3] @ delta[:3])) + math.sqrt(float(delta[3:] @ delta[3:])) * (
            1.0 + math.sqrt(float(C @ C)))
        R, C, r, z, J, cost = R_new, C_new, r_new, z_new, J_new, cost_new
        lam = max(lam / 10.0, 1e-12)
        if step < xtol * (1.0 + normC):
            converged = True
            message = "step below xtol"
            break
    else:
        message = f"max_iterations={max_iterations} reached"
    U, _, Vt = np.linalg.svd(R)
    R = U @ Vt
    n = len(X)
    return LsqFit(R, C, J.T @ J, cost, converged, it, message, n, -r[:n] / w, -r[n:] / w)


def extension_inside(fit: LsqFit, points_world, pixels, sigma, focal_px, principal_point,
                     chi2: float):
    """``(inside (N,), covariance (6, 6))`` of the least-squares extension test."""
    N = len(points_world)
    try:
        cov = np.linalg.inv(fit.H)
    except np.linalg.LinAlgError:
        return np.zeros(N, bool), np.full((6, 6), np.inf)
    if not np.all(np.isfinite(cov)):
        return np.zeros(N, bool), cov
    u, v, z, J = _project(fit.R, fit.C, np.asarray(points_world, dtype=float), float(focal_px),
                          principal_point)
    s2 = np.asarray(sigma, dtype=float) ** 2
    Ju, Jv = J[0], J[1]
    JuC, JvC = Ju @ cov, Jv @ cov
    a = np.einsum("ij,ij->i", JuC, Ju) + s2
    b = np.einsum("ij,ij->i", JuC, Jv)
    c = np.einsum("ij,ij->i", JvC, Jv) + s2
    ru, rv = pixels[:, 0] - u, pixels[:, 1] - v
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        q = (c * ru * ru - 2 * b * ru * rv + a * rv * rv) / (a * c - b * b)
    return (z > 0) & np.isfinite(q) & (q <= chi2), cov


def fit_and_extend(points_world, pixels, sigma, mask, focal_px, principal_point, R0, C0,
                   chi2: float, *, xtol: float = 1e-8, max_iterations: int = 50,
                   lambda0: float = 1e-3):
    """:func:`fit_collinearity` on ``mask``, then :func:`extension_inside` on all points."""
    m = np.asarray(mask, bool)
    fit = fit_collinearity(pixels[m], points_world[m], sigma[m], focal_px, principal_point,
                           R0, C0, max_iterations=max_iterations, xtol=xtol, lambda0=lambda0)
    inside, cov = extension_inside(fit, points_world, pixels, sigma, focal_px,
                                   principal_point, chi2)
    return fit, inside, cov


def image_strata(pixels, camera, grid):
    """(N,) label of the ``grid x grid`` image cell each pixel falls in."""
    cx = np.clip((pixels[:, 0] / camera.width * grid).astype(int), 0, grid - 1)
    cy = np.clip((pixels[:, 1] / camera.height * grid).astype(int), 0, grid - 1)
    return cy * grid + cx


def spread_accept(pixels, min_area_frac, min_shape):
    """The spread criterion of step (1) as a vectorised ``accept(samples (K, 3))``."""
    span = pixels.max(axis=0) - pixels.min(axis=0)
    box = max(float(span[0] * span[1]), 1e-12)

    def accept(samples):
        p = pixels[samples]  # (K, 3, 2)
        e1, e2, e3 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0], p[:, 2] - p[:, 1]
        area = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
        sides = (e1**2).sum(1) + (e2**2).sum(1) + (e3**2).sum(1)
        shape = 4.0 * math.sqrt(3.0) * area / np.maximum(sides, 1e-300)
        return (area >= min_area_frac * box) & (shape >= min_shape)

    return accept
