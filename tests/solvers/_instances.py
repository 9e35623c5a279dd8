"""Random P3P instances shared by the solver tests (fixed seeds)."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation


def random_instances(n, rng=0, depth=(1.0, 10.0), half_fov=1.0):
    """``n`` random poses with three points each, inside the field of view.

    Returns bearings (n,3,3), points_world (n,3,3), R (n,3,3), t (n,3).
    """
    rng = np.random.default_rng(rng)
    R = Rotation.random(n, random_state=rng).as_matrix()
    t = rng.normal(size=(n, 3)) * 2.0
    uv = rng.uniform(-half_fov, half_fov, size=(n, 3, 2))
    z = rng.uniform(*depth, size=(n, 3))
    x_cam = np.concatenate([uv, np.ones((n, 3, 1))], axis=2) * z[..., None]
    bearings = x_cam / np.linalg.norm(x_cam, axis=2, keepdims=True)
    points_world = np.einsum("nji,nkj->nki", R, x_cam - t[:, None, :])
    return bearings, points_world, R, t


def pose_error(R, t, R_true, t_true):
    """||R - R_true||_F + ||t - t_true|| (elementwise over leading axes)."""
    return np.linalg.norm(R - R_true, axis=(-2, -1)) + np.linalg.norm(t - t_true, axis=-1)
