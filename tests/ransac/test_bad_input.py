"""Bad arguments raise ValueError naming the argument."""

import numpy as np
import pytest

from aerial_ldp import ransac


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_ransac_rejects_non_finite_data(bad):
    pts = np.random.default_rng(0).uniform(0, 1, (20, 2))
    pts[3, 1] = bad
    with pytest.raises(ValueError, match="`data`"):
        ransac.ransac(pts, ransac.LineModel, 2, 0.1)


def test_ransac_rejects_fewer_points_than_min_samples():
    with pytest.raises(ValueError, match="`min_samples`"):
        ransac.ransac(np.zeros((2, 2)), ransac.CircleModel, 3, 0.1)
    with pytest.raises(ValueError, match="`min_samples`"):
        ransac.ransac(np.zeros((5, 2)), ransac.LineModel, 0, 0.1)


@pytest.mark.parametrize("threshold", [0.0, -1.0, np.nan, np.inf])
def test_ransac_rejects_bad_threshold(threshold):
    with pytest.raises(ValueError, match="`residual_threshold`"):
        ransac.ransac(np.random.default_rng(0).uniform(size=(10, 2)), ransac.LineModel, 2, threshold)


def test_ransac_rejects_mismatched_data_arrays():
    with pytest.raises(ValueError, match="`data`"):
        ransac.ransac((np.zeros((5, 2)), np.zeros((4, 2))), ransac.LineModel, 2, 0.1)


@pytest.mark.parametrize("w", [0.0, 1.2, -0.3])
def test_paper_trials_rejects_bad_w(w):
    with pytest.raises(ValueError, match="`w`"):
        ransac.PaperTrials(w=w)


@pytest.mark.parametrize("z", [0.0, 1.0, 1.5])
def test_stopping_rules_reject_bad_z(z):
    for rule in (ransac.AdaptiveTrials, ransac.HypergeometricTrials, lambda z: ransac.PaperTrials(0.5, z)):
        with pytest.raises(ValueError, match="`z`"):
            rule(z)


@pytest.mark.parametrize("confidence", [0.0, 1.0])
def test_ransac_rejects_bad_confidence(confidence):
    with pytest.raises(ValueError, match="`confidence`"):
        ransac.ransac(np.random.default_rng(0).uniform(size=(10, 2)), ransac.LineModel, 2, 0.1,
                      confidence=confidence)


@pytest.mark.parametrize("field,value", [("scoring", "lmeds"), ("sampler", "sobol"), ("stopping", "never"),
                                         ("max_trials", -1), ("on_no_consensus", "retry"),
                                         ("accept_consensus", 0), ("batch_size", 0)])
def test_ransac_rejects_bad_options(field, value):
    with pytest.raises(ValueError, match=f"`{field}`"):
        ransac.ransac(np.random.default_rng(0).uniform(size=(10, 2)), ransac.LineModel, 2, 0.1,
                      **{field: value})


def test_ransac_rejects_unknown_keyword():
    with pytest.raises(TypeError, match="max_iterations"):
        ransac.ransac(np.zeros((5, 2)), ransac.LineModel, 2, 0.1, max_iterations=3)


def test_sampler_inputs_validated():
    with pytest.raises(ValueError, match="`quality`"):
        ransac.ProsacSampler(np.ones(3)).bind(2, 5)
    with pytest.raises(ValueError, match="`strata`"):
        ransac.QuasiRandomSampler(strata=np.zeros(5, int)).bind(2, 5)


def test_coincident_points_are_degenerate_not_a_crash():
    pts = np.r_[np.zeros((20, 2)), [[1.0, 1.0], [2.0, 2.0]]]
    result = ransac.ransac(pts, ransac.LineModel, 2, 0.1, rng=0, stopping=ransac.FixedTrials(50))
    assert result.stats.degenerate > 30
    all_same = ransac.ransac(np.ones((6, 2)), ransac.LineModel, 2, 0.1, rng=0)
    assert not all_same.ok and all_same.model is None and all_same.stats.degenerate == all_same.stats.trials
