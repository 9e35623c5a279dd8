"""The package's argument checks: shapes, finiteness, per-point sigmas, bearings.

Bad input raises :class:`aerial_ldp.errors.InputError` (a ``ValueError``)
whose message names the argument in backticks, as every public function of
the package promises. Every module checks its arrays through these.
"""

from __future__ import annotations

import numpy as np

from aerial_ldp.errors import InputError

__all__ = ["as_array", "as_bearings", "as_correspondences", "as_sigma", "as_triples",
           "check_finite", "shape_text"]


def shape_text(shape) -> str:
    """``(None, 3)`` -> ``"(N, 3)"``, ``(5,)`` -> ``"(5,)"``, as the error messages spell shapes."""
    parts = ["N" if s is None else str(s) for s in shape]
    return "(" + parts[0] + ",)" if len(parts) == 1 else "(" + ", ".join(parts) + ")"


def check_finite(arr: np.ndarray, name: str) -> None:
    """Raise naming ``name`` (and, for a 2-D array, its first bad rows) unless all is finite."""
    # One reduction in the usual (all finite) case; the rows only for the message.
    if np.isfinite(arr).all():
        return
    where = ""
    if arr.ndim == 2:
        bad = ~np.all(np.isfinite(arr), axis=1)
        where = f" (rows {np.flatnonzero(bad)[:10].tolist()})"
    raise InputError(f"`{name}` contains NaN or infinite values{where}")


def as_array(value, name: str, shape: tuple, *, finite: bool = True) -> np.ndarray:
    """Float array of the given shape (``None`` = any length), all finite.

    Parameters
    ----------
    value : array_like
    name : str
        Argument name used in the error messages.
    shape : tuple of int or None
        Wanted shape; ``None`` matches any length on that axis.
    finite : bool
        Also require every entry to be finite (off when the caller checks
        finiteness later, after other arguments' shapes).
    """
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as error:
        raise InputError(f"`{name}` must be a numeric array: {error}") from None
    if arr.ndim != len(shape) or any(
        want is not None and got != want for got, want in zip(arr.shape, shape, strict=True)
    ):
        raise InputError(f"`{name}` must have shape {shape_text(shape)}, got {arr.shape}")
    if finite:
        check_finite(arr, name)
    return arr


def as_correspondences(points_world, pixels, *, min_points: int = 0):
    """``(X (N, 3), uv (N, 2))`` float arrays of N >= ``min_points`` finite correspondences.

    Shapes first, then the lengths, then finiteness, each message naming the
    argument.
    """
    X = as_array(points_world, "points_world", (None, 3), finite=False)
    uv = as_array(pixels, "pixels", (None, 2), finite=False)
    if len(X) != len(uv):
        raise InputError(f"`points_world` and `pixels` have different lengths "
                         f"({len(X)} vs {len(uv)})")
    if len(X) < min_points:
        raise InputError(f"`points_world` needs at least {min_points} points, got {len(X)}")
    check_finite(X, "points_world")
    check_finite(uv, "pixels")
    return X, uv


def as_triples(bearings, points_world):
    """``(f (K, 3, 3), X (K, 3, 3))`` finite float arrays of K P3P triples, same K."""
    f = as_array(bearings, "bearings", (None, 3, 3))
    X = as_array(points_world, "points_world", (None, 3, 3))
    if len(f) != len(X):
        raise InputError(f"`points_world` has {len(X)} triples but `bearings` has {len(f)}")
    return f, X


def as_sigma(sigma, n: int, name: str = "sigma") -> np.ndarray:
    """(n,) float copy of a scalar or per-point standard deviation, all positive."""
    s = np.asarray(sigma, dtype=float)
    if s.ndim == 0:
        s = np.full(n, float(s))
    elif s.shape != (n,):
        raise InputError(f"`{name}` must be a scalar or have shape ({n},), got {s.shape}")
    else:
        s = s.copy()
    if not np.all(np.isfinite(s)) or np.any(s <= 0):
        raise InputError(f"`{name}` must be positive and finite")
    return s


def as_bearings(value, name: str, shape: tuple) -> np.ndarray:
    """Finite bearings of the given shape, rescaled to unit length.

    A bearing of zero length (or one too short to carry a direction) raises.
    """
    arr = as_array(value, name, shape)
    norm = np.linalg.norm(arr, axis=-1, keepdims=True)
    if np.any(norm <= np.finfo(float).tiny):
        raise InputError(f"`{name}` contains a zero-length bearing")
    return arr / norm
