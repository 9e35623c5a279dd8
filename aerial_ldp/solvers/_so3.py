"""Small rotation helpers shared by the resection and its uncertainty."""

from __future__ import annotations

import functools

import numpy as np

__all__ = ["exp_so3", "exp_so3_axes"]


def exp_so3(w: np.ndarray) -> np.ndarray:
    """(3, 3) rotation matrix of a rotation vector (Rodrigues), cheap for one vector."""
    theta = float(np.sqrt(w @ w))
    K = np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])
    if theta < 1e-8:
        return np.eye(3) + K + 0.5 * K @ K
    return np.eye(3) + (np.sin(theta) / theta) * K + ((1 - np.cos(theta)) / theta**2) * K @ K


@functools.lru_cache(maxsize=8)
def exp_so3_axes(h: float) -> np.ndarray:
    """(6, 3, 3) ``Exp(+h e_k)`` for k = x, y, z, then ``Exp(-h e_k)``: Rodrigues
    about a coordinate axis, the six steps of :func:`aerial_ldp.solvers.pose_uncertainty.hpr_jacobian` in one go
    (cached, read-only: every call of :func:`aerial_ldp.solvers.pose_uncertainty.pose_std` uses the same h)."""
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
