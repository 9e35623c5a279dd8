"""pycolmap 4.2.1: ``estimate_and_refine_absolute_pose`` (LO-RANSAC P3P + EPnP, Ceres refinement).

Conventions checked against pycolmap 4.2.1 (tests/compare/test_pycolmap_adapter.py):

* Pixels: COLMAP puts the centre of the top-left pixel at (0.5, 0.5), as this
  package does, so pixels and principal point pass unchanged.
* Threshold: ``RANSACOptions.max_error`` is a reprojection error in pixels
  (image space since COLMAP 3.12; earlier lines used other units).
* Pose: ``cam_from_world`` (Rigid3d: quaternion x, y, z, w then translation).
* Covariance (``return_covariance=True``): 6 x 6 over the Ceres tangent space
  of ``Rigid3d.params``, i.e. (dq, dt) with Ceres' EigenQuaternionManifold
  ``q <- Exp(dq) * q``, where that Exp is the quaternion ``(cos|dq|,
  sin|dq| dq/|dq|)`` -- a rotation by ``2|dq|`` about the camera axes --
  so the rotation vector is ``theta = 2 dq``; then the translation t. It is
  computed for unit pixel noise (no variance-factor scaling) with the Cauchy
  loss of the refinement. :func:`estimate` converts it to this package's
  (X, Y, Z, theta) ordering (aerial_ldp.compare.PeerResult).

References
----------
Schoenberger & Frahm (2016), "Structure-from-Motion Revisited" (COLMAP).
"""

from __future__ import annotations

import time

import numpy as np

from aerial_ldp.camera import Camera, Pose
from aerial_ldp.compare._result import PeerResult, covariance_from_rotation_translation

__all__ = ["estimate", "to_colmap_camera", "colmap_covariance_to_ours"]

NAME = "pycolmap"


def to_colmap_camera(camera: Camera):
    """A pycolmap SIMPLE_PINHOLE camera; same pixel convention, no shift."""
    import pycolmap

    cx, cy = camera.principal_point
    return pycolmap.Camera(model="SIMPLE_PINHOLE", width=camera.width, height=camera.height,
                           params=[camera.focal_px, cx, cy])


def colmap_covariance_to_ours(pose: Pose, cov_colmap: np.ndarray) -> np.ndarray:
    """(6, 6) covariance of (X, Y, Z, theta) from COLMAP's (dq, dt) tangent covariance."""
    S = np.diag([2.0, 2.0, 2.0, 1.0, 1.0, 1.0])  # theta = 2 dq
    return covariance_from_rotation_translation(pose, S @ cov_colmap @ S)


def estimate(points_world, pixels, camera: Camera, *, threshold_px: float,
             confidence: float, max_iterations: int, seed: int) -> PeerResult:
    import pycolmap

    n = len(points_world)
    opts = pycolmap.AbsolutePoseEstimationOptions()
    opts.ransac.max_error = float(threshold_px)
    opts.ransac.confidence = float(confidence)
    opts.ransac.max_num_trials = int(max_iterations)
    opts.ransac.min_num_trials = min(opts.ransac.min_num_trials, int(max_iterations))
    opts.ransac.random_seed = int(seed)
    opts.ransac.num_threads = 1
    # LO-RANSAC stops early only above min_inlier_ratio; keep it below the
    # grid's hardest case (20 % inliers) so that it does not give up.
    opts.ransac.min_inlier_ratio = 0.01
    cam = to_colmap_camera(camera)
    t0 = time.perf_counter()
    out = pycolmap.estimate_and_refine_absolute_pose(pixels, points_world, cam, opts,
                                                     return_covariance=True)
    dt = time.perf_counter() - t0
    if out is None:
        return PeerResult.failure(NAME, n, "pycolmap found no pose", dt)
    rig = out["cam_from_world"]
    pose = Pose(rig.rotation.matrix(), np.asarray(rig.translation, dtype=float))
    cov = out.get("covariance")
    cov = None if cov is None else colmap_covariance_to_ours(pose, np.asarray(cov))
    inliers = np.asarray(out["inlier_mask"], dtype=bool).reshape(-1)
    return PeerResult(NAME, pose, inliers, cov, dt, True, "",
                      {"num_inliers": int(out["num_inliers"])})
