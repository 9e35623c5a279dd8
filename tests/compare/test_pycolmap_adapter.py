"""pycolmap adapter: pose, inliers, threshold units and covariance ordering."""

import numpy as np

from aerial_ldp.compare import estimate_pose, oracle
from aerial_ldp.compare.pycolmap_adapter import colmap_covariance_to_ours
from data_synth.ldp import make_ldp
from tests.compare._helpers import center_error, rotation_error


def test_pycolmap_adapter_clean_problem_exact(clean_problem):
    p = clean_problem
    r = estimate_pose("pycolmap", p.points_world, p.pixels, p.camera, seed=0)
    assert r.ok and r.inliers.all()
    assert center_error(r, p) < 1e-3
    assert rotation_error(r, p) < 1e-6


def test_pycolmap_adapter_outliers_recovers_pose_and_inliers(noisy_problem):
    p = noisy_problem
    r = estimate_pose("pycolmap", p.points_world, p.pixels, p.camera, threshold_px=4.0, seed=0)
    assert r.ok
    assert center_error(r, p) < 5.0
    assert (r.inliers & ~p.is_inlier).sum() == 0
    assert r.inliers.sum() >= 0.9 * p.n_inliers
    assert r.covariance.shape == (6, 6)


def test_pycolmap_adapter_threshold_is_in_pixels(noisy_problem):
    p = noisy_problem
    r = estimate_pose("pycolmap", p.points_world, p.pixels, p.camera, threshold_px=1.0, seed=0)
    err = np.linalg.norm(p.camera.project(p.points_world, r.pose) - p.pixels, axis=1)
    # about the inliers within 1 px of the refined pose, not within 1 normalised unit
    assert abs(int(r.inliers.sum()) - int((err < 1.0).sum())) <= 3
    assert r.inliers.sum() < p.n_inliers


def test_pycolmap_adapter_covariance_matches_oracle_in_our_ordering():
    # With tiny noise pycolmap's Cauchy loss weighs every residual ~1, so its
    # (J^T J)^-1 for unit pixel noise must equal the oracle's at the same pose
    # and inliers, once converted: a wrong ordering, a missed factor 2 on the
    # quaternion tangent or a right- instead of left-perturbation breaks this.
    p = make_ldp(80, 0.25, view="oblique", noise_px=0.01, rng=13)
    r = estimate_pose("pycolmap", p.points_world, p.pixels, p.camera, seed=0)
    o = oracle(p.points_world, p.pixels, p.camera, r.inliers, r.pose, sigma_px=1.0)
    scale = np.sqrt(np.outer(np.diag(o.covariance), np.diag(o.covariance)))
    np.testing.assert_allclose(r.covariance / scale, o.covariance / scale, atol=2e-3)


def test_pycolmap_covariance_conversion_doubles_quaternion_tangent():
    from aerial_ldp.camera import Pose

    pose = Pose.from_center(np.eye(3), [0.0, 0.0, 0.0])  # t = 0: no coupling
    cov = np.diag([1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
    ours = colmap_covariance_to_ours(pose, cov)
    np.testing.assert_allclose(np.diag(ours), [4.0, 5.0, 6.0, 4.0, 8.0, 12.0])
