"""Least-squares space resection: the collinearity equations, solved by Levenberg-Marquardt.

Given N >= 3 control points ``X_i`` (world, metres) and their pixels ``u_i``,
find the ``cam_from_world`` pose minimising

    sum_i || (project(R (X_i - C)) - u_i) / sigma_i ||^2,

``project(x) = f * (x / z, y / z) + principal_point`` (the collinearity
equations). The unknowns are the centre of perspective ``C`` and a rotation
``R``; the update is ``C <- C + dC`` and ``R <- Exp(dtheta) @ R``, so the six
parameters (and the rows/columns of every covariance in this module) are ordered

    (X, Y, Z, theta_x, theta_y, theta_z)

— the centre in world metres, then the rotation vector (radians) of a small
rotation applied on the left of ``cam_from_world``, i.e. about the *camera*
axes. :func:`pose_std` turns that covariance into standard deviations of X, Y, Z
and of heading, pitch and roll (aerial_ldp.camera conventions).

The Jacobian is analytic: ``d x_cam / dC = -R`` and
``d x_cam / dtheta = -[x_cam]_x``, chained with the pinhole derivative. The
Levenberg-Marquardt iteration (:func:`lm_collinearity`, a numba kernel: the
Jacobian, the 6x6 normal equations and the damping update in one compiled
loop) is shared with RANSAC/LD's search (``aerial_ldp._ld_lsq``, which keeps
the numpy version of the same iteration as the reference it is tested
against).

References
----------
Fischler & Bolles (1981), Sec. IV.A step (5) ("a least-squares routine, see [1]
or [7]") and Sec. IV.E (standard deviations of X, Y, Z, heading, pitch, roll);
Wolf, *Elements of Photogrammetry* (1974), space resection by collinearity.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numba
import numpy as np

from aerial_ldp._validate import as_array, as_sigma, check_finite
from aerial_ldp.camera import R_CAM_FROM_BODY, R_NED_FROM_ENU, Camera, Pose
from aerial_ldp.errors import InputError

__all__ = [
    "ResectionResult",
    "resection",
    "pose_std",
    "projection_jacobian",
    "STD_KEYS",
    "lm_fit",
    "lm_collinearity",
    "lm_outcome",
]

STD_KEYS = ("X", "Y", "Z", "heading", "pitch", "roll")


def _exp_so3(w: np.ndarray) -> np.ndarray:
    """(3, 3) rotation matrix of a rotation vector (Rodrigues), cheap for one vector."""
    theta = float(np.sqrt(w @ w))
    K = np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])
    if theta < 1e-8:
        return np.eye(3) + K + 0.5 * K @ K
    return np.eye(3) + (np.sin(theta) / theta) * K + ((1 - np.cos(theta)) / theta**2) * K @ K


@functools.lru_cache(maxsize=8)
def _exp_so3_axes(h: float) -> np.ndarray:
    """(6, 3, 3) ``Exp(+h e_k)`` for k = x, y, z, then ``Exp(-h e_k)``: Rodrigues
    about a coordinate axis, the six steps of :func:`hpr_jacobian` in one go
    (cached, read-only: every call of :func:`pose_std` uses the same h)."""
    c, sn = np.cos(h), np.sin(h)
    out = np.empty((6, 3, 3))
    for k in range(3):
        i, j = (k + 1) % 3, (k + 2) % 3
        for sign, m in ((1.0, k), (-1.0, k + 3)):
            out[m] = np.eye(3)
            out[m, i, i] = out[m, j, j] = c
            out[m, j, i] = sign * sn
            out[m, i, j] = -sign * sn
    out.flags.writeable = False
    return out


def projection_jacobian(R, t, points_world, focal_px: float, principal_point):
    """Projections of points under one or many poses, and their pose Jacobians.

    Parameters
    ----------
    R : (..., 3, 3) array
        ``cam_from_world`` rotations (any leading batch shape ``B``).
    t : (..., 3) array
        ``cam_from_world`` translations.
    points_world : (N, 3) array
        World points, metres.
    focal_px : float
    principal_point : (2,) array

    Returns
    -------
    uv : (..., N, 2) array
        Pixels (not masked for points behind the camera: check ``z``).
    z : (..., N) array
        Depth of each point in each camera.
    J : (..., N, 2, 6) array
        ``d uv / d(C, theta)`` in the parameter order of this module.
    """
    R = np.asarray(R, dtype=float)
    t = np.asarray(t, dtype=float)
    X = np.asarray(points_world, dtype=float)
    x_cam = np.matmul(X, np.swapaxes(R, -1, -2)) + t[..., None, :]
    z = x_cam[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        inv_z = 1.0 / z
        xn = x_cam[..., 0] * inv_z
        yn = x_cam[..., 1] * inv_z
    uv = np.stack([xn, yn], axis=-1) * focal_px + np.asarray(principal_point, dtype=float)
    # Closed forms of -D R and -D [x_cam]_x, D = f/z [[1, 0, -x/z], [0, 1, -y/z]]:
    # no per-point matrix products.
    fz = (focal_px * inv_z)[..., None]
    r0, r1, r2 = R[..., None, 0, :], R[..., None, 1, :], R[..., None, 2, :]
    J = np.empty(x_cam.shape[:-1] + (2, 6))
    J[..., 0, :3] = -fz * (r0 - xn[..., None] * r2)
    J[..., 1, :3] = -fz * (r1 - yn[..., None] * r2)
    f = focal_px
    J[..., 0, 3] = -f * xn * yn
    J[..., 0, 4] = f * (1.0 + xn * xn)
    J[..., 0, 5] = -f * yn
    J[..., 1, 3] = -f * (1.0 + yn * yn)
    J[..., 1, 4] = f * xn * yn
    J[..., 1, 5] = f * xn
    return uv, z, J


# ---------------------------------------------------------------------------
# The Levenberg-Marquardt iteration, compiled. One kernel serves
# :func:`resection` and the search's least squares (aerial_ldp._ld_lsq);
# at the LDP's sizes (tens to a thousand points) the numpy version's cost is
# its ~20 small array calls per step, not its arithmetic.

_JIT = dict(cache=True, nogil=True, error_model="numpy")

# Outcome codes of the kernel (message, converged).
LM_MAX_ITERATIONS, LM_STEP, LM_NO_DECREASE, LM_DIVERGED, LM_NONFINITE = 0, 1, 2, 3, 4


@numba.njit(**_JIT)
def _exp_so3_nb(w0, w1, w2, out):
    theta = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
    K = np.array([[0.0, -w2, w1], [w2, 0.0, -w0], [-w1, w0, 0.0]])
    KK = K @ K
    if theta < 1e-8:
        a, b = 1.0, 0.5
    else:
        a, b = math.sin(theta) / theta, (1.0 - math.cos(theta)) / (theta * theta)
    for i in range(3):
        for j in range(3):
            out[i, j] = (1.0 if i == j else 0.0) + a * K[i, j] + b * KK[i, j]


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
        # -D R and -D [x_cam]_x in closed form, D = f/z [[1, 0, -x/z], [0, 1, -y/z]].
        for k in range(3):
            ju[k] = -fz * (R[0, k] - xn * R[2, k]) * wi
            jv[k] = -fz * (R[1, k] - yn * R[2, k]) * wi
        ju[3] = -f * xn * yn * wi
        ju[4] = f * (1.0 + xn * xn) * wi
        ju[5] = -f * yn * wi
        jv[3] = -f * (1.0 + yn * yn) * wi
        jv[4] = f * xn * yn * wi
        jv[5] = f * xn * wi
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
def _solve6(A, b, x):
    """x = A^-1 b by Gaussian elimination with partial pivoting (LAPACK gesv's
    algorithm); False for an exactly singular A (gesv's LinAlgError)."""
    n = 6
    M = A.copy()
    y = b.copy()
    for k in range(n):
        p = k
        big = abs(M[k, k])
        for i in range(k + 1, n):
            if abs(M[i, k]) > big:
                big, p = abs(M[i, k]), i
        if big == 0.0:
            return False
        if p != k:
            for j in range(n):
                M[k, j], M[p, j] = M[p, j], M[k, j]
            y[k], y[p] = y[p], y[k]
        for i in range(k + 1, n):
            m = M[i, k] / M[k, k]
            for j in range(k + 1, n):
                M[i, j] -= m * M[k, j]
            y[i] -= m * y[k]
    for k in range(n - 1, -1, -1):
        s = y[k]
        for j in range(k + 1, n):
            s -= M[k, j] * x[j]
        x[k] = s / M[k, k]
    return True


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
            if not _solve6(A, g, delta):
                lam *= 10.0
                continue
            for a in range(6):
                delta[a] = -delta[a]
            for k in range(3):
                C_new[k] = C[k] + delta[k]
            _exp_so3_nb(delta[3], delta[4], delta[5], dR)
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


@dataclass(frozen=True)
class ResectionResult:
    """Outcome of :func:`resection`.

    Attributes
    ----------
    pose : Pose
        The least-squares ``cam_from_world`` pose.
    covariance : (6, 6) array
        Covariance of (X, Y, Z, theta_x, theta_y, theta_z) (module docstring),
        metres and radians; scaled as ``covariance_scale`` says.
    residuals : (N, 2) array
        Observed minus predicted pixels.
    rms : float
        Root mean square of the residual vector lengths, pixels.
    sigma0 : float
        A-posteriori standard deviation of unit weight,
        ``sqrt(sum(r_i^2 / sigma_i^2) / (2N - 6))`` (NaN for N = 3).
    converged : bool
        The last step moved less than ``xtol``.
    iterations : int
    covariance_scale : str
        ``"apriori"`` (the given sigmas taken as true) or ``"aposteriori"``
        (multiplied by ``sigma0**2``).
    message : str
    """

    pose: Pose
    covariance: np.ndarray
    residuals: np.ndarray
    rms: float
    sigma0: float
    converged: bool
    iterations: int
    covariance_scale: str
    message: str = ""
    normal_matrix: np.ndarray = field(default=None, repr=False)

    @property
    def std(self) -> dict[str, float]:
        """Standard deviations of X, Y, Z (m) and heading, pitch, roll (rad)."""
        return pose_std(self.pose, self.covariance)

    def __bool__(self) -> bool:
        return bool(self.converged)


def _check_inputs(pixels, points_world, sigma):
    uv = as_array(pixels, "pixels", (None, 2), finite=False)
    X = as_array(points_world, "points_world", (None, 3), finite=False)
    if len(uv) != len(X):
        raise InputError(
            f"`pixels` and `points_world` have different lengths ({len(uv)} vs {len(X)})"
        )
    if len(uv) < 3:
        raise InputError(f"`pixels` needs at least 3 points, got {len(uv)}")
    check_finite(uv, "pixels")
    check_finite(X, "points_world")
    s = np.ones(len(uv)) if sigma is None else as_sigma(sigma, len(uv))
    return uv, X, s


def resection(
    pixels,
    points_world,
    camera: Camera,
    pose0: Pose,
    *,
    sigma=None,
    covariance_scale: str = "auto",
    max_iterations: int = 50,
    xtol: float = 1e-8,
    lambda0: float = 1e-3,
) -> ResectionResult:
    """Least-squares space resection from a starting pose.

    Parameters
    ----------
    pixels : (N, 2) array
        Observed pixels (package convention: top-left corner is (0, 0)).
    points_world : (N, 3) array
        Control points, world metres. N >= 3 (N >= 4 for ``sigma0``).
    camera : Camera
    pose0 : Pose
        Starting ``cam_from_world`` pose; Levenberg-Marquardt damping makes a
        poor start (tens of degrees, tens of percent of the range) converge.
    sigma : float or (N,) array, optional
        Expected image error of each point, pixels (default 1 px).
    covariance_scale : {"auto", "apriori", "aposteriori"}
        ``"apriori"`` trusts the sigmas; ``"aposteriori"`` multiplies the
        covariance by ``sigma0**2`` (the usual photogrammetric report);
        ``"auto"`` (default) is ``"apriori"`` when ``sigma`` is given and
        ``"aposteriori"`` otherwise.
    max_iterations : int
    xtol : float
        Convergence when the parameter step (m and rad) is below
        ``xtol * (1 + |C|)``.
    lambda0 : float
        Initial Marquardt damping (relative to the diagonal).

    Returns
    -------
    ResectionResult

    References
    ----------
    Fischler & Bolles (1981), Sec. IV.A step (5); Sec. IV.E.

    Examples
    --------
    >>> import numpy as np
    >>> from aerial_ldp import Camera, Pose
    >>> cam = Camera(2000, 2000, 2000.0)
    >>> truth = Pose.from_center(np.diag([1.0, -1.0, -1.0]), [0.0, 0.0, 1219.2])
    >>> X = np.random.default_rng(0).uniform([-500, -500, -30], [500, 500, 30], (12, 3))
    >>> start = Pose.from_center(truth.R, [20.0, -10.0, 1200.0])
    >>> res = resection(cam.project(X, truth), X, cam, start)
    >>> bool(np.allclose(res.pose.center, truth.center, atol=1e-6))
    True
    """
    if not isinstance(camera, Camera):
        raise InputError(f"`camera` must be an aerial_ldp.Camera, got {type(camera).__name__}")
    if not isinstance(pose0, Pose):
        raise InputError(f"`pose0` must be an aerial_ldp.Pose, got {type(pose0).__name__}")
    if covariance_scale not in ("auto", "apriori", "aposteriori"):
        raise InputError(
            f"`covariance_scale` must be 'auto', 'apriori' or 'aposteriori', got {covariance_scale!r}"
        )
    uv_obs, X, s = _check_inputs(pixels, points_world, sigma)
    scale = covariance_scale
    if scale == "auto":
        scale = "apriori" if sigma is not None else "aposteriori"
    R, C, H, cost, converged, it, message, residuals = lm_fit(
        X, uv_obs, s, camera.focal_px, camera.principal_point, pose0.R, pose0.center,
        max_iterations=max_iterations, xtol=xtol, lambda0=lambda0)
    pose = Pose.from_center(R, C)
    n = len(X)
    dof = 2 * n - 6
    sigma0 = float(np.sqrt(cost / dof)) if dof > 0 else float("nan")
    try:
        cov = np.linalg.inv(H)
    except np.linalg.LinAlgError:
        cov = np.full((6, 6), np.inf)
        converged = False
        message = "singular normal matrix (degenerate geometry)"
    if scale == "aposteriori" and dof > 0:
        cov = cov * sigma0**2
    rms = float(np.sqrt(np.mean(np.sum(residuals**2, axis=1))))
    return ResectionResult(
        pose=pose,
        covariance=cov,
        residuals=residuals,
        rms=rms,
        sigma0=sigma0,
        converged=converged,
        iterations=it,
        covariance_scale=scale,
        message=message,
        normal_matrix=H,
    )


def _hpr_of(R_cam_from_world: np.ndarray) -> np.ndarray:
    """(..., 3) heading, pitch, roll of (..., 3, 3) rotations; same as
    :func:`aerial_ldp.camera.heading_pitch_roll` (intrinsic ZYX of the body in
    NED), written out so that it vectorises."""
    M = R_NED_FROM_ENU @ np.swapaxes(R_cam_from_world, -1, -2) @ R_CAM_FROM_BODY
    heading = np.arctan2(M[..., 1, 0], M[..., 0, 0])
    pitch = -np.arcsin(np.clip(M[..., 2, 0], -1.0, 1.0))
    roll = np.arctan2(M[..., 2, 1], M[..., 2, 2])
    return np.stack([heading, pitch, roll], axis=-1)


def hpr_jacobian(pose: Pose, h: float = 1e-6) -> np.ndarray:
    """(3, 3) ``d(heading, pitch, roll) / d theta`` (central differences).

    ``theta`` is the left rotation-vector perturbation of ``cam_from_world``
    used throughout this module. Heading wraps at +-pi; differences are wrapped.
    """
    return _hpr_jacobian_kernel(np.ascontiguousarray(pose.R), float(h), _exp_so3_axes(h),
                                R_NED_FROM_ENU, R_CAM_FROM_BODY)


def _hpr_jacobian_numpy(pose: Pose, h: float = 1e-6) -> np.ndarray:
    """:func:`hpr_jacobian` in numpy (the reference of the compiled kernel)."""
    hpr = _hpr_of(_exp_so3_axes(h) @ pose.R)
    diff = np.angle(np.exp(1j * (hpr[:3] - hpr[3:])))
    return diff.T / (2 * h)


@numba.njit(**_JIT)
def _hpr_jacobian_kernel(R, h, steps, ned_from_enu, cam_from_body):
    """:func:`_hpr_jacobian_numpy` in one compiled loop over the six steps."""
    hpr = np.empty((6, 3))
    for m in range(6):
        # M = ned_from_enu @ (steps[m] @ R)^T @ cam_from_body
        M = ned_from_enu @ (steps[m] @ R).T @ cam_from_body
        hpr[m, 0] = math.atan2(M[1, 0], M[0, 0])
        hpr[m, 1] = -math.asin(min(max(M[2, 0], -1.0), 1.0))
        hpr[m, 2] = math.atan2(M[2, 1], M[2, 2])
    J = np.empty((3, 3))
    for i in range(3):  # row i: angle i; column k: step about axis k
        for k in range(3):
            d = hpr[k, i] - hpr[k + 3, i]
            J[i, k] = math.atan2(math.sin(d), math.cos(d)) / (2 * h)
    return J


def pose_std(pose: Pose, covariance) -> dict[str, float]:
    """Standard deviations of X, Y, Z (m) and heading, pitch, roll (rad).

    Parameters
    ----------
    pose : Pose
    covariance : (6, 6) array
        Covariance of (X, Y, Z, theta) in this module's order.

    Returns
    -------
    dict
        Keys ``X, Y, Z, heading, pitch, roll``. The attitude part is
        ``J Sigma_theta J^T`` with ``J = d(heading, pitch, roll) / d theta``
        (first order; near pitch = +-90 deg heading and roll are not defined
        and their deviations blow up).

    References
    ----------
    Fischler & Bolles (1981), Sec. IV.E (the standard deviations it prints).
    """
    cov = np.asarray(covariance, dtype=float)
    if cov.shape != (6, 6):
        raise InputError(f"`covariance` must have shape (6, 6), got {cov.shape}")
    J = hpr_jacobian(pose)
    cov_hpr = J @ cov[3:, 3:] @ J.T
    var = np.concatenate([np.diag(cov[:3, :3]), np.diag(cov_hpr)])
    return {k: float(np.sqrt(max(v, 0.0))) for k, v in zip(STD_KEYS, var, strict=True)}


def hpr_covariance(pose: Pose, covariance) -> np.ndarray:
    """(6, 6) covariance of (X, Y, Z, heading, pitch, roll) from this module's order."""
    cov = np.asarray(covariance, dtype=float)
    T = np.eye(6)
    T[3:, 3:] = hpr_jacobian(pose)
    return T @ cov @ T.T
