"""Vectorised roots of real quartics (Ferrari's method, in real arithmetic).

``quartic_roots(G)`` takes ``(K, 5)`` coefficients ``G4..G0`` and returns the
real parts and imaginary magnitudes of the four roots of every quartic, with
no Python loop over ``K``. The resolvent cubic's largest real root is found in
closed form (Cardano or the trigonometric form) and polished by Newton's
method; each quadratic factor is solved in the cancellation-free form
(``y1 = (-B - sign(B) sqrt(D)) / 2``, ``y2 = C / y1``). A complex pair is
returned once, as its common real part, so a pair whose imaginary part is
only rounding noise (a near-double real root) becomes one candidate that the
caller polishes; the caller decides what "near-real" means.

References
----------
Ferrari's method, e.g. E. Dehn, *Algebraic Equations* (1960) -- the paper's
ref. [5] for the closed form of A18.
"""

from __future__ import annotations

import numpy as np

__all__ = ["quartic_roots", "polyval4", "newton_polish4"]

# Newton steps on the resolvent cubic (its closed-form root is polished later
# through the quartic and A1-A3 anyway)
NEWTON_CUBIC = 0


def _largest_cubic_root(A, B, C):
    """Largest real root of ``m**3 + A m**2 + B m + C`` (elementwise)."""
    P = B - A * A * (1.0 / 3.0)
    Q = (2.0 * A * A * A - 9.0 * A * B) * (1.0 / 27.0) + C
    disc = 0.25 * Q * Q + P * P * P * (1.0 / 27.0)
    one = disc > 0
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        # one real root: Cardano, written to avoid cancellation (u != 0 there)
        u = np.cbrt(-0.5 * Q - np.copysign(np.sqrt(np.maximum(disc, 0.0)), Q))
        z1 = u - P / (3.0 * u)
        # three real roots: the trigonometric form, k = 0 gives the largest
        rad = np.sqrt(np.minimum(P, 0.0) * (-1.0 / 3.0))
        arg = -0.5 * Q / np.maximum(rad * rad * rad, 1e-300)
        z3 = 2.0 * rad * np.cos(np.arccos(np.clip(arg, -1.0, 1.0)) * (1.0 / 3.0))
    m = np.where(one, z1, z3) - A * (1.0 / 3.0)
    f = ((m + A) * m + B) * m + C
    for _ in range(NEWTON_CUBIC):  # Newton on the cubic, a step kept only if |f| drops
        df = (3.0 * m + 2.0 * A) * m + B
        with np.errstate(divide="ignore", invalid="ignore"):
            m_new = m - f / df
        f_new = ((m_new + A) * m_new + B) * m_new + C
        better = np.abs(f_new) < np.abs(f)
        m = np.where(better, m_new, m)
        f = np.where(better, f_new, f)
    return m


def _quadratic(B, C):
    """Roots of ``y**2 + B y + C``: (re1, re2, im) with im >= 0 for a complex pair."""
    D = B * B - 4.0 * C
    real = D >= 0
    sq = np.sqrt(np.abs(D))
    half = -0.5 * B
    y1 = half - 0.5 * np.copysign(sq, B) * real        # the real part when D < 0
    with np.errstate(divide="ignore", invalid="ignore"):
        y2 = np.where(real & (y1 != 0), C / y1, half)
    return y1, y2, 0.5 * sq * ~real


def quartic_roots(G4, G3, G2, G1, G0):
    """Roots of ``G4 x^4 + G3 x^3 + G2 x^2 + G1 x + G0`` (elementwise, 1-D arrays).

    Returns
    -------
    re : (K, 4) array
        Real parts. A complex-conjugate pair appears in slots (0, 1) or
        (2, 3) with the same real part.
    im : (K, 4) array
        Imaginary magnitudes (0 for a real root).
    """
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / G4
    a, b, c, d = G3 * inv, G2 * inv, G1 * inv, G0 * inv
    a2 = a * a
    p = b - 0.375 * a2
    q = c - 0.5 * a * b + 0.125 * a2 * a
    r = d - 0.25 * a * c + 0.0625 * a2 * b - 0.01171875 * a2 * a2
    # y^4 + p y^2 + q y + r = (y^2 + m)^2 - (s y - q / (2 s))^2 with s^2 = 2m - p
    # when m is a root of the resolvent m^3 - p/2 m^2 - r m + (p r / 2 - q^2 / 8);
    # its largest root has 2m - p >= 0 (the cubic is -q^2/8 <= 0 at m = p/2).
    m = _largest_cubic_root(-0.5 * p, -r, 0.5 * p * r - 0.125 * q * q)
    s = np.sqrt(np.maximum(2.0 * m - p, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        h = np.where(s > 0, 0.5 * q / s, 0.0)
    re = np.empty((len(a), 4))
    im = np.empty((len(a), 4))
    shift = 0.25 * a
    for k, (B, C) in enumerate(((s, m - h), (-s, m + h))):
        r1, r2, i12 = _quadratic(B, C)
        re[:, 2 * k] = r1 - shift
        re[:, 2 * k + 1] = r2 - shift
        im[:, 2 * k] = i12
        im[:, 2 * k + 1] = i12
    return re, im


def polyval4(G, x):
    """Value and derivative of the quartics ``G = (G4, .., G0)`` at ``x``."""
    G4, G3, G2, G1, G0 = G
    f = (((G4 * x + G3) * x + G2) * x + G1) * x + G0
    df = ((4.0 * G4 * x + 3.0 * G3) * x + 2.0 * G2) * x + G1
    return f, df


def newton_polish4(G, x, iterations: int = 2):
    """Newton steps on the quartic; where they do not lower ``|f|``, ``x`` is kept."""
    f0, df = polyval4(G, x)
    x0, f = x, f0
    for _ in range(iterations):
        with np.errstate(divide="ignore", invalid="ignore"):
            x = x - f / df
        f, df = polyval4(G, x)
    better = np.abs(f) < np.abs(f0)          # False for NaN
    return x if better.all() else np.where(better, x, x0)
