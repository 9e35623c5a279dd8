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

The answer after the search (the fixed point, the variance factor, weak
poses, the prior) is :mod:`aerial_ldp.ld.final`'s.

References
----------
Fischler & Bolles (1981), Sec. IV.A step (5) (least-squares space resection
on the consensus, then extension of the consensus with the refined model),
Sec. IV.E (standard deviations of the camera parameters); Wolf, *Elements of
Photogrammetry* (1974): the a-posteriori variance factor.
"""

from __future__ import annotations

import math

import numpy as np

from aerial_ldp.ld import _kernels
from aerial_ldp.camera import Pose
from aerial_ldp.solvers.kernels import lm_fit, lm_outcome
from aerial_ldp.solvers.resection import ResectionResult

__all__ = ["LsqFit", "as_resection_result", "extension_chi2", "extension_inside",
           "fit_and_extend", "fit_collinearity", "fitted_pose", "lean_result", "refine_consensus",
           "refine_lean"]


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
                              _kernels.isotropic_base(np.ascontiguousarray(sigma, dtype=float)),
                              float(focal_px),
                              float(principal_point[0]), float(principal_point[1]))
    return q <= chi2, cov


def fitted_pose(R: np.ndarray, C: np.ndarray) -> Pose:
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
    return ResectionResult(pose=fitted_pose(fit.R, fit.C), covariance=cov,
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
