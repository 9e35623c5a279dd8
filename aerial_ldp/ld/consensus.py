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

The tests run on the compiled kernels of :mod:`aerial_ldp.ld._kernels`; their
vectorised numpy references live in ``tests/ld/_reference.py``
(``tests/ld/test_numba.py`` checks the two agree to rounding).

References
----------
Fischler & Bolles (1981), Sec. IV.A steps (3)-(4); Sec. II.A (tolerance from
perturbing the data).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from aerial_ldp.ld import _kernels

__all__ = [
    "candidate_factor_analytic",
    "candidate_factor_perturb",
    "ellipse_test",
    "ellipse_test_analytic",
    "near_counts",
    "pose_difference",
]


def _f64(a) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=float)


def candidate_factor_analytic(R, t, X3, sigma3, focal_px, principal_point):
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
    return _kernels.factor_analytic(_f64(R), _f64(t), _f64(X3), _f64(sigma3), float(focal_px))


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


def near_counts(R, t, points_world, pixels, sigma, focal_px, principal_point, chi2,
                max_model_px):
    """(M,) number of points each candidate could take in at all (the cheap pre-test).

    A point can be inside its ellipse only if it is in front of the camera
    and ``|r|^2 <= chi2 (max_model_px^2 + sigma^2)``; that bounds the
    consensus from above without any covariance.
    """
    X = np.asarray(points_world, dtype=float)
    s2 = np.asarray(sigma, dtype=float) ** 2
    return _kernels.near_counts(_f64(R), _f64(t), _f64(X), _f64(pixels), _f64(s2),
                                float(focal_px), float(principal_point[0]),
                                float(principal_point[1]), float(chi2), float(max_model_px))


def ellipse_test(R, t, L, points_world, pixels, sigma, focal_px, principal_point, chi2,
                 max_model_px=None, min_near: int = 0):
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

    Returns
    -------
    inside : (M, N) bool array
        Inside the ellipse and in front of the camera.
    d2 : (M, N) array
        Squared Mahalanobis distance (``inf`` behind the camera, and for pairs
        the cap's prefilter or an unusable candidate skipped).
    """
    s2 = np.asarray(sigma, dtype=float) ** 2
    R, t, X, uv, s2 = _f64(R), _f64(t), _f64(points_world), _f64(pixels), _f64(s2)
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
                          principal_point, chi2, max_model_px=None, min_near: int = 0):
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

    Returns
    -------
    inside : (M, N) bool array
    d2 : (M, N) array
        As :func:`ellipse_test`.
    """
    s2 = np.asarray(sigma, dtype=float) ** 2
    cap = -1.0 if max_model_px is None else float(max_model_px)
    d2 = _kernels.ellipse_analytic(_f64(R), _f64(t), _f64(X3), _f64(sigma3), _f64(points_world),
                                    _f64(pixels), _f64(s2), float(focal_px),
                                    float(principal_point[0]), float(principal_point[1]),
                                    float(chi2), cap, int(min_near))
    return d2 <= chi2, d2
