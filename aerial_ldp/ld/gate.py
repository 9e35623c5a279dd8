"""The navigation prior as a gate on RANSAC/LD's P3P candidates (beyond the paper).

With 4-5 good matches among twenty-odd wrong ones, the search of
:func:`aerial_ldp.ld.locate` can end on a consensus of wrong matches that
happens to be as large as the good one; the final fit then refuses that weak
pose because it disagrees with the navigation prior, and the frame has no
pose although its good points were there. ``locate`` then searches once more
with :func:`prior_gate`: a candidate whose pose is not consistent with the
prior is dropped before its consensus is tested, so the search looks for the
best consensus among the poses the navigation allows.

A candidate's distance from the prior is

``d^2 = e^T (Sigma_candidate + Sigma_prior)^-1 e``,  ``e = (C - C_prior, theta)``,

``theta`` the rotation vector of ``R R_prior^T`` (the left perturbation of
:mod:`aerial_ldp.solvers.resection`), ``Sigma_candidate`` the step (3)
covariance of the candidate (:func:`~aerial_ldp.ld.consensus.candidate_factor_analytic`,
from the expected errors of its three points) and ``Sigma_prior`` the
prior's, its heading/pitch/roll sigmas taken to ``theta`` through
:func:`~aerial_ldp.solvers.pose_uncertainty.hpr_jacobian`. The candidate is
kept when ``d^2`` is within the chi-square quantile (3 degrees of freedom for
a prior of the centre or of the attitude only, 6 for both). The candidate's
own covariance cannot be left out: with 1 px image errors a P3P pose from
three good points of a nadir frame from 1200 m is typically 20 m and often
100 m off, against a 5 m prior. Measured on the 5-of-25 problems of
docs/benchmarks.md (prior 5 m / 2 deg, 99.99 %): the prior's covariance
alone would drop half of the good candidates; with the candidate's, 2-3 %
of the all-good triples lose every candidate, and about one wrong candidate
in 100 000 is kept.
"""

from __future__ import annotations

from typing import Callable

import numpy as np
from scipy.spatial.transform import Rotation
from scipy.special import chdtri

from aerial_ldp.camera import Camera, Pose
from aerial_ldp.camera.attitude import rotation_from_heading_pitch_roll
from aerial_ldp.ld.consensus import candidate_factor_analytic
from aerial_ldp.solvers.pose_uncertainty import hpr_jacobian

__all__ = ["prior_gate"]

# An attitude prior whose normal matrix in theta is this ill-conditioned
# (heading and roll at pitch +-90 deg) gates the centre only.
_MAX_CONDITION = 1e12


def prior_gate(prior, probability: float,
               camera: Camera) -> Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
                                           np.ndarray]:
    """The gate ``keep(R, t, X3, sigma3) -> (M,) bool`` of a navigation prior.

    Parameters
    ----------
    prior : PosePrior
        Centre and/or heading, pitch, roll with their sigmas.
    probability : float in (0, 1)
        Chi-square quantile of the gate (``LDOptions.prior_gate``).
    camera : Camera

    Returns
    -------
    callable
        ``keep(R (M, 3, 3), t (M, 3), X3 (M, 3, 3), sigma3 (M, 3))``: which
        candidates (``cam_from_world``, each with its triple's control points
        and expected image errors in pixels) are consistent with the prior.
        A candidate without a finite step (3) covariance (a degenerate
        triple) is never kept: it could not be tested anyway.
    """
    dims: list[int] = []
    cov = np.zeros((6, 6))
    if prior.center is not None:
        dims += [0, 1, 2]
        cov[:3, :3] = np.diag(prior.center_sigma ** 2)
    R_prior = None
    if prior.hpr is not None:
        R_prior = rotation_from_heading_pitch_roll(prior.hpr)
        J = hpr_jacobian(Pose.from_trusted(R_prior, np.zeros(3)))
        info = J.T @ np.diag(prior.hpr_sigma ** -2.0) @ J
        if np.linalg.cond(info) < _MAX_CONDITION:
            dims += [3, 4, 5]
            cov[3:, 3:] = np.linalg.inv(info)
        else:
            R_prior = None
    if not dims:  # an attitude-only prior at gimbal lock constrains nothing here
        return lambda R, t, X3, sigma3: np.ones(len(R), bool)
    sel = np.array(dims)
    cov_prior = cov[np.ix_(sel, sel)]
    limit = float(chdtri(len(sel), 1.0 - probability))
    f, pp = camera.focal_px, camera.principal_point
    center = prior.center

    def keep(R, t, X3, sigma3):
        M = len(R)
        out = np.zeros(M, bool)
        if M == 0:
            return out
        L = candidate_factor_analytic(R, t, X3, sigma3, f, pp)
        finite = np.isfinite(L).all(axis=(1, 2))
        if not finite.any():
            return out
        R, t, L = R[finite], t[finite], L[finite][:, sel]
        e = np.empty((len(R), 6))
        if center is not None:
            e[:, :3] = -np.einsum("mji,mj->mi", R, t) - center
        if R_prior is not None:
            e[:, 3:] = Rotation.from_matrix(R @ R_prior.T).as_rotvec()
        e = e[:, sel]
        S = L @ L.transpose(0, 2, 1) + cov_prior
        d2 = np.einsum("mi,mi->m", e, np.linalg.solve(S, e[..., None])[..., 0])
        out[finite] = d2 <= limit
        return out

    return keep
