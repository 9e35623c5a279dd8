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
Levenberg-Marquardt iteration (:func:`aerial_ldp.solvers.kernels.lm_collinearity`,
a numba kernel: the Jacobian, the 6x6 normal equations and the damping update
in one compiled loop) is shared with RANSAC/LD's local optimisation
(:mod:`aerial_ldp.ld.refine`).

References
----------
Fischler & Bolles (1981), Sec. IV.A step (5) ("a least-squares routine, see [1]
or [7]") and Sec. IV.E (standard deviations of X, Y, Z, heading, pitch, roll);
Wolf, *Elements of Photogrammetry* (1974), space resection by collinearity.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from aerial_ldp._validate import as_correspondences, as_sigma
from aerial_ldp.camera import Camera, Pose
from aerial_ldp.errors import InputError
from aerial_ldp.solvers.kernels import lm_fit, project_jacobian_batch
from aerial_ldp.solvers.pose_uncertainty import (
    STD_KEYS,
    hpr_covariance,
    hpr_jacobian,
    pose_std,
)

__all__ = [
    "ResectionResult",
    "resection",
    "pose_std",
    "projection_jacobian",
    "STD_KEYS",
    "hpr_jacobian",
    "hpr_covariance",
]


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
    batch = R.shape[:-2]
    pp = np.asarray(principal_point, dtype=float)
    # The closed form of kernels.pixel_rows, the one pose Jacobian of the package.
    uv, z, J = project_jacobian_batch(
        np.ascontiguousarray(R.reshape(-1, 3, 3)), np.ascontiguousarray(t.reshape(-1, 3)),
        np.ascontiguousarray(points_world, dtype=float), float(focal_px), float(pp[0]),
        float(pp[1]))
    n = z.shape[1]
    return uv.reshape(batch + (n, 2)), z.reshape(batch + (n,)), J.reshape(batch + (n, 2, 6))


# ---------------------------------------------------------------------------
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
    camera.require_pinhole("the resection")
    if not isinstance(pose0, Pose):
        raise InputError(f"`pose0` must be an aerial_ldp.Pose, got {type(pose0).__name__}")
    if covariance_scale not in ("auto", "apriori", "aposteriori"):
        raise InputError(
            f"`covariance_scale` must be 'auto', 'apriori' or 'aposteriori', got {covariance_scale!r}"
        )
    X, uv_obs = as_correspondences(points_world, pixels, min_points=3)
    s = np.ones(len(X)) if sigma is None else as_sigma(sigma, len(X))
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
