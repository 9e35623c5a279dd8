"""PoseLib 2.0.5: ``estimate_absolute_pose`` (LO-MSAC with P3P, then bundle refinement).

Conventions checked against PoseLib 2.0.5 (tests/compare/test_poselib_adapter.py):

* Camera: a COLMAP-style model, ``poselib.Camera('SIMPLE_PINHOLE', [f, cx, cy],
  width, height)``; projection is ``f x/z + c``, so with the principal point
  given in this package's convention (pixel centres at +0.5) the pixels pass
  unchanged.
* Threshold: ``RansacOptions.max_reproj_error`` is in pixels.
* Pose: ``CameraPose`` is ``cam_from_world`` (``R``, ``t``).
* No covariance is returned.

References
----------
Larsson & contributors, PoseLib (github.com/PoseLib/PoseLib).
"""

from __future__ import annotations

import time

import numpy as np

from aerial_ldp.camera import Camera, Pose
from aerial_ldp.compare._result import PeerResult

__all__ = ["estimate", "to_poselib_camera"]

NAME = "poselib"


def to_poselib_camera(camera: Camera):
    import poselib

    cx, cy = camera.principal_point
    return poselib.Camera("SIMPLE_PINHOLE", [camera.focal_px, cx, cy], camera.width,
                          camera.height)


def estimate(points_world, pixels, camera: Camera, *, threshold_px: float,
             confidence: float, max_iterations: int, seed: int) -> PeerResult:
    import poselib

    n = len(points_world)
    ransac = {
        "max_reproj_error": float(threshold_px),
        "success_prob": float(confidence),
        "max_iterations": int(max_iterations),
        "min_iterations": min(1000, int(max_iterations)),
        "seed": int(seed),
    }
    cam = to_poselib_camera(camera)
    t0 = time.perf_counter()
    pose_pl, info = poselib.estimate_absolute_pose(pixels, points_world, cam, ransac, {})
    dt = time.perf_counter() - t0
    inliers = np.asarray(info.get("inliers", np.zeros(n, dtype=bool)), dtype=bool).reshape(-1)
    if inliers.size != n:
        inliers = np.zeros(n, dtype=bool)
    R = np.asarray(pose_pl.R, dtype=float)
    t = np.asarray(pose_pl.t, dtype=float)
    # PoseLib always returns a pose object; an empty consensus means it found nothing.
    if info.get("num_inliers", int(inliers.sum())) < 3 or not np.all(np.isfinite(R)):
        return PeerResult.failure(NAME, n, "PoseLib found no consensus", dt)
    pose = Pose(R, t)
    return PeerResult(NAME, pose, inliers, None, dt, True, "",
                      {"iterations": int(info.get("iterations", -1))})
