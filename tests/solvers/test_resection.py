"""Least-squares space resection: convergence, Jacobian, covariance, std devs, bad input."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from scipy.stats import chi2

from aerial_ldp.camera import Camera, Pose, heading_pitch_roll, rotation_from_heading_pitch_roll
from aerial_ldp.solvers.resection import (
    STD_KEYS,
    hpr_covariance,
    pose_std,
    projection_jacobian,
    resection,
)

CAM = Camera(2000, 2000, 2000.0)


def _scene(rng, n=20, hpr=(30.0, 5.0, -3.0)):
    R = rotation_from_heading_pitch_roll(hpr, degrees=True)
    truth = Pose.from_center(R, [10.0, -20.0, 1219.2])
    X = np.column_stack([rng.uniform(-450, 450, (n, 2)), rng.uniform(-30, 30, n)])
    return truth, X, CAM.project(X, truth)


def test_resection_converges_from_bad_start():
    rng = np.random.default_rng(0)
    truth, X, uv = _scene(rng)
    start = Pose.from_center(Rotation.from_rotvec([0.3, -0.2, 0.4]).as_matrix() @ truth.R,
                             truth.center + [250.0, -150.0, -300.0])
    res = resection(uv, X, CAM, start)
    assert res.converged
    assert np.allclose(res.pose.center, truth.center, atol=1e-6)
    assert truth.rotation_angle_to(res.pose) < 1e-9
    assert res.rms < 1e-6


def test_resection_projection_jacobian_matches_finite_differences():
    rng = np.random.default_rng(1)
    truth, X, _ = _scene(rng, n=5)
    _, _, J = projection_jacobian(truth.R, truth.t, X, CAM.focal_px, CAM.principal_point)
    h = 1e-6
    for k in range(6):
        d = np.zeros(6)
        d[k] = h
        C = truth.center

        def uv_of(sign):
            R = Rotation.from_rotvec(sign * d[3:]).as_matrix() @ truth.R
            return CAM.project(X, Pose.from_center(R, C + sign * d[:3]))

        num = (uv_of(1) - uv_of(-1)) / (2 * h)
        assert np.allclose(J[:, :, k], num, rtol=1e-4, atol=1e-6)


def test_resection_covariance_covers_truth_at_nominal_rate():
    rng = np.random.default_rng(2)
    truth, X, uv0 = _scene(rng, n=15)
    d2_centre, d2_all, sig0 = [], [], []
    for _ in range(300):
        uv = uv0 + rng.normal(0, 1.0, uv0.shape)
        res = resection(uv, X, CAM, truth, sigma=1.0)
        e = np.concatenate([res.pose.center - truth.center,
                            Rotation.from_matrix(res.pose.R @ truth.R.T).as_rotvec()])
        d2_all.append(e @ np.linalg.solve(res.covariance, e))
        d2_centre.append(e[:3] @ np.linalg.solve(res.covariance[:3, :3], e[:3]))
        sig0.append(res.sigma0)
    cover3 = np.mean(np.array(d2_centre) <= chi2.ppf(0.95, 3))
    cover6 = np.mean(np.array(d2_all) <= chi2.ppf(0.95, 6))
    assert 0.91 <= cover3 <= 0.99
    assert 0.91 <= cover6 <= 0.99
    assert abs(np.mean(sig0) - 1.0) < 0.05


def test_resection_aposteriori_scaling_by_sigma0():
    rng = np.random.default_rng(3)
    truth, X, uv0 = _scene(rng)
    uv = uv0 + rng.normal(0, 2.0, uv0.shape)
    a = resection(uv, X, CAM, truth, sigma=1.0)                       # a priori (sigma given)
    b = resection(uv, X, CAM, truth)                                  # a posteriori
    assert a.covariance_scale == "apriori" and b.covariance_scale == "aposteriori"
    assert np.allclose(b.covariance, a.covariance * b.sigma0**2, rtol=1e-6)
    assert 1.4 < b.sigma0 < 2.8


def test_resection_pose_std_matches_monte_carlo_attitude():
    rng = np.random.default_rng(4)
    truth, X, uv0 = _scene(rng, n=12)
    hprs, res = [], None
    for _ in range(300):
        res = resection(uv0 + rng.normal(0, 1.0, uv0.shape), X, CAM, truth, sigma=1.0)
        hprs.append(heading_pitch_roll(res.pose))
    std = pose_std(res.pose, res.covariance)
    assert set(std) == set(STD_KEYS)
    mc = np.std(np.array(hprs), axis=0)
    for k, name in enumerate(("heading", "pitch", "roll")):
        assert 0.8 < std[name] / mc[k] < 1.25
    full = hpr_covariance(res.pose, res.covariance)
    assert np.allclose(np.sqrt(np.diag(full))[3:], [std["heading"], std["pitch"], std["roll"]])


def test_resection_bad_input_names_the_argument():
    rng = np.random.default_rng(5)
    truth, X, uv = _scene(rng)
    with pytest.raises(ValueError, match="`pixels`"):
        resection(uv[:-1], X, CAM, truth)
    bad = uv.copy()
    bad[3, 0] = np.nan
    with pytest.raises(ValueError, match="`pixels`"):
        resection(bad, X, CAM, truth)
    with pytest.raises(ValueError, match="`sigma`"):
        resection(uv, X, CAM, truth, sigma=0.0)
    with pytest.raises(ValueError, match="`camera`"):
        resection(uv, X, {"f": 1}, truth)
    with pytest.raises(ValueError, match="`covariance_scale`"):
        resection(uv, X, CAM, truth, covariance_scale="x")


def test_resection_via_solvers_package():
    from aerial_ldp import solvers

    rng = np.random.default_rng(6)
    truth, X, uv = _scene(rng)
    assert solvers.resection(uv, X, CAM, truth).converged
