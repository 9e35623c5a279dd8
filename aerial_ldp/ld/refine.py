"""RANSAC/LD step (5): least squares on the consensus, the extension test, refit until stable.

The local optimisation of the search fits the collinearity equations to a
consensus and re-tests every control point with the fitted pose's
covariance, once or twice per new best candidate. The fit is the
Levenberg-Marquardt kernel of :mod:`aerial_ldp.solvers.resection`
(:func:`~aerial_ldp.solvers.kernels.lm_fit`, compiled with numba: same
parameters ``(X, Y, Z, theta)``, damping schedule and step criterion), without
building a :class:`~aerial_ldp.camera.Pose` per step or validating inputs:
at the sizes of the LDP (tens to a thousand points) per-call overhead, not
arithmetic, is what the search pays for. The extension test is compiled too
(:mod:`aerial_ldp.ld._kernels`); the numpy references of both are in
``tests/ld/_reference.py``.

After the search, :func:`final_fit` (beyond the paper; ``final_fit="settle"``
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
* the covariance ``H^-1`` scaled by the variance factor ``sigma0^2 =
  sum(r^2 / sigma^2) / (n_obs - 6)`` of the final fit
  (:func:`covariance_scale_of`).

References
----------
Fischler & Bolles (1981), Sec. IV.A step (5) (least-squares space resection
on the consensus, then extension of the consensus with the refined model),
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
from aerial_ldp.camera import Pose
from aerial_ldp.solvers.kernels import lm_fit, lm_outcome
from aerial_ldp.solvers.pose_uncertainty import hpr_jacobian
from aerial_ldp.solvers.resection import ResectionResult, projection_jacobian

__all__ = ["FinalFit", "LsqFit", "as_resection_result", "covariance_scale_of", "extension_chi2",
           "extension_inside", "final_fit", "fit_and_extend", "fit_collinearity",
           "fit_with_prior", "lean_result", "prior_std_ratio", "refine_consensus", "refine_lean",
           "robust_scale", "settle_consensus", "WEAK_BELOW"]


class LsqFit:
    """A least-squares fit: ``R`` (3, 3), ``C`` (3,), normal matrix ``H`` (6, 6),
    weighted cost, convergence flag, iterations, message, number of points."""

    __slots__ = (
        "C",
        "H",
        "R",
        "converged",
        "cost",
        "iterations",
        "message",
        "n",
        "res_u",
        "res_v",
    )

    def __init__(self, R, C, H, cost, converged, iterations, message, n, res_u, res_v):
        self.R, self.C, self.H, self.cost = R, C, H, cost
        self.converged, self.iterations, self.message, self.n = converged, iterations, message, n
        self.res_u, self.res_v = res_u, res_v

    @property
    def t(self) -> np.ndarray:
        return -self.R @ self.C


def fit_collinearity(pixels, points_world, sigma, focal_px, principal_point, R0, C0, *,
                     max_iterations: int = 50, xtol: float = 1e-8,
                     lambda0: float = 1e-3) -> LsqFit:
    """Levenberg-Marquardt on the collinearity equations from ``(R0, C0)``.

    An :class:`LsqFit` from the arguments of
    :func:`aerial_ldp.solvers.kernels.lm_fit` (``pixels`` first), with the
    iteration and damping schedule of :func:`aerial_ldp.solvers.resection.resection`.
    """
    R, C, H, cost, converged, it, message, res = lm_fit(
        points_world, pixels, sigma, focal_px, principal_point, R0, C0,
        max_iterations=max_iterations, xtol=xtol, lambda0=lambda0)
    return LsqFit(R, C, H, cost, converged, it, message, len(res), res[:, 0], res[:, 1])


def extension_inside(fit: LsqFit, points_world, pixels, sigma, focal_px, principal_point,
                     chi2: float):
    """Step (4)'s ellipse test with the least-squares covariance (a priori, ``H^-1``).

    Returns ``(inside (N,) bool, covariance (6, 6))``; points behind the camera
    are never inside; a singular normal matrix gives no member and an
    ``inf`` covariance.
    """
    N = len(points_world)
    try:
        cov = np.linalg.inv(fit.H)
    except np.linalg.LinAlgError:
        return np.zeros(N, bool), np.full((6, 6), np.inf)
    if not np.all(np.isfinite(cov)):
        return np.zeros(N, bool), cov
    q = _kernels.extension_d2(fit.R, fit.C, cov, np.ascontiguousarray(points_world, dtype=float),
                              np.ascontiguousarray(pixels, dtype=float),
                              np.ascontiguousarray(sigma, dtype=float), float(focal_px),
                              float(principal_point[0]), float(principal_point[1]))
    return q <= chi2, cov


def _fitted_pose(R: np.ndarray, C: np.ndarray) -> Pose:
    """The :class:`Pose` of a fit, without :meth:`Pose.__post_init__`'s checks.

    ``R`` leaves the kernel orthonormalised by SVD and ``R, C`` are finite
    whenever the fit converged (the only fits the search keeps), so the
    checks (``allclose``, ``det``, three array validations: ~0.1 ms, a tenth
    of a ``locate`` at N = 25) could only pass; a non-finite fit still goes
    through them.
    """
    t = -R @ C
    if not (np.isfinite(R).all() and np.isfinite(t).all()):
        return Pose.from_center(R, C)
    return Pose.from_trusted(R, t)


def fit_and_extend(points_world, pixels, sigma, mask, focal_px, principal_point, R0, C0,
                   chi2: float, *, xtol: float = 1e-8, max_iterations: int = 50,
                   lambda0: float = 1e-3):
    """:func:`fit_collinearity` on the points in ``mask``, then
    :func:`extension_inside` on all of them: one round of the search's step (5).

    Parameters
    ----------
    points_world : (N, 3) array
    pixels : (N, 2) array
    sigma : (N,) array
    mask : (N,) bool array
        The consensus to fit.
    focal_px, principal_point, R0, C0, xtol, max_iterations, lambda0
        As :func:`fit_collinearity`.
    chi2 : float
        Ellipse size of the extension test.

    Returns
    -------
    fit : LsqFit
    inside : (N,) bool array
    cov : (6, 6) array
        ``H^-1`` (``inf`` for a singular normal matrix: then nobody is inside).
    """
    # One compiled call (:func:`aerial_ldp.ld._kernels.lo_round`).
    R, C, H, cost, code, it, ru, rv, cov, inside = _kernels.lo_round(
        np.ascontiguousarray(points_world, dtype=float), np.ascontiguousarray(pixels, dtype=float),
        np.ascontiguousarray(sigma, dtype=float), np.ascontiguousarray(mask, dtype=bool),
        float(focal_px), float(principal_point[0]), float(principal_point[1]),
        np.ascontiguousarray(R0, dtype=float), np.ascontiguousarray(C0, dtype=float),
        int(max_iterations), float(xtol), float(lambda0), float(chi2))
    converged, message = lm_outcome(code, max_iterations)
    fit = LsqFit(R, C, H, float(cost), converged, int(it), message, len(ru), ru, rv)
    return fit, inside, cov


def as_resection_result(fit: LsqFit, cov: np.ndarray | None = None, *,
                        aposteriori: bool = False) -> ResectionResult:
    """The fit as :class:`~aerial_ldp.solvers.resection.ResectionResult`.

    The covariance is a priori (``H^-1``, or ``cov`` when given) or, with
    ``aposteriori`` and a defined ``sigma0``, scaled by ``sigma0^2``.
    """
    if cov is None:
        try:
            cov = np.linalg.inv(fit.H)
        except np.linalg.LinAlgError:
            cov = np.full((6, 6), np.inf)
    converged, message = fit.converged, fit.message
    if not np.all(np.isfinite(cov)):
        converged, message = False, "singular normal matrix (degenerate geometry)"
    dof = 2 * fit.n - 6
    sigma0 = math.sqrt(fit.cost / dof) if dof > 0 else math.nan
    scale = "apriori"
    if aposteriori and math.isfinite(sigma0):
        cov, scale = cov * sigma0**2, "aposteriori"
    residuals = np.column_stack([fit.res_u, fit.res_v])
    rms = math.sqrt(float(np.mean(fit.res_u**2 + fit.res_v**2)))
    return ResectionResult(pose=_fitted_pose(fit.R, fit.C), covariance=cov,
                           residuals=residuals, rms=rms, sigma0=sigma0, converged=converged,
                           iterations=fit.iterations, covariance_scale=scale, message=message,
                           normal_matrix=fit.H)


# Least-squares convergence inside the search: steps below 1e-6 of the range
# (about a millimetre at 1.2 km) change nothing the ellipse test can see and
# save one Levenberg-Marquardt iteration per fit.
_LSQ_XTOL = 1e-6


def refine_consensus(points_world, pixels, sigma, camera, pose0, mask0: np.ndarray,
                     chi2: float, max_rounds: int, covariance_scale: str, sigma_given: bool,
                     min_members: int = 6):
    """Step (5) and the second fit of Sec. IV.D: least squares, extend, refit until stable.

    ``pose0`` is a :class:`~aerial_ldp.camera.Pose` or a ``(R, t)`` pair
    (the search passes its candidates unwrapped: a Pose validates itself).
    Returns ``(result, mask, history)``: the last :class:`ResectionResult`, the
    consensus it was fitted on, and the consensus size after each fit. The
    extension test is the step (4) ellipse with the least-squares covariance
    (a-priori, i.e. in units of the expected errors) in place of the
    candidate's; points behind the camera never join. ``None`` as result when
    the consensus falls below ``min_members`` (the paper: 6) or the fit fails.
    """
    lean, mask, history = refine_lean(points_world, pixels, sigma, camera, pose0, mask0, chi2,
                                      max_rounds, min_members)
    return lean_result(lean, covariance_scale, sigma_given), mask, history


def refine_lean(points_world, pixels, sigma, camera, pose0, mask0, chi2, max_rounds,
                min_members: int = 6):
    """:func:`refine_consensus` up to the fit: ``((fit, cov) or None, mask, history)``.

    The search runs this on every new best and builds a
    :class:`ResectionResult` only for the one it keeps (:func:`lean_result`).
    """
    mask = mask0.copy()
    seen = {mask.tobytes()}
    history: list[int] = []
    f, pp = camera.focal_px, camera.principal_point
    if isinstance(pose0, Pose):
        R, C = pose0.R, pose0.center
    else:
        R = np.asarray(pose0[0], dtype=float)
        C = -R.T @ np.asarray(pose0[1], dtype=float)
    fit = cov = None
    fitted = None
    for _ in range(max(1, max_rounds)):
        if np.count_nonzero(mask) < min_members:
            return None, mask, history
        fit, new, cov = fit_and_extend(points_world, pixels, sigma, mask, f, pp, R, C, chi2,
                                       xtol=_LSQ_XTOL)
        fitted, R, C = mask, fit.R, fit.C
        if not np.isfinite(cov).all():
            return None, mask, history
        history.append(int(np.count_nonzero(new)))
        key = new.tobytes()
        if key == mask.tobytes():  # same shape and dtype: equal bytes = equal masks
            break
        if key in seen:  # a cycle between two sets: stop at the current one
            break
        seen.add(key)
        mask = new
    if np.count_nonzero(mask) < min_members:
        return None, mask, history
    if fitted is not mask:  # max_rounds ended on an extension: fit the final set
        fit = fit_collinearity(pixels[mask], points_world[mask], sigma[mask], f, pp, R, C,
                               xtol=_LSQ_XTOL)
        try:
            cov = np.linalg.inv(fit.H)
        except np.linalg.LinAlgError:
            return None, mask, history
    if not fit.converged or not np.isfinite(cov).all():
        return None, mask, history
    return (fit, cov), mask, history


def lean_result(lean, covariance_scale: str, sigma_given: bool) -> ResectionResult | None:
    """The :class:`ResectionResult` of a :func:`refine_lean` outcome, covariance scaled."""
    if lean is None:
        return None
    # The reported covariance: a priori (the given sigmas) or scaled by sigma0^2.
    # ("variance_factor" is decided by final_fit after the search.)
    scale = covariance_scale
    if scale in ("auto", "variance_factor"):
        scale = "apriori" if sigma_given else "aposteriori"
    return as_resection_result(*lean, aposteriori=scale == "aposteriori")


def extension_chi2(opts, chi2: float) -> float:
    """Ellipse size of the least-squares extension test (``extension_confidence``, else G)."""
    if opts.extension_confidence is None:
        return chi2
    return float(-2.0 * math.log1p(-opts.extension_confidence))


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
# test, 1 % two-sided (the claims are then pessimistic, as on real NCC matches).
VARIANCE_FACTOR_ALPHA = 0.005
# The prior is used when the image-only centre agrees with it: chi-square, 3 dof, 99.9 %.
PRIOR_GATE_CHI2 = 16.266236196238129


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
                     mask: np.ndarray, chi2: float, max_rounds: int, min_members: int):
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
    seen = {mask.tobytes()}
    history: list[int] = []
    k = 1.0
    for _ in range(max(1, max_rounds)):
        k = robust_scale(fit.res_u, fit.res_v, sigma[mask])
        # the pose's covariance and each point's own error widen together
        q = _kernels.extension_d2(fit.R, fit.C, cov * (k * k), X, uv,
                                  np.ascontiguousarray(sigma * k, dtype=float), float(f),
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
                        weak: bool) -> tuple[float, str]:
    """``(scale, source)``: what multiplies ``H^-1`` and what it is called.

    ``"variance_factor"``: ``sigma0^2`` when it is above 1; when it is below
    1 only if significantly so (``P(chi2_dof <= dof sigma0^2) < 0.5 %``) and
    the frame is not weak (with 4-8 redundant observations ``sigma0^2`` says
    little); else 1. ``"auto"``: 1 with ``sigma`` given, ``sigma0^2``
    without. Sources: ``"apriori"``, ``"aposteriori"``, ``"variance_factor"``.
    """
    if not math.isfinite(sigma0_sq) or dof <= 0:
        return 1.0, "apriori"
    if mode == "aposteriori" or (mode == "auto" and not sigma_given):
        return sigma0_sq, "aposteriori"
    if mode in ("apriori", "auto"):
        return 1.0, "apriori"
    if sigma0_sq > 1.0:
        return sigma0_sq, "variance_factor"
    if not weak and gammainc(dof / 2.0, dof * sigma0_sq / 2.0) < VARIANCE_FACTOR_ALPHA:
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


def final_fit(points_world, pixels, sigma, camera, first: tuple, mask: np.ndarray, chi2: float,
              *, max_rounds: int, min_members: int, settle: bool, covariance_scale: str,
              sigma_given: bool, prior=None,
              prior_min_std_ratio: float = 0.3) -> tuple[FinalFit | str, list]:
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

    Returns
    -------
    (FinalFit or str, history)
        A reason string instead of the fit when there is no pose.
    """
    history: list[int] = []
    k = 1.0
    fit, cov = first
    if settle:
        fit, cov, mask, history, k = settle_consensus(points_world, pixels, sigma, camera, fit,
                                                      cov, mask, chi2, max_rounds, min_members)
        if fit is None:
            return (f"the final least-squares fit left {int(mask.sum())} consensus members "
                    f"(fewer than {min_members}) or failed to converge"), history
    if not np.all(np.isfinite(cov)):
        return "singular normal matrix (degenerate geometry)", history
    R, C, cost = fit.R, fit.C, fit.cost
    n = int(np.count_nonzero(mask))
    weak = n < WEAK_BELOW
    n_obs = 2 * n
    prior_used, prior_d2 = False, math.nan
    if prior is not None:
        dof = n_obs - 6
        scale, _ = covariance_scale_of(cost / dof if dof > 0 else math.nan, dof,
                                       covariance_scale, sigma_given, weak)
        prior_d2 = 0.0
        if prior.center is not None:
            e = C - prior.center
            prior_d2 = float(e @ np.linalg.solve(scale * cov[:3, :3]
                                                 + np.diag(prior.center_sigma ** 2), e))
        needed = weak or prior_std_ratio(R, C, scale * cov, prior) >= prior_min_std_ratio
        if prior_d2 <= PRIOR_GATE_CHI2 and needed:
            R, C, H, cost, n_obs = fit_with_prior(points_world[mask], pixels[mask], sigma[mask],
                                                  camera, R, C, prior)
            cov = np.linalg.inv(H)
            prior_used = True
        elif weak:
            return (f"the weak pose ({n} members) disagrees with the navigation prior "
                    f"(centre d^2 = {prior_d2:.1f} > {PRIOR_GATE_CHI2:.1f})"), history
    dof = n_obs - 6
    s0sq = cost / dof if dof > 0 else math.nan
    scale, source = covariance_scale_of(s0sq, dof, covariance_scale, sigma_given, weak)
    cov = cov * scale
    widen = 1.0
    if weak:
        # 2-4 redundant observations: the quadratic model of the cost may not hold
        # out to the ellipsoid's edge (module docstring of aerial_ldp.ld.profile)
        cov, gains = profile_widen(points_world[mask], pixels[mask], sigma[mask], camera, R, C,
                                   cov, scale, prior if prior_used else None)
        widen = float(gains.max())
    return FinalFit(_fitted_pose(R, C), cov, mask, history, s0sq, source, k,
                    prior_used, prior_d2, widen), history
