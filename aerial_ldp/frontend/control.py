"""How well a landmark's own ground position is known, in the pixels of a frame.

A landmark is a control point: its X, Y are where the reference ortho shows
its feature, its height is the DEM's there. Neither is exact. The ortho has
a horizontal accuracy (``ortho_sigma_m``, stated when the database is
built), and the DEM's height at a feature is uncertain by its own stated
accuracy and, above all, by how rough the DEM is under the feature: a roof
edge, a wall, a tree crown in a DSM (each landmark's ``height_sigma_m``,
:func:`aerial_ldp.frontend.terrain.candidate_terrain`'s ``roughness``).

Seen from a frame, a ground error ``dX`` moves the landmark's image by
``J dX`` (``J`` the projection's Jacobian with respect to the point): a
height error moves it along the frame's line of sight, by more the more
oblique the view. The matcher adds the largest variance of ``J S J^T`` to
each match's expected error (``Matches.sigma_px``; the covariance itself is
``Matches.control_cov_px``): RANSAC/LD's search and its least squares use
it, so a landmark on a rough DSM weighs less and the pose's standard
deviations hold its share. The final consensus test holds each match to the
correlator's own expected error alone (:mod:`aerial_ldp.georef.passes`): a
landmark whose height is off by more than that is left out, as the paper
leaves out the database's gross errors.

Measured on the real UAV frames of the benchmarks (docs/benchmarks.md,
``odm``): a metre of height moves a landmark 3.7-4.5 px in these frames; of
89 matches (the four frames, one prior each), 9 of the 10 gross ones lay
where the DSM leaves the feature's plane by more than 0.75 m (38 matches),
1 of 51 on smoother ground, and the correct matches' median error grows
from 0.5-0.6 px to 0.8-1.0 px from the one to the other; the correct
matches' errors were 2.5 times their claimed ones (RMS of the ratio, frame
0140) before this term, 1.2 times with it.

References
----------
Fischler & Bolles (1981), Sec. IV.E (landmarks with known ground
coordinates; the standard deviations of the camera parameters); Wolf,
*Elements of Photogrammetry* (1974): control points of a given accuracy in
space resection.
"""

from __future__ import annotations

import numpy as np

from aerial_ldp.camera import Camera, Pose

__all__ = ["control_covariance_px", "largest_sigma"]

# finite-difference step of the projection's Jacobian, m: far below a landmark's range
_STEP_M = 0.05


def control_covariance_px(points_world: np.ndarray, camera: Camera, pose: Pose,
                          horizontal_m: float | np.ndarray, vertical_m: float | np.ndarray
                          ) -> np.ndarray:
    """(N, 2, 2) the image covariance (px^2) a landmark's ground uncertainty alone makes.

    Parameters
    ----------
    points_world : (N, 3) array
        Landmarks in the local ENU frame (m).
    camera : Camera
    pose : Pose
        ``cam_from_world`` the frame is seen from (the prior's, or a pass's).
    horizontal_m : float or (N,) array
        Standard deviation of each landmark's east and north, m.
    vertical_m : float or (N,) array
        Standard deviation of each landmark's height, m.

    Returns
    -------
    (N, 2, 2) array
        ``J diag(h^2, h^2, v^2) J^T``; 0 where both sigmas are 0, NaN where
        the point does not project.
    """
    X = np.asarray(points_world, dtype=float).reshape(-1, 3)
    n = len(X)
    h = np.broadcast_to(np.asarray(horizontal_m, dtype=float), (n,))
    v = np.broadcast_to(np.asarray(vertical_m, dtype=float), (n,))
    if np.any(h < 0) or np.any(v < 0):
        raise ValueError("`horizontal_m` and `vertical_m` must be non-negative")
    out = np.zeros((n, 2, 2))
    todo = (h > 0) | (v > 0)
    if not todo.any():
        return out
    Xt = X[todo]
    base = camera.project(Xt, pose)
    J = np.empty((len(Xt), 2, 3))
    for k in range(3):  # three axes, each vectorised over the points
        step = np.zeros(3)
        step[k] = _STEP_M
        J[:, :, k] = (camera.project(Xt + step, pose) - base) / _STEP_M
    s2 = np.stack([h[todo] ** 2, h[todo] ** 2, v[todo] ** 2], axis=1)  # (M, 3)
    out[todo] = np.einsum("nik,nk,njk->nij", J, s2, J)
    return out


def largest_sigma(cov: np.ndarray) -> np.ndarray:
    """(N,) square root of the largest eigenvalue of each symmetric 2 x 2 of ``cov``."""
    half_tr = 0.5 * (cov[:, 0, 0] + cov[:, 1, 1])
    det = cov[:, 0, 0] * cov[:, 1, 1] - cov[:, 0, 1] ** 2
    return np.sqrt(half_tr + np.sqrt(np.maximum(half_tr ** 2 - det, 0.0)))
