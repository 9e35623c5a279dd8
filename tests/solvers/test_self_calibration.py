"""Resection with the interior orientation as weighted observations."""

import numpy as np
import pytest

from aerial_ldp.camera import Camera, Pose, rotation_from_heading_pitch_roll
from aerial_ldp.errors import InputError
from aerial_ldp.camera import IntrinsicsPrior
from aerial_ldp.solvers.self_calibration import resection_with_intrinsics

GIVEN = Camera.from_colmap("OPENCV", 1368, 912, [914.0, 912.0, 684.0, 456.0,
                                                 -0.26, 0.11, 0.0, 0.0])
# the flight's real camera: 0.6 % longer focal, principal point 4 and -3 px off
TRUE = Camera.from_colmap("OPENCV", 1368, 912, [914.0 * 1.006, 912.0 * 1.006, 688.0, 453.0,
                                                -0.26, 0.11, 0.0, 0.0])


def _problem(seed, n=25):
    rng = np.random.default_rng(seed)
    pose = Pose.from_center(rotation_from_heading_pitch_roll(np.radians([30.0, 30.0, 2.0])),
                            [0.0, -60.0, 100.0])
    uv_true = np.column_stack([rng.uniform(60, 1308, n), rng.uniform(60, 852, n)])
    rays = (pose.R.T @ TRUE.bearings(uv_true).T).T
    h = rng.uniform(0.0, 8.0, n)  # terrain and roofs
    t = (h - pose.center[2]) / rays[:, 2]
    X = pose.center + t[:, None] * rays
    sigma = np.full(n, 0.5)
    uv = TRUE.project(X, pose) + rng.normal(0, 0.5, (n, 2))
    return X, uv, sigma, pose


def _d2(fit, pose):
    e = fit.pose.center - pose.center
    return float(e @ np.linalg.solve(fit.covariance[:3, :3], e))


def test_a_camera_held_exact_biases_the_pose_and_its_sigmas_do_not_say_so():
    exact = [_d2(resection_with_intrinsics(*_problem(k)[:3], GIVEN, _problem(k)[3],
                                           IntrinsicsPrior()), _problem(k)[3]) for k in range(8)]
    free = [_d2(resection_with_intrinsics(*_problem(k)[:3], GIVEN, _problem(k)[3],
                                          IntrinsicsPrior(0.01, 8.0)), _problem(k)[3])
            for k in range(8)]
    # chi-square, 3 dof: 99.9 % below 16.3; honest d^2 average 3
    assert np.median(exact) > 16.3
    assert np.median(free) < 7.8 and max(free) < 16.3


def test_the_correction_recovers_the_true_camera_within_its_std():
    X, uv, sigma, pose = _problem(0, n=60)
    fit = resection_with_intrinsics(X, uv, sigma, GIVEN, pose, IntrinsicsPrior(0.02, 20.0))
    c, s = fit.correction, fit.correction_std
    assert abs(c["focal_rel"] - 0.006) < 3 * s["focal_rel"] and s["focal_rel"] < 0.004
    np.testing.assert_array_less(np.abs(c["principal_point_px"] - [4.0, -3.0]),
                                 3 * s["principal_point_px"])
    assert c["k1"] == c["k2"] == 0.0 and s["k1"] == s["k2"] == 0.0  # held
    assert fit.camera.focal_px == pytest.approx(914.0 * (1 + c["focal_rel"]))
    assert 0.7 < fit.sigma0 < 1.3


def test_k1_on_a_pinhole_adds_radial_terms_and_zero_sigmas_hold_the_camera():
    X, uv, sigma, pose = _problem(1)
    pin = Camera(1368, 912, 914.0)
    fit = resection_with_intrinsics(X, uv, sigma, pin, pose, IntrinsicsPrior(0.05, 10.0, 0.3))
    assert fit.camera.model == "RADIAL" and fit.correction["k1"] < -0.1
    assert fit.correction["k2"] == 0.0  # held (no sigma)
    both = resection_with_intrinsics(X, uv, sigma, pin, pose,
                                     IntrinsicsPrior(0.05, 10.0, 0.3, 0.3))
    # the true lens: k1 -0.26, k2 0.11
    assert abs(both.correction["k1"] + 0.26) < 3 * both.correction_std["k1"]
    assert abs(both.correction["k2"] - 0.11) < 3 * both.correction_std["k2"]
    held = resection_with_intrinsics(X, uv, sigma, TRUE, pose, IntrinsicsPrior())
    np.testing.assert_array_equal(held.camera.params, TRUE.params)
    assert _d2(held, pose) < 16.3


def test_bad_arguments_are_named():
    X, uv, sigma, pose = _problem(2, n=4)
    with pytest.raises(InputError, match="focal_rel"):
        IntrinsicsPrior(focal_rel=-1.0)
    with pytest.raises(InputError, match="cannot determine the pose"):
        resection_with_intrinsics(X[:3], uv[:3], sigma[:3], GIVEN, pose,
                                  IntrinsicsPrior(0.01, 5, 0.1))
    with pytest.raises(InputError, match="must match"):
        resection_with_intrinsics(X, uv[:2], sigma, GIVEN, pose, IntrinsicsPrior(0.01))


def test_held_exact_it_is_the_space_resection_in_the_same_parameters():
    # the covariance's convention is resection's: centre, then the left perturbation of
    # the solution's rotation, whatever the start (0.3 rad off here)
    from scipy.spatial.transform import Rotation

    from aerial_ldp.solvers.resection import resection

    X, _, _, pose = _problem(3)
    pin = Camera(1368, 912, 914.0)
    uv = pin.project(X, pose) + np.random.default_rng(3).normal(0, 0.5, (len(X), 2))
    sigma = np.full(len(X), 0.6)  # sigma0 below 1: neither covariance is rescaled
    start = Pose.from_center(Rotation.from_rotvec([0.3, -0.3, 0.3]).as_matrix() @ pose.R,
                             pose.center + [3.0, -2.0, 4.0])
    a = resection_with_intrinsics(X, uv, sigma, pin, start, IntrinsicsPrior())
    b = resection(uv, X, pin, start, sigma=sigma, covariance_scale="apriori")
    assert a.sigma0 < 1
    np.testing.assert_allclose(a.pose.center, b.pose.center, atol=1e-5)
    np.testing.assert_allclose(a.covariance, b.covariance, rtol=1e-4,
                               atol=1e-6 * np.abs(b.covariance).max())


def _with_pose_prior(k, n=8):
    """A problem whose matches claim 0.5 px but are 1 px off, and a pose prior as stated."""
    from scipy.spatial.transform import Rotation

    X, uv, sigma, pose = _problem(k, n=n)
    rng = np.random.default_rng(100 + k)
    uv = uv + rng.normal(0, 0.5 * np.sqrt(3), uv.shape)
    c_prior = pose.center + rng.normal(0, 0.3, 3)
    r_prior = Rotation.from_rotvec(rng.normal(0, np.radians(0.2), 3)).as_matrix() @ pose.R

    def rows(R, C):
        return np.r_[(C - c_prior) / 0.3,
                     Rotation.from_matrix(R @ r_prior.T).as_rotvec() / np.radians(0.2)]
    return X, uv, sigma, pose, rows


def test_the_variance_factor_is_the_matches_own_and_never_scales_the_priors():
    # matches at 1 px that claim 0.5: their variance factor is 4, whatever the camera's and
    # the pose's prior rows (which the old count took as observations: 2.7 on average)
    s0sq = [resection_with_intrinsics(*_with_pose_prior(k)[:3], TRUE, _with_pose_prior(k)[3],
                                      IntrinsicsPrior(0.01, 5.0),
                                      pose_rows=_with_pose_prior(k)[4]).sigma0 ** 2
            for k in range(40)]
    assert 3.3 < np.mean(s0sq) < 4.7
    # the covariance is that of the matches' sigmas widened by sigma0, the priors as given
    X, uv, sigma, pose, rows = _with_pose_prior(0)
    fit = resection_with_intrinsics(X, uv, sigma, TRUE, pose, IntrinsicsPrior(0.01, 5.0),
                                    pose_rows=rows)
    assert fit.sigma0 > 1
    widened = resection_with_intrinsics(X, uv, sigma * fit.sigma0, TRUE, pose,
                                        IntrinsicsPrior(0.01, 5.0), pose_rows=rows)
    # (the widened matches' own factor is about 1, not exactly: the priors now weigh more)
    assert 0.9 < widened.sigma0 < 1.1
    np.testing.assert_allclose(fit.covariance, widened.covariance, rtol=0.05,
                               atol=1e-4 * np.abs(widened.covariance).max())
    np.testing.assert_allclose(fit.pose.center, widened.pose.center, atol=0.01)
