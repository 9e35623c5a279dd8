"""RANSAC/LD step (5): least squares on the consensus, the extension test, refit until stable.

The local optimisation of the search fits the collinearity equations to a
consensus and re-tests every control point with the fitted pose's
covariance, once or twice per new best candidate. The fit is the
Levenberg-Marquardt kernel of :mod:`aerial_ldp.solvers.resection`
(:func:`~aerial_ldp.solvers.resection.lm_fit`, compiled with numba: same
parameters ``(X, Y, Z, theta)``, damping schedule and step criterion), without
building a :class:`~aerial_ldp.camera.Pose` per step or validating inputs:
at the sizes of the LDP (tens to a thousand points) per-call overhead, not
arithmetic, is what the search pays for. ``backend="numpy"`` runs the same
iteration in numpy, the reference the kernel is tested against
(``tests/ld/test_numba.py``, ``tests/ld/test_speed_paths.py``); the
extension test likewise has a compiled (:mod:`aerial_ldp.ld._kernels`) and a
numpy form.

References
----------
Fischler & Bolles (1981), Sec. IV.A step (5) (least-squares space resection
on the consensus, then extension of the consensus with the refined model).
"""

from __future__ import annotations

import math

import numpy as np

from aerial_ldp.ld import _kernels
from aerial_ldp.camera import Pose
from aerial_ldp.errors import InputError
from aerial_ldp.solvers.resection import ResectionResult, lm_fit, lm_outcome

__all__ = ["LsqFit", "as_resection_result", "extension_chi2", "extension_inside", "fit_and_extend",
           "fit_collinearity", "lean_result", "refine_consensus", "refine_lean"]


def _exp_so3(w: np.ndarray) -> np.ndarray:
    theta = math.sqrt(float(w @ w))
    K = np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])
    if theta < 1e-8:
        return np.eye(3) + K + 0.5 * K @ K
    return np.eye(3) + (math.sin(theta) / theta) * K + ((1 - math.cos(theta)) / theta**2) * K @ K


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
                     lambda0: float = 1e-3, backend: str = "numba") -> LsqFit:
    """Levenberg-Marquardt on the collinearity equations from ``(R0, C0)``.

    Parameters
    ----------
    pixels : (n, 2) array
    points_world : (n, 3) array
    sigma : (n,) array
        Expected image errors (pixels): the weights.
    focal_px : float
    principal_point : (2,) array
    R0 : (3, 3) array
        ``cam_from_world`` rotation of the start.
    C0 : (3,) array
        Centre of the start, metres.
    backend : {"numba", "numpy"}
        The compiled kernel (default) or the numpy reference.

    Returns
    -------
    LsqFit
        The iteration and damping schedule of
        :func:`aerial_ldp.solvers.resection.resection`.
    """
    if backend == "numba":
        R, C, H, cost, converged, it, message, res = lm_fit(
            points_world, pixels, sigma, focal_px, principal_point, R0, C0,
            max_iterations=max_iterations, xtol=xtol, lambda0=lambda0)
        return LsqFit(R, C, H, cost, converged, it, message, len(res), res[:, 0], res[:, 1])
    if backend != "numpy":
        raise InputError(f"`backend` must be 'numba' or 'numpy', got {backend!r}")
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
            R_new = _exp_so3(delta[3:]) @ R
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
                     chi2: float, backend: str = "numba"):
    """Step (4)'s ellipse test with the least-squares covariance (a priori, ``H^-1``).

    Returns ``(inside (N,) bool, covariance (6, 6))``; points behind the camera
    are never inside; a singular normal matrix gives no member and an
    ``inf`` covariance. ``backend``: the compiled kernel (default) or numpy.
    """
    N = len(points_world)
    try:
        cov = np.linalg.inv(fit.H)
    except np.linalg.LinAlgError:
        return np.zeros(N, bool), np.full((6, 6), np.inf)
    if not np.all(np.isfinite(cov)):
        return np.zeros(N, bool), cov
    if backend == "numba":
        q = _kernels.extension_d2(fit.R, fit.C, cov, np.ascontiguousarray(points_world, dtype=float),
                                   np.ascontiguousarray(pixels, dtype=float),
                                   np.ascontiguousarray(sigma, dtype=float), float(focal_px),
                                   float(principal_point[0]), float(principal_point[1]))
        return q <= chi2, cov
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
                   lambda0: float = 1e-3, backend: str = "numba"):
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
    backend : {"numba", "numpy"}
        One compiled call (:func:`aerial_ldp.ld._kernels.lo_round`), or the two
        numpy functions.

    Returns
    -------
    fit : LsqFit
    inside : (N,) bool array
    cov : (6, 6) array
        ``H^-1`` (``inf`` for a singular normal matrix: then nobody is inside).
    """
    if backend == "numpy":
        m = np.asarray(mask, bool)
        fit = fit_collinearity(pixels[m], points_world[m], sigma[m], focal_px, principal_point,
                               R0, C0, max_iterations=max_iterations, xtol=xtol, lambda0=lambda0,
                               backend="numpy")
        inside, cov = extension_inside(fit, points_world, pixels, sigma, focal_px,
                                       principal_point, chi2, backend="numpy")
        return fit, inside, cov
    if backend != "numba":
        raise InputError(f"`backend` must be 'numba' or 'numpy', got {backend!r}")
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
                     chi2: float, max_rounds: int, covariance_scale: str, sigma_given: bool):
    """Step (5) and the second fit of Sec. IV.D: least squares, extend, refit until stable.

    ``pose0`` is a :class:`~aerial_ldp.camera.Pose` or a ``(R, t)`` pair
    (the search passes its candidates unwrapped: a Pose validates itself).
    Returns ``(result, mask, history)``: the last :class:`ResectionResult`, the
    consensus it was fitted on, and the consensus size after each fit. The
    extension test is the step (4) ellipse with the least-squares covariance
    (a-priori, i.e. in units of the expected errors) in place of the
    candidate's; points behind the camera never join. ``None`` as result when
    the consensus falls below 6 or the fit fails.
    """
    lean, mask, history = refine_lean(points_world, pixels, sigma, camera, pose0, mask0, chi2,
                                  max_rounds)
    return lean_result(lean, covariance_scale, sigma_given), mask, history


def refine_lean(points_world, pixels, sigma, camera, pose0, mask0, chi2, max_rounds):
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
        if np.count_nonzero(mask) < 6:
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
    if np.count_nonzero(mask) < 6:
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
    scale = covariance_scale
    if scale == "auto":
        scale = "apriori" if sigma_given else "aposteriori"
    return as_resection_result(*lean, aposteriori=scale == "aposteriori")


def extension_chi2(opts, chi2: float) -> float:
    """Ellipse size of the least-squares extension test (``extension_confidence``, else G)."""
    if opts.extension_confidence is None:
        return chi2
    return float(-2.0 * math.log1p(-opts.extension_confidence))
