"""Degenerate and near-degenerate P3P configurations (docs/solvers.md).

* Collinear control points: the triangle ABC has no plane; A1-A3 have a
  one-parameter family of solutions (the CP may turn about the line).
  -> no solution, reason ``"collinear control points"``.
* Centre in the plane of the control points (the three bearings coplanar):
  the tetrahedron is flat, each solution is its own mirror image and A.4's
  lift RL vanishes. -> no solution, reason ``"centre of perspective in the
  plane of the control points"``.
* The danger cylinder: the right circular cylinder through A, B, C whose axis
  is normal to their plane. On it the Jacobian of A1-A3 is singular -- two
  solutions merge -- so near it small errors in the angles move the legs a
  lot. Solutions are still returned (they are the right ones to the accuracy
  the data allow), with a warning.

References
----------
Fischler & Bolles (1981), Sec. III and App. A; E. H. Thompson (1966), "Space
resection: failure cases"; Wolfe, Mathis, Sklair, Magee (1991), "The
perspective view of three points", IEEE PAMI 13(1).
"""

from __future__ import annotations

import numpy as np

from aerial_ldp._validate import as_array, as_bearings
from aerial_ldp.solvers._soa import cross3, dot3, split

__all__ = [
    "triples_ok",
    "collinear",
    "centre_in_plane",
    "triple_reason",
    "triple_reasons",
    "circumcircle",
    "danger_cylinder_distance",
    "danger_cylinder_warning",
    "COLLINEAR",
    "COPLANAR_CENTRE",
]

COLLINEAR = "collinear control points"
COPLANAR_CENTRE = "centre of perspective in the plane of the control points"
# |AB x AC| <= COLLINEAR_TOL * max side^2  ->  collinear
COLLINEAR_TOL = 1e-10
# |det[f_a, f_b, f_c]| <= COPLANAR_TOL  ->  centre in the plane ABC
COPLANAR_TOL = 1e-13
# relative distance to the danger cylinder below which p3p warns
DANGER_TOL = 1e-3


def collinear(X) -> np.ndarray:
    """(K,) bool for points as a nested tuple (``X[i][j]``: coordinate j of point i)."""
    u = [X[1][j] - X[0][j] for j in range(3)]
    v = [X[2][j] - X[0][j] for j in range(3)]
    w = cross3(u, v)
    d = [u[j] - v[j] for j in range(3)]
    longest2 = np.maximum(np.maximum(dot3(u, u), dot3(v, v)), dot3(d, d))
    return dot3(w, w) <= COLLINEAR_TOL**2 * longest2 * longest2


def centre_in_plane(f) -> np.ndarray:
    """(K,) bool for unit bearings as a nested tuple: det[f_a, f_b, f_c] ~ 0."""
    return np.abs(dot3(f[0], cross3(f[1], f[2]))) <= COPLANAR_TOL


def triples_ok(f, X) -> np.ndarray:
    """(K,) bool: not degenerate (nested tuples of unit bearings and points)."""
    return ~(collinear(X) | centre_in_plane(f))


def triple_reasons(bearings, points_world) -> list:
    """Per triple of (K,3,3) bearings and points, why it is degenerate, or None."""
    f = as_bearings(bearings, "bearings", (None, 3, 3))
    X = as_array(points_world, "points_world", (None, 3, 3))
    col, cop = collinear(split(X)), centre_in_plane(split(f))
    return [COLLINEAR if c else COPLANAR_CENTRE if p else None
            for c, p in zip(col, cop, strict=True)]


def triple_reason(bearings, points_world):
    """The reason one triple (bearings (3,3), points (3,3)) is degenerate, or None."""
    return triple_reasons(np.asarray(bearings, float)[None], np.asarray(points_world, float)[None])[0]


def circumcircle(points_world):
    """Centre (3,), radius and unit normal (3,) of the circle through A, B, C."""
    A, B, C = as_array(points_world, "points_world", (3, 3))
    u, v = A - C, B - C
    w = np.cross(u, v)
    w2 = w @ w
    if w2 == 0:
        return C, np.inf, np.array([0.0, 0.0, 1.0])
    centre = C + np.cross(u @ u * v - v @ v * u, w) / (2.0 * w2)
    return centre, float(np.linalg.norm(A - centre)), w / np.sqrt(w2)


def danger_cylinder_distance(points_world, center) -> float:
    """Signed distance of ``center`` from the danger cylinder, in circumradii.

    0 on the cylinder, -1 on its axis, positive outside.
    """
    O, r, n = circumcircle(points_world)
    L = as_array(center, "center", (3,))
    d = L - O
    radial = np.linalg.norm(d - (d @ n) * n)
    return float(radial / r - 1.0)


def danger_cylinder_warning(points_world, center, tol: float = DANGER_TOL):
    """A warning text when ``center`` is within ``tol`` circumradii of the cylinder."""
    dist = danger_cylinder_distance(points_world, center)
    if abs(dist) <= tol:
        return (f"centre of perspective {abs(dist):.1e} circumradii from the danger "
                "cylinder: solutions nearly merge and are sensitive to noise")
    return None
