"""OpenCV adapters (AP3P and USAC_MAGSAC): pose, inliers, the half-pixel convention."""

import cv2
import numpy as np
import pytest

from aerial_ldp.compare import estimate_pose
from aerial_ldp.compare.opencv_adapter import OPENCV_PIXEL_OFFSET, to_opencv
from tests.compare._helpers import center_error, rotation_error


@pytest.mark.parametrize("name", ["opencv_ap3p", "opencv_magsac"])
def test_opencv_adapter_clean_problem_exact(name, clean_problem):
    p = clean_problem
    r = estimate_pose(name, p.points_world, p.pixels, p.camera, seed=0)
    assert r.ok and r.inliers.all()
    assert center_error(r, p) < 1e-2
    assert rotation_error(r, p) < 1e-5


@pytest.mark.parametrize("name", ["opencv_ap3p", "opencv_magsac"])
def test_opencv_adapter_outliers_recovers_pose(name, noisy_problem):
    p = noisy_problem
    r = estimate_pose(name, p.points_world, p.pixels, p.camera, threshold_px=4.0, seed=0)
    assert r.ok
    assert center_error(r, p) < 5.0
    assert (r.inliers & ~p.is_inlier).sum() == 0
    # inliers of the best minimal-sample model (OpenCV does not re-score after its refit)
    assert r.inliers.sum() >= 0.8 * p.n_inliers


def test_opencv_to_opencv_shifts_pixels_and_principal_point(clean_problem):
    p = clean_problem
    uv, K = to_opencv(p.pixels, p.camera)
    assert OPENCV_PIXEL_OFFSET == 0.5
    np.testing.assert_allclose(p.pixels - uv, 0.5)
    np.testing.assert_allclose(p.camera.principal_point - K[:2, 2], 0.5)
    # OpenCV's own projection with the converted K lands on the converted pixels
    rvec, _ = cv2.Rodrigues(p.pose_true.R)
    proj, _ = cv2.projectPoints(p.points_world, rvec, p.pose_true.t, K, None)
    np.testing.assert_allclose(proj.reshape(-1, 2), uv, atol=1e-6)


def test_opencv_half_pixel_shift_would_bias_the_pose(clean_problem):
    # The adapter is exact on noise-free data; shifting the pixels by 0.5 px
    # without the principal point (the bug the conversion prevents) moves the
    # centre by decimetres at 4,000 ft.
    p = clean_problem
    good = estimate_pose("opencv_ap3p", p.points_world, p.pixels, p.camera, seed=0)
    assert center_error(good, p) < 1e-2
    uv, K = to_opencv(p.pixels, p.camera)
    ok, rvec, tvec, _ = cv2.solvePnPRansac(p.points_world, uv, p.camera.K, None,
                                           reprojectionError=4.0, flags=cv2.SOLVEPNP_AP3P)
    R, _ = cv2.Rodrigues(rvec)
    biased_center = -R.T @ tvec.reshape(3)
    assert ok and np.linalg.norm(biased_center - p.pose_true.center) > 0.1
