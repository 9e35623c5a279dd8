"""The compiled RANSAC/LD kernels equal their numpy references to rounding (Sec. IV.A steps 3-5)."""

from __future__ import annotations


import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import aerial_ldp.ld.refine as refine_mod
import aerial_ldp.ld.search as search_mod
from aerial_ldp.ld.consensus import (
    candidate_factor_analytic,
    ellipse_test,
    ellipse_test_analytic,
    near_counts,
)
from aerial_ldp.ld.refine import (
    as_resection_result,
    extension_inside,
    fit_and_extend,
    fit_collinearity,
)
from aerial_ldp.ld.search import spread_accept
from aerial_ldp.camera import Camera, Pose, rotation_from_heading_pitch_roll
from aerial_ldp.ld import locate
from aerial_ldp.solvers import p3p_batch
from aerial_ldp.solvers.pose_uncertainty import hpr_jacobian
from aerial_ldp.solvers.resection import resection
from tests.ld import _reference as numpy_ref
from tests.solvers import _reference as solvers_ref
from data_synth.ldp import make_ldp

CAM = Camera.aerial_default()
F, PP = CAM.focal_px, CAM.principal_point


def _candidates(p, n_triples, seed=0):
    xy = (p.pixels - PP) / F
    b = np.column_stack([xy, np.ones(len(xy))])
    b /= np.linalg.norm(b, axis=1, keepdims=True)
    rng = np.random.default_rng(seed)
    triples = np.array([rng.choice(len(b), 3, replace=False) for _ in range(n_triples)])
    R, t, idx = p3p_batch(b[triples], p.points_world[triples])
    return R, t, p.points_world[triples][idx]


def _same_d2(a, b):
    assert np.array_equal(np.isfinite(a), np.isfinite(b))
    fin = np.isfinite(a)
    assert np.allclose(a[fin], b[fin], rtol=1e-7, atol=1e-9)


def test_ld_numba_factor_analytic_equals_numpy():
    p = make_ldp(40, 0.5, rng=1, view="oblique")
    R, t, X3 = _candidates(p, 30)
    s3 = np.random.default_rng(2).uniform(0.5, 2.0, (len(R), 3))
    # a degenerate candidate (all three points on one ray) must come out inf in both
    X3 = X3.copy()
    X3[0] = X3[0, 0]
    got = candidate_factor_analytic(R, t, X3, s3, F, PP)
    ref = numpy_ref.candidate_factor_analytic(R, t, X3, s3, F, PP)
    assert np.array_equal(np.isfinite(got), np.isfinite(ref))
    assert not np.isfinite(got[0]).any() and np.isfinite(got[1:]).all()
    scale = np.abs(ref[1:]).max(axis=(1, 2), keepdims=True)
    assert np.allclose(got[1:] / scale, ref[1:] / scale, rtol=0, atol=1e-9)


@pytest.mark.parametrize("cap, min_near", [(None, 0), (15.0, 0), (15.0, 4)])
def test_ld_numba_ellipse_test_equals_numpy(cap, min_near):
    p = make_ldp(60, 0.5, rng=5)
    R, t, X3 = _candidates(p, 40)
    s3 = np.ones((len(R), 3))
    L = numpy_ref.candidate_factor_analytic(R, t, X3, s3, F, PP)
    L[1] = np.inf  # an unusable candidate
    sigma = np.random.default_rng(6).uniform(0.8, 1.5, len(p.pixels))
    got_in, got_d2 = ellipse_test(R, t, L, p.points_world, p.pixels, sigma, F, PP, 9.21, cap,
                                  min_near=min_near)
    ref_in, ref_d2 = numpy_ref.ellipse_test(R, t, L, p.points_world, p.pixels, sigma, F, PP, 9.21, cap,
                                  min_near=min_near)
    assert np.array_equal(got_in, ref_in)
    assert got_in.sum() > 0
    _same_d2(got_d2, ref_d2)


def test_ld_numba_ellipse_test_callable_factor_sees_the_same_candidates():
    p = make_ldp(50, 0.6, rng=7, view="oblique")
    R, t, X3 = _candidates(p, 40)
    s3 = np.ones((len(R), 3))
    asked = {}

    def factor(backend):
        def f(sel):
            asked[backend] = sel.copy()
            return candidate_factor_analytic(R[sel], t[sel], X3[sel], s3[sel], F, PP)
        return f

    got = ellipse_test(R, t, factor("numba"), p.points_world, p.pixels, np.ones(50), F, PP,
                       9.21, 15.0, min_near=4)
    ref = numpy_ref.ellipse_test(R, t, factor("numpy"), p.points_world, p.pixels, np.ones(50), F, PP,
                       9.21, 15.0, min_near=4)
    assert np.array_equal(asked["numba"], asked["numpy"]) and 0 < asked["numba"].sum() < len(R)
    assert np.array_equal(got[0], ref[0])
    _same_d2(got[1], ref[1])


@pytest.mark.parametrize("cap, min_near", [(None, 0), (15.0, 4)])
def test_ld_numba_ellipse_test_analytic_equals_the_two_step_test(cap, min_near):
    p = make_ldp(45, 0.5, rng=14, view="oblique")
    R, t, X3 = _candidates(p, 40)
    X3 = X3.copy()
    X3[2] = X3[2, 0]  # degenerate: no factor, outside everywhere
    s3 = np.random.default_rng(15).uniform(0.5, 2.0, (len(R), 3))
    sigma = np.ones(45)
    got = ellipse_test_analytic(R, t, X3, s3, p.points_world, p.pixels, sigma, F, PP, 9.21, cap,
                                min_near)
    ref = numpy_ref.ellipse_test_analytic(R, t, X3, s3, p.points_world, p.pixels, sigma, F, PP, 9.21, cap,
                                min_near)
    L = numpy_ref.candidate_factor_analytic(R, t, X3, s3, F, PP)
    two = numpy_ref.ellipse_test(R, t, L, p.points_world, p.pixels, sigma, F, PP, 9.21, cap,
                                 min_near)
    for a in (ref, two):
        assert np.array_equal(got[0], a[0])
        _same_d2(got[1], a[1])
    assert not got[0][2].any() and got[0].sum() > 0


def test_ld_numba_near_counts_equals_numpy():
    p = make_ldp(80, 0.5, rng=8)
    R, t, _ = _candidates(p, 30)
    s = np.ones(80)
    got = near_counts(R, t, p.points_world, p.pixels, s, F, PP, 9.21, 15.0)
    ref = numpy_ref.near_counts(R, t, p.points_world, p.pixels, s, F, PP, 9.21, 15.0)
    assert np.array_equal(got, ref) and got.max() > 0


def test_ld_numba_lm_equals_numpy_iteration():
    p = make_ldp(50, 0.0, rng=9, view="oblique")
    sigma = np.random.default_rng(10).uniform(0.7, 1.5, 50)
    R0 = Rotation.from_rotvec([0.05, -0.04, 0.08]).as_matrix() @ p.pose_true.R
    C0 = p.pose_true.center + [60.0, -40.0, 30.0]
    for max_it in (2, 50):
        got = fit_collinearity(p.pixels, p.points_world, sigma, F, PP, R0, C0,
                               max_iterations=max_it)
        ref = numpy_ref.fit_collinearity(p.pixels, p.points_world, sigma, F, PP, R0, C0,
                               max_iterations=max_it)
        assert (got.iterations, got.converged, got.message) == (ref.iterations, ref.converged,
                                                                ref.message)
        assert np.allclose(got.C, ref.C, atol=1e-8) and np.allclose(got.R, ref.R, atol=1e-12)
        assert np.allclose(got.H, ref.H, rtol=1e-9)
        assert np.isclose(got.cost, ref.cost, rtol=1e-9)
        assert np.allclose(got.res_u, ref.res_u, atol=1e-8)
        assert np.allclose(got.res_v, ref.res_v, atol=1e-8)
    assert ref.converged and got.message == "step below xtol"


def test_ld_numba_resection_equals_the_numpy_iteration():
    p = make_ldp(30, 0.0, rng=11)
    start = Pose.from_center(p.pose_true.R, p.pose_true.center + [25.0, 10.0, -20.0])
    res = resection(p.pixels, p.points_world, CAM, start)  # a posteriori (sigma not given)
    ref = as_resection_result(
        numpy_ref.fit_collinearity(p.pixels, p.points_world, np.ones(30), F, PP, start.R, start.center), aposteriori=True)
    assert res.converged and res.iterations == ref.iterations
    assert res.covariance_scale == ref.covariance_scale == "aposteriori"
    assert np.allclose(res.pose.center, ref.pose.center, atol=1e-9)
    assert np.allclose(res.covariance, ref.covariance, rtol=1e-8)
    assert np.isclose(res.sigma0, ref.sigma0, rtol=1e-9)
    assert np.allclose(res.residuals, ref.residuals, atol=1e-9)


def test_ld_numba_extension_inside_equals_numpy():
    p = make_ldp(120, 0.4, rng=12, view="oblique")
    inl = p.is_inlier
    s = np.full(120, 1.2)
    fit = fit_collinearity(p.pixels[inl], p.points_world[inl], s[inl], F, PP, p.pose_true.R,
                           p.pose_true.center)
    got, cov_g = extension_inside(fit, p.points_world, p.pixels, s, F, PP, 18.4)
    ref, cov_r = numpy_ref.extension_inside(fit, p.points_world, p.pixels, s, F, PP, 18.4)
    assert np.array_equal(got, ref) and np.array_equal(cov_g, cov_r)
    assert got[inl].mean() > 0.99 and not got[~inl].any()


def test_ld_numba_fit_and_extend_equals_numpy():
    p = make_ldp(70, 0.4, rng=16)
    mask = p.is_inlier.copy()
    mask[np.flatnonzero(mask)[:5]] = False  # the round should take these back in
    s = np.full(70, 1.0)
    start = (p.pose_true.R, p.pose_true.center + [4.0, -3.0, 2.0])
    got = fit_and_extend(p.points_world, p.pixels, s, mask, F, PP, *start, 18.4, xtol=1e-6)
    ref = numpy_ref.fit_and_extend(p.points_world, p.pixels, s, mask, F, PP, *start, 18.4, xtol=1e-6)
    assert np.array_equal(got[1], ref[1]) and got[1].sum() > mask.sum()
    assert np.allclose(got[2], ref[2], rtol=1e-8)
    assert (got[0].iterations, got[0].message) == (ref[0].iterations, ref[0].message)
    assert np.allclose(got[0].C, ref[0].C, atol=1e-8)
    # a singular normal matrix (zero weights: H = 0) gives nobody and an inf covariance
    for fn in (fit_and_extend, numpy_ref.fit_and_extend):
        with np.errstate(invalid="ignore"):  # the numpy residuals are r / w = 0 / 0
            _, inside, cov = fn(p.points_world, p.pixels, np.full(70, np.inf), mask,
                                F, PP, *start, 18.4)
        assert not inside.any() and not np.isfinite(cov).all()


def test_ld_numba_hpr_jacobian_equals_numpy():
    for hpr in [(0.0, 0.0, 0.0), (179.9999, 3.0, -2.0), (30.0, 5.0, -3.0), (-120.0, 20.0, 10.0)]:
        pose = Pose(rotation_from_heading_pitch_roll(hpr, degrees=True), np.zeros(3))
        assert np.allclose(hpr_jacobian(pose), solvers_ref.hpr_jacobian(pose), atol=1e-8)


def test_ld_numba_locate_equals_the_numpy_paths(monkeypatch):
    problems = [make_ldp(n, eps, rng=20 + i, view=v)
                for i, (n, eps, v) in enumerate([(25, 0.2, "nadir"), (60, 0.5, "oblique"),
                                                 (300, 0.6, "nadir")])]
    fast = [locate(p.points_world, p.pixels, CAM, rng=3) for p in problems]
    for mod, name in [(search_mod, "ellipse_test"), (search_mod, "near_counts"),
                      (search_mod, "ellipse_test_analytic"), (refine_mod, "fit_collinearity"),
                      (refine_mod, "fit_and_extend")]:
        monkeypatch.setattr(mod, name, getattr(numpy_ref, name))
    slow = [locate(p.points_world, p.pixels, CAM, rng=3) for p in problems]
    for a, b in zip(fast, slow, strict=True):
        assert a.ok and b.ok
        assert np.array_equal(a.consensus, b.consensus)
        assert (a.triples_considered, a.positions_considered) == (b.triples_considered,
                                                                  b.positions_considered)
        assert np.allclose(a.center, b.center, atol=1e-7)
        assert np.allclose(a.covariance, b.covariance, rtol=1e-6)


def test_ld_numba_spread_test_decides_exactly_as_numpy():
    p = make_ldp(40, 0.5, rng=17)
    uv = p.pixels.copy()
    uv[5] = uv[3] + [1e-3, 2e-3]  # near-coincident points: tiny triangles
    uv[6] = 0.5 * (uv[3] + uv[4])  # collinear with 3 and 4
    samples = np.random.default_rng(18).integers(0, 40, (5000, 3))
    samples[:3] = [[3, 4, 6], [3, 5, 7], [1, 2, 8]]
    for frac, shape in [(0.01, 0.1), (0.05, 0.3)]:
        got = spread_accept(uv, frac, shape)(samples)
        ref = numpy_ref.spread_accept(uv, frac, shape)(samples)
        assert got.dtype == bool and np.array_equal(got, ref)
        assert 0 < got.sum() < len(got) and not got[0] and not got[1]


def test_ld_numba_wrappers_take_any_array_layout():
    # The kernels want C-contiguous float64; the wrappers convert lists,
    # Fortran-order and strided views, and give what the numpy reference gives.
    p = make_ldp(40, 0.5, rng=13)
    R, t, X3 = _candidates(p, 20)
    s3 = np.ones((len(R), 3))
    X_f = np.asfortranarray(p.points_world)
    uv_strided = np.column_stack([p.pixels, np.zeros(40)])[:, :2]
    assert not X_f.flags.c_contiguous and not uv_strided.flags.c_contiguous
    got = near_counts(list(R), t.tolist(), X_f, uv_strided, [1.0] * 40, F, PP, 9.21, 15.0)
    ref = numpy_ref.near_counts(R, t, p.points_world, p.pixels, np.ones(40), F, PP, 9.21, 15.0)
    assert np.array_equal(got, ref) and got.max() > 0
    L = candidate_factor_analytic(np.asfortranarray(R), t, X3, s3, F, PP)
    assert np.array_equal(np.isfinite(L), np.isfinite(
        numpy_ref.candidate_factor_analytic(R, t, X3, s3, F, PP)))
    m = p.is_inlier
    fit = fit_collinearity(uv_strided[m], X_f[m], np.ones(m.sum()), F, PP,
                           np.asfortranarray(p.pose_true.R), p.pose_true.center)
    ref_fit = numpy_ref.fit_collinearity(p.pixels[m], p.points_world[m], np.ones(m.sum()), F,
                                         PP, p.pose_true.R, p.pose_true.center)
    assert fit.converged and np.allclose(fit.C, ref_fit.C, atol=1e-8)
