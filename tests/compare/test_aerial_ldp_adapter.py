"""aerial_ldp's own locate behind the peers' signature."""

import numpy as np

from aerial_ldp.compare import estimate_pose
from data_synth.ldp import make_ldp
from tests.compare._helpers import center_error


def test_aerial_ldp_adapter_outliers_recovers_pose_and_covariance(noisy_problem):
    p = noisy_problem
    r = estimate_pose("aerial_ldp", p.points_world, p.pixels, p.camera, seed=0)
    assert r.ok and r.name == "aerial_ldp"
    assert center_error(r, p) < 5.0
    assert (r.inliers & ~p.is_inlier).sum() == 0
    assert r.covariance.shape == (6, 6)
    assert np.all(np.linalg.eigvalsh(r.covariance) > 0)


def test_aerial_ldp_adapter_five_inliers_is_a_weak_pose_four_is_none():
    p = make_ldp(25, n_inliers=5, view="nadir", rng=21)
    r = estimate_pose("aerial_ldp", p.points_world, p.pixels, p.camera, seed=0)
    assert r.ok and r.extra["weak"] and r.extra["covariance_source"]
    e = r.pose.center - p.pose_true.center
    assert e @ np.linalg.solve(r.covariance[:3, :3], e) < 16.27  # inside its 99.9 % ellipsoid
    p = make_ldp(25, n_inliers=4, view="nadir", rng=21)
    r = estimate_pose("aerial_ldp", p.points_world, p.pixels, p.camera, seed=0)
    assert not r and r.pose is None and r.reason


def test_aerial_ldp_adapter_passes_locate_keywords(noisy_problem):
    p = noisy_problem
    r = estimate_pose("aerial_ldp", p.points_world, p.pixels, p.camera, seed=0,
                      sigma=1.0, ellipse_confidence=0.999)
    assert r.ok and center_error(r, p) < 5.0
