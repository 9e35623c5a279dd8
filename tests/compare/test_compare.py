"""The common signature, the oracle and the bad-input paths."""

import numpy as np
import pytest

from aerial_ldp.compare import PEERS, PeerResult, estimate_pose, oracle, rotation_error_vector
from data_synth.ldp import make_ldp


def test_compare_oracle_clean_problem_returns_truth(clean_problem):
    p = clean_problem
    o = oracle(p.points_world, p.pixels, p.camera, p.is_inlier, p.pose_true)
    assert o.ok
    np.testing.assert_allclose(o.pose.center, p.pose_true.center, atol=1e-6)
    np.testing.assert_allclose(rotation_error_vector(o.pose, p.pose_true), 0.0, atol=1e-9)


def test_compare_oracle_covariance_predicts_its_scatter():
    # Over many noisy draws of one geometry the oracle's centre scatters as its
    # covariance says (normalised squared error averages 3 for 3 dof).
    d2 = []
    for seed in range(60):
        p = make_ldp(30, 0.3, view="nadir", heading_deg=0.0, rng=seed)
        o = oracle(p.points_world, p.pixels, p.camera, p.is_inlier, p.pose_true)
        e = o.pose.center - p.pose_true.center
        d2.append(e @ np.linalg.solve(o.covariance[:3, :3], e))
    assert 2.2 < np.mean(d2) < 3.9


def test_compare_oracle_uses_only_true_inliers(noisy_problem):
    p = noisy_problem
    o = oracle(p.points_world, p.pixels, p.camera, p.is_inlier, p.pose_true)
    np.testing.assert_array_equal(o.inliers, p.is_inlier)
    assert np.linalg.norm(o.pose.center - p.pose_true.center) < 5.0


def test_compare_peer_result_falsy_on_failure():
    r = PeerResult.failure("x", 4, "nothing")
    assert not r and r.pose is None and r.center is None and not r.inliers.any()


@pytest.mark.parametrize("name", [n for n in PEERS if n != "aerial_ldp"])
def test_compare_peers_share_signature_and_agree(name, noisy_problem):
    p = noisy_problem
    r = estimate_pose(name, p.points_world, p.pixels, p.camera, threshold_px=4.0,
                      confidence=0.999, max_iterations=5000, seed=1)
    assert isinstance(r, PeerResult) and r.name == name and r.ok
    assert r.inliers.shape == (p.n_points,)
    assert r.time_s > 0


def test_compare_estimate_pose_bad_input_names_argument(noisy_problem):
    p = noisy_problem
    with pytest.raises(ValueError, match="`name`"):
        estimate_pose("nope", p.points_world, p.pixels, p.camera)
    with pytest.raises(ValueError, match="`pixels`"):
        estimate_pose("poselib", p.points_world, p.pixels[:-1], p.camera)
    bad = p.pixels.copy()
    bad[0, 0] = np.nan
    with pytest.raises(ValueError, match="`pixels`"):
        estimate_pose("poselib", p.points_world, bad, p.camera)
    with pytest.raises(ValueError, match="`camera`"):
        estimate_pose("poselib", p.points_world, p.pixels, None)
    with pytest.raises(ValueError, match="`threshold_px`"):
        estimate_pose("poselib", p.points_world, p.pixels, p.camera, threshold_px=0.0)
