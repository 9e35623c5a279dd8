"""Shared argument checks: shapes, finiteness, per-point sigmas.

Bad input raises :class:`aerial_ldp.errors.InputError` (a ``ValueError``)
whose message names the argument in backticks, as every public function of
the package promises.
"""

from __future__ import annotations

import numpy as np

from aerial_ldp.errors import InputError

__all__ = ["as_array", "check_finite", "as_sigma", "shape_text"]


def shape_text(shape) -> str:
    """``(None, 3)`` -> ``"(N, 3)"``, as the error messages spell shapes."""
    return "(" + ", ".join("N" if s is None else str(s) for s in shape) + ")"


def check_finite(arr: np.ndarray, name: str) -> None:
    """Raise naming ``name`` unless every entry of ``arr`` is finite."""
    if not np.all(np.isfinite(arr)):
        raise InputError(f"`{name}` contains NaN or infinite values")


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


def as_sigma(sigma, n: int, name: str = "sigma") -> np.ndarray:
    """(n,) float copy of a scalar or per-point standard deviation, all positive."""
    s = np.broadcast_to(np.asarray(sigma, dtype=float), (n,)).copy()
    if not np.all(np.isfinite(s)) or np.any(s <= 0):
        raise InputError(f"`{name}` must be positive and finite")
    return s
