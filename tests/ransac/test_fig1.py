"""Sec. II.D: RANSAC on Fig. 1 -- all 21 pairs, tolerance 0.8, the six valid points."""

import numpy as np

from aerial_ldp import ransac
from pipelines import paper_sec2


def test_fig1_ransac_all_21_pairs_finds_six_valid_points():
    result = paper_sec2.fig1_ransac()
    st = result.stats
    assert st.trials == 21 and st.hypotheses == 21 and st.degenerate == 0
    assert st.stop_reason == ransac.StopReason.EXHAUSTED       # no consensus of seven exists
    assert result.ok and result.inliers.tolist() == [True] * 6 + [False]
    assert st.best_consensus == 6


def test_fig1_ransac_random_pairs_within_a_few_trials():
    # w = .85: "we should expect to find a suitable consensus set within two or three trials"
    found = []
    for seed in range(50):
        res = ransac.ransac(paper_sec2.FIG1_POINTS, ransac.LineModel, 2, 0.8, rng=seed, sampler="uniform",
                            stopping=ransac.PaperTrials(w=0.85, z=0.95), refine=False)
        assert res.stats.trials == 3
        found.append(res.stats.best_consensus == 6)
    assert np.mean(found) > 0.8


def test_fig1_ransac_refit_keeps_the_six():
    res = ransac.ransac(paper_sec2.FIG1_POINTS, ransac.LineModel, 2, 0.8, rng=0, sampler="exhaustive")
    assert res.inliers.tolist() == [True] * 6 + [False]
