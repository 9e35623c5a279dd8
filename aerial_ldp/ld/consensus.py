"""RANSAC/LD steps (3) and (4): candidate uncertainty and per-point error ellipses.

Step (3) estimates the error of a P3P candidate from the expected error of the
three image points. Two equivalent ways are offered:

* ``"perturb"`` (the paper's words): move each of the six image coordinates
  by +-sigma, solve P3P again, keep the solution nearest the candidate and
  take the central differences; ``Cov = sum_k d_k d_k^T``.
* ``"analytic"``: the first-order version of the same thing. The candidate
  reprojects its three points exactly, so by the implicit-function theorem
  ``d pose / d uv = J_p^-1`` with ``J_p`` the (6, 6) Jacobian of the three
  projections w.r.t. the pose, and ``Cov = J_p^-1 diag(sigma^2) J_p^-T``.
  Vectorised over candidates; ``tests/ld/test_steps.py`` checks it against
  the perturbation estimate.

Step (4) propagates a pose covariance to every control point
(``J_j Cov J_j^T``, ``J_j`` the point's projection Jacobian), adds the point's
own expected error ``sigma_j^2 I`` and accepts the point when its residual
lies inside the ellipse ``r^T Sigma_j^-1 r <= chi2_2(G)``. Points behind the
camera never join.

Pose parameters everywhere: (X, Y, Z, theta) as in
:mod:`aerial_ldp.solvers.resection`.

``backend="numba"`` (the default of :func:`candidate_factor_analytic`,
:func:`near_counts` and :func:`ellipse_test`) runs the compiled kernels of
:mod:`aerial_ldp.ld._kernels`; ``backend="numpy"`` the vectorised numpy code
below, the reference they are tested against (``tests/ld/test_numba.py``).

References
----------
Fischler & Bolles (1981), Sec. IV.A steps (3)-(4); Sec. II.A (tolerance from
perturbing the data).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from aerial_ldp.ld import _kernels
from aerial_ldp.errors import InputError

__all__ = [
    "candidate_factor_analytic",
    "candidate_factor_perturb",
    "ellipse_test",
    "ellipse_test_analytic",
    "near_counts",
    "pose_difference",
]


def _check_backend(backend: str) -> bool:
    """True for the compiled kernels."""
    if backend not in ("numba", "numpy"):
        raise InputError(f"`backend` must be 'numba' or 'numpy', got {backend!r}")
    return backend == "numba"


def _f64(a) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=float)


def candidate_factor_analytic(R, t, X3, sigma3, focal_px, principal_point,
                              backend: str = "numba"):
    """Square-root factors ``L`` with ``Cov = L L^T`` for P3P candidates.

    Parameters
    ----------
    R : (M, 3, 3) array
    t : (M, 3) array
    X3 : (M, 3, 3) array
        The three control points of each candidate's triple.
    sigma3 : (M, 3) array
        Expected image error of those points, pixels.

    Returns
    -------
    L : (M, 6, 6) array
        ``J_p^-1 diag(sigma)``; rows of a degenerate candidate (singular
        ``J_p``, e.g. a triple on the danger cylinder) are ``inf``.
    """
    if _check_backend(backend):
        return _kernels.factor_analytic(_f64(R), _f64(t), _f64(X3), _f64(sigma3),
                                         float(focal_px))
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


def pose_difference(R_a, t_a, R_b, t_b):
    """(..., 6) parameters (dC, dtheta) taking pose b to pose a: ``R_a = Exp(dtheta) R_b``."""
    C_a = -np.einsum("...ji,...j->...i", R_a, t_a)
    C_b = -np.einsum("...ji,...j->...i", R_b, t_b)
    dR = np.einsum("...ij,...kj->...ik", R_a, R_b)
    dtheta = Rotation.from_matrix(dR.reshape(-1, 3, 3)).as_rotvec().reshape(dR.shape[:-2] + (3,))
    return np.concatenate([C_a - C_b, dtheta], axis=-1)


def candidate_factor_perturb(R, t, cand_triple, bearings3, X3, sigma3, focal_px, p3p_batch):
    """The paper's step (3): ``L`` (``Cov = L L^T``) by perturbing the image points.

    Parameters
    ----------
    R, t : (M, 3, 3), (M, 3) arrays
        Candidates.
    cand_triple : (M,) int array
        Row of ``bearings3`` / ``X3`` / ``sigma3`` each candidate came from.
    bearings3 : (K, 3, 2) array
        The triples' *pixel offsets from the principal point* divided by the
        focal length (normalised image coordinates).
    X3 : (K, 3, 3) array
    sigma3 : (K, 3) array
    p3p_batch : callable
        ``solvers.p3p_batch``-like: (bearings (K,3,3), points (K,3,3)) ->
        (R, t, triple_index).

    Returns
    -------
    L : (M, 6, 6) array
        Columns are the central differences ``(pose(+s e_k) - pose(-s e_k)) / 2``;
        ``inf`` when a perturbed problem lost the candidate's solution.
    """
    # 12 perturbed copies per triple: coordinate k (u1 v1 u2 v2 u3 v3), sign +-.
    xy = np.repeat(bearings3[:, None], 12, axis=1).copy()  # (K, 12, 3, 2)
    for k in range(6):
        p, c = divmod(k, 2)
        step = sigma3[:, p] / focal_px
        xy[:, 2 * k, p, c] += step
        xy[:, 2 * k + 1, p, c] -= step
    rays = np.concatenate([xy, np.ones(xy.shape[:-1] + (1,))], axis=-1)
    rays /= np.linalg.norm(rays, axis=-1, keepdims=True)
    Rp, tp, idx = p3p_batch(rays.reshape(-1, 3, 3), np.repeat(X3, 12, axis=0))
    Rp, tp, idx = np.asarray(Rp), np.asarray(tp), np.asarray(idx)
    M = len(R)
    L = np.full((M, 6, 6), np.inf)
    if len(idx) == 0:
        return L
    triple_of = idx // 12
    pert_of = idx % 12
    for m in range(M):  # paper mode only: a handful of candidates per run
        sel = triple_of == cand_triple[m]
        if not np.any(sel):
            continue
        diffs = pose_difference(Rp[sel], tp[sel], np.broadcast_to(R[m], (sel.sum(), 3, 3)),
                                np.broadcast_to(t[m], (sel.sum(), 3)))
        size = np.linalg.norm(diffs[:, :3], axis=1) + np.linalg.norm(diffs[:, 3:], axis=1) * 1e3
        cols = np.empty((12, 6))
        ok = True
        for q in range(12):
            here = pert_of[sel] == q
            if not np.any(here):
                ok = False
                break
            j = np.argmin(np.where(here, size, np.inf))
            cols[q] = diffs[j]
        if ok:
            L[m] = ((cols[0::2] - cols[1::2]) / 2.0).T
    return L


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
                max_model_px, backend: str = "numba"):
    """(M,) number of points each candidate could take in at all (the cheap pre-test).

    A point can be inside its ellipse only if it is in front of the camera
    and ``|r|^2 <= chi2 (max_model_px^2 + sigma^2)``; that bounds the
    consensus from above without any covariance.
    """
    X = np.asarray(points_world, dtype=float)
    s2 = np.asarray(sigma, dtype=float) ** 2
    if _check_backend(backend):
        return _kernels.near_counts(_f64(R), _f64(t), _f64(X), _f64(pixels), _f64(s2),
                                     float(focal_px), float(principal_point[0]),
                                     float(principal_point[1]), float(chi2), float(max_model_px))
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
                 max_model_px=None, min_near: int = 0, backend: str = "numba"):
    """Step (4): which control points lie inside their error ellipse, per candidate.

    Parameters
    ----------
    R, t : (M, 3, 3), (M, 3) arrays
        Candidate poses.
    L : (M, 6, 6) array, or callable
        Square-root factors of their covariances (``Cov = L L^T``); or
        ``L(selected (M,) bool) -> (K, 6, 6)``, called only for the candidates
        that survive the cheap pre-test below (saves the factor of hopeless
        ones). Rows with non-finite entries make a candidate unusable.
    points_world : (N, 3) array
    pixels : (N, 2) array
    sigma : (N,) array
        Each point's own expected error, pixels.
    chi2 : float
        Ellipse size, the chi-square quantile with 2 dof at confidence G.
    max_model_px : float, optional
        A point whose pose-induced standard deviation (largest semi-axis of
        ``J_j Cov J_j^T``, pixels) exceeds this cannot join: its ellipse would
        be too wide to tell a gross error from a good match. None: no cap
        (the paper).
    min_near : int
        With a cap, candidates with fewer than this many points within the
        largest possible ellipse are skipped (all their points outside):
        they cannot gather a consensus.
    backend : {"numba", "numpy"}
        The compiled kernels (default) or the numpy reference.

    Returns
    -------
    inside : (M, N) bool array
        Inside the ellipse and in front of the camera.
    d2 : (M, N) array
        Squared Mahalanobis distance (``inf`` behind the camera, and for pairs
        the cap's prefilter or an unusable candidate skipped).
    """
    R = np.asarray(R, dtype=float)
    X = np.asarray(points_world, dtype=float)
    s2 = np.asarray(sigma, dtype=float) ** 2
    if _check_backend(backend):
        return _ellipse_test_compiled(R, t, L, X, pixels, s2, focal_px, principal_point, chi2,
                                      max_model_px, min_near)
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


def _ellipse_test_compiled(R, t, L, X, pixels, s2, focal_px, principal_point, chi2,
                           max_model_px, min_near):
    """:func:`ellipse_test` on the kernels of :mod:`aerial_ldp.ld._kernels`."""
    R, t, X, uv, s2 = _f64(R), _f64(t), _f64(X), _f64(pixels), _f64(s2)
    f, ppx, ppy = float(focal_px), float(principal_point[0]), float(principal_point[1])
    M = len(R)
    live = np.ones(M, bool)
    if max_model_px is not None and min_near > 0:
        live = _kernels.near_counts(R, t, X, uv, s2, f, ppx, ppy, float(chi2),
                                     float(max_model_px)) >= min_near
    if callable(L):
        Lfull = np.full((M, 6, 6), np.inf)
        if np.any(live):
            Lfull[live] = L(live)
        L = Lfull
    L = _f64(L)
    usable = live & np.isfinite(L).all(axis=(1, 2))
    cap = -1.0 if max_model_px is None else float(max_model_px)
    d2 = _kernels.ellipse_d2(R, t, L, usable, X, uv, s2, f, ppx, ppy, float(chi2), cap)
    return d2 <= chi2, d2


def ellipse_test_analytic(R, t, X3, sigma3, points_world, pixels, sigma, focal_px,
                          principal_point, chi2, max_model_px=None, min_near: int = 0,
                          backend: str = "numba"):
    """:func:`ellipse_test` with the analytic step (3) factors of the candidates.

    The same as ``ellipse_test(R, t, lambda sel: candidate_factor_analytic(R[sel],
    t[sel], X3[sel], sigma3[sel], ...), ...)``; compiled, it is one kernel call
    (pre-test counts, factors of the live candidates, distances) instead of
    a dozen array operations: the search's hot path at small N.

    Parameters
    ----------
    R, t : (M, 3, 3), (M, 3) arrays
        Candidate poses.
    X3 : (M, 3, 3) array
        Each candidate's three control points.
    sigma3 : (M, 3) array
        Their expected image errors, pixels.
    points_world, pixels, sigma, focal_px, principal_point, chi2, max_model_px, min_near
        As :func:`ellipse_test`.
    backend : {"numba", "numpy"}

    Returns
    -------
    inside : (M, N) bool array
    d2 : (M, N) array
        As :func:`ellipse_test`.
    """
    if not _check_backend(backend):
        def factor(sel):
            return candidate_factor_analytic(R[sel], t[sel], X3[sel], sigma3[sel], focal_px,
                                             principal_point, backend="numpy")
        return ellipse_test(R, t, factor, points_world, pixels, sigma, focal_px, principal_point,
                            chi2, max_model_px, min_near, backend="numpy")
    s2 = np.asarray(sigma, dtype=float) ** 2
    cap = -1.0 if max_model_px is None else float(max_model_px)
    d2 = _kernels.ellipse_analytic(_f64(R), _f64(t), _f64(X3), _f64(sigma3), _f64(points_world),
                                    _f64(pixels), _f64(s2), float(focal_px),
                                    float(principal_point[0]), float(principal_point[1]),
                                    float(chi2), cap, int(min_near))
    return d2 <= chi2, d2
