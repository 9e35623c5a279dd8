"""RANSAC/LD step by step (Sec. IV.A (1)-(6))."""

from __future__ import annotations

import math

import numpy as np
from scipy.stats import chi2

from aerial_ldp.ld.consensus import (
    candidate_factor_analytic,
    candidate_factor_perturb,
    ellipse_test,
)
from aerial_ldp.ld.search import image_strata, spread_accept
from aerial_ldp.camera import Camera, Pose
from aerial_ldp.ld import LDOptions, consensus_threshold, locate
from aerial_ldp.ransac import trial_budget
from aerial_ldp.ransac.samplers import QuasiRandomSampler
from aerial_ldp.solvers import p3p_batch
from data_synth.ldp import make_ldp

CAM = Camera.aerial_default()


def _triple_inputs(p, triples, pixels=None):
    uv = p.pixels_true if pixels is None else pixels
    xy = (uv - CAM.principal_point) / CAM.focal_px
    f = np.column_stack([xy, np.ones(len(xy))])
    f /= np.linalg.norm(f, axis=1, keepdims=True)
    return f[triples], p.points_world[triples], xy[triples]


def test_ld_step1_spread_sampler_draws_well_spread_triples():
    p = make_ldp(60, 0.0, rng=0)
    accept = spread_accept(p.pixels, 0.01, 0.1)
    strata = image_strata(p.pixels, CAM, 3)
    bound = QuasiRandomSampler(accept=accept, strata=strata).bind(3, 60)
    samples = bound.draw(200, np.random.default_rng(0))
    assert len(samples) == 200 and np.all(accept(samples))
    cells = strata[samples]
    assert np.all((cells[:, 0] != cells[:, 1]) & (cells[:, 0] != cells[:, 2]) & (cells[:, 1] != cells[:, 2]))
    # The criterion refuses collinear and tiny triangles.
    uv = np.array([[100.0, 100], [1000, 1000], [1900, 1900], [500, 500], [502, 501], [501, 503]])
    ok = spread_accept(uv, 0.01, 0.1)(np.array([[0, 1, 2], [3, 4, 5], [0, 2, 4 - 4 + 1]]))
    assert not ok[0] and not ok[1]


def test_ld_step2_every_p3p_solution_is_a_candidate():
    p = make_ldp(30, 0.2, rng=1)
    r = locate(p.points_world, p.pixels, CAM, rng=1, options="paper", outlier_prob=0.2,
               accept_consensus=None)
    # Without early acceptance all k triples are tried; each gives up to 4 positions.
    assert r.triples_considered == trial_budget(0.8, 3, 0.99)
    assert r.stats.samples_with_hypotheses <= r.positions_considered <= 4 * r.triples_considered
    assert r.positions_considered > r.stats.samples_with_hypotheses  # P3P's several solutions


def test_ld_step3_analytic_uncertainty_equals_perturbation():
    p = make_ldp(30, 0.0, rng=2, view="oblique")
    rng = np.random.default_rng(2)
    triples = np.array([rng.choice(30, 3, replace=False) for _ in range(20)])
    f, X3, xy3 = _triple_inputs(p, triples)
    R, t, idx = p3p_batch(f, X3)
    s3 = np.ones((len(triples), 3))
    La = candidate_factor_analytic(R, t, X3[idx], s3[idx], CAM.focal_px, CAM.principal_point)
    Lp = candidate_factor_perturb(R, t, idx, xy3, X3, s3, CAM.focal_px, p3p_batch)
    good = np.all(np.isfinite(La), axis=(1, 2)) & np.all(np.isfinite(Lp), axis=(1, 2))
    assert good.sum() >= 20
    Ca = La[good] @ np.swapaxes(La[good], 1, 2)
    Cp = Lp[good] @ np.swapaxes(Lp[good], 1, 2)
    sd_a = np.sqrt(np.diagonal(Ca, axis1=1, axis2=2))
    sd_p = np.sqrt(np.diagonal(Cp, axis1=1, axis2=2))
    ratio = sd_p / sd_a
    # First order vs central differences of 1 px: equal to a fraction of a percent for
    # most candidates; near a double root of the quartic a 1 px perturbation jumps to
    # the other branch (both estimates are then huge) -- the few outliers of the ratio.
    worst = np.abs(ratio - 1).max(axis=1)
    assert np.median(worst) < 0.01
    assert np.mean(worst < 0.1) > 0.75


def test_ld_step4_error_ellipse_membership_and_cheirality():
    pose = Pose.from_center(np.diag([1.0, -1.0, -1.0]), [0.0, 0.0, 1000.0])
    X = np.array([[0.0, 0, 0], [100, 0, 0], [0, 100, 0], [0, 0, 2000.0]])  # last: behind
    uv = CAM.project_camera(X @ pose.R.T + pose.t)
    uv[3] = [1000.0, 1000.0]
    uv[1] += [2.0, 0.0]                                  # 2 px off: inside a 3-sigma ellipse
    uv[2] += [0.0, 10.0]                                 # 10 px off: outside
    L = np.zeros((1, 6, 6))                              # an exact pose: only the point error
    inside, d2 = ellipse_test(pose.R[None], pose.t[None], L, X, uv, np.ones(4),
                              CAM.focal_px, CAM.principal_point, chi2.ppf(0.99, 2))
    assert inside[0].tolist() == [True, True, False, False]
    assert np.isinf(d2[0, 3])
    # Pose uncertainty widens the ellipse: 10 px becomes acceptable.
    L = np.eye(6)[None] * np.array([5.0, 5.0, 5.0, 0.005, 0.005, 0.005])
    inside, _ = ellipse_test(pose.R[None], pose.t[None], L, X, uv, np.ones(4),
                             CAM.focal_px, CAM.principal_point, chi2.ppf(0.99, 2))
    assert inside[0, 2] and not inside[0, 3]


def test_ld_step5_threshold_and_extension_refit():
    assert consensus_threshold(30, 0.8) == 16 and consensus_threshold(12, 0.5) == 7
    assert consensus_threshold(1000, 0.2) == 104
    p = make_ldp(60, 0.3, rng=3)
    r = locate(p.points_world, p.pixels, CAM, rng=3, options="paper", outlier_prob=0.3)
    assert r.ok and r.first_consensus >= consensus_threshold(60, 0.7)
    assert r.stats.stop_reason == "accepted"
    assert r.consensus_history and r.consensus_history[-1] == r.num_consensus
    assert r.num_consensus >= r.first_consensus - 2
    assert not np.any(r.consensus & ~p.is_inlier)
    assert r.num_consensus >= 0.95 * p.n_inliers


def test_ld_step6_k_trials_then_largest_or_failure():
    p = make_ldp(30, 1.0, rng=4)                         # every tuple a gross error
    r = locate(p.points_world, p.pixels, CAM, rng=4, options="paper", outlier_prob=0.5)
    k = math.ceil(math.log(1 - 0.99) / math.log(1 - 0.5**3))
    assert r.triples_considered == k == trial_budget(0.5, 3, 0.99)
    assert not r.ok and r.pose is None and "fewer than 6" in r.reason
    assert not r.consensus.any()


def test_ld_paper_preset_is_the_paper():
    o = LDOptions.preset("paper")
    assert (o.accept_consensus, o.stopping, o.scoring, o.local_optimization, o.uncertainty,
            o.sampler, o.p3p, o.sigma_default, o.max_model_px, o.extension_confidence,
            o.ellipse_confidence) == (
        "paper", "paper", "count", False, "perturb", "spread", "closed", 1.0, None, None, None)
    d = LDOptions()
    assert d.confidence == o.confidence == 0.99


def test_ld_step4_cap_keeps_huge_ellipses_out_and_skips_hopeless_candidates():
    pose = Pose.from_center(np.diag([1.0, -1.0, -1.0]), [0.0, 0.0, 1000.0])
    X = np.array([[0.0, 0, 0], [100, 0, 0], [0, 100, 0], [-100, 0, 0], [0, -100, 0]])
    uv = CAM.project_camera(X @ pose.R.T + pose.t) + [12.0, 0.0]  # all 12 px off
    R, t = np.stack([pose.R, pose.R]), np.stack([pose.t, pose.t + [0.0, 0.0, 500.0]])
    huge = np.eye(6) * np.array([50.0, 50.0, 50.0, 0.05, 0.05, 0.05])
    q = chi2.ppf(0.99, 2)
    inside, _ = ellipse_test(R[:1], t[:1], huge[None], X, uv, np.ones(5), CAM.focal_px,
                             CAM.principal_point, q)
    assert inside.all()                                   # the paper: no cap, all join
    asked = []

    def factor(sel):
        asked.append(sel.copy())
        return np.broadcast_to(huge, (int(sel.sum()), 6, 6))

    inside, _ = ellipse_test(R, t, factor, X, uv, np.ones(5), CAM.focal_px,
                             CAM.principal_point, q, max_model_px=15.0, min_near=4)
    assert not inside.any()                               # 50 m / 0.05 rad: far beyond 15 px
    assert asked[0].tolist() == [True, False]             # the second candidate is far off
