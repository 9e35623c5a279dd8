"""OpenCV 5.1: ``cv2.solvePnPRansac`` with SOLVEPNP_AP3P, and with USAC_MAGSAC.

Conventions checked against OpenCV 5.1 (tests/compare/test_opencv_adapter.py):

* Pixels: OpenCV puts the centre of the top-left pixel at (0, 0), half a pixel
  from this package's (0.5, 0.5). :func:`to_opencv` subtracts 0.5 from the
  pixels *and* from the principal point, so the two stay consistent; a shift
  of one without the other would move the centre by ~0.3 m at 4,000 ft.
* Threshold: ``reprojectionError`` (classic) and ``UsacParams.threshold`` are
  reprojection errors in pixels.
* Pose: ``rvec, tvec`` map object (world) to camera: ``cam_from_world``.
* Two variants: ``'ap3p'`` is the classic RANSAC with the AP3P minimal solver
  (final fit on the inliers by EPnP + LM, as OpenCV documents); ``'magsac'`` is
  the USAC framework with MAGSAC++ scoring (``flags=cv2.USAC_MAGSAC``).
* Randomness: the classic RANSAC draws from ``cv::theRNG()``, seeded through
  ``cv2.setRNGSeed``; USAC is seeded from the same call.
* No covariance is returned.

References
----------
Ke & Roumeliotis (2017), AP3P; Barath et al. (2020), MAGSAC++.
"""

from __future__ import annotations

import time

import cv2
import numpy as np

from aerial_ldp.camera import Camera, Pose
from aerial_ldp.compare._result import PeerResult

__all__ = ["estimate_ap3p", "estimate_magsac", "to_opencv", "OPENCV_PIXEL_OFFSET"]

# this package's pixel coordinates minus OpenCV's, for the same image point
OPENCV_PIXEL_OFFSET = 0.5


def to_opencv(pixels, camera: Camera) -> tuple[np.ndarray, np.ndarray]:
    """Pixels (N, 2) and K (3, 3) in OpenCV's convention (top-left pixel centre at 0)."""
    K = camera.K.copy()
    K[0, 2] -= OPENCV_PIXEL_OFFSET
    K[1, 2] -= OPENCV_PIXEL_OFFSET
    return np.ascontiguousarray(pixels - OPENCV_PIXEL_OFFSET, dtype=np.float64), K


def _result(name, n, ok, rvec, tvec, inliers, dt) -> PeerResult:
    if not ok or rvec is None or inliers is None or len(inliers) < 3:
        return PeerResult.failure(name, n, "OpenCV found no pose", dt)
    R, _ = cv2.Rodrigues(np.asarray(rvec, dtype=float).reshape(3))
    t = np.asarray(tvec, dtype=float).reshape(3)
    if not (np.all(np.isfinite(R)) and np.all(np.isfinite(t))):
        return PeerResult.failure(name, n, "OpenCV returned a non-finite pose", dt)
    mask = np.zeros(n, dtype=bool)
    mask[np.asarray(inliers).reshape(-1)] = True
    return PeerResult(name, Pose(R, t), mask, None, dt, True, "")


def _solve_pnp_ransac(name, flags, points_world, pixels, camera: Camera, *, threshold_px: float,
                      confidence: float, max_iterations: int, seed: int) -> PeerResult:
    uv, K = to_opencv(pixels, camera)
    X = np.ascontiguousarray(points_world, dtype=np.float64)
    cv2.setRNGSeed(int(seed))
    t0 = time.perf_counter()
    ok, rvec, tvec, inliers = cv2.solvePnPRansac(
        X, uv, K, None, iterationsCount=int(max_iterations),
        reprojectionError=float(threshold_px), confidence=float(confidence),
        flags=flags)
    dt = time.perf_counter() - t0
    return _result(name, len(X), ok, rvec, tvec, inliers, dt)


def estimate_ap3p(points_world, pixels, camera: Camera, *, threshold_px: float,
                  confidence: float, max_iterations: int, seed: int) -> PeerResult:
    """``cv2.solvePnPRansac`` with the AP3P minimal solver (classic RANSAC loop)."""
    return _solve_pnp_ransac("opencv_ap3p", cv2.SOLVEPNP_AP3P, points_world, pixels, camera,
                             threshold_px=threshold_px, confidence=confidence,
                             max_iterations=max_iterations, seed=seed)


def estimate_magsac(points_world, pixels, camera: Camera, *, threshold_px: float,
                    confidence: float, max_iterations: int, seed: int) -> PeerResult:
    """``cv2.solvePnPRansac`` with ``USAC_MAGSAC`` (OpenCV's USAC framework)."""
    return _solve_pnp_ransac("opencv_magsac", cv2.USAC_MAGSAC, points_world, pixels, camera,
                             threshold_px=threshold_px, confidence=confidence,
                             max_iterations=max_iterations, seed=seed)
