"""The SO(3) exponential (Rodrigues), the one the package updates rotations with.

:func:`exp_so3` is compiled (the Levenberg-Marquardt kernel of
:mod:`aerial_ldp.solvers.kernels` calls it); :func:`exp_so3_axes` is its
special case for the six steps ``+-h`` about the coordinate axes, written with
``cos h`` and ``sin h`` directly for the central differences of
:func:`aerial_ldp.solvers.pose_uncertainty.hpr_jacobian`.
"""

from __future__ import annotations

import functools
import math

import numba
import numpy as np

__all__ = ["exp_so3", "exp_so3_axes"]


@numba.njit(cache=True, nogil=True, error_model="numpy")
def exp_so3(w0, w1, w2, out):
    """``out`` (3, 3) = Exp of the rotation vector (w0, w1, w2) (Rodrigues;
    second order below 1e-8 rad)."""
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
