"""Input checks for :func:`aerial_ldp.ld.locate` and the choice of P3P solver.

Bad input raises :class:`aerial_ldp.errors.InputError` (a ``ValueError``)
naming the argument, as DESIGN.md asks.

References
----------
Fischler & Bolles (1981), Sec. IV.A (the 6-tuples: X, Y, Z, x, y, expected error).
"""

from __future__ import annotations

import numpy as np

from aerial_ldp.camera import Camera
from aerial_ldp.errors import InputError

__all__ = ["camera_of", "validate", "p3p_function", "batch_of"]


def camera_of(camera) -> Camera:
    if isinstance(camera, Camera):
        return camera
    if isinstance(camera, dict):
        return Camera.from_dict(camera)
    raise InputError(f"`camera` must be an aerial_ldp.Camera (or its dict), got {type(camera).__name__}")


def validate(points_world, pixels, sigma, scores, sigma_default):
    X = np.asarray(points_world, dtype=float)
    uv = np.asarray(pixels, dtype=float)
    if X.ndim != 2 or X.shape[1] != 3:
        raise InputError(f"`points_world` must have shape (N, 3), got {X.shape}")
    if uv.ndim != 2 or uv.shape[1] != 2:
        raise InputError(f"`pixels` must have shape (N, 2), got {uv.shape}")
    if len(X) != len(uv):
        raise InputError(f"`points_world` and `pixels` have different lengths ({len(X)} vs {len(uv)})")
    bad = ~np.all(np.isfinite(X), axis=1)
    if np.any(bad):
        raise InputError(f"`points_world` has NaN or infinite rows: {np.flatnonzero(bad)[:10].tolist()}")
    bad = ~np.all(np.isfinite(uv), axis=1)
    if np.any(bad):
        raise InputError(f"`pixels` has NaN or infinite rows: {np.flatnonzero(bad)[:10].tolist()}")
    if sigma is None:
        s = np.full(len(X), float(sigma_default))
    else:
        s = np.asarray(sigma, dtype=float)
        if s.ndim == 0:
            s = np.full(len(X), float(s))
        if s.shape != (len(X),):
            raise InputError(f"`sigma` must be a scalar or have shape ({len(X)},), got {s.shape}")
        if not np.all(np.isfinite(s)) or np.any(s <= 0):
            raise InputError("`sigma` must be positive and finite (pixels)")
    q = None
    if scores is not None:
        q = np.asarray(scores, dtype=float)
        if q.shape != (len(X),):
            raise InputError(f"`scores` must have shape ({len(X)},), got {q.shape}")
        if not np.all(np.isfinite(q)):
            raise InputError("`scores` contains NaN or infinite values")
    return X, uv, s, q


def p3p_function(kind: str):
    from aerial_ldp import solvers

    if kind == "closed":
        if hasattr(solvers, "p3p_batch"):
            return solvers.p3p_batch
        from aerial_ldp.solvers.p3p import p3p_batch

        return p3p_batch
    for name in ("p3p_iterative_batch", "p3p_batch_iterative"):
        if hasattr(solvers, name):
            return getattr(solvers, name)
    if hasattr(solvers, "p3p_iterative"):
        return batch_of(solvers.p3p_iterative)
    raise InputError("`p3p='iterative'` needs solvers.p3p_iterative, which is not available")


def batch_of(single):
    """Wrap a one-triple solver (bearings, points) -> list[Pose] into the batch signature."""

    def batch(bearings, points):
        Rs, ts, idx = [], [], []
        for k in range(len(bearings)):
            for pose in single(bearings[k], points[k]):
                Rs.append(pose.R)
                ts.append(pose.t)
                idx.append(k)
        if not Rs:
            return np.zeros((0, 3, 3)), np.zeros((0, 3)), np.zeros(0, int)
        return np.array(Rs), np.array(ts), np.array(idx)

    return batch
