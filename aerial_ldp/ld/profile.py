"""The centre covariance of a weak pose widened to its profile-likelihood region.

With 4-5 correspondences the linearised covariance ``H^-1`` of a resection
is optimistic in its tail: along the tilt/translation ambiguity (a nadir
frame from a few thousand feet, points in a small part of the image) the
collinearity cost grows more slowly than its quadratic model, so the
likelihood region of the centre reaches further than the ellipsoid of
``H^-1``. :func:`profile_widen` measures that region along each principal
axis of the centre covariance: the profile cost ``min over the attitude of
S(R, C)`` with ``C`` moved along the axis, against ``S`` at the fit. Where
it reaches the chi-square quantile later than the quadratic model says, the
axis's variance (with the attitude's coupled part) is widened so that the
ellipsoid holds the profile region at that quantile; it is never narrowed
(a covariance is symmetric: the wider side of the axis governs).

The profile region (a likelihood-ratio region) is the better-calibrated one
in a nonlinear model: its coverage follows chi-square to second order, the
linearised (Wald) ellipsoid's to first order only. Where the model is
nearly linear, as on every frame with tens of members, the profile meets
the quantile where the quadratic does and nothing changes.

References
----------
Fischler & Bolles (1981), Sec. IV.E (standard deviations of the camera
parameters); Bates & Watts, *Nonlinear Regression Analysis and Its
Applications* (1988), Ch. 6 (profile t and likelihood regions against the
linear approximation).
"""

from __future__ import annotations

import math

import numpy as np
import cv2
from scipy.optimize import brentq

from aerial_ldp.camera import Pose, heading_pitch_roll
from aerial_ldp.solvers.pose_uncertainty import hpr_jacobian
from aerial_ldp.solvers.resection import projection_jacobian

__all__ = ["MAX_WIDEN", "PROFILE_QUANTILE", "prior_rows", "profile_cost", "profile_widen"]

# The ellipsoid is made to hold the profile region at chi-square 3 dof, 99.9 %:
# the level at which a wrong weak pose has to be owned by its own covariance.
PROFILE_QUANTILE = 16.266236196238129
# An axis is widened at most this much (std): beyond, the centre is not
# determined along it at all and the ellipsoid says so well enough.
MAX_WIDEN = 8.0
# A profile within this fraction of the quadratic model's cost is linear enough.
_LINEAR_TOL = 0.02


def prior_rows(R: np.ndarray, C: np.ndarray, prior) -> tuple[np.ndarray, np.ndarray]:
    """Weighted residuals (k,) and Jacobian (k, 6) of the prior's pseudo-observations.

    Centre: ``(C_prior - C) / sigma``, d/dC = I / sigma. Attitude: the
    wrapped ``(hpr_prior - hpr(R)) / sigma``, d/dtheta =
    :func:`~aerial_ldp.solvers.pose_uncertainty.hpr_jacobian` / sigma.
    """
    rows_r, rows_J = [], []
    if prior.center is not None:
        w = 1.0 / prior.center_sigma
        rows_r.append(w * (prior.center - C))
        rows_J.append(np.hstack([np.diag(w), np.zeros((3, 3))]))
    if prior.hpr is not None:
        w = 1.0 / prior.hpr_sigma
        pose = Pose.from_trusted(R, -R @ C)
        d = np.angle(np.exp(1j * (prior.hpr - heading_pitch_roll(pose))))
        rows_r.append(w * d)
        rows_J.append(np.hstack([np.zeros((3, 3)), w[:, None] * hpr_jacobian(pose)]))
    return np.concatenate(rows_r), np.vstack(rows_J)


def _attitude_rows(R, C, points_world, pixels, w, focal_px, pp, prior):
    """Weighted residuals and their Jacobian w.r.t. theta only (centre fixed)."""
    t = -R @ C
    uv, z, J = projection_jacobian(R, t, points_world, focal_px, pp)
    r = ((pixels - uv) * w[:, None]).reshape(-1)
    Jt = (J[:, :, 3:] * w[:, None, None]).reshape(-1, 3)
    if prior is not None:
        rp, Jp = prior_rows(R, C, prior)
        r, Jt = np.concatenate([r, rp]), np.vstack([Jt, Jp[:, 3:]])
    return r, Jt, bool(np.all(z > 0))


def profile_cost(points_world, pixels, sigma, camera, R0, C, prior=None, *,
                 iterations: int = 6, tol: float = 1e-10) -> tuple[float, np.ndarray]:
    """``min over the attitude of S(R, C)`` with the centre held at ``C``.

    Gauss-Newton on the rotation vector from ``R0``, until a step is below
    ``tol`` rad (from a start on the quadratic model's profile path, one or
    two steps where the cost is nearly quadratic).

    Parameters
    ----------
    points_world, pixels, sigma : (n, 3), (n, 2), (n,) arrays
        The consensus members.
    camera : Camera
    R0 : (3, 3) array
        Start of the attitude.
    C : (3,) array
        The centre, held fixed.
    prior : PosePrior, optional
        Its pseudo-observations join the cost (as in the final fit with it).

    Returns
    -------
    cost : float
        Weighted sum of squares at the best attitude (``inf`` if a point
        falls behind the camera).
    R : (3, 3) array
        That attitude.
    """
    f, pp = camera.focal_px, camera.principal_point
    w = 1.0 / np.asarray(sigma, dtype=float)
    R = np.asarray(R0, dtype=float)
    for _ in range(iterations):
        r, Jt, front = _attitude_rows(R, C, points_world, pixels, w, f, pp, prior)
        if not front:
            return math.inf, R
        try:
            delta = np.linalg.solve(Jt.T @ Jt, Jt.T @ r)
        except np.linalg.LinAlgError:
            return math.inf, R
        R = cv2.Rodrigues(delta)[0] @ R
        if float(delta @ delta) < tol * tol:
            break
    r, _, front = _attitude_rows(R, C, points_world, pixels, w, f, pp, prior)
    return (float(r @ r) if front else math.inf), R


def profile_widen(points_world, pixels, sigma, camera, R, C, cov, scale: float, prior=None,
                  *, quantile: float = PROFILE_QUANTILE) -> tuple[np.ndarray, np.ndarray]:
    """Widen ``cov`` so that its centre ellipsoid holds the profile-likelihood region.

    For each principal axis ``u`` (eigenvalue ``lam``) of the centre block,
    both ways: the distance ``a`` (in units of the ellipsoid's half-axis
    ``sqrt(lam * quantile)``) at which the profile cost rises by
    ``scale * quantile`` above the fit's (the quadratic model: at ``a = 1``).
    With ``g`` the larger of the two (at least 1, at most ``MAX_WIDEN``),
    ``cov + (g^2 - 1) lam w w^T`` with ``w = cov[:, :3] u / lam``: the
    variance of the centre along ``u`` times ``g^2``, the attitude's part
    that moves with it alike, the rest unchanged.

    Parameters
    ----------
    points_world, pixels, sigma : (n, 3), (n, 2), (n,) arrays
        The members of the fit.
    camera : Camera
    R, C : (3, 3), (3,) arrays
        The fitted pose (``cam_from_world`` rotation, centre).
    cov : (6, 6) array
        Its reported covariance: ``scale * H^-1``.
    scale : float
        The factor already applied to ``H^-1`` (the variance factor, or 1).
    prior : PosePrior, optional
        When the fit used it.
    quantile : float
        The chi-square (3 dof) quantile the ellipsoid has to hold.

    Returns
    -------
    cov : (6, 6) array
        Widened (``cov`` itself when no axis needs it).
    gains : (3,) array
        ``g`` per principal axis, ascending eigenvalue order.
    """
    cov = np.asarray(cov, dtype=float)
    lam, U = np.linalg.eigh(cov[:3, :3])
    base, R = profile_cost(points_world, pixels, sigma, camera, R, C, prior)
    if not math.isfinite(base) or np.any(lam <= 0):
        return cov, np.ones(3)
    gains = np.ones(3)
    for i in range(3):
        u, half = U[:, i], math.sqrt(lam[i] * quantile)
        w = cov[:, :3] @ u / lam[i]
        for sign in (1.0, -1.0):
            def rise(a, sign=sign, u=u, w=w, half=half, iterations=6):
                # start the attitude on the quadratic model's profile path
                R0 = cv2.Rodrigues(sign * a * half * w[3:])[0] @ R
                c, _ = profile_cost(points_world, pixels, sigma, camera, R0,
                                    C + sign * a * half * u, prior, iterations=iterations)
                return min((c - base) / scale - quantile, 1e12)  # inf: behind the camera

            # screen: one Gauss-Newton step from the path's start reaches the
            # minimum where the cost is nearly quadratic (an upper bound elsewhere)
            if rise(1.0, iterations=1) >= -_LINEAR_TOL * quantile:
                continue
            lo, hi = 1.0, 2.0
            while hi < MAX_WIDEN and rise(hi) < 0:
                lo, hi = hi, min(2.0 * hi, MAX_WIDEN)
            a = MAX_WIDEN if rise(hi) < 0 else brentq(rise, lo, hi, xtol=1e-3)
            gains[i] = max(gains[i], a)
    if np.all(gains == 1.0):
        return cov, gains
    W = cov[:, :3] @ U / lam  # columns w_i
    out = cov + (W * ((gains ** 2 - 1.0) * lam)) @ W.T
    return 0.5 * (out + out.T), gains
