"""Numpy references of compiled solver kernels, kept to check the kernels against."""

from __future__ import annotations

import numpy as np

from aerial_ldp.camera import R_CAM_FROM_BODY, R_NED_FROM_ENU, Pose
from aerial_ldp.solvers._so3 import exp_so3_axes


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
    """:func:`aerial_ldp.solvers.pose_uncertainty.hpr_jacobian` in numpy."""
    hpr = _hpr_of(exp_so3_axes(h) @ pose.R)
    diff = np.angle(np.exp(1j * (hpr[:3] - hpr[3:])))
    return diff.T / (2 * h)
