"""The loop of Sec. II: stopping rules, acceptance at t, fall-backs, refinement, statistics."""

import math

import numpy as np
import pytest

from aerial_ldp import ransac
from aerial_ldp.ransac import RansacOptions, StopReason


class Line1D:
    """A toy estimator: data are values, a model is a value, inliers within `tol`.

    Each sample yields two hypotheses, the sample mean and a decoy far away, so
    M = 2 K (as P3P gives several candidates per triple).
    """

    sample_size = 2

    def __init__(self, values, tol=0.5, decoys=True):
        self.values, self.threshold, self.decoys = np.asarray(values, float), tol, decoys
        self.num_data = len(self.values)
        self.refits = 0

    def fit_minimal(self, samples):
        v = self.values[samples]
        ok = np.abs(v[:, 0] - v[:, 1]) > 0           # coincident values: degenerate
        means = v[ok].mean(axis=1)
        idx = np.flatnonzero(ok)
        if not self.decoys:
            return means, idx
        return np.column_stack([means, means + 1e3]).ravel(), np.repeat(idx, 2)

    def residuals(self, models):
        return np.abs(np.asarray(models)[:, None] - self.values[None, :])

    def refit(self, mask, model):
        self.refits += 1
        return float(np.median(self.values[mask])) if mask.any() else None

    def refit_inliers(self, model):
        return np.abs(self.values - model) <= self.threshold


def _values(seed=0, n=100, good=60):
    rng = np.random.default_rng(seed)
    v = np.r_[rng.normal(10.0, 0.1, good), rng.uniform(20, 100, n - good)]
    return v, np.arange(n) < good


def test_engine_counts_several_hypotheses_per_sample():
    v, truth = _values()
    result = ransac.run(Line1D(v), RansacOptions(stopping=ransac.FixedTrials(40)), rng=0)
    st = result.stats
    assert st.trials == 40 and st.hypotheses == 2 * st.samples_with_hypotheses
    assert st.samples_with_hypotheses + st.degenerate == st.trials
    assert np.array_equal(result.inliers, truth)
    assert result.model == pytest.approx(10.0, abs=0.05)


def test_engine_paper_trials_from_given_w():
    v, _ = _values()
    rule = ransac.PaperTrials(w=0.6, z=0.99)
    result = ransac.run(Line1D(v), RansacOptions(stopping=rule), rng=0)
    assert result.stats.trials == math.ceil(ransac.required_trials(0.6, 2, 0.99)) == 11
    assert result.stats.stop_reason == StopReason.TRIALS


def test_engine_paper_trials_from_sd_margin():
    v, _ = _values()
    rule = ransac.PaperTrials(w=0.5, z=None, num_sd=2)
    result = ransac.run(Line1D(v), RansacOptions(stopping=rule), rng=0)
    assert result.stats.trials == math.ceil(4 + 2 * ransac.trials_sd(0.5, 2))


@pytest.mark.parametrize("rule", [ransac.AdaptiveTrials(0.99), ransac.HypergeometricTrials(0.99)])
def test_engine_adaptive_rules_stop_from_best_consensus(rule):
    v, truth = _values()
    result = ransac.run(Line1D(v), RansacOptions(stopping=rule), rng=3)
    st = result.stats
    assert np.array_equal(result.inliers, truth)
    assert st.stop_reason == StopReason.TRIALS
    assert st.required_trials == pytest.approx(rule.trials(st.best_consensus, len(v), 2))
    assert st.trials == max(st.best_trial, math.ceil(st.required_trials - 1e-9))


def test_engine_string_stopping_rules_use_confidence():
    v, _ = _values()
    for name in ("adaptive", "hypergeometric"):
        res = ransac.run(Line1D(v), RansacOptions(stopping=name, confidence=0.9), rng=0)
        assert res.stats.stop_reason == StopReason.TRIALS
    res = ransac.run(Line1D(v), RansacOptions(stopping="fixed", max_trials=17), rng=0)
    assert res.stats.trials == 17 and res.stats.stop_reason == StopReason.MAX_TRIALS


def test_engine_accepts_at_first_consensus_reaching_t():
    v, truth = _values()
    result = ransac.run(Line1D(v), RansacOptions(accept_consensus=55, stopping="fixed", max_trials=500), rng=0)
    st = result.stats
    assert st.stop_reason == StopReason.ACCEPTED
    assert st.best_trial == st.trials and st.best_consensus >= 55
    assert st.trials < 50 and st.history[-1] == (st.trials, st.best_consensus)
    assert np.array_equal(result.inliers, truth)


def test_engine_no_consensus_fail_or_largest():
    v, truth = _values()
    opts = RansacOptions(accept_consensus=90, stopping=ransac.FixedTrials(30), on_no_consensus="fail")
    failed = ransac.run(Line1D(v), opts, rng=0)
    assert not failed.ok and failed.model is None and "no consensus of 90" in failed.reason
    assert not failed.inliers.any() and failed.stats.best_consensus == 60
    largest = ransac.run(Line1D(v), RansacOptions(accept_consensus=90, stopping=ransac.FixedTrials(30),
                                                  on_no_consensus="largest"), rng=0)
    assert largest.ok and np.array_equal(largest.inliers, truth)


def test_engine_min_consensus_failure_keeps_model():
    v, _ = _values()
    result = ransac.run(Line1D(v), RansacOptions(min_consensus=70), rng=0)
    assert not result.ok and result.model is not None and "min_consensus" in result.reason


def test_engine_degenerate_samples_skipped_and_counted():
    v = np.r_[np.full(50, 5.0), np.full(3, 7.0)]      # almost every pair coincides
    result = ransac.run(Line1D(v, decoys=False), RansacOptions(stopping=ransac.FixedTrials(200)), rng=0)
    st = result.stats
    assert st.degenerate > 150 and st.samples_with_hypotheses == 200 - st.degenerate
    everything = ransac.run(Line1D(np.full(10, 1.0)), RansacOptions(stopping=ransac.FixedTrials(20)), rng=0)
    assert not everything.ok and everything.stats.degenerate == 20 and "no hypothesis" in everything.reason


def test_engine_valid_samples_filter_counts_degenerate():
    v, truth = _values()
    est = Line1D(v)
    est.valid_samples = lambda s: s[:, 0] % 2 == 0      # refuse half of the samples
    result = ransac.run(est, RansacOptions(stopping=ransac.FixedTrials(100)), rng=0)
    assert 30 < result.stats.degenerate < 70
    assert np.array_equal(result.inliers, truth)


def test_engine_refit_extends_consensus_until_stable():
    rng = np.random.default_rng(4)
    v = np.r_[rng.uniform(9.0, 11.0, 80), rng.uniform(30, 60, 20)]
    est = Line1D(v, tol=1.05, decoys=False)
    result = ransac.run(est, RansacOptions(stopping=ransac.FixedTrials(5)), rng=1)
    st = result.stats
    assert st.refinements >= 1 and st.refinements == est.refits
    assert np.array_equal(result.inliers, est.refit_inliers(result.model))     # stable
    assert st.num_inliers >= st.best_consensus
    unrefined = ransac.run(Line1D(v, tol=1.05, decoys=False),
                           RansacOptions(stopping=ransac.FixedTrials(5), refine=False), rng=1)
    assert unrefined.stats.refinements == 0 and unrefined.stats.num_inliers == st.best_consensus


def test_engine_msac_scoring(line_data):
    pts, truth = line_data
    result = ransac.ransac(pts, ransac.LineModel, 2, 0.5, rng=0, scoring="msac")
    assert result.ok and result.stats.score < 0
    assert np.mean(result.inliers == truth) > 0.98


def test_engine_inliers_only_estimator_and_msac_needs_residuals():
    v, truth = _values()

    class InliersOnly(Line1D):
        def inliers(self, models):
            return np.abs(np.asarray(models)[:, None] - self.values[None, :]) <= 0.5

    est = InliersOnly(v)
    result = ransac.run(est, RansacOptions(stopping=ransac.FixedTrials(20)), rng=0)
    assert np.array_equal(result.inliers, truth)

    class NoResiduals:
        sample_size, num_data = 2, len(v)
        fit_minimal = est.fit_minimal
        inliers = est.inliers

    with pytest.raises(ValueError, match="`scoring`"):
        ransac.run(NoResiduals(), RansacOptions(scoring="msac"))


def test_engine_result_does_not_depend_on_batch_size(small_line_data):
    pts, _ = small_line_data
    runs = []
    for batch in (1, 7, None):
        res = ransac.ransac(pts, ransac.LineModel, 2, 0.5, rng=0, batch_size=batch,
                            sampler=ransac.ExhaustiveSampler(shuffle=False), stopping="adaptive")
        runs.append((res.stats.trials, res.stats.best_trial, res.stats.history, res.stats.hypotheses))
    assert runs[0] == runs[1] == runs[2]


def test_engine_min_trials_and_max_trials():
    v, _ = _values()
    res = ransac.run(Line1D(v), RansacOptions(stopping="adaptive", min_trials=60), rng=0)
    assert res.stats.trials == 60
    res = ransac.run(Line1D(v), RansacOptions(stopping=ransac.PaperTrials(w=0.01), max_trials=25), rng=0)
    assert res.stats.trials == 25 and res.stats.stop_reason == StopReason.MAX_TRIALS


def test_engine_reproducible_from_seed(line_data):
    pts, _ = line_data
    a = ransac.ransac(pts, ransac.LineModel, 2, 0.5, rng=42)
    b = ransac.ransac(pts, ransac.LineModel, 2, 0.5, rng=np.random.default_rng(42))
    assert a.stats.history == b.stats.history and np.array_equal(a.inliers, b.inliers)


def test_engine_list_models_in_any_sample_order():
    v, truth = _values()

    class Shuffled(Line1D):
        def fit_minimal(self, samples):
            models, idx = super().fit_minimal(samples)
            return list(models[::-1]), idx[::-1]            # a list, sample indices descending

    plain = ransac.run(Line1D(v), RansacOptions(stopping=ransac.FixedTrials(30)), rng=0)
    shuffled = ransac.run(Shuffled(v), RansacOptions(stopping=ransac.FixedTrials(30)), rng=0)
    assert shuffled.stats.history == plain.stats.history
    assert np.array_equal(shuffled.inliers, truth)
