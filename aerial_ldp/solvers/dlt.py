"""P6P: the 3x4 direct linear transform of Sec. III, for a known camera.

Six or more correspondences in general position fix the 3x4 matrix T that
maps 3-space to the image in homogeneous coordinates (Sec. III: each
correspondence gives three equations and one scale unknown; eliminating the
scale leaves the two rows of the usual DLT). T is found as the null vector
of the 2N x 12 design matrix after Hartley's normalisation of both point
sets; with the calibration K known, ``inv(K) T ~ [R | t]``: the centre is
T's null vector and R the rotation nearest to the left 3x3 block.

:func:`p6p_paper` follows the paper's own route to a unique answer: a
synthetic control point in the plane of three given ones, projected by T,
and App. B's planar solver.

Degenerate: coplanar points (use :func:`p4p_planar`), or points and centre
on a twisted cubic -- the design matrix has a second null vector; the
result is :class:`NoSolution`.

References
----------
Fischler & Bolles (1981), Sec. III (P6P); R. Hartley, "In defense of the
eight-point algorithm", IEEE PAMI 19(6), 1997; Hartley & Zisserman,
*Multiple View Geometry*, 2nd ed., Sec. 7.1.
"""

from __future__ import annotations

import numpy as np

from aerial_ldp.camera import Camera, Pose
from aerial_ldp.errors import InputError
from aerial_ldp._validate import as_array, as_correspondences
from aerial_ldp.solvers._checks import NoSolution

__all__ = ["dlt", "dlt_matrix", "p6p_paper"]

# second-smallest / largest singular value of the normalised design matrix
# below which T is not unique
_RANK_TOL = 1e-9


def _normaliser(pts: np.ndarray) -> np.ndarray:
    """Hartley: centroid to the origin, mean distance sqrt(dim)."""
    dim = pts.shape[1]
    c = pts.mean(axis=0)
    mean_dist = np.mean(np.linalg.norm(pts - c, axis=1))
    s = np.sqrt(dim) / mean_dist if mean_dist > 0 else 1.0
    N = np.eye(dim + 1)
    N[:dim, :dim] *= s
    N[:dim, dim] = -s * c
    return N


def _inputs(pixels, points_world, camera):
    X, uv = as_correspondences(points_world, pixels, min_points=6)
    if not isinstance(camera, Camera):
        raise InputError("`camera` must be an aerial_ldp.Camera")
    camera.require_pinhole("the DLT")
    return uv, X


def dlt_matrix(pixels, points_world):
    """The 3x4 DLT matrix T (``[u, v, 1]' ~ T [X, Y, Z, 1]'``), or NoSolution.

    ``pixels (N, 2)``, ``points_world (N, 3)``, N >= 6; Hartley-normalised,
    returned with unit Frobenius norm.
    """
    uv = as_array(pixels, "pixels", (None, 2))
    X = as_array(points_world, "points_world", (None, 3))
    n = len(X)
    Nx, Nu = _normaliser(X), _normaliser(uv)
    Xh = np.column_stack([X, np.ones(n)]) @ Nx.T
    uh = np.column_stack([uv, np.ones(n)]) @ Nu.T
    A = np.zeros((2 * n, 12))
    A[0::2, 0:4] = Xh
    A[0::2, 8:12] = -uh[:, 0:1] * Xh
    A[1::2, 4:8] = Xh
    A[1::2, 8:12] = -uh[:, 1:2] * Xh
    _, s, Vt = np.linalg.svd(A, full_matrices=False)
    if s[-2] <= _RANK_TOL * s[0]:
        return NoSolution("the 3x4 DLT is not unique: the control points are coplanar "
                          "(use p4p_planar) or lie with the centre on a twisted cubic")
    T = np.linalg.solve(Nu, Vt[-1].reshape(3, 4) @ Nx)
    return T / np.linalg.norm(T)


def _coplanar(X) -> bool:
    s = np.linalg.svd(X - X.mean(axis=0), compute_uv=False)
    return s[2] <= 1e-9 * s[0]


def dlt(pixels, points_world, camera: Camera):
    """Pose (``cam_from_world``) from N >= 6 correspondences by the DLT.

    Parameters
    ----------
    pixels : (N, 2) array
        Pixel positions (the package convention: top-left corner at (0, 0)).
    points_world : (N, 3) array
        Control points, world frame.
    camera : Camera
        The known calibration.

    Returns
    -------
    Pose or NoSolution
        ``NoSolution`` (falsy, with ``reason``) for coplanar points or a
        critical configuration.
    """
    uv, X = _inputs(pixels, points_world, camera)
    if _coplanar(X):
        return NoSolution("coplanar control points: the 3x4 DLT is not unique (use p4p_planar)")
    T = dlt_matrix(uv, X)
    if not isinstance(T, np.ndarray):
        return T
    M = np.linalg.solve(camera.K, T)           # ~ lambda [R | t]
    A = M[:, :3]
    if np.linalg.det(A) < 0:
        M, A = -M, -A
    centre = -np.linalg.solve(A, M[:, 3])      # T's null vector
    U, _, Vt = np.linalg.svd(A)
    R = U @ Vt                                 # nearest rotation (det A > 0)
    pose = Pose.from_center(R, centre)
    depth = pose.transform(X)[:, 2]
    if np.count_nonzero(depth > 0) < len(X) / 2:
        return NoSolution("the control points are behind the camera")
    return pose


def p6p_paper(pixels, points_world, camera: Camera, triple=(0, 1, 2)):
    """Centre (3,) by the paper's route: DLT, a synthetic coplanar point, App. B.

    With T from the DLT, a fourth point D = B + C - A in the plane of the
    control points A, B, C (no three collinear) is projected by T; App. B on
    A, B, C, D in that plane's frame gives the centre, returned in the world
    frame. Returns NoSolution where the DLT or App. B does.
    """
    from aerial_ldp.solvers.p4p_planar import p4p_planar

    uv, X = _inputs(pixels, points_world, camera)
    pose = dlt(uv, X, camera)
    if not pose:
        return pose
    T = dlt_matrix(uv, X)
    A, B, C = X[list(triple)]
    D = B + C - A
    ex = (B - A) / np.linalg.norm(B - A)
    n = np.cross(B - A, C - A)
    n /= np.linalg.norm(n)
    if n @ (pose.center - A) < 0:
        n = -n                                 # App. B puts the centre at Z > 0
    ey = np.cross(n, ex)
    plane = np.array([A, B, C, D])
    obj = np.column_stack([(plane - A) @ ex, (plane - A) @ ey])
    img_h = np.column_stack([plane, np.ones(4)]) @ T.T
    img = img_h[:, :2] / img_h[:, 2:]
    xy = (img - camera.principal_point) / camera.focal_px     # focal = 1
    local = p4p_planar(xy, obj, 1.0)
    if not isinstance(local, np.ndarray):
        return local
    return A + local[0] * ex + local[1] * ey + local[2] * n
