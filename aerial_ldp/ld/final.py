"""RANSAC/LD after the search: the answer :func:`aerial_ldp.ld.locate` returns.

Beyond the paper, :func:`final_fit` (``final_fit="settle"``
and ``covariance_scale="variance_factor"`` of the default preset) makes the
answer independent of the seed and its error bars hold when the matches'
errors are not what they claim:

* :func:`settle_consensus`: least squares, extension and refit iterated to a
  fixed point with every expected error widened by the robust scale ``k`` of
  the consensus residuals (the median of ``|r_i / sigma_i|^2`` against that of
  chi-square with 2 dof, corrected for the redundancy; 1 <= k <= 3, and 1
  with fewer than 8 members): a good match whose true error is twice its
  claim is inside the widened ellipse whatever candidate the search ended on,
  so the final set (and pose) is the same for every seed;
* the navigation prior (:class:`~aerial_ldp.ld.inputs.PosePrior`) as
  weighted pseudo-observations of the centre and of heading, pitch, roll
  (:func:`fit_with_prior`), used when the image-only centre agrees with it
  (chi-square, 3 dof, 99.9 %) and the frame needs it (weak, or an image-only
  std of at least ``prior_min_std_ratio`` of the prior's sigma:
  :func:`prior_std_ratio`);
* the covariance ``H^-1`` scaled by the matches' variance factor ``sigma0^2 =
  sum(r^2 / sigma^2) / (2n - 6)`` of the final fit (:func:`covariance_scale_of`);
  with the prior, the matches' sigmas are scaled before it is fused, the
  prior's sigmas never;
* a weak consensus (4-5 members): its rival sets one member swapped
  (:mod:`aerial_ldp.ld.rivals`; the best-fitting one is kept, the others
  widen its covariance) and its centre covariance widened to the
  profile-likelihood region (:mod:`aerial_ldp.ld.profile`).

References
----------
Fischler & Bolles (1981), Sec. IV.A steps (5)-(6) (least-squares space
resection on the consensus, its extension; fewer than six members: fail),
Sec. IV.E (standard deviations of the camera parameters); Wolf, *Elements of
Photogrammetry* (1974): the a-posteriori variance factor.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation
from scipy.special import gammainc

from aerial_ldp.ld import _kernels
from aerial_ldp.ld.profile import prior_rows, profile_widen
from aerial_ldp.ld.refine import LsqFit, fit_collinearity, fitted_pose
from aerial_ldp.ld.rivals import Rival, swap_rivals, weigh_rivals
from aerial_ldp.ld.search import image_strata
from aerial_ldp.camera import Pose
from aerial_ldp.solvers.pose_uncertainty import hpr_jacobian
from aerial_ldp.solvers.resection import projection_jacobian

__all__ = ["FinalFit", "Refused", "covariance_scale_of", "final_fit", "fit_with_prior",
           "prior_std_ratio", "robust_scale", "settle_consensus", "WEAK_BELOW"]


# ----------------------------------------------------------------------------- final fit

# Below this many members a pose is weak: few checks against a wrong consensus.
WEAK_BELOW = 6
# Median of chi-square with 2 dof (2 ln 2): the robust scale of 2-D residuals.
_MEDIAN_CHI2_2 = 2.0 * math.log(2.0)
# The robust scale widens the claimed errors at most this much (a match 3x
# worse than it claims is a gross error) ...
MAX_SIGMA_SCALE = 3.0
# ... and is estimated from at least this many members (else it stays 1).
MIN_SCALE_MEMBERS = 8
# A variance factor below 1 is used only when significantly so: chi-square
# lower-tail test at 0.5 % on 2n - 6 dof (the claims are then pessimistic, as
# on real NCC matches).
VARIANCE_FACTOR_ALPHA = 0.005
# ... and only when the members occupy at least this many cells of a 4 x 4 grid over
# the frame: an error common to a cluster of members (a local offset of the reference or
# of its DEM under them) moves them together, and the pose absorbs it (k clusters leave
# 2k - 6 redundant observations against such errors), so a few clusters' small
# residuals are no evidence of pessimistic claims
SHRINK_MIN_CELLS = 6
# The prior is used when the image-only centre agrees with it: chi-square, 3 dof, 99.9 %.
PRIOR_GATE_CHI2 = 16.266236196238129


class Refused(str):
    """A reason for no pose that a search within the navigation prior may overcome.

    The consensus fell below the least size, or a weak pose disagrees with
    the prior: either way the search may have ended on a wrong consensus
    (``LDOptions.prior_gate``). A plain ``str`` otherwise.
    """


def robust_scale(res_u: np.ndarray, res_v: np.ndarray, sigma: np.ndarray) -> float:
    """Factor ``k`` (1 <= k <= 3) by which the members' residuals exceed their claims.

    ``k^2 = median(|r_i|^2 / sigma_i^2) / (2 ln 2) * 2n / (2n - 6)``: the
    median of chi-square with 2 dof is ``2 ln 2``, and the fit's residuals
    are smaller than the errors by the redundancy ``(2n - 6) / 2n``. The
    median, unlike ``sigma0``, is not moved by a few members at the edge of
    their ellipse. 1 with fewer than ``MIN_SCALE_MEMBERS`` members.

    Parameters
    ----------
    res_u, res_v : (n,) arrays
        Residuals of the consensus members, pixels.
    sigma : (n,) array
        Their expected errors, pixels.
    """
    n = len(sigma)
    if n < MIN_SCALE_MEMBERS:
        return 1.0
    q = (res_u * res_u + res_v * res_v) / (sigma * sigma)
    h = n // 2
    part = np.partition(q, h)  # the median without np.median's overhead (~0.05 ms)
    med = part[h] if n % 2 else 0.5 * (part[h] + part[:h].max())
    k2 = float(med) / _MEDIAN_CHI2_2 * (2 * n) / (2 * n - 6)
    return min(MAX_SIGMA_SCALE, max(1.0, math.sqrt(k2)))


def settle_consensus(points_world, pixels, sigma, camera, fit: LsqFit, cov: np.ndarray,
                     mask: np.ndarray, chi2: float, max_rounds: int, min_members: int,
                     point_cov: np.ndarray | None = None):
    """Least squares, extension with widened errors, refit: to a fixed point.

    Parameters
    ----------
    points_world, pixels, sigma : (N, 3), (N, 2), (N,) arrays
    camera : Camera
    fit : LsqFit
        The least-squares fit on ``mask`` the search ended with ...
    cov : (6, 6) array
        ... and its ``H^-1``.
    mask : (N,) bool array
    chi2 : float
        Ellipse size of the extension test.
    max_rounds, min_members : int
    point_cov : (N, 2, 2) array, optional
        Each point's own image covariance for the test, px^2 (a landmark's
        height error moves its image along one line); default
        ``sigma^2 I``. The fits weigh by ``sigma`` either way.

    Returns
    -------
    fit : LsqFit or None
        The fit on the final set (None: below ``min_members`` or no convergence).
    cov : (6, 6) array or None
        Its ``H^-1`` (a priori).
    mask : (N,) bool array
        The final set: the members of its own widened extension test, unless
        the rounds ran out or cycled (then the last set).
    history : list of int
        The set size after each round that changed it.
    k : float
        The robust scale of the last round (:func:`robust_scale`).
    """
    f, pp = camera.focal_px, camera.principal_point
    X = np.ascontiguousarray(points_world, dtype=float)
    uv = np.ascontiguousarray(pixels, dtype=float)
    if point_cov is None:
        base = _kernels.isotropic_base(np.ascontiguousarray(sigma, dtype=float))
    else:
        base = np.ascontiguousarray(np.asarray(point_cov, float).reshape(-1, 4)[:, [0, 1, 3]])
    seen = {mask.tobytes()}
    history: list[int] = []
    k = 1.0
    for _ in range(max(1, max_rounds)):
        # k: whether the claims the weights use hold; with ``point_cov`` the test's own
        # errors widen by it too
        k = robust_scale(fit.res_u, fit.res_v, sigma[mask])
        # the pose's covariance and each point's own error widen together
        q = _kernels.extension_d2(fit.R, fit.C, cov * (k * k), X, uv, base * (k * k), float(f),
                                  float(pp[0]), float(pp[1]))
        inside = q <= chi2
        key = inside.tobytes()
        if key in seen:  # the fixed point (or a cycle: stop at the current set)
            break
        seen.add(key)
        mask = inside
        history.append(int(np.count_nonzero(mask)))
        if history[-1] < min_members:
            return None, None, mask, history, k
        fit = fit_collinearity(pixels[mask], points_world[mask], sigma[mask], f, pp, fit.R, fit.C)
        try:
            cov = np.linalg.inv(fit.H)
        except np.linalg.LinAlgError:
            return None, None, mask, history, k
        if not fit.converged or not np.all(np.isfinite(cov)):
            return None, None, mask, history, k
    return fit, cov, mask, history, k


def fit_with_prior(points_world, pixels, sigma, camera, R, C, prior, *,
                   max_iterations: int = 20, xtol: float = 1e-10):
    """Gauss-Newton on the collinearity equations plus the prior's pseudo-observations.

    Parameters
    ----------
    points_world, pixels, sigma : (n, 3), (n, 2), (n,) arrays
        The consensus members.
    camera : Camera
    R, C : (3, 3), (3,) arrays
        Start (the image-only fit: a few iterations suffice).
    prior : PosePrior

    Returns
    -------
    R, C, H, cost, n_obs
        The pose, the (6, 6) normal matrix of both kinds of observation, the
        weighted cost and the number of observations (2n + 3 or 6).
    """
    f, pp = camera.focal_px, camera.principal_point
    w = 1.0 / sigma
    for it in range(max_iterations + 1):
        uv, _, J = projection_jacobian(R, -R @ C, points_world, f, pp)
        r = ((pixels - uv) * w[:, None]).reshape(-1)
        Jw = (J * w[:, None, None]).reshape(-1, 6)
        rp, Jp = prior_rows(R, C, prior)
        H = Jw.T @ Jw + Jp.T @ Jp
        cost = float(r @ r + rp @ rp)
        if it == max_iterations:
            break
        delta = np.linalg.solve(H, Jw.T @ r + Jp.T @ rp)
        C = C + delta[:3]
        R = Rotation.from_rotvec(delta[3:]).as_matrix() @ R
        norm_c = math.sqrt(float(C @ C))
        step = math.sqrt(float(delta[:3] @ delta[:3])) + math.sqrt(float(delta[3:] @ delta[3:])) \
            * (1.0 + norm_c)
        if step < xtol * (1.0 + norm_c):
            max_iterations = it + 1  # one more pass: H and the cost at the final pose
    return R, C, H, cost, 2 * len(points_world) + len(rp)


def prior_std_ratio(R: np.ndarray, C: np.ndarray, cov: np.ndarray, prior) -> float:
    """Largest image-only std / prior sigma over the axes the prior constrains.

    Centre X, Y, Z from ``cov[:3, :3]``; heading, pitch, roll through
    :func:`~aerial_ldp.solvers.pose_uncertainty.hpr_jacobian`. Fusing a prior
    of sigma ``s_p`` into an estimate of std ``s`` shrinks the std by the
    factor ``1 / sqrt(1 + (s / s_p)^2)``: below a ratio of 0.3 that is
    less than 5 %, while a biased prior (lever arm, datum, timing) would
    still pull the pose by ``s^2 / (s^2 + s_p^2)`` of its bias.
    """
    ratios = []
    if prior.center is not None:
        ratios.append(np.sqrt(np.maximum(np.diag(cov)[:3], 0.0)) / prior.center_sigma)
    if prior.hpr is not None:
        J = hpr_jacobian(Pose.from_trusted(R, -R @ C))
        var = np.einsum("ij,jk,ik->i", J, cov[3:, 3:], J)
        ratios.append(np.sqrt(np.maximum(var, 0.0)) / prior.hpr_sigma)
    return float(np.max(np.concatenate(ratios)))


def covariance_scale_of(sigma0_sq: float, dof: int, mode: str, sigma_given: bool,
                        weak: bool, cells: int | None = None) -> tuple[float, str]:
    """``(scale, source)``: what multiplies ``H^-1`` and what it is called.

    ``"variance_factor"``: ``sigma0^2`` when it is above 1; when it is below
    1 only if significantly so (``P(chi2_dof <= dof sigma0^2) < 0.5 %``), the
    frame is not weak (with 4-8 redundant observations ``sigma0^2`` says
    little) and its members spread over at least ``SHRINK_MIN_CELLS`` cells
    of a 4 x 4 grid over the frame (``cells``; None: not tested); else 1.
    ``"auto"``: 1 with ``sigma`` given, ``sigma0^2`` without. Sources:
    ``"apriori"``, ``"aposteriori"``, ``"variance_factor"``.
    """
    if not math.isfinite(sigma0_sq) or dof <= 0:
        return 1.0, "apriori"
    if mode == "aposteriori" or (mode == "auto" and not sigma_given):
        return sigma0_sq, "aposteriori"
    if mode in ("apriori", "auto"):
        return 1.0, "apriori"
    if sigma0_sq > 1.0:
        return sigma0_sq, "variance_factor"
    spread = cells is None or cells >= SHRINK_MIN_CELLS
    if not weak and spread and gammainc(dof / 2.0, dof * sigma0_sq / 2.0) < VARIANCE_FACTOR_ALPHA:
        return sigma0_sq, "variance_factor"
    return 1.0, "apriori"


@dataclass
class FinalFit:
    """Outcome of :func:`final_fit` (fields as in :class:`aerial_ldp.ld.LDResult`)."""

    pose: Pose
    covariance: np.ndarray
    mask: np.ndarray
    history: list = field(default_factory=list)
    variance_factor: float = math.nan
    covariance_source: str = "apriori"
    sigma_scale: float = 1.0
    prior_used: bool = False
    prior_d2: float = math.nan
    profile_gain: float = 1.0
    rival_sets: int = 0
    rival_probability: float = 0.0


def final_fit(points_world, pixels, sigma, camera, first: tuple, mask: np.ndarray, chi2: float,
              *, max_rounds: int, min_members: int, settle: bool, covariance_scale: str,
              sigma_given: bool, prior=None,
              prior_min_std_ratio: float = 0.3,
              point_cov: np.ndarray | None = None) -> tuple[FinalFit | str, list]:
    """The answer of :func:`aerial_ldp.ld.locate` after the search (module docstring).

    Parameters
    ----------
    points_world, pixels, sigma : (N, 3), (N, 2), (N,) arrays
    camera : Camera
    first : (LsqFit, (6, 6) array)
        The search's fit on ``mask`` and its ``H^-1`` (:func:`refine_lean`).
    mask : (N,) bool array
    chi2 : float
        Ellipse size of the extension test.
    max_rounds, min_members : int
    settle : bool
        Iterate to the fixed point (:func:`settle_consensus`) or keep ``mask``.
    covariance_scale : str
        :func:`covariance_scale_of`'s ``mode``.
    sigma_given : bool
    prior : PosePrior, optional
    prior_min_std_ratio : float
        The prior enters a frame that is not weak only if the image-only
        std of some prior axis is at least this fraction of the prior's
        sigma there (:func:`prior_std_ratio`; ``LDOptions.prior_min_std_ratio``).
    point_cov : (N, 2, 2) array, optional
        The points' image covariances for the consensus test
        (:func:`settle_consensus`).

    Returns
    -------
    (FinalFit or str, history)
        A reason string instead of the fit when there is no pose (a
        :class:`Refused` when another search could find one).
    """
    history: list[int] = []
    k = 1.0
    fit, cov = first
    if settle:
        fit, cov, mask, history, k = settle_consensus(points_world, pixels, sigma, camera, fit,
                                                      cov, mask, chi2, max_rounds, min_members,
                                                      point_cov)
        if fit is None:
            return Refused(f"the final least-squares fit left {int(mask.sum())} consensus "
                           f"members (fewer than {min_members}) or failed to converge"), history
    if not np.all(np.isfinite(cov)):
        return "singular normal matrix (degenerate geometry)", history
    R, C, cost = fit.R, fit.C, fit.cost
    n = int(np.count_nonzero(mask))
    weak = n < WEAK_BELOW
    n_rivals, rival_p, spread = 0, 0.0, None
    if weak:
        # one gross error can stand in for a good member: weigh the sets that fit as well
        rivals = swap_rivals(points_world, pixels, sigma, camera, fit, mask, chi2)
        if rivals:
            extra = None if prior is None else (
                lambda R_, C_: float(np.sum(prior_rows(R_, C_, prior)[0] ** 2)))
            best, spread, rival_p = weigh_rivals(Rival(mask, fit, cov), rivals, extra)
            fit, cov, mask, n_rivals = best.fit, best.cov, best.mask, len(rivals)
            R, C, cost = fit.R, fit.C, fit.cost
    # the variance factor is the matches': their residuals on their own redundancy
    # (2n - 6). The prior's pseudo-observations are the navigation's claims, which no
    # image residual can shrink; counted in, they made a few matches that agree
    # closely (e.g. two tight clusters) look like evidence of pessimistic claims and
    # shrank the prior's sigmas with the matches'.
    dof = 2 * n - 6
    s0sq = cost / dof if dof > 0 else math.nan
    cells = len(np.unique(image_strata(pixels[mask], camera, 4)))
    scale, source = covariance_scale_of(s0sq, dof, covariance_scale, sigma_given, weak, cells)
    prior_used, prior_d2 = False, math.nan
    if prior is not None:
        prior_d2 = 0.0
        if prior.center is not None:
            e = C - prior.center
            prior_d2 = float(e @ np.linalg.solve(scale * cov[:3, :3]
                                                 + np.diag(prior.center_sigma ** 2), e))
        needed = weak or prior_std_ratio(R, C, scale * cov, prior) >= prior_min_std_ratio
        if prior_d2 <= PRIOR_GATE_CHI2 and needed:
            # the matches' sigmas scaled by their variance factor, the prior's as given
            s_img = sigma[mask] * math.sqrt(scale)
            R, C, H, _, _ = fit_with_prior(points_world[mask], pixels[mask], s_img, camera,
                                           R, C, prior)
            cov = np.linalg.inv(H)
            prior_used = True
        elif weak:
            return Refused(f"the weak pose ({n} members) disagrees with the navigation prior "
                           f"(centre d^2 = {prior_d2:.1f} > {PRIOR_GATE_CHI2:.1f})"), history
    if not prior_used:
        cov = cov * scale
    widen = 1.0
    if weak:
        # 2-4 redundant observations: the quadratic model of the cost may not hold
        # out to the ellipsoid's edge (module docstring of aerial_ldp.ld.profile)
        s_w = sigma[mask] * math.sqrt(scale) if prior_used else sigma[mask]
        cov, gains = profile_widen(points_world[mask], pixels[mask], s_w, camera, R, C,
                                   cov, 1.0 if prior_used else scale,
                                   prior if prior_used else None)
        widen = float(gains.max())
    if spread is not None:
        cov = cov + spread
    return FinalFit(fitted_pose(R, C), cov, mask, history, s0sq, source, k,
                    prior_used, prior_d2, widen, n_rivals, rival_p), history
