"""From the legs of the perspective tetrahedron to a pose (App. A.4).

Three ways, which agree to rounding (``tests/solvers/test_orientation.py``):

* :func:`center_from_legs` + :func:`rotation_from_image_plane` -- the paper's
  construction. The centre L is the intersection R of the planes P1 (normal
  to AB through L), P2 (normal to AC through L) and P3 (through A, B, C),
  lifted off P3 by RL = sqrt(LA^2 - AR^2) along AB x AC, on the side of the
  camera; then the image plane through the three image points fixes the
  optical axis (its normal through L) and one image point fixes the roll.
* :func:`absolute_orientation` -- Kabsch/Umeyama: the rotation that best maps
  the control points onto the points ``leg * bearing`` in the camera frame.
* the triad (orthonormal frame of the control triangle in both frames), the
  vectorised form ``p3p_batch`` uses (:func:`aerial_ldp.solvers.p3p_core.poses_from_legs`).

All return ``cam_from_world`` (x_cam = R X + t).

References
----------
Fischler & Bolles (1981), App. A.4 and Fig. 9; W. Kabsch (1976), S. Umeyama
(1991) for the least-squares rotation.
"""

from __future__ import annotations

import numpy as np

from aerial_ldp.camera import Pose
from aerial_ldp._validate import as_array, as_bearings
from aerial_ldp.errors import InputError

__all__ = [
    "center_from_legs",
    "rotation_from_image_plane",
    "absolute_orientation",
    "pose_from_legs",
]


def _unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def center_from_legs(points_world, legs, *, side="above", bearings=None) -> np.ndarray:
    """Centre of perspective L from the control points and the legs (A.4 (1)-(6)).

    Parameters
    ----------
    points_world : (3, 3) array
        Control points A, B, C (rows), world frame.
    legs : (3,) array
        a = |LA|, b = |LB|, c = |LC|.
    side : {"above", "bearings"}
        Which of the two mirror positions about the plane ABC to return.
        ``"above"`` is the paper's assumption (Sec. III: the camera is above
        the landmarks): the side of larger world Z. ``"bearings"`` uses the
        handedness of the three bearings, which holds for any viewpoint (the
        rotation ``cam_from_world`` keeps det[A-L, B-L, C-L] and
        det[f_a, f_b, f_c] of the same sign).
    bearings : (3, 3) array, optional
        Needed for ``side="bearings"``.

    Returns
    -------
    (3,) array
        L in the world frame.
    """
    X = as_array(points_world, "points_world", (3, 3))
    a, b, c = as_array(legs, "legs", (3,))
    A, B, C = X
    AB, AC = B - A, C - A
    Rab, Rac = np.linalg.norm(AB), np.linalg.norm(AC)
    # (1) P1: normal to AB through Q, the foot of L on AB; AQ = a cos(LAB)
    #     with cos(LAB) = (a^2 + Rab^2 - b^2) / (2 a Rab) (law of cosines).
    n1 = AB / Rab
    d1 = n1 @ A + (a * a + Rab * Rab - b * b) / (2.0 * Rab)
    # (2) P2: normal to AC through L, likewise.
    n2 = AC / Rac
    d2 = n2 @ A + (a * a + Rac * Rac - c * c) / (2.0 * Rac)
    # (3) P3: the plane of A, B, C; normal AB x AC (step 6's cross product).
    cross = np.cross(AB, AC)
    n3 = cross / np.linalg.norm(cross)
    d3 = n3 @ A
    # (4) R = P1 n P2 n P3, the point of P3 closest to L.
    R = np.linalg.solve(np.stack([n1, n2, n3]), np.array([d1, d2, d3]))
    # (5) RL from the right triangle A, R, L.
    RL = np.sqrt(max(a * a - float(np.sum((R - A) ** 2)), 0.0))
    # (6) L = R +- RL * n3, the sign from the side of the camera.
    if side == "above":
        sign = 1.0 if n3[2] >= 0 else -1.0
    elif side == "bearings":
        if bearings is None:
            raise InputError("`bearings` are needed for side='bearings'")
        f = as_bearings(bearings, "bearings", (3, 3))
        # det[A-L, B-L, C-L] for L = R + s RL n3 has the sign of -s (n3 . cross)
        sign = -1.0 if np.linalg.det(f) > 0 else 1.0
    else:
        raise InputError(f"`side` must be 'above' or 'bearings', got {side!r}")
    return R + sign * RL * n3


def rotation_from_image_plane(points_world, center, bearings, focal: float = 1.0) -> np.ndarray:
    """``cam_from_world`` rotation from the image plane (A.4 image orientation (1)-(4)).

    (2) Each image point lies on its ray from L at distance ``focal / f_z``
    (``f`` the unit bearing, ``f_z`` its component along the optical axis);
    (3) the plane through the three image points: its normal through L gives
    the principal point and the optical (Z) axis; (4) the vector from the
    principal point to an image point fixes the rotation about Z.
    """
    X = as_array(points_world, "points_world", (3, 3))
    L = as_array(center, "center", (3,))
    f = as_bearings(bearings, "bearings", (3, 3))
    if np.any(f[:, 2] <= 0):
        raise InputError("`bearings` must point in front of the camera (z > 0)")
    rays = _unit(X - L)
    image_pts = L + (focal / f[:, 2])[:, None] * rays          # (2)
    normal = np.cross(image_pts[1] - image_pts[0], image_pts[2] - image_pts[0])
    normal = normal / np.linalg.norm(normal)                   # (3)
    if normal @ (image_pts[0] - L) < 0:
        normal = -normal                                       # Z axis points forward
    principal = L + (normal @ (image_pts[0] - L)) * normal
    # (4) use the image point farthest from the principal point
    i = int(np.argmax(np.hypot(f[:, 0], f[:, 1]) / f[:, 2]))
    v_world = _unit(image_pts[i] - principal)
    v_cam = _unit(np.array([f[i, 0], f[i, 1], 0.0]))
    z_cam = np.array([0.0, 0.0, 1.0])
    frame_world = np.column_stack([v_world, np.cross(normal, v_world), normal])
    frame_cam = np.column_stack([v_cam, np.cross(z_cam, v_cam), z_cam])
    return frame_cam @ frame_world.T


def absolute_orientation(points_world, points_cam) -> Pose:
    """Least-squares rigid ``cam_from_world`` mapping ``points_world`` onto ``points_cam``.

    Kabsch/Umeyama without scale: centre both sets, SVD of the cross-covariance,
    a reflection turned into a rotation. Exact for three consistent points.
    """
    X = as_array(points_world, "points_world", (None, 3))
    Y = as_array(points_cam, "points_cam", (None, 3))
    if len(X) != len(Y) or len(X) < 3:
        raise InputError("`points_world` and `points_cam` need the same length >= 3")
    mx, my = X.mean(axis=0), Y.mean(axis=0)
    H = (Y - my).T @ (X - mx)
    U, _, Vt = np.linalg.svd(H)
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt)) or 1.0])
    R = U @ D @ Vt
    return Pose(R, my - R @ mx)


def pose_from_legs(points_world, bearings, legs, *, method="triad") -> Pose:
    """Pose from one set of legs: ``"triad"``, ``"kabsch"`` or ``"paper"`` (A.4)."""
    X = as_array(points_world, "points_world", (3, 3))
    f = as_bearings(bearings, "bearings", (3, 3))
    legs = as_array(legs, "legs", (3,))
    if method == "triad":
        from aerial_ldp.solvers.p3p_core import poses_from_legs, split

        origin = X.mean(axis=0)
        R, t = poses_from_legs(split(f[None]), split((X - origin)[None]), np.zeros(1, dtype=int),
                               tuple(legs[:, None]))
        return Pose(R[0], t[0] - R[0] @ origin)
    if method == "kabsch":
        return absolute_orientation(X, legs[:, None] * f)
    if method == "paper":
        L = center_from_legs(X, legs, side="bearings", bearings=f)
        return Pose.from_center(rotation_from_image_plane(X, L, f), L)
    raise InputError(f"`method` must be 'triad', 'kabsch' or 'paper', got {method!r}")
