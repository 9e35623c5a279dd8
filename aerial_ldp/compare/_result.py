"""The result every peer adapter returns, and the conversions they share."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from aerial_ldp.camera import Camera, Pose
from aerial_ldp._validate import as_correspondences
from aerial_ldp.errors import InputError

__all__ = ["PeerResult", "check_correspondences", "covariance_from_rotation_translation",
           "rotation_error_vector"]


@dataclass(frozen=True)
class PeerResult:
    """Outcome of one robust pose estimate.

    Attributes
    ----------
    name : str
        The solver (``compare.PEERS`` key).
    pose : Pose or None
        ``cam_from_world``; None when the solver returned nothing.
    inliers : (N,) bool array
        The solver's inlier (consensus) mask; all False without a pose.
    covariance : (6, 6) array or None
        Covariance of (X, Y, Z, theta_x, theta_y, theta_z): the centre in world
        metres, then the rotation vector of a small rotation applied on the
        left of ``cam_from_world`` (about the camera axes), radians -- the
        ordering of ``aerial_ldp.solvers.resection``. None if the solver
        reports none.
    time_s : float
        Wall time of the solver call alone (conversions excluded where
        possible).
    ok : bool
        False when the solver failed or declined to answer.
    reason : str
        Why ``ok`` is False ('' otherwise).
    """

    name: str
    pose: Pose | None
    inliers: np.ndarray
    covariance: np.ndarray | None = None
    time_s: float = 0.0
    ok: bool = True
    reason: str = ""
    extra: dict = field(default_factory=dict)

    def __bool__(self) -> bool:
        return bool(self.ok)

    @classmethod
    def failure(cls, name: str, n: int, reason: str, time_s: float = 0.0) -> "PeerResult":
        return cls(name, None, np.zeros(n, dtype=bool), None, time_s, False, reason)

    @property
    def center(self) -> np.ndarray | None:
        return None if self.pose is None else self.pose.center


def check_correspondences(points_world, pixels, camera) -> tuple[np.ndarray, np.ndarray]:
    """Validated float copies of the correspondences; raises InputError naming the argument."""
    X, uv = as_correspondences(points_world, pixels)
    if not isinstance(camera, Camera):
        raise InputError(f"`camera` must be an aerial_ldp.Camera, got {type(camera).__name__}")
    camera.require_pinhole("the peer comparison")
    return np.ascontiguousarray(X), np.ascontiguousarray(uv)


def covariance_from_rotation_translation(pose: Pose, cov_theta_t: np.ndarray) -> np.ndarray:
    """(6, 6) covariance of (C, theta) from one of (theta, t).

    ``cov_theta_t`` is over (theta, t): theta the left rotation vector of
    ``cam_from_world`` (``R = Exp(theta) R0``), t its translation. With
    ``C = -R.T t``: ``dC = -R0.T [t0]x dtheta - R0.T dt``.
    """
    R0, t0 = pose.R, pose.t
    tx = np.array([[0.0, -t0[2], t0[1]], [t0[2], 0.0, -t0[0]], [-t0[1], t0[0], 0.0]])
    J = np.zeros((6, 6))
    J[:3, :3] = -R0.T @ tx
    J[:3, 3:] = -R0.T
    J[3:, :3] = np.eye(3)
    cov = J @ np.asarray(cov_theta_t, dtype=float) @ J.T
    return 0.5 * (cov + cov.T)


def rotation_error_vector(pose_est: Pose, pose_true: Pose) -> np.ndarray:
    """(3,) theta with ``R_true = Exp(theta) R_est`` (the covariance's rotation part)."""
    return Rotation.from_matrix(pose_true.R @ pose_est.R.T).as_rotvec()
