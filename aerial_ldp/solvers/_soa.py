"""Structure-of-arrays helpers: 3-vectors as tuples of contiguous (K,) arrays."""

from __future__ import annotations

import numpy as np


def split(arr):
    """(K, 3, 3) array -> nested 3 x 3 tuple of contiguous (K,) arrays."""
    T = np.ascontiguousarray(np.moveaxis(arr, 0, -1))
    return tuple(tuple(T[i, j] for j in range(3)) for i in range(3))


def cross3(u, v):
    return (u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0])


def dot3(u, v):
    return u[0] * v[0] + u[1] * v[1] + u[2] * v[2]


def unit3(x, y, z):
    inv = 1.0 / np.sqrt(x * x + y * y + z * z)
    return x * inv, y * inv, z * inv
