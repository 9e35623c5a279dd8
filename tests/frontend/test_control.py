"""A landmark's ground uncertainty seen from a frame (frontend/control.py)."""

from __future__ import annotations

import numpy as np
import pytest

from aerial_ldp.camera import Camera, Pose
from aerial_ldp.frontend.control import control_covariance_px, largest_sigma

H = 200.0  # the camera's height above the landmarks, m
F = 1000.0


def _nadir():
    # camera x = east, y = south, z = down: looking straight down from (0, 0, H)
    R = np.diag([1.0, -1.0, -1.0])
    return Camera(2000, 2000, F, (1000.0, 1000.0)), Pose.from_center(R, [0.0, 0.0, H])


def test_a_horizontal_error_seen_from_nadir_is_its_ground_size_in_pixels():
    cam, pose = _nadir()
    X = np.array([[0.0, 0.0, 0.0], [60.0, -40.0, 0.0]])
    cov = control_covariance_px(X, cam, pose, 0.5, 0.0)
    # f / H pixels per metre, the same in both axes (near the centre exactly)
    np.testing.assert_allclose(largest_sigma(cov)[0], F * 0.5 / H, rtol=1e-3)
    np.testing.assert_allclose(cov[0], (F * 0.5 / H) ** 2 * np.eye(2), rtol=1e-3, atol=1e-6)


def test_a_height_error_moves_the_image_along_its_ray_and_not_at_nadir():
    cam, pose = _nadir()
    d = np.array([60.0, -80.0])  # 100 m from the nadir point
    X = np.array([[0.0, 0.0, 0.0], [d[0], d[1], 0.0]])
    cov = control_covariance_px(X, cam, pose, 0.0, 0.3)
    sig = largest_sigma(cov)
    assert sig[0] < 1e-6  # straight below: a height error does not move the image
    # r = f d / (H - z): dr/dz = f d / H^2, along the radial line of the image
    np.testing.assert_allclose(sig[1], F * 100.0 / H**2 * 0.3, rtol=1e-3)
    w, v = np.linalg.eigh(cov[1])
    radial = np.array([d[0], -d[1]]) / 100.0  # image y points south
    assert abs(abs(v[:, 1] @ radial) - 1.0) < 1e-6 and w[0] < 1e-6 * w[1]


def test_no_uncertainty_is_no_covariance_and_a_negative_sigma_is_refused():
    cam, pose = _nadir()
    X = np.zeros((3, 3))
    assert not control_covariance_px(X, cam, pose, 0.0, np.zeros(3)).any()
    with pytest.raises(ValueError, match="non-negative"):
        control_covariance_px(X, cam, pose, -1.0, 0.0)
