"""Planar P4P by the collineation of Appendix B.

Four control points in the object plane Z = 0 and their images (image-plane
coordinates with the origin at the principal point, in the units of the
focal length) fix the collineation T (B1, computed as in part 4). The ideal
lines of the two planes map to the vanishing lines VLI (B2) and VLO (B5);
the distance DI of VLI from the principal point and the focal length give
the tilt theta (B3, B4); the optical axis meets the object plane at PPO
(B6), at distance DO from VLO (B7); the pan angle (B8) and the signs XSGN,
YSGN (B9, B10) place the centre of perspective (B11-B14)::

    DCP = DO sin(theta)
    XCP = XSGN |DCP sin(theta) cos(pan)| + c1 / c3
    YCP = YSGN |DCP sin(theta) sin(pan)| + c2 / c3
    ZCP = DCP cos(theta)

Where VLI = [0, 0, k] the planes are parallel (theta = 0): the centre is
above PPO at ZCP = f / s, s the scale of the (then similar) collineation.

Notes
-----
B6 is printed ``[PPO] = [inv[T]]' * [0, 0, 1]'``, the same expression as B2;
the example's numbers (PPO = the third *row* of the printed inv(T)') show the
intended ``inv[T] * [0, 0, 1]'``, the image of the principal point.

References
----------
Fischler & Bolles (1981), App. B (B1-B14, parts 3-5).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from aerial_ldp.errors import InputError
from aerial_ldp._validate import as_array
from aerial_ldp.solvers._checks import NoSolution

__all__ = ["p4p_planar", "p4p_planar_steps", "PlanarP4PSteps", "collineation"]

# Tilt below which the planes are treated as parallel (the general formulas
# become 0 * inf there; the parallel formula's model error is ~ tilt).
PARALLEL_TILT = 1e-8
# No three points within this (relative) of a common line.
_COLLINEAR_TOL = 1e-9


@dataclass(frozen=True)
class PlanarP4PSteps:
    """Every intermediate quantity of App. B, named as in the paper."""

    T: np.ndarray          # (3,3) collineation, object plane -> image plane (B1)
    inv_T: np.ndarray      # (3,3)
    VLI: np.ndarray        # (3,) vanishing line in the image plane (B2)
    DI: float              # distance of VLI from the principal point (B3)
    tilt: float            # theta, rad (B4)
    VLO: np.ndarray        # (3,) vanishing line in the object plane (B5)
    PPO: np.ndarray        # (3,) the optical axis on the object plane, homogeneous (B6)
    DO: float              # distance of PPO from VLO (B7)
    pan: float             # rad (B8)
    XSGN: int              # (B9)
    YSGN: int              # (B10)
    DCP: float             # (B11)
    centre: np.ndarray     # (3,) XCP, YCP, ZCP (B12-B14)
    parallel: bool         # the image and object planes are parallel

    def as_dict(self) -> dict:
        return {k: (v.tolist() if isinstance(v, np.ndarray) else v)
                for k, v in self.__dict__.items()}


def _collinear_triple(pts) -> bool:
    """True if any three of the four 2-D points are (nearly) collinear."""
    scale = np.max(np.linalg.norm(pts - pts.mean(axis=0), axis=1))
    for i, j, k in ((0, 1, 2), (0, 1, 3), (0, 2, 3), (1, 2, 3)):
        u, v = pts[j] - pts[i], pts[k] - pts[i]
        if abs(u[0] * v[1] - u[1] * v[0]) <= _COLLINEAR_TOL * scale * scale:
            return True
    return False


def collineation(image_xy, object_xy) -> np.ndarray:
    """T with ``k_i [x_i, y_i, 1]' = T [X_i, Y_i, 1]'``, computed as in App. B part 4.

    ``[T]' = inv[Q] * [W] * [P]`` with the rows of Q and P the first three
    object and image points, and W = diag(w1, w2, 1) from the fourth.
    """
    P = np.column_stack([image_xy[:3], np.ones(3)])
    Q = np.column_stack([object_xy[:3], np.ones(3)])
    P4 = np.append(image_xy[3], 1.0)
    Q4 = np.append(object_xy[3], 1.0)
    v1, v2, v3 = np.linalg.solve(P.T, P4)        # [V] = [inv[P]]' * [P4]
    r1, r2, r3 = np.linalg.solve(Q.T, Q4)        # [R] = [inv[Q]]' * [Q4]
    W = np.diag([v1 / r1 * r3 / v3, v2 / r2 * r3 / v3, 1.0])
    return (np.linalg.solve(Q, W @ P)).T         # [T]' = inv[Q] * [W] * [P]


def p4p_planar_steps(image_xy, object_xy, focal):
    """App. B step by step; a :class:`PlanarP4PSteps`, or :class:`NoSolution`.

    Parameters
    ----------
    image_xy : (4, 2) array
        Image-plane points P_i, origin at the principal point, focal-length units.
    object_xy : (4, 2) array
        Object-plane points Q_i (the plane Z = 0).
    focal : float
        Distance from the centre of perspective to the image plane.
    """
    p = as_array(image_xy, "image_xy", (4, 2))
    q = as_array(object_xy, "object_xy", (4, 2))
    f = float(focal)
    if not np.isfinite(f) or f <= 0:
        raise InputError(f"`focal` must be positive and finite, got {focal!r}")
    if _collinear_triple(q):
        return NoSolution("three of the control points are collinear")
    if _collinear_triple(p):
        return NoSolution("three image points are collinear: the centre of "
                          "perspective lies in the object plane")
    T = collineation(p, q)
    inv_T = np.linalg.inv(T)
    e3 = np.array([0.0, 0.0, 1.0])
    VLI = inv_T.T @ e3                                             # B2
    a1, a2, a3 = VLI
    VLO = T.T @ e3                                                 # B5
    b1, b2, b3 = VLO
    PPO = inv_T @ e3                                               # B6 (see Notes)
    c1, c2, c3 = PPO
    tilt = float(np.arctan2(f * np.hypot(a1, a2), abs(a3)))        # B3, B4
    if tilt <= PARALLEL_TILT:
        # parallel planes: T ~ [[s A, t], [0, 0, 1]], A orthogonal, s = f / ZCP
        A = T[:2, :2] / T[2, 2]
        s = np.sqrt(abs(np.linalg.det(A)))
        centre = np.array([c1 / c3, c2 / c3, f / s])
        return PlanarP4PSteps(T, inv_T, VLI, np.inf, 0.0, VLO, PPO, np.inf, 0.0, 1, 1,
                              float(f / s), centre, True)
    DI = float(abs(a3) / np.hypot(a1, a2))                         # B3
    bc = b1 * c1 + b2 * c2 + b3 * c3
    DO = float(abs(bc / (c3 * np.hypot(b1, b2))))                  # B7
    pan = float(np.arctan(-b2 / b1)) if b1 != 0 else float(np.copysign(np.pi / 2, -b2))  # B8
    XSGN = 1 if b1 != 0 and bc / (b1 * c3) < 0 else -1             # B9
    YSGN = 1 if b2 != 0 and bc / (b2 * c3) < 0 else -1             # B10
    DCP = DO * np.sin(tilt)                                        # B11
    centre = np.array([
        XSGN * abs(DCP * np.sin(tilt) * np.cos(pan)) + c1 / c3,    # B12
        YSGN * abs(DCP * np.sin(tilt) * np.sin(pan)) + c2 / c3,    # B13
        DCP * np.cos(tilt),                                        # B14
    ])
    return PlanarP4PSteps(T, inv_T, VLI, DI, tilt, VLO, PPO, DO, pan, XSGN, YSGN,
                          float(DCP), centre, False)


def p4p_planar(image_xy, object_xy, focal):
    """Centre of perspective (3,) in the object-plane frame from four coplanar points.

    The unique solution of App. B with the camera on the +Z side of the
    object plane Z = 0; :class:`NoSolution` (empty, with ``reason``) when three
    of the points are collinear. See :func:`p4p_planar_steps`.

    Examples
    --------
    The paper's example (App. B.5):

    >>> P = [(-0.071263, 0.029665), (-0.053033, -0.006379),
    ...      (-0.014063, 0.061579), (0.080120, -0.030305)]
    >>> Q = [(-30, 80), (-100, -20), (140, 50), (-40, -240)]
    >>> p4p_planar(P, Q, 0.3048).round(3).tolist()
    [-400.202, -300.117, 350.196]
    """
    steps = p4p_planar_steps(image_xy, object_xy, focal)
    return steps.centre if steps else steps
