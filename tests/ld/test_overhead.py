"""locate's per-call shortcuts give the same answers as the long way round."""

import numpy as np
import pytest

from aerial_ldp.errors import InputError
from aerial_ldp.ld import PRESETS, LDOptions, locate
from aerial_ldp.ld.locate import _collinear
from aerial_ldp.ld.options import _resolve_options
from data_synth.ldp import make_ldp
from tests.ld import _reference as numpy_ref


def _collinear_svd(X):
    sv = np.linalg.svd(X - X.mean(axis=0), compute_uv=False)
    return bool(sv[0] == 0 or sv[1] <= 1e-9 * sv[0])


def test_ld_collinear_bound_agrees_with_svd():
    rng = np.random.default_rng(5)
    direction = np.array([0.3, -0.8, 0.5])
    cases = [rng.uniform(-500, 500, (25, 3)), np.zeros((8, 3)), np.ones((6, 3)) * 7.0]
    for eps in (0.0, 1e-13, 1e-10, 1e-7, 1e-4, 1e-1):
        line = rng.uniform(-500, 500, (12, 1)) * direction + 100.0
        cases.append(line + eps * rng.normal(size=line.shape))
    flat = rng.uniform(-500, 500, (20, 3))
    flat[:, 2] = 0.0
    cases.append(flat)
    results = [_collinear(X) for X in cases]
    assert results == [_collinear_svd(X) for X in cases]
    assert results[1] and results[2] and results[3] and not results[0]


def test_ld_resolve_options_equals_replace():
    base = PRESETS["paper"]
    got = _resolve_options("paper", None, 0.95, {"max_trials": 300})
    assert got == LDOptions.preset("paper", confidence=0.95, max_trials=300)
    assert _resolve_options(None, None, None, {}) is PRESETS["default"]
    assert _resolve_options(base, 0.3, None, {}) == LDOptions.preset("paper", outlier_prob=0.3)
    # 1 and True hash alike; the cache keeps them apart
    assert type(_resolve_options(None, None, None, {"local_optimization": 1}).local_optimization) is int
    assert _resolve_options(None, None, None, {"local_optimization": True}).local_optimization is True


def test_ld_resolve_options_still_validates():
    with pytest.raises(InputError, match="confidence"):
        _resolve_options(None, None, 1.5, {})
    with pytest.raises(InputError, match="unknown option"):
        _resolve_options(None, None, None, {"bogus": 1})
    with pytest.raises(InputError, match="preset"):
        _resolve_options("fast", None, None, {})


def test_ld_locate_cached_options_same_result():
    p = make_ldp(25, 0.5, rng=3)
    a = locate(p.points_world, p.pixels, p.camera, rng=4, confidence=0.99, max_trials=1000)
    b = locate(p.points_world, p.pixels, p.camera, rng=4,
               options=LDOptions.preset("default", confidence=0.99, max_trials=1000))
    assert a.ok and b.ok
    np.testing.assert_array_equal(a.consensus, b.consensus)
    np.testing.assert_array_equal(a.center, b.center)
    np.testing.assert_array_equal(a.residuals, b.residuals)
    np.testing.assert_array_equal(a.residuals, p.pixels - p.camera.project(p.points_world, a.pose))
    assert a.triples_considered == b.triples_considered
    assert a.std == b.std


def test_ld_image_strata_compiled_equals_numpy():
    from aerial_ldp.ld.search import image_strata

    p = make_ldp(200, 0.3, rng=9)
    uv = np.vstack([p.pixels, [[-3.0, 5.0], [2000.0, 2000.0], [2500.0, -1.0], [666.6667, 1333.3334]]])
    for grid in (1, 3, 7):
        np.testing.assert_array_equal(image_strata(uv, p.camera, grid),
                                      numpy_ref.image_strata(uv, p.camera, grid))
