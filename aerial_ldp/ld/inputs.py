"""Input checks for :func:`aerial_ldp.ld.locate` and the choice of P3P solver.

Bad input raises :class:`aerial_ldp.errors.InputError` (a ``ValueError``)
naming the argument, as DESIGN.md asks.

References
----------
Fischler & Bolles (1981), Sec. IV.A (the 6-tuples: X, Y, Z, x, y, expected error).
"""

from __future__ import annotations

import functools

import numpy as np

from aerial_ldp.camera import Camera
from aerial_ldp.errors import InputError

__all__ = ["camera_of", "validate", "p3p_function"]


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
    # One reduction each in the usual (all finite) case; the rows only for the message.
    if not np.isfinite(X).all():
        bad = ~np.all(np.isfinite(X), axis=1)
        raise InputError(f"`points_world` has NaN or infinite rows: {np.flatnonzero(bad)[:10].tolist()}")
    if not np.isfinite(uv).all():
        bad = ~np.all(np.isfinite(uv), axis=1)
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
    """The batch P3P behind step (2): the closed form of App. A or the iterative A.3.

    The closed form also returns the near-real candidates (a complex pair of
    A18 close to the real axis, polished to the least-squares configuration):
    with 1 px noise about one all-good nadir triple in ten loses its true root
    to such a pair (docs/benchmarks.md, "Noisy near-nadir triples").
    """
    from aerial_ldp import solvers

    if kind == "closed":
        return functools.partial(solvers.p3p_batch, near_real=True)
    if kind == "iterative":
        return solvers.p3p_iterative_batch
    raise InputError(f"`p3p` must be 'closed' or 'iterative', got {kind!r}")

