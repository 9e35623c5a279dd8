"""Input checks for :func:`aerial_ldp.ld.locate` and the choice of P3P solver.

Bad input raises :class:`aerial_ldp.errors.InputError` (a ``ValueError``)
naming the argument (:mod:`aerial_ldp._validate`).

References
----------
Fischler & Bolles (1981), Sec. IV.A (the 6-tuples: X, Y, Z, x, y, expected error).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from aerial_ldp._validate import as_array, as_correspondences, as_sigma
from aerial_ldp.camera import Camera
from aerial_ldp.errors import InputError

__all__ = ["PosePrior", "camera_of", "validate", "p3p_function"]


def _three(value, name: str, positive: bool = False) -> np.ndarray:
    """A (3,) float array from 3 numbers (or one, repeated), checked."""
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(3, float(arr))
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise InputError(f"`prior.{name}` must be 3 finite numbers (or one), got {value!r}")
    if positive and np.any(arr <= 0):
        raise InputError(f"`prior.{name}` must be positive, got {value!r}")
    return arr


@dataclass(frozen=True)
class PosePrior:
    """A navigation prior (GNSS / INS) for :func:`aerial_ldp.ld.locate`.

    Used in the final least squares as weighted pseudo-observations of the
    pose, next to the image observations (:func:`aerial_ldp.ld.final.fit_with_prior`),
    when the image-only pose agrees with it and needs it (a weak frame, or an
    image-only std of at least ``LDOptions.prior_min_std_ratio`` of the
    prior's sigma); a weak frame (fewer than six consensus members) that
    disagrees with it gets no pose.

    Parameters
    ----------
    center : (3,) array, optional
        Prior centre of perspective, world metres (the frame of ``points_world``).
    center_sigma : float or (3,) array
        Its standard deviation per axis, metres (> 0); required with ``center``.
    hpr : (3,) array, optional
        Prior heading, pitch, roll, radians, conventions of
        :func:`aerial_ldp.camera.heading_pitch_roll` (world frame).
    hpr_sigma : float or (3,) array
        Their standard deviations, radians (> 0); required with ``hpr``.

    Examples
    --------
    >>> import numpy as np
    >>> p = PosePrior(center=[10.0, -5.0, 1200.0], center_sigma=5.0,
    ...               hpr=np.radians([90.0, 0.0, 0.0]), hpr_sigma=np.radians(2.0))
    >>> p.center_sigma.tolist()
    [5.0, 5.0, 5.0]
    """

    center: np.ndarray | None = None
    center_sigma: np.ndarray | float | None = None
    hpr: np.ndarray | None = None
    hpr_sigma: np.ndarray | float | None = None

    def __post_init__(self) -> None:
        if self.center is None and self.hpr is None:
            raise InputError("`prior` needs a `center` and/or an attitude `hpr`")
        for value, sigma, vname, sname in (
                (self.center, self.center_sigma, "center", "center_sigma"),
                (self.hpr, self.hpr_sigma, "hpr", "hpr_sigma")):
            if value is None:
                if sigma is not None:
                    raise InputError(f"`prior.{sname}` given without `prior.{vname}`")
                continue
            if sigma is None:
                raise InputError(f"`prior.{vname}` needs `prior.{sname}`")
            object.__setattr__(self, vname, _three(value, vname))
            object.__setattr__(self, sname, _three(sigma, sname, positive=True))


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

