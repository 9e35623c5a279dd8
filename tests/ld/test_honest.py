"""locate()'s final fit: variance factor, fixed-point consensus, weak frames, the prior."""

from __future__ import annotations

import numpy as np
import pytest

from aerial_ldp import Camera
from aerial_ldp.camera import heading_pitch_roll
from aerial_ldp.errors import InputError
from aerial_ldp.ld import LDOptions, PosePrior, locate
from aerial_ldp.ld.final import (
    MAX_SIGMA_SCALE,
    PRIOR_GATE_CHI2,
    covariance_scale_of,
    fit_with_prior,
    prior_std_ratio,
    robust_scale,
)
from aerial_ldp.solvers.resection import resection
from data_synth.ldp import make_ldp

CAM = Camera.aerial_default()


def _prior(pose, rng, sigma_m=5.0, sigma_deg=2.0, offset_m=None):
    """A GNSS-grade prior drawn around ``pose`` (or ``offset_m`` away from it)."""
    s_a = np.radians(sigma_deg)
    c = pose.center + (rng.normal(0, sigma_m, 3) if offset_m is None else offset_m)
    return PosePrior(center=c, center_sigma=sigma_m,
                     hpr=heading_pitch_roll(pose) + rng.normal(0, s_a, 3), hpr_sigma=s_a)


def test_variance_factor_scales_the_covariance_when_errors_are_twice_the_claim():
    p = make_ldp(60, 0.2, noise_px=2.0, rng=21)
    r = locate(p.points_world, p.pixels, CAM, sigma=1.0, rng=0)
    paper = locate(p.points_world, p.pixels, CAM, sigma=1.0, rng=0, options="paper")
    assert r.ok and r.covariance_source == "variance_factor"
    assert 2.5 < r.variance_factor < 6.0                  # (2 px / 1 px)^2 = 4
    assert np.isclose(r.sigma0 ** 2, r.variance_factor)
    assert paper.covariance_source == "apriori"           # the paper trusts the claim
    # the same fit a priori, then scaled: std grows by sigma0
    ref = resection(p.pixels[r.consensus], p.points_world[r.consensus], CAM, r.pose, sigma=1.0,
                    covariance_scale="apriori")
    assert np.allclose(r.covariance, ref.covariance * r.variance_factor, rtol=1e-5)
    assert not np.any(r.consensus & ~p.is_inlier)
    assert r.num_consensus >= 0.95 * p.n_inliers           # the 2 px matches are kept
    assert 1.5 < r.sigma_scale <= MAX_SIGMA_SCALE


def test_variance_factor_below_one_only_when_significant():
    p = make_ldp(60, 0.2, noise_px=0.5, rng=22)
    claimed_2px = locate(p.points_world, p.pixels, CAM, sigma=2.0, rng=0)
    assert claimed_2px.covariance_source == "variance_factor"
    assert claimed_2px.variance_factor < 0.2                # (0.5 / 2)^2 = 0.06
    right = locate(p.points_world, p.pixels, CAM, sigma=0.5, rng=0)
    assert right.covariance_source == "apriori" and 0.5 < right.variance_factor < 1.6
    assert covariance_scale_of(0.9, 40, "variance_factor", True, False) == (1.0, "apriori")
    assert covariance_scale_of(0.2, 40, "variance_factor", True, False)[1] == "variance_factor"
    # a weak frame's variance factor has 4 dof: never below a priori
    assert covariance_scale_of(0.01, 4, "variance_factor", True, True) == (1.0, "apriori")
    assert covariance_scale_of(3.0, 4, "variance_factor", True, True) == (3.0, "variance_factor")
    assert covariance_scale_of(0.5, 40, "auto", False, False) == (0.5, "aposteriori")


@pytest.mark.parametrize("noise_px, seed, source", [(0.5, 32, "apriori"),
                                                     (0.2, 30, "variance_factor")])
def test_a_few_close_matches_scale_their_own_sigmas_never_the_priors(noise_px, seed, source):
    # 8 matches half (or a fifth) of their claimed 1 px off, a prior as loose as the
    # images: the variance factor is the matches', on their 2n - 6 = 10 dof. The
    # prior's six pseudo-observations counted in had made 0.5 px errors "significantly"
    # below the claim (16 dof) and shrunk the prior's sigmas with the matches' (a real
    # DJI frame 2.4 of its centre std off its truth on 8 members in two clusters).
    p = make_ldp(8, n_inliers=8, noise_px=noise_px, rng=seed)
    alone = locate(p.points_world, p.pixels, CAM, sigma=1.0, rng=0)
    q = PosePrior(center=p.pose_true.center + np.random.default_rng(seed).normal(0, 1, 3),
                  center_sigma=max(1.0, alone.std["X"]), hpr=heading_pitch_roll(p.pose_true),
                  hpr_sigma=np.radians(2.0))
    r = locate(p.points_world, p.pixels, CAM, sigma=1.0, rng=0, prior=q)
    assert r.ok and r.prior_used and np.array_equal(r.consensus, alone.consensus)
    assert r.covariance_source == alone.covariance_source == source
    assert r.variance_factor == alone.variance_factor
    scale = r.variance_factor if source == "variance_factor" else 1.0
    c = r.consensus
    *_, H, _, _ = fit_with_prior(p.points_world[c], p.pixels[c], np.full(c.sum(), np.sqrt(scale)),
                                 CAM, r.pose.R, r.center, q)
    assert np.allclose(r.covariance, np.linalg.inv(H), rtol=1e-6)
    assert r.std["X"] < alone.std["X"] and r.std["Y"] < alone.std["Y"]


def test_two_clusters_agreeing_closely_are_no_evidence_of_pessimistic_claims():
    # 10 matches in two tight clusters at opposite edges of the frame, each cluster moved
    # by a common 1.5 px (a local offset of the reference): the pose absorbs the offsets
    # and the residuals (0.1 px) look 100 x below the 1 px claims. Shrunk by them, the
    # centre's std claimed a few decimetres at 1-2 m from the truth (a real soft
    # reference's DJI frame, d^2 = 55); the members occupy 2 of the 16 cells
    from aerial_ldp.ld.final import SHRINK_MIN_CELLS

    pose = make_ldp(8, n_inliers=8, rng=3).pose_true
    rng = np.random.default_rng(4)
    centres = np.array([[0.12 * CAM.width, 0.4 * CAM.height], [0.9 * CAM.width, 0.6 * CAM.height]])
    uv = np.vstack([c + rng.uniform(-100.0, 100.0, (5, 2)) for c in centres])
    rays = CAM.bearings(uv) @ pose.R
    X = pose.center + (-pose.center[2] / rays[:, 2])[:, None] * rays
    shift = np.repeat(rng.normal(0, 1.5, (2, 2)), 5, axis=0)
    pixels = CAM.project(X, pose) + shift + rng.normal(0, 0.1, (10, 2))
    r = locate(X, pixels, CAM, sigma=1.0, rng=0)
    assert r.ok and r.num_consensus == 10 and r.variance_factor < 0.05
    assert r.covariance_source == "apriori"
    # the same residuals over the frame (2n - 6 = 14 dof, 6 cells or more) do shrink it
    assert covariance_scale_of(r.variance_factor, 14, "variance_factor", True, False,
                               SHRINK_MIN_CELLS)[1] == "variance_factor"
    assert covariance_scale_of(r.variance_factor, 14, "variance_factor", True, False,
                               SHRINK_MIN_CELLS - 1) == (1.0, "apriori")


def test_final_answer_does_not_depend_on_the_seed():
    # 2 px errors claimed as 1 px: before the fixed point the set (17-19 of 20)
    # and the centre moved with the seed by up to 2.5 std (docs/ld.md)
    p = make_ldp(25, 0.2, view="oblique", noise_px=2.0, rng=23)
    runs = [locate(p.points_world, p.pixels, CAM, sigma=1.0, rng=s) for s in range(10)]
    assert all(r.ok for r in runs)
    assert all(np.array_equal(r.consensus, runs[0].consensus) for r in runs)
    centres = np.array([r.center for r in runs])
    std = np.array([runs[0].std[k] for k in ("X", "Y", "Z")])
    assert np.all(centres.std(axis=0) < 1e-6 * std)


def test_weak_frame_gets_a_flagged_pose_with_an_honest_covariance():
    p = make_ldp(25, n_inliers=5, rng=24)
    r = locate(p.points_world, p.pixels, CAM, rng=0)
    assert r.ok and r.weak and r.num_consensus == 5
    assert np.array_equal(r.consensus, p.is_inlier)
    e = r.center - p.pose_true.center
    assert e @ np.linalg.solve(r.covariance[:3, :3], e) < 16.27   # 99.9 % ellipsoid
    assert r.summary()["weak"] is True
    paper = locate(p.points_world, p.pixels, CAM, rng=0, options="paper")
    assert not paper.ok and "fewer than 6" in paper.reason and not paper.weak


def test_a_frame_with_six_members_is_not_weak():
    p = make_ldp(30, n_inliers=12, rng=25)
    r = locate(p.points_world, p.pixels, CAM, rng=0)
    assert r.ok and not r.weak and r.num_consensus == 12


def test_prior_turns_a_weak_frame_into_a_better_one():
    p = make_ldp(25, n_inliers=5, rng=26)
    alone = locate(p.points_world, p.pixels, CAM, rng=0)
    q = _prior(p.pose_true, np.random.default_rng(0))
    r = locate(p.points_world, p.pixels, CAM, rng=0, prior=q)
    assert r.ok and r.prior_used and r.weak and r.prior_d2 <= PRIOR_GATE_CHI2
    for k in ("X", "Y", "Z", "heading", "pitch", "roll"):
        assert r.std[k] <= alone.std[k] + 1e-12
    assert r.std["X"] < 5.0 and r.std["Y"] < 5.0           # never looser than the prior
    assert np.linalg.norm(r.center - p.pose_true.center) < 10


def test_prior_far_off_is_refused_and_a_weak_frame_then_has_no_pose():
    far = np.array([300.0, -200.0, 0.0])
    weak = make_ldp(25, n_inliers=5, rng=26)
    r = locate(weak.points_world, weak.pixels, CAM, rng=0,
               prior=_prior(weak.pose_true, np.random.default_rng(0), offset_m=far))
    assert not r.ok and "disagrees with the navigation prior" in r.reason
    strong = make_ldp(100, 0.3, rng=27)
    a = locate(strong.points_world, strong.pixels, CAM, rng=0)
    b = locate(strong.points_world, strong.pixels, CAM, rng=0,
               prior=_prior(strong.pose_true, np.random.default_rng(0), offset_m=far))
    assert b.ok and not b.prior_used and b.prior_d2 > PRIOR_GATE_CHI2
    assert np.array_equal(a.center, b.center) and np.array_equal(a.covariance, b.covariance)


def test_prior_does_not_pull_a_well_determined_frame():
    p = make_ldp(1000, 0.5, rng=28)
    a = locate(p.points_world, p.pixels, CAM, rng=0)
    q = _prior(p.pose_true, np.random.default_rng(1))
    b = locate(p.points_world, p.pixels, CAM, rng=0, prior=q)
    # image-only std ~0.2 m against the prior's 5 m: the prior is not needed
    assert b.ok and not b.prior_used and b.prior_d2 <= PRIOR_GATE_CHI2
    assert np.array_equal(a.center, b.center) and np.array_equal(a.covariance, b.covariance)
    assert prior_std_ratio(a.pose.R, a.center, a.covariance, q) < 0.3
    # forced in, it is one weak observation among 1000 points
    c = locate(p.points_world, p.pixels, CAM, rng=0, prior=q, prior_min_std_ratio=0.0)
    assert c.prior_used
    std = np.array([a.std[k] for k in ("X", "Y", "Z")])
    assert np.all(np.abs(c.center - a.center) < 0.1 * std)
    assert np.all(np.array([c.std[k] for k in ("X", "Y", "Z")]) <= std)


def test_prior_std_ratio():
    q = PosePrior(center=[0.0, 0.0, 0.0], center_sigma=[5.0, 5.0, 10.0], hpr=[0.0, 0.0, 0.0],
                  hpr_sigma=0.01)
    cov = np.diag([1.0, 4.0, 4.0, 1e-8, 1e-8, 1e-8])
    R = np.diag([1.0, -1.0, -1.0])
    assert np.isclose(prior_std_ratio(R, np.array([0.0, 0.0, 1000.0]), cov, q), 0.4)
    q = PosePrior(hpr=[0.0, 0.0, 0.0], hpr_sigma=1e-5)      # attitude only: 1e-4 / 1e-5
    assert np.isclose(prior_std_ratio(R, np.array([0.0, 0.0, 1000.0]), cov, q), 10.0,
                      rtol=1e-3)


def test_fit_with_prior_limits():
    p = make_ldp(30, 0.0, rng=29)
    fit = resection(p.pixels, p.points_world, CAM, p.pose_true, sigma=1.0)
    R, C = fit.pose.R, fit.pose.center
    target = C + np.array([3.0, -2.0, 1.0])
    tight = PosePrior(center=target, center_sigma=1e-4)
    _, C1, H1, _, n_obs = fit_with_prior(p.points_world, p.pixels, np.ones(30), CAM, R, C, tight)
    assert np.allclose(C1, target, atol=1e-3) and n_obs == 63
    loose = PosePrior(center=target, center_sigma=1e6, hpr=heading_pitch_roll(fit.pose),
                      hpr_sigma=1e3)
    R2, C2, H2, _, n_obs = fit_with_prior(p.points_world, p.pixels, np.ones(30), CAM, R, C, loose)
    assert np.allclose(C2, C, atol=1e-6) and np.allclose(R2, R, atol=1e-10) and n_obs == 66
    assert np.allclose(H2, fit.normal_matrix, rtol=1e-6)


def test_robust_scale():
    rng = np.random.default_rng(30)
    res = rng.normal(0, 2.0, (400, 2))
    k = robust_scale(res[:, 0], res[:, 1], np.ones(400))
    assert 1.8 < k < 2.2
    assert robust_scale(res[:7, 0], res[:7, 1], np.ones(7)) == 1.0     # too few members
    assert robust_scale(res[:, 0] * 10, res[:, 1] * 10, np.ones(400)) == MAX_SIGMA_SCALE
    assert robust_scale(res[:, 0] / 10, res[:, 1] / 10, np.ones(400)) == 1.0


def test_prior_and_option_errors_name_the_argument():
    p = make_ldp(20, 0.0, rng=31)
    with pytest.raises(InputError, match="center"):
        PosePrior()
    with pytest.raises(InputError, match="center_sigma"):
        PosePrior(center=[0.0, 0.0, 1000.0])
    with pytest.raises(InputError, match="center_sigma"):
        PosePrior(center=[0.0, 0.0, 1000.0], center_sigma=0.0)
    with pytest.raises(InputError, match="hpr"):
        PosePrior(hpr=[0.0, 0.0], hpr_sigma=0.1)
    with pytest.raises(InputError, match="hpr_sigma"):
        PosePrior(center=[0.0, 0.0, 1.0], center_sigma=1.0, hpr_sigma=0.1)
    q = PosePrior(center=p.pose_true.center, center_sigma=5.0)
    with pytest.raises(InputError, match="use_prior"):
        locate(p.points_world, p.pixels, CAM, options="paper", prior=q)
    with pytest.raises(InputError, match="prior"):
        locate(p.points_world, p.pixels, CAM, prior={"center": [0, 0, 0]})
    with pytest.raises(InputError, match="min_consensus"):
        LDOptions(min_consensus=3)
    with pytest.raises(InputError, match="final_fit"):
        LDOptions(final_fit="never")
    with pytest.raises(InputError, match="prior_min_std_ratio"):
        LDOptions(prior_min_std_ratio=-1.0)
