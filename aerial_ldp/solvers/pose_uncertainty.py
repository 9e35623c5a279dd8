"""Standard deviations of X, Y, Z, heading, pitch and roll from a pose covariance.

The covariance is ordered as :mod:`aerial_ldp.solvers.resection` writes it:
centre X, Y, Z (metres), then the rotation vector of a small rotation applied
on the left of ``cam_from_world``. Heading, pitch and roll follow
:func:`aerial_ldp.camera.heading_pitch_roll`.

References
----------
Fischler & Bolles (1981), Sec. IV.E (the standard deviations of the camera
parameters).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from aerial_ldp.camera import R_CAM_FROM_BODY, R_NED_FROM_ENU, Pose
from aerial_ldp._validate import as_array
from aerial_ldp.solvers._so3 import exp_so3_axes as _exp_so3_axes

__all__ = ["STD_KEYS", "hpr_jacobian", "hpr_covariance", "pose_std"]

STD_KEYS = ("X", "Y", "Z", "heading", "pitch", "roll")

_JIT = dict(cache=True, nogil=True, error_model="numpy")


def hpr_jacobian(pose: Pose, h: float = 1e-6) -> np.ndarray:
    """(3, 3) ``d(heading, pitch, roll) / d theta`` (central differences).

    ``theta`` is the left rotation-vector perturbation of ``cam_from_world``
    used throughout this module. Heading wraps at +-pi; differences are wrapped.
    """
    return _hpr_jacobian_kernel(np.ascontiguousarray(pose.R), float(h), _exp_so3_axes(h),
                                R_NED_FROM_ENU, R_CAM_FROM_BODY)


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
    cov = as_array(covariance, "covariance", (6, 6), finite=False)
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
