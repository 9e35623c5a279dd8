"""Sec. II.B-C formulas against the figures the paper prints."""

import math

import pytest

from aerial_ldp import ransac
from aerial_ldp.ransac import formulas
from pipelines import paper_sec2


def test_expected_trials_reproduces_printed_table():
    table = paper_sec2.ek_table()
    for w in paper_sec2.EK_W:
        for n, printed, mine in zip(paper_sec2.EK_N, paper_sec2.EK_PRINTED[w], table[w]):
            if printed is None:
                assert mine is None                    # the paper's empty cells stay empty
            elif (w, n) != (0.8, 5):
                assert mine == printed, (w, n)


def test_expected_trials_single_difference_is_the_papers_3_0():
    # 0.8**-5 = 3.0518: no rounding gives the printed 3.0
    assert paper_sec2.ek_differences() == [(0.8, 5)]
    assert ransac.expected_trials(0.8, 5) == pytest.approx(3.0517578125)


def test_expected_trials_is_w_to_minus_n():
    assert ransac.expected_trials(0.5, 4) == 16.0
    assert ransac.expected_trials(1.0, 3) == 1.0


def test_trials_sd_printed_value():
    assert round(ransac.trials_sd(0.5, 4), 1) == 15.5
    assert ransac.trials_sd(0.5, 4) == pytest.approx(math.sqrt(1 - 1 / 16) * 16)


def test_required_trials_printed_value():
    k = ransac.required_trials(0.5, 4, 0.9)
    assert isinstance(k, float)
    assert round(k, 1) == 35.7
    assert k == pytest.approx(math.log(0.1) / math.log(15 / 16))


def test_required_trials_approximations_23_and_30():
    # w**n << 1: k ~ 2.3 E(k) for z = .90 and 3.0 E(k) for z = .95
    w, n = 0.1, 4
    for z, factor in ((0.90, 2.3), (0.95, 3.0)):
        assert round(ransac.required_trials_approx(w, n, z) / ransac.expected_trials(w, n), 1) == factor
        assert ransac.required_trials(w, n, z) == pytest.approx(ransac.required_trials_approx(w, n, z), rel=1e-3)


def test_required_trials_all_inliers_is_zero():
    assert ransac.required_trials(1.0, 3, 0.99) == 0.0
    assert ransac.trial_budget(1.0, 3, 0.99) == 1


def test_trial_budget_is_ceiling():
    assert ransac.trial_budget(0.5, 4, 0.9) == 36
    assert ransac.trial_budget(0.85, 2, 0.95) == 3       # Sec. II.D: "two or three trials"


def test_min_consensus_size_t_minus_n_is_5():
    for n in (1, 2, 3, 4):
        assert ransac.min_consensus_size(n) == n + 5
    assert ransac.false_consensus_probability(0.5, 8, 3) < 0.05 < ransac.false_consensus_probability(0.5, 7, 3)


def test_hypergeometric_probability_exact_and_limit():
    assert ransac.all_inlier_probability(5, 10, 2) == pytest.approx(5 / 10 * 4 / 9)
    assert ransac.all_inlier_probability(1, 10, 2) == 0.0
    assert ransac.hypergeometric_trials(1, 10, 2, 0.99) == math.inf
    big = ransac.hypergeometric_trials(500_000, 1_000_000, 3, 0.99)
    assert big == pytest.approx(ransac.required_trials(0.5, 3, 0.99), rel=1e-4)
    # without replacement a clean sample is less likely, so more trials are needed
    assert ransac.hypergeometric_trials(15, 30, 3, 0.99) > ransac.required_trials(0.5, 3, 0.99)


@pytest.mark.parametrize("w", [0.0, -0.1, 1.5, float("nan")])
def test_formulas_reject_bad_w(w):
    for call in (lambda: ransac.expected_trials(w, 2), lambda: ransac.trials_sd(w, 2),
                 lambda: ransac.required_trials(w, 2, 0.9)):
        with pytest.raises(ValueError, match="`w`"):
            call()


@pytest.mark.parametrize("z", [0.0, 1.0, -0.5, 2.0, float("nan")])
def test_formulas_reject_bad_z(z):
    with pytest.raises(ValueError, match="`z`"):
        ransac.required_trials(0.5, 2, z)


@pytest.mark.parametrize("n", [0, -1, 2.5, True])
def test_formulas_reject_bad_n(n):
    with pytest.raises(ValueError, match="`n`"):
        formulas.expected_trials(0.5, n)
