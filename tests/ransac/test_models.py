"""LineModel, CircleModel, PlaneModel: minimal fits, batch residuals, least squares."""

import numpy as np
import pytest

from aerial_ldp import ransac


def test_line_model_minimal_and_residuals():
    pts = np.array([[0.0, 1.0], [2.0, 5.0], [1.0, 0.0], [1.0, 1.0], [1.0, 1.0]])
    params, idx = ransac.LineModel.minimal_batch(np.array([[0, 1], [3, 4], [0, 2]]), pts)
    assert idx.tolist() == [0, 2]                       # (3, 4) coincide: no line
    line = ransac.LineModel.from_params(params[0])
    assert line.slope_intercept() == pytest.approx((1.0, 2.0))
    # perpendicular distance of (1, 0) from y = 1 + 2x is |2 - 0 + 1| / sqrt(5)
    assert line.residuals(pts)[2] == pytest.approx(3 / np.sqrt(5))
    batch = ransac.LineModel.residuals_batch(params, pts)
    assert batch.shape == (2, 5) and np.allclose(batch[0], line.residuals(pts))


def test_line_model_from_estimate_total_least_squares():
    rng = np.random.default_rng(0)
    x = rng.uniform(-5, 5, 200)
    pts = np.column_stack([x, -0.3 * x + 4 + rng.normal(0, 0.01, 200)])
    a, b = ransac.LineModel.from_estimate(pts).slope_intercept()
    assert a == pytest.approx(4, abs=0.01) and b == pytest.approx(-0.3, abs=0.01)
    failed = ransac.LineModel.from_estimate(np.ones((4, 2)))
    assert not failed and "coincide" in failed.message
    vertical = ransac.LineModel.from_estimate(np.array([[2.0, 0], [2.0, 1], [2.0, 5]]))
    assert vertical.residuals(np.array([[3.0, 7.0]]))[0] == pytest.approx(1.0)


def test_circle_model_three_points_and_collinear():
    pts = np.array([[1.0, 0], [-1.0, 0], [0, 1.0], [0, 0], [2.0, 0]])
    params, idx = ransac.CircleModel.minimal_batch(np.array([[0, 1, 2], [1, 3, 4]]), pts)
    assert idx.tolist() == [0]                          # (−1,0), (0,0), (2,0) collinear
    circle = ransac.CircleModel.from_params(params[0])
    assert circle.center == pytest.approx([0, 0], abs=1e-12) and circle.radius == pytest.approx(1.0)
    assert ransac.CircleModel.from_minimal(pts[[1, 3, 4]]) == []


def test_circle_model_ransac_recovers_arc():
    rng = np.random.default_rng(2)
    t = rng.uniform(0, np.pi, 150)                      # an arc, the paper's example
    pts = np.column_stack([3 + 5 * np.cos(t), -1 + 5 * np.sin(t)]) + rng.normal(0, 0.02, (150, 2))
    pts[:50] = rng.uniform(-5, 10, (50, 2))
    result = ransac.ransac(pts, ransac.CircleModel, 3, 0.1, rng=0)
    assert result.ok
    assert result.model.center == pytest.approx([3, -1], abs=0.02)
    assert result.model.radius == pytest.approx(5, abs=0.02)
    assert result.inliers[50:].mean() > 0.99


def test_circle_model_from_estimate_failure():
    assert not ransac.CircleModel.from_estimate(np.array([[0.0, 0], [1, 1], [2, 2], [3, 3]]))
    assert not ransac.CircleModel.from_estimate(np.zeros((2, 2)))


def test_plane_model_ransac_recovers_plane():
    rng = np.random.default_rng(3)
    xy = rng.uniform(-10, 10, (300, 2))
    z = 0.2 * xy[:, 0] - 0.1 * xy[:, 1] + 3 + rng.normal(0, 0.01, 300)
    pts = np.column_stack([xy, z])
    pts[:90, 2] += rng.uniform(1, 20, 90)
    result = ransac.ransac(pts, ransac.PlaneModel, 3, 0.05, rng=0)
    n = result.model.normal * np.sign(result.model.normal[2])
    assert n == pytest.approx(np.array([-0.2, 0.1, 1]) / np.linalg.norm([-0.2, 0.1, 1]), abs=1e-3)
    assert result.inliers[90:].all() and not result.inliers[:90].any()


def test_plane_model_collinear_sample_is_degenerate():
    pts = np.array([[0.0, 0, 0], [1, 1, 1], [2, 2, 2], [0, 1, 0]])
    _, idx = ransac.PlaneModel.minimal_batch(np.array([[0, 1, 2], [0, 1, 3]]), pts)
    assert idx.tolist() == [1]
    assert not ransac.PlaneModel.from_estimate(pts[:3])
