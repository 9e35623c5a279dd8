"""Input checks for :func:`aerial_ldp.ld.locate` and the choice of P3P solver.

Bad input raises :class:`aerial_ldp.errors.InputError` (a ``ValueError``)
naming the argument (:mod:`aerial_ldp._validate`).

References
----------
Fischler & Bolles (1981), Sec. IV.A (the 6-tuples: X, Y, Z, x, y, expected error).
"""

from __future__ import annotations

import functools

import numpy as np

from aerial_ldp._validate import as_array, as_correspondences, as_sigma
from aerial_ldp.camera import Camera
from aerial_ldp.errors import InputError

__all__ = ["camera_of", "validate", "p3p_function"]


def camera_of(camera) -> Camera:
    # RANSAC/LD's projections are the ideal pinhole's: a lens model must be undistorted away
    # first (camera.undistort_pixels, camera.pinhole), never silently ignored
    if isinstance(camera, Camera):
        return camera.require_pinhole("RANSAC/LD")
    if isinstance(camera, dict):
        return Camera.from_dict(camera).require_pinhole("RANSAC/LD")
    raise InputError(f"`camera` must be an aerial_ldp.Camera (or its dict), got {type(camera).__name__}")


def validate(points_world, pixels, sigma, scores, sigma_default):
    """``(X, uv, sigma, scores)`` of one :func:`~aerial_ldp.ld.locate` call, checked."""
    X, uv = as_correspondences(points_world, pixels)
    s = np.full(len(X), float(sigma_default)) if sigma is None else as_sigma(sigma, len(X))
    q = None if scores is None else as_array(scores, "scores", (len(X),))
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

