"""P6P: the 3x4 DLT with Hartley normalisation, for a known camera."""

import numpy as np
import pytest

from aerial_ldp import Camera, solvers
from aerial_ldp.camera import Pose, rotation_from_heading_pitch_roll


def _scene(rng, n=8, relief=60.0):
    R = rotation_from_heading_pitch_roll(rng.uniform(-0.4, 0.4, 3))
    C = np.array([*rng.uniform(-100, 100, 2), 1219.2])       # 4,000 ft
    pose = Pose.from_center(R, C)
    X = np.column_stack([rng.uniform(-500, 500, (n, 2)), rng.uniform(-relief, relief, n)])
    return pose, X


def test_dlt_random_round_trip():
    rng = np.random.default_rng(51)
    cam = Camera.aerial_default()
    for n in (6, 7, 12, 40):
        pose, X = _scene(rng, n)
        got = solvers.dlt(cam.project(X, pose), X, cam)
        np.testing.assert_allclose(got.center, pose.center, atol=1e-6)
        np.testing.assert_allclose(got.R, pose.R, atol=1e-9)


def test_dlt_noisy_pixels_stay_close():
    rng = np.random.default_rng(52)
    cam = Camera.aerial_default()
    pose, X = _scene(rng, 30)
    uv = cam.project(X, pose) + rng.normal(scale=0.5, size=(30, 2))
    got = solvers.dlt(uv, X, cam)
    assert np.linalg.norm(got.center - pose.center) < 5.0
    assert pose.rotation_angle_to(got) < 5e-3


def test_dlt_paper_route_agrees():
    rng = np.random.default_rng(53)
    cam = Camera.aerial_default()
    pose, X = _scene(rng, 6)
    uv = cam.project(X, pose)
    np.testing.assert_allclose(solvers.p6p_paper(uv, X, cam), pose.center, atol=1e-6)


def test_dlt_coplanar_points_no_solution():
    rng = np.random.default_rng(54)
    cam = Camera.aerial_default()
    pose, X = _scene(rng, 10, relief=0.0)
    result = solvers.dlt(cam.project(X, pose), X, cam)
    assert not result and "coplanar" in result.reason


def test_dlt_bad_input():
    cam = Camera.aerial_default()
    X = np.random.default_rng(0).normal(size=(6, 3))
    with pytest.raises(ValueError, match="points_world"):
        solvers.dlt(np.zeros((5, 2)), X[:5], cam)
    with pytest.raises(ValueError, match="pixels"):
        solvers.dlt(np.full((6, 2), np.nan), X, cam)
    with pytest.raises(ValueError, match="camera"):
        solvers.dlt(np.zeros((6, 2)), X, "camera")
