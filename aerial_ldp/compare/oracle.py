"""The oracle: maximum likelihood on the true inliers, started from the truth.

No robust estimator can beat it on average: it is told which correspondences
are good and where the answer is, and only has to minimise the reprojection
error (the collinearity equations) over them. The benchmark quotes every
solver's centre error as a ratio to the oracle's.

Parameters are (X, Y, Z, theta_x, theta_y, theta_z): the centre, then the
rotation vector of a small rotation applied on the left of the reference
``cam_from_world`` (about the camera axes), as ``PeerResult.covariance``.

References
----------
Fischler & Bolles (1981), Sec. IV.A step (5) (the least-squares resection).
"""

from __future__ import annotations

import time

import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from aerial_ldp.camera import Camera, Pose
from aerial_ldp.compare._result import PeerResult, check_correspondences
from aerial_ldp.errors import InputError

__all__ = ["oracle", "collinearity_residuals"]

NAME = "oracle"


def _skew(v: np.ndarray) -> np.ndarray:
    S = np.zeros(v.shape[:-1] + (3, 3))
    S[..., 0, 1], S[..., 0, 2] = -v[..., 2], v[..., 1]
    S[..., 1, 0], S[..., 1, 2] = v[..., 2], -v[..., 0]
    S[..., 2, 0], S[..., 2, 1] = -v[..., 1], v[..., 0]
    return S


def _pose_of(params: np.ndarray, R0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    R = Rotation.from_rotvec(params[3:]).as_matrix() @ R0
    return R, -R @ params[:3]


def collinearity_residuals(params, R0, points_world, pixels, camera: Camera, sigma_px=1.0):
    """(2N,) normalised reprojection residuals and their (2N, 6) Jacobian."""
    R, t = _pose_of(params, R0)
    x_cam = points_world @ R.T + t
    z = x_cam[:, 2]
    xn, yn = x_cam[:, 0] / z, x_cam[:, 1] / z
    f = camera.focal_px
    uv = np.column_stack([xn, yn]) * f + camera.principal_point
    r = ((uv - pixels) / sigma_px).reshape(-1)
    D = np.zeros((len(z), 2, 3))
    fz = f / z
    D[:, 0, 0], D[:, 0, 2] = fz, -fz * xn
    D[:, 1, 1], D[:, 1, 2] = fz, -fz * yn
    J = np.empty((len(z), 2, 6))
    # x_cam = R (X - C): d/dC = -R; a left rotation d(theta) gives -[x_cam - ...]:
    # d x_cam = [dtheta]x R (X - C) = -[x_cam]x dtheta
    J[:, :, :3] = -D @ R
    J[:, :, 3:] = -np.einsum("nij,njk->nik", D, _skew(x_cam))
    return r, J.reshape(-1, 6) / sigma_px


def oracle(points_world, pixels, camera: Camera, is_inlier, pose_true: Pose, *,
           sigma_px: float = 1.0) -> PeerResult:
    """Maximum-likelihood pose on the true inliers, from the true pose.

    Parameters
    ----------
    points_world : (N, 3) array
    pixels : (N, 2) array
        This package's pixel convention.
    camera : Camera
    is_inlier : (N,) bool array
        The planted good correspondences (>= 3).
    pose_true : Pose
        Starting point.
    sigma_px : float
        Pixel noise of the good correspondences; scales the covariance.

    Returns
    -------
    PeerResult
        ``inliers`` is ``is_inlier``; ``covariance`` is ``sigma^2 (J^T J)^-1``
        at the optimum.
    """
    X, uv = check_correspondences(points_world, pixels, camera)
    mask = np.asarray(is_inlier, dtype=bool)
    if mask.shape != (len(X),):
        raise InputError(f"`is_inlier` must have shape ({len(X)},), got {mask.shape}")
    if mask.sum() < 3:
        return PeerResult.failure(NAME, len(X), "fewer than 3 true inliers")
    Xi, ui = X[mask], uv[mask]
    R0 = pose_true.R
    x0 = np.concatenate([pose_true.center, np.zeros(3)])
    t0 = time.perf_counter()
    sol = least_squares(
        lambda p: collinearity_residuals(p, R0, Xi, ui, camera, sigma_px)[0], x0,
        jac=lambda p: collinearity_residuals(p, R0, Xi, ui, camera, sigma_px)[1],
        method="lm", x_scale="jac", xtol=1e-12, ftol=1e-12)
    dt = time.perf_counter() - t0
    R, t = _pose_of(sol.x, R0)
    pose = Pose(R, t)
    # Re-linearise at the optimum in its own frame so theta is about the result.
    _, J = collinearity_residuals(np.concatenate([pose.center, np.zeros(3)]), R, Xi, ui,
                                  camera, sigma_px)
    try:
        cov = np.linalg.inv(J.T @ J)
    except np.linalg.LinAlgError:
        cov = None
    return PeerResult(NAME, pose, mask.copy(), cov, dt, True, "",
                      {"cost": float(sol.cost), "nfev": int(sol.nfev)})
