"""Weak poses: the centre ellipsoid widened to the profile-likelihood region (aerial_ldp.ld.profile),
rival consensus sets one swap away (aerial_ldp.ld.rivals)."""

from __future__ import annotations

import numpy as np
from scipy.stats import chi2

from aerial_ldp.camera import Camera, Pose
from aerial_ldp.ld import locate
from aerial_ldp.ld.profile import profile_cost, profile_widen
from aerial_ldp.solvers.resection import resection
from data_synth.ldp import make_ldp

CAM = Camera(2000, 2000, 2000.0)
POSE = Pose.from_center(np.diag([1.0, -1.0, -1.0]), np.array([0.0, 0.0, 1219.0]))


def _draw(rng, n, spread, noise):
    """``n`` points seen in the central ``spread`` of the image, 10 % relief, noisy pixels."""
    uv = rng.uniform(1000 * (1 - spread), 1000 * (1 + spread), (n, 2))
    depth = 1219.0 + rng.uniform(-120, 120, n)
    cam_pts = np.column_stack([(uv - 1000) / 2000 * depth[:, None], depth])
    X = POSE.center + cam_pts @ POSE.R  # R^T x_cam
    return X, CAM.project(X, POSE) + rng.normal(0, noise, (n, 2))


def test_profile_cost_is_zero_rise_at_the_fit_and_quadratic_nearby():
    rng = np.random.default_rng(1)
    X, uv = _draw(rng, 30, 0.9, 1.0)
    fit = resection(uv, X, CAM, POSE, sigma=1.0, covariance_scale="apriori")
    s = np.ones(len(X))
    base, _ = profile_cost(X, uv, s, CAM, fit.pose.R, fit.pose.center)
    assert np.isclose(base, np.sum(fit.residuals ** 2), rtol=1e-6)
    d = np.array([0.3, -0.2, 0.1])
    c, _ = profile_cost(X, uv, s, CAM, fit.pose.R, fit.pose.center + d)
    # linear model: the rise is d^T (H^-1)_cc^-1 d
    assert np.isclose(c - base, d @ np.linalg.solve(fit.covariance[:3, :3], d), rtol=0.02)


def test_well_determined_frame_is_left_alone():
    rng = np.random.default_rng(2)
    X, uv = _draw(rng, 30, 0.9, 1.0)
    fit = resection(uv, X, CAM, POSE, sigma=1.0, covariance_scale="apriori")
    cov, gains = profile_widen(X, uv, np.ones(30), CAM, fit.pose.R, fit.pose.center,
                               fit.covariance, 1.0)
    assert np.all(gains == 1.0) and np.array_equal(cov, fit.covariance)


def test_widening_restores_the_coverage_of_a_nonlinear_four_point_resection():
    # 4 points in the central fifth of the image with 10 px errors: the cost
    # is far from quadratic out to the 99.9 % ellipsoid
    rng = np.random.default_rng(7)
    q95 = chi2.ppf(0.95, 3)
    lin = wide = 0
    trials = 100
    gains = []
    for _ in range(trials):
        X, uv = _draw(rng, 4, 0.2, 10.0)
        fit = resection(uv, X, CAM, POSE, sigma=10.0, covariance_scale="apriori")
        cov, g = profile_widen(X, uv, np.full(4, 10.0), CAM, fit.pose.R, fit.pose.center,
                               fit.covariance, 1.0)
        e = POSE.center - fit.pose.center
        lin += e @ np.linalg.solve(fit.covariance[:3, :3], e) <= q95
        wide += e @ np.linalg.solve(cov[:3, :3], e) <= q95
        gains.append(g.max())
    assert lin < 0.90 * trials             # the linearised ellipsoid under-covers (88 of 100)
    assert wide >= lin + 3                 # 91 of 100
    assert min(gains) >= 1.0 and max(gains) > 1.2


def test_locate_widens_weak_poses_only():
    rng = np.random.default_rng(3)
    X, uv = _draw(rng, 5, 0.2, 10.0)
    r = locate(X, uv, CAM, sigma=10.0, rng=0)
    assert r.ok and r.weak and r.profile_gain > 1.05
    ref = resection(uv, X, CAM, r.pose, sigma=10.0, covariance_scale="apriori")
    # the reported centre variance exceeds the linearised one along some principal axis
    cov0 = ref.covariance[:3, :3] * max(1.0, r.variance_factor)
    _, U = np.linalg.eigh(cov0)
    ratio = np.einsum("ji,jk,ki->i", U, r.covariance[:3, :3], U) / np.einsum(
        "ji,jk,ki->i", U, cov0, U)
    assert np.all(ratio >= 1 - 1e-9) and ratio.max() > 1.05 ** 2
    X, uv = _draw(rng, 12, 0.9, 1.0)
    r = locate(X, uv, CAM, sigma=1.0, rng=0)
    assert r.ok and not r.weak and r.profile_gain == 1.0


def test_weak_pose_takes_the_best_fitting_of_its_rival_sets():
    # the edge case's nadir problem 217 (bench_honest / bench_ld seeds): the search
    # ends on four good members and one gross error, 476 m off with a tight
    # covariance; the five good ones are a rival one swap away and fit far better
    p = make_ldp(25, view="nadir", n_inliers=5, rng=np.random.default_rng([2026, 99, 0, 217]))
    r = locate(p.points_world, p.pixels, p.camera, confidence=0.99, rng=217, max_trials=10000)
    assert r.ok and r.weak and r.rival_sets >= 1
    assert np.array_equal(r.consensus, p.is_inlier)
    assert np.linalg.norm(r.center - p.pose_true.center) < 10
    assert 0 < r.rival_probability < 0.01  # the swapped set fits far worse


def test_rival_weights_are_likelihood_ratios():
    from aerial_ldp.ld.refine import LsqFit
    from aerial_ldp.ld.rivals import Rival, weigh_rivals

    def fit(C, cost):
        return LsqFit(np.eye(3), np.asarray(C, float), np.eye(6), cost, True, 1, "", 5,
                      np.zeros(5), np.zeros(5))
    a = Rival(np.ones(3, bool), fit([0, 0, 0], 4.0), np.eye(6))
    b = Rival(np.ones(3, bool), fit([10, 0, 0], 2.0), np.eye(6))
    best, M, p_other = weigh_rivals(a, [b])
    assert best is b
    p = np.exp(-1.0) / (1 + np.exp(-1.0))
    assert np.isclose(p_other, p)
    assert np.isclose(M[0, 0], p * 100) and np.isclose(M.sum(), p * 100)
