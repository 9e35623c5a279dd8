"""RANSAC/LD's fast paths give the same answers as the plain ones (Sec. IV.A steps 4-5)."""

from __future__ import annotations

import numpy as np

import aerial_ldp.ld.search as search_mod
from aerial_ldp.ld.consensus import (
    candidate_factor_analytic,
    ellipse_test,
    near_counts,
)
from aerial_ldp.ld.refine import as_resection_result, extension_inside, fit_collinearity
from aerial_ldp.ld.search import pretest_floor, pretest_subset
from aerial_ldp.camera import Camera, Pose
from aerial_ldp.ld import LDOptions, locate
from aerial_ldp.solvers import p3p_batch
from aerial_ldp.solvers.resection import resection
from data_synth.ldp import make_ldp
from tests.ld._reference import _project_planes, _times_factor

CAM = Camera.aerial_default()


def _candidates(p, n_triples, seed=0):
    uv = p.pixels
    xy = (uv - CAM.principal_point) / CAM.focal_px
    f = np.column_stack([xy, np.ones(len(xy))])
    f /= np.linalg.norm(f, axis=1, keepdims=True)
    rng = np.random.default_rng(seed)
    triples = np.array([rng.choice(len(uv), 3, replace=False) for _ in range(n_triples)])
    R, t, idx = p3p_batch(f[triples], p.points_world[triples])
    X3 = p.points_world[triples][idx]
    L = candidate_factor_analytic(R, t, X3, np.ones((len(idx), 3)), CAM.focal_px,
                                  CAM.principal_point)
    return R, t, L


def test_ld_lsq_fit_equals_solvers_resection():
    p = make_ldp(60, 0.0, rng=3, view="oblique")
    start = Pose.from_center(p.pose_true.R, p.pose_true.center + [15.0, -8.0, 5.0])
    sigma = np.full(60, 1.5)
    ref = resection(p.pixels, p.points_world, CAM, start, sigma=sigma, covariance_scale="apriori")
    fit = fit_collinearity(p.pixels, p.points_world, sigma, CAM.focal_px, CAM.principal_point,
                           start.R, start.center)
    got = as_resection_result(fit)
    assert got.converged and got.iterations == ref.iterations
    assert np.allclose(got.pose.center, ref.pose.center, atol=1e-9)
    assert np.allclose(got.pose.R, ref.pose.R, atol=1e-12)
    assert np.allclose(got.covariance, ref.covariance, rtol=1e-9, atol=0)
    assert np.allclose(got.residuals, ref.residuals, atol=1e-9)
    assert np.isclose(got.sigma0, ref.sigma0) and np.isclose(got.rms, ref.rms)
    assert got.covariance_scale == "apriori"


def test_ld_lsq_extension_test_equals_the_step4_ellipse():
    p = make_ldp(80, 0.3, rng=4)
    inl = p.is_inlier
    start = Pose.from_center(p.pose_true.R, p.pose_true.center + [3.0, 2.0, -1.0])
    s = np.ones(80)
    fit = fit_collinearity(p.pixels[inl], p.points_world[inl], s[inl], CAM.focal_px,
                           CAM.principal_point, start.R, start.center)
    inside, cov = extension_inside(fit, p.points_world, p.pixels, s, CAM.focal_px,
                                   CAM.principal_point, 18.4)
    L = np.linalg.cholesky(cov)
    pose = Pose.from_center(fit.R, fit.C)
    ref, _ = ellipse_test(pose.R[None], pose.t[None], L[None], p.points_world, p.pixels, s,
                          CAM.focal_px, CAM.principal_point, 18.4)
    assert np.array_equal(inside, ref[0])
    assert inside[inl].mean() > 0.95 and not np.any(inside & ~inl)


def test_ld_projection_planes_match_camera_project():
    p = make_ldp(50, 0.5, rng=5, view="oblique")
    R, t, _ = _candidates(p, 6)
    _, _, zc, xn, yn = _project_planes(R, t, p.points_world, CAM.focal_px, CAM.principal_point)
    for m in range(len(R)):
        uv = CAM.project(p.points_world, Pose(R[m], t[m]))
        front = zc[m] > 0
        assert np.allclose(CAM.focal_px * xn[m][front] + CAM.principal_point[0], uv[front, 0])
        assert np.allclose(CAM.focal_px * yn[m][front] + CAM.principal_point[1], uv[front, 1])


def test_ld_times_factor_blocks_equal_the_batched_product():
    rng = np.random.default_rng(6)
    L = rng.normal(size=(4, 6, 6))
    many = np.repeat(np.arange(4), 40)     # 40 pairs per candidate: per-block products
    few = np.array([0, 1, 1, 2, 3])        # < 16 per candidate: the batched product
    for cand in (many, few):
        J = rng.normal(size=(len(cand), 2, 6))
        assert np.allclose(_times_factor(J, L, cand), J @ L[cand])


def test_ld_near_counts_bound_the_consensus_from_above():
    p = make_ldp(300, 0.5, rng=7)
    R, t, L = _candidates(p, 40)
    inside, _ = ellipse_test(R, t, L, p.points_world, p.pixels, np.ones(300), CAM.focal_px,
                             CAM.principal_point, 9.21, max_model_px=15.0)
    near = near_counts(R, t, p.points_world, p.pixels, np.ones(300), CAM.focal_px,
                       CAM.principal_point, 9.21, 15.0)
    assert np.all(near >= inside.sum(axis=1)) and inside.sum(axis=1).max() > 100


def test_ld_pretest_floor_passes_a_rival_and_drops_a_stray():
    # support 200 of 1000, 64 subset points: a rival has ~12.8 of them near, a stray ~0.
    floor = pretest_floor(200, 1000, 64)
    assert 1.0 < floor < 12.8 - 2 * np.sqrt(12.8 * 0.8)
    assert pretest_floor(0, 1000, 64) == 1.0
    assert pretest_subset(200, LDOptions()) is None          # too few points for a subset
    assert pretest_subset(1000, LDOptions(max_model_px=None)) is None   # paper: no cap, no bound
    sub = pretest_subset(1000, LDOptions())
    assert len(np.unique(sub)) == search_mod.PRETEST_POINTS
    assert np.array_equal(sub, pretest_subset(1000, LDOptions()))


def test_ld_pretest_changes_nothing_but_the_work(monkeypatch):
    p = make_ldp(400, 0.6, rng=5, view="oblique")
    fast = locate(p.points_world, p.pixels, CAM, rng=3)
    monkeypatch.setattr(search_mod, "PRETEST_POINTS", 10**6)   # subset never small enough
    full = locate(p.points_world, p.pixels, CAM, rng=3)
    assert fast.ok and full.ok
    assert fast.stats.preempted > 0 and full.stats.preempted == 0
    assert fast.triples_considered == full.triples_considered
    assert fast.positions_considered == full.positions_considered
    assert np.array_equal(fast.consensus, full.consensus)
    assert np.allclose(fast.center, full.center, atol=1e-9)
    assert not np.any(fast.consensus & ~p.is_inlier)


def test_ld_p3p_chunks_keep_the_trial_accounting():
    # Triples solved but not reached when the search stops are not trials.
    p = make_ldp(60, 0.2, rng=8)
    r = locate(p.points_world, p.pixels, CAM, rng=0)
    st = r.stats
    assert r.ok and st.trials == r.triples_considered < 64
    assert st.trials == st.samples_with_hypotheses + st.degenerate
    assert st.trials >= np.ceil(st.required_trials - 1e-9)
