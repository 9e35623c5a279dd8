"""Roots of quartics by Ferrari's method in real arithmetic (numba), as the P3P kernel solves A18.

The resolvent cubic's largest real root in closed form (Cardano or the
trigonometric form), each quadratic factor in the cancellation-free form,
and A18 solved for 1/x where its leading coefficient is small. The compiled
functions are called by :mod:`aerial_ldp.solvers.p3p_kernels` inside its
loop over triples; :func:`quartic_roots` and :func:`a18_roots` run them on
rows of coefficients (``tests/solvers/test_quartic.py`` checks them
against the numpy twin in ``tests/solvers/_reference.py``).

References
----------
Fischler & Bolles (1981), App. A (A18-A23); Ferrari's method, e.g. E. Dehn,
*Algebraic Equations* (1960) -- the paper's ref. [5].
"""

from __future__ import annotations

import math

import numba
import numpy as np

from aerial_ldp.solvers import p3p_core as core

__all__ = ["quartic_roots", "a18_roots"]

_JIT = dict(cache=True, nogil=True, error_model="numpy")


@numba.njit(**_JIT)
def _fmax(a, b):
    # np.maximum: NaN propagates
    if a != a:
        return a
    if b != b:
        return b
    return a if a >= b else b


@numba.njit(**_JIT)
def _fmin(a, b):
    if a != a:
        return a
    if b != b:
        return b
    return a if a <= b else b


@numba.njit(**_JIT)
def _largest_cubic_root(A, B, C):
    P = B - A * A * (1.0 / 3.0)
    Q = (2.0 * A * A * A - 9.0 * A * B) * (1.0 / 27.0) + C
    disc = 0.25 * Q * Q + P * P * P * (1.0 / 27.0)
    if disc > 0:
        u = np.cbrt(-0.5 * Q - math.copysign(math.sqrt(_fmax(disc, 0.0)), Q))
        z = u - P / (3.0 * u)
    else:
        rad = math.sqrt(_fmin(P, 0.0) * (-1.0 / 3.0))
        arg = -0.5 * Q / _fmax(rad * rad * rad, 1e-300)
        z = 2.0 * rad * math.cos(math.acos(_fmax(_fmin(arg, 1.0), -1.0)) * (1.0 / 3.0))
    return z - A * (1.0 / 3.0)


@numba.njit(**_JIT)
def _quadratic(B, C):
    D = B * B - 4.0 * C
    real = 1.0 if D >= 0 else 0.0
    sq = math.sqrt(abs(D))
    half = -0.5 * B
    y1 = half - 0.5 * math.copysign(sq, B) * real
    y2 = C / y1 if (real == 1.0 and y1 != 0) else half
    return y1, y2, 0.5 * sq * (1.0 - real)


@numba.njit(**_JIT)
def _quartic_roots(G4, G3, G2, G1, G0, S, row_re, row_im):
    """Roots of ``G4 x^4 + .. + G0`` by Ferrari's method, in real arithmetic.

    The resolvent cubic's largest real root in closed form (Cardano or the
    trigonometric form); each quadratic factor in the cancellation-free form.
    ``S[row_re, 0:4]`` real parts, ``S[row_im, 0:4]`` imaginary magnitudes: a complex pair
    sits in slots (0, 1) or (2, 3) with the same real part.
    """
    inv = 1.0 / G4
    a, b, c, d = G3 * inv, G2 * inv, G1 * inv, G0 * inv
    a2 = a * a
    p = b - 0.375 * a2
    q = c - 0.5 * a * b + 0.125 * a2 * a
    r = d - 0.25 * a * c + 0.0625 * a2 * b - 0.01171875 * a2 * a2
    m = _largest_cubic_root(-0.5 * p, -r, 0.5 * p * r - 0.125 * q * q)
    s = math.sqrt(_fmax(2.0 * m - p, 0.0))
    h = 0.5 * q / s if s > 0 else 0.0
    shift = 0.25 * a
    r1, r2, i12 = _quadratic(s, m - h)
    S[row_re, 0], S[row_re, 1], S[row_im, 0], S[row_im, 1] = r1 - shift, r2 - shift, i12, i12
    r1, r2, i12 = _quadratic(-s, m + h)
    S[row_re, 2], S[row_re, 3], S[row_im, 2], S[row_im, 3] = r1 - shift, r2 - shift, i12, i12


@numba.njit(**_JIT)
def _roots(G4, G3, G2, G1, G0, flip_ratio, S, row_re, row_im):
    """Roots of A18, for 1/x where |G4| < flip_ratio |G0| (a root near infinity
    ruins Ferrari's method; its reciprocal is harmless)."""
    if abs(G4) < flip_ratio * abs(G0):
        _quartic_roots(G0, G1, G2, G3, G4, S, row_re, row_im)
        for i in range(4):
            r, v = S[row_re, i], S[row_im, i]
            n2 = 1.0 / (r * r + v * v)
            S[row_re, i], S[row_im, i] = r * n2, v * n2
    else:
        _quartic_roots(G4, G3, G2, G1, G0, S, row_re, row_im)


@numba.njit(**_JIT)
def _polyval4(G4, G3, G2, G1, G0, x):
    f = (((G4 * x + G3) * x + G2) * x + G1) * x + G0
    df = ((4.0 * G4 * x + 3.0 * G3) * x + 2.0 * G2) * x + G1
    return f, df


@numba.njit(**_JIT)
def _roots_rows(G, flip_ratio, re, im):
    S = np.empty((2, 4))
    for k in range(G.shape[0]):
        _roots(G[k, 0], G[k, 1], G[k, 2], G[k, 3], G[k, 4], flip_ratio, S, 0, 1)
        for i in range(4):
            re[k, i], im[k, i] = S[0, i], S[1, i]


def quartic_roots(G, flip_ratio=0.0):
    """Roots of the quartics ``G (K, 5)`` = G4..G0 by the kernel's Ferrari method.

    Returns ``re (K, 4)`` real parts and ``im (K, 4)`` imaginary magnitudes
    (a complex pair in slots (0, 1) or (2, 3), with the same real part). With
    ``flip_ratio > 0``, rows with |G4| < flip_ratio |G0| are solved for 1/x.
    """
    G = np.ascontiguousarray(np.atleast_2d(G), dtype=np.float64)
    re, im = np.empty((len(G), 4)), np.empty((len(G), 4))
    _roots_rows(G, float(flip_ratio), re, im)
    return re, im


def a18_roots(G):
    """Roots of A18 as the solver finds them (``G (K, 5)``; 1/x where |G4| is small)."""
    return quartic_roots(G, core.FLIP_RATIO)
