"""PoseLib adapter: pose, inliers, threshold units."""

import numpy as np

from aerial_ldp.compare import estimate_pose
from tests.compare._helpers import center_error, rotation_error


def test_poselib_adapter_clean_problem_exact(clean_problem):
    p = clean_problem
    r = estimate_pose("poselib", p.points_world, p.pixels, p.camera, seed=0)
    assert r.ok and r.inliers.all() and r.covariance is None
    assert center_error(r, p) < 1e-3
    assert rotation_error(r, p) < 1e-6


def test_poselib_adapter_outliers_recovers_pose_and_inliers(noisy_problem):
    p = noisy_problem
    r = estimate_pose("poselib", p.points_world, p.pixels, p.camera, threshold_px=4.0, seed=0)
    assert r.ok
    assert center_error(r, p) < 5.0
    np.testing.assert_array_equal(r.inliers, p.is_inlier)


def test_poselib_adapter_threshold_is_in_pixels(noisy_problem):
    p = noisy_problem
    r = estimate_pose("poselib", p.points_world, p.pixels, p.camera, threshold_px=1.0, seed=0)
    err = np.linalg.norm(p.camera.project(p.points_world, r.pose) - p.pixels, axis=1)
    assert abs(int(r.inliers.sum()) - int((err < 1.0).sum())) <= 3
