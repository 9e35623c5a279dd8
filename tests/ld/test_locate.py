"""locate(): defaults, outputs, beyond-paper options, failure paths, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from aerial_ldp import Camera, LDResult, locate
from aerial_ldp.solvers.resection import STD_KEYS
from data_synth.ldp import make_ldp

CAM = Camera.aerial_default()


def test_locate_defaults_just_work():
    p = make_ldp(40, 0.3, rng=10)
    r = locate(p.points_world, p.pixels, p.camera)
    assert isinstance(r, LDResult) and r.ok and bool(r)
    assert np.linalg.norm(r.center - p.pose_true.center) < 10
    assert not np.any(r.consensus & ~p.is_inlier)
    assert r.covariance.shape == (6, 6) and np.all(np.linalg.eigvalsh(r.covariance) > 0)
    assert set(r.std) == set(STD_KEYS) and all(v > 0 for v in r.std.values())
    assert r.residuals.shape == (40, 2)
    assert r.triples_considered >= 1 and r.positions_considered >= 1
    assert np.allclose(r.center, r.pose.center)


def test_locate_is_reproducible_from_a_seed():
    p = make_ldp(40, 0.5, rng=11)
    a = locate(p.points_world, p.pixels, CAM, rng=5)
    b = locate(p.points_world, p.pixels, CAM, rng=5)
    assert np.array_equal(a.consensus, b.consensus) and np.allclose(a.center, b.center)
    assert a.triples_considered == b.triples_considered


@pytest.mark.parametrize("overrides", [
    {"stopping": "adaptive"}, {"stopping": "paper"}, {"scoring": "count"},
    {"local_optimization": False}, {"sampler": "uniform"}, {"uncertainty": "perturb"},
    {"options": "paper"},
])
def test_locate_every_option_finds_the_pose(overrides):
    p = make_ldp(40, 0.4, rng=12, view="oblique")
    r = locate(p.points_world, p.pixels, CAM, rng=1, outlier_prob=0.4, **overrides)
    assert r.ok and np.linalg.norm(r.center - p.pose_true.center) < 10
    assert not np.any(r.consensus & ~p.is_inlier)


def test_locate_prosac_uses_scores():
    p = make_ldp(200, 0.7, rng=13)
    scores = p.is_inlier + np.random.default_rng(0).uniform(0, 0.5, 200)  # informative
    r = locate(p.points_world, p.pixels, CAM, rng=2, scores=scores, sampler="prosac")
    u = locate(p.points_world, p.pixels, CAM, rng=2)
    assert r.ok and u.ok
    assert r.stats.best_trial <= u.stats.best_trial
    assert np.linalg.norm(r.center - p.pose_true.center) < 10


def test_locate_per_point_sigma_widens_the_tolerance():
    p = make_ldp(40, 0.0, rng=14, noise_px=3.0)
    # the paper takes the expected error as given
    tight = locate(p.points_world, p.pixels, CAM, rng=0, options="paper")     # assumes 1 px
    loose = locate(p.points_world, p.pixels, CAM, rng=0, sigma=np.full(40, 3.0), options="paper")
    assert loose.ok and loose.num_consensus > tight.num_consensus
    # the default widens a claim the residuals contradict (robust scale, at most 3x)
    widened = locate(p.points_world, p.pixels, CAM, rng=0)
    assert widened.num_consensus == 40 and widened.sigma_scale > 2.5
    assert widened.variance_factor > 4 and widened.covariance_source == "variance_factor"


def test_locate_too_few_inliers_says_so_instead_of_a_wrong_pose():
    p = make_ldp(25, n_inliers=4, rng=15)
    r = locate(p.points_world, p.pixels, CAM, rng=0)
    assert not r.ok and r.pose is None and r.center is None and "fewer than 5" in r.reason
    p = make_ldp(25, n_inliers=5, rng=15)
    r = locate(p.points_world, p.pixels, CAM, rng=0, options="paper")
    assert not r.ok and r.pose is None and r.center is None and "fewer than 6" in r.reason


def test_locate_fewer_than_six_tuples_is_not_ok():
    p = make_ldp(5, 0.0, rng=16)
    r = locate(p.points_world, p.pixels, CAM, options="paper")
    assert not r.ok and "at least 6" in r.reason and r.pose is None
    r = locate(p.points_world[:4], p.pixels[:4], CAM)
    assert not r.ok and "at least 5" in r.reason and r.pose is None
    r = locate(p.points_world, p.pixels, CAM)                 # five good tuples: weak, not wrong
    assert r.ok and r.weak and np.linalg.norm(r.center - p.pose_true.center) < 20


def test_locate_collinear_landmarks_is_not_ok():
    X = np.column_stack([np.linspace(-300, 300, 10), np.linspace(-100, 100, 10), np.zeros(10)])
    uv = np.random.default_rng(0).uniform(0, 2000, (10, 2))
    r = locate(X, uv, CAM)
    assert not r.ok and "collinear" in r.reason


def test_locate_bad_input_raises_naming_the_argument():
    p = make_ldp(20, 0.0, rng=17)
    X, uv = p.points_world, p.pixels
    bad = uv.copy()
    bad[4] = np.nan
    with pytest.raises(ValueError, match="`pixels`"):
        locate(X, bad, CAM)
    badX = X.copy()
    badX[2, 1] = np.inf
    with pytest.raises(ValueError, match="`points_world`"):
        locate(badX, uv, CAM)
    with pytest.raises(ValueError, match="different lengths"):
        locate(X[:-1], uv, CAM)
    with pytest.raises(ValueError, match="`sigma`"):
        locate(X, uv, CAM, sigma=np.r_[np.ones(19), 0.0])
    with pytest.raises(ValueError, match="`sigma`"):
        locate(X, uv, CAM, sigma=-1.0)
    with pytest.raises(ValueError, match="`camera`"):
        locate(X, uv, "hasselblad")
    with pytest.raises(ValueError, match="`outlier_prob`"):
        locate(X, uv, CAM, outlier_prob=1.5)
    with pytest.raises(ValueError, match="`confidence`"):
        locate(X, uv, CAM, confidence=1.0)
    with pytest.raises(ValueError, match="unknown option"):
        locate(X, uv, CAM, colour="red")


def test_locate_accepts_a_camera_dict():
    p = make_ldp(30, 0.2, rng=18)
    r = locate(p.points_world, p.pixels, CAM.as_dict(), rng=0)
    assert r.ok


def test_locate_summary_is_json_ready():
    import json

    p = make_ldp(30, 0.2, rng=19)
    s = locate(p.points_world, p.pixels, CAM, rng=0).summary()
    assert json.loads(json.dumps(s))["ok"] is True


def test_an_anisotropic_covariance_keeps_an_error_along_its_line_and_not_across_it():
    """``covariance=``: the final consensus test reads each tuple's 2 x 2 expected error.

    One tuple 6 px off (8 sigma of its isotropic 0.75 px): with a covariance of 4 px
    along the offset it stays in the consensus; the same offset across that direction
    leaves it out, as it does with the isotropic sigma alone.
    """
    p = make_ldp(30, 0.0, rng=21, noise_px=0.5)
    uv = p.pixels.copy()
    off = np.array([0.6, 0.8])
    uv[0] += 6.0 * off
    sigma = np.full(30, 0.75)
    cov = np.repeat((0.75 ** 2 * np.eye(2))[None], 30, axis=0)
    along = cov.copy()
    along[0] += 4.0 ** 2 * np.outer(off, off)
    across = cov.copy()
    across[0] += 4.0 ** 2 * np.outer([-off[1], off[0]], [-off[1], off[0]])
    # sigma bounds each covariance (its largest eigenvalue), as locate asks
    s = sigma.copy()
    s[0] = np.hypot(0.75, 4.0)
    iso = locate(p.points_world, uv, p.camera, sigma=sigma, rng=0)
    kept = locate(p.points_world, uv, p.camera, sigma=s, covariance=along, rng=0)
    left = locate(p.points_world, uv, p.camera, sigma=s, covariance=across, rng=0)
    assert iso.ok and kept.ok and left.ok
    assert not iso.consensus[0] and kept.consensus[0] and not left.consensus[0]
    assert kept.consensus[1:].all() and left.consensus[1:].all()


@pytest.mark.parametrize("bad, match", [
    (np.zeros((5, 2, 2)), r"shape \(30, 2, 2\)"),
    (np.repeat(np.array([[[1.0, 2.0], [2.0, 1.0]]]), 30, axis=0), "positive definite"),
    (np.repeat(np.array([[[1.0, 0.5], [0.0, 1.0]]]), 30, axis=0), "symmetric"),
])
def test_a_bad_covariance_is_refused_naming_it(bad, match):
    from aerial_ldp.errors import InputError

    p = make_ldp(30, 0.0, rng=22)
    with pytest.raises(InputError, match=match):
        locate(p.points_world, p.pixels, p.camera, covariance=bad)
