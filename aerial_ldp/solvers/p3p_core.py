"""Shared pieces of the App. A P3P solvers: tuning constants and SoA helpers.

The closed-form solver itself is the compiled kernel
:mod:`aerial_ldp.solvers.p3p_kernels` (which takes the constants below);
:mod:`aerial_ldp.solvers.p3p_iterative` and
:mod:`aerial_ldp.solvers.orientation` use the structure-of-arrays helpers
(every quantity a 1-D array over triples or over solutions, no Python loop
over either).
"""

from __future__ import annotations

import numpy as np

from aerial_ldp.solvers._soa import cross3, split, unit3

__all__ = ["quartic_from_K", "unique_mask", "triad", "poses_from_legs", "normalise", "split"]

# A26 is used unless |m q' - m' q| <= A27_TOL * (1 + |m|) (1 + x^2 + K1 + K2); then A27.
A27_TOL = 1e-3
# A root of A18 whose imaginary part is below this (relative) is tried as real.
IMAG_TOL = 1e-5
# Relative residual of A1-A3 after polishing below which a candidate is a solution.
RESIDUAL_TOL = 1e-9
# A18 is solved for 1/x where |G4| < FLIP_RATIO |G0| (a root near infinity).
# (The kernel takes one Newton step on A18 and one on A1-A3.)
FLIP_RATIO = 0.01
# Near-real candidates (``near_real=True``): a complex pair of A18 with
# IMAG_TOL < im / (1 + |re|) and im <= NEAR_REAL_TOL |re| is tried at its real
# part. With noisy bearings the true root of a triple near the danger
# cylinder often becomes such a pair: the exact system has no real solution
# there, only a nearest consistent one.
NEAR_REAL_TOL = 0.2
# Levenberg-Marquardt steps on A1-A3 (least squares) for those candidates.
NEAR_REAL_ITERATIONS = 10
# A polished near-real candidate is kept when no angle of the tetrahedron at L
# needs to change by more than this (rad) to make A1-A3 consistent: 2e-3 rad is
# 4 px at f = 2000 px, a few times the 1 px noise of the aerial scenario.
NEAR_REAL_ANGLE_TOL = 2e-3
# A near-real candidate whose legs are within this (relative) of another
# solution of its triple is the same solution (the merged copy is dropped).
NEAR_REAL_MERGE_TOL = 1e-4


def quartic_from_K(K1, K2, cab, cac, cbc):
    """G4..G0 of A18 exactly as A19-A23 (elementwise; common factors shared)."""
    k12 = K1 * K2
    u = k12 - K1 - K2                 # (K1 K2 - K1 - K2)
    v = k12 + K1 - K2                 # (K1 K2 + K1 - K2)
    w = k12 - K1 + K2                 # (K1 K2 - K1 + K2) = (K1 K2 + K2 - K1)
    cab2, cac2, cbc2 = cab * cab, cac * cac, cbc * cbc
    s = K2 * (1.0 - K1) * cab         # K2 (1 - K1) cos_ab
    G4 = u * u - 4.0 * k12 * cbc2                                          # A19
    G3 = 4.0 * (u * s + K1 * cbc * (w * cac + 2.0 * K2 * cab * cbc))       # A20
    G2 = (4.0 * s * s + 2.0 * v * u                                        # A21
          + 4.0 * K1 * ((K1 - K2) * cbc2 + (1.0 - K2) * K1 * cac2
                        - 2.0 * K2 * (1.0 + K1) * cab * cac * cbc))
    G1 = 4.0 * (v * s + K1 * (w * cac * cbc + 2.0 * k12 * cab * cac2))     # A22
    G0 = v * v - 4.0 * K1 * k12 * cac2                                     # A23
    return G4, G3, G2, G1, G0


def unique_mask(kk, a, b, c, tol=1e-7, only=None):
    """False for a solution equal (legs within ``tol``, relative) to an earlier
    one of the same triple.

    Repeats come from a double root of A18 (two roots polish to one solution)
    and from A27, which gives both values of y to each root of a double pair;
    with ``near_real``, from a near-real pair polishing onto a solution already
    found. ``kk`` ascending, at most 10 candidates per triple; ``only`` (n,)
    bool restricts which solutions may be dropped.
    """
    keep = np.ones(len(kk), dtype=bool)
    x = b / a
    for j in range(1, 10):
        if len(kk) <= j:
            break
        same = kk[j:] == kk[:-j]
        if not same.any():
            break
        same &= np.abs(x[j:] - x[:-j]) <= tol * x[j:]
        if only is not None:
            same &= only[j:]
        idx = np.nonzero(same)[0]
        if len(idx) == 0:
            continue
        i2 = idx + j
        d = np.maximum(np.abs(a[i2] - a[idx]), np.abs(c[i2] - c[idx]))
        keep[i2[d <= tol * np.maximum(a[i2], c[i2])]] = False
    return keep


def triad(A, B, C):
    """Orthonormal frame (u1, u2, u3) of triangles given as 3-tuples of arrays:
    ``u1`` along AB, ``u3`` along AB x AC."""
    e1 = (B[0] - A[0], B[1] - A[1], B[2] - A[2])
    e2 = (C[0] - A[0], C[1] - A[1], C[2] - A[2])
    u1 = unit3(*e1)
    u3 = unit3(*cross3(e1, e2))
    return u1, cross3(u3, u1), u3


def poses_from_legs(f, Xc, kk, legs):
    """``R (n,3,3)`` and ``t (n,3)`` from legs by the triads of both triangles.

    ``f`` and ``Xc`` are 3 x 3 nested tuples of (K,) arrays (``f[i][j]``:
    component j of the bearing of point i); ``Xc`` is centred on its centroid,
    so ``t`` is the centroid of the points in the camera frame. The world
    triads are computed per triple and gathered.
    """
    Fw = [[comp[kk] for comp in u] for u in triad(*Xc)]
    Y = [[legs[i] * f[i][j][kk] for j in range(3)] for i in range(3)]
    Fc = triad(*Y)
    # R = Fc Fw^T: R_ij = sum_k (u_k^cam)_i (u_k^world)_j
    R = np.empty((len(kk), 3, 3))
    for i in range(3):
        for j in range(3):
            R[:, i, j] = Fc[0][i] * Fw[0][j] + Fc[1][i] * Fw[1][j] + Fc[2][i] * Fw[2][j]
    t = np.empty((len(kk), 3))
    for i in range(3):
        t[:, i] = (Y[0][i] + Y[1][i] + Y[2][i]) * (1.0 / 3.0)
    return R, t


def normalise(f):
    """Unit bearings from a nested tuple; ``None`` if one has zero length."""
    out = []
    for v in f:
        n2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2]
        if not np.all(n2 > 0):
            return None
        inv = 1.0 / np.sqrt(n2)
        out.append((v[0] * inv, v[1] * inv, v[2] * inv))
    return tuple(out)


