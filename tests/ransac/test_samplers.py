"""Every sampler on planted-outlier data, and the samples each one draws."""

import math

import numpy as np

from aerial_ldp import ransac
from aerial_ldp.ransac.samplers import distinct_indices, make_sampler


def _recovers(result, truth, slope=0.5, intercept=2.0):
    assert result.ok, result.reason
    a, b = result.model.slope_intercept()
    assert abs(b - slope) < 0.01 and abs(a - intercept) < 0.3
    agree = np.mean(result.inliers == truth)
    assert agree > 0.98, agree


def test_distinct_indices_rows_are_distinct_and_in_range():
    rows = distinct_indices(np.random.default_rng(0), 2000, 4, 9)
    assert rows.shape == (2000, 4) and rows.min() >= 0 and rows.max() < 9
    assert all(len(set(r)) == 4 for r in rows)
    # every index equally likely (Floyd's algorithm is uniform over subsets)
    counts = np.bincount(rows.ravel(), minlength=9) / rows.size
    assert np.allclose(counts, 1 / 9, atol=0.01)


def test_distinct_indices_per_row_upper_bound():
    upper = np.array([2, 3, 10, 50])
    rows = distinct_indices(np.random.default_rng(1), 4, 2, upper)
    assert np.all(rows < upper[:, None]) and np.all(rows[:, 0] != rows[:, 1])


def test_uniform_sampler_recovers_line(line_data):
    pts, truth = line_data
    result = ransac.ransac(pts, ransac.LineModel, 2, 0.5, rng=0, sampler="uniform")
    _recovers(result, truth)


def test_exhaustive_sampler_tries_every_pair_once(small_line_data):
    pts, truth = small_line_data
    bound = make_sampler("exhaustive", 2, len(pts))
    rows = np.concatenate([bound.draw(100, np.random.default_rng(0)) for _ in range(6)])
    assert len(rows) == math.comb(30, 2) == bound.total
    assert len({tuple(sorted(r)) for r in rows}) == len(rows)
    result = ransac.ransac(pts, ransac.LineModel, 2, 0.5, rng=0, sampler="exhaustive",
                           stopping=ransac.FixedTrials())
    assert result.stats.trials == 435 and result.stats.stop_reason == ransac.StopReason.EXHAUSTED
    _recovers(result, truth)


def test_auto_sampler_is_exhaustive_only_for_few_combinations():
    assert make_sampler("auto", 2, 7).total == 21
    assert make_sampler("auto", 3, 30, exhaustive_limit=1000).total is None   # C(30,3) = 4060


def test_quasi_random_sampler_applies_spread_criterion(line_data):
    pts, truth = line_data
    seen = []

    def far_apart(samples):
        seen.append(samples)
        return np.abs(pts[samples[:, 0], 0] - pts[samples[:, 1], 0]) > 30.0

    strata = np.minimum((pts[:, 0] // 25).astype(int), 3)
    sampler = ransac.QuasiRandomSampler(accept=far_apart, strata=strata)
    result = ransac.ransac(pts, ransac.LineModel, 2, 0.5, rng=1, sampler=sampler)
    _recovers(result, truth)
    assert result.stats.rejected_by_sampler > 0
    bound = sampler.bind(2, len(pts))
    rows = bound.draw(500, np.random.default_rng(2))
    assert len(rows) == 500
    assert np.all(np.abs(pts[rows[:, 0], 0] - pts[rows[:, 1], 0]) > 30.0)
    assert np.all(strata[rows[:, 0]] != strata[rows[:, 1]])   # one datum per stratum


def test_quasi_random_sampler_exhausts_when_nothing_passes(small_line_data):
    pts, _ = small_line_data
    sampler = ransac.QuasiRandomSampler(accept=lambda s: np.zeros(len(s), bool), max_rounds=3)
    result = ransac.ransac(pts, ransac.LineModel, 2, 0.5, rng=0, sampler=sampler)
    assert not result.ok and result.stats.stop_reason == ransac.StopReason.EXHAUSTED
    assert result.stats.trials == 0 and result.stats.rejected_by_sampler > 0


def test_prosac_sampler_draws_best_data_first(line_data):
    pts, truth = line_data
    quality = np.where(truth, 1.0, 0.0) + np.random.default_rng(5).uniform(0, 0.9, len(pts))
    bound = ransac.ProsacSampler(quality).bind(2, len(pts))
    first = bound.draw(20, np.random.default_rng(0))
    top = np.argsort(-quality)[:12]
    assert np.isin(first, top).all()                  # early samples from the top-ranked data
    result = ransac.ransac(pts, ransac.LineModel, 2, 0.5, rng=0, sampler=ransac.ProsacSampler(quality),
                           stopping="adaptive")
    _recovers(result, truth)
    assert result.stats.best_trial == 1               # the best data form a clean first sample


def test_prosac_sampler_becomes_uniform_after_growth(small_line_data):
    pts, _ = small_line_data
    bound = ransac.ProsacSampler(np.arange(30.0), growth_trials=50).bind(2, 30)
    rows = np.concatenate([bound.draw(100, np.random.default_rng(0)) for _ in range(10)])
    assert bound.n == 30
    assert set(rows[-200:].ravel()) == set(range(30))
