"""scikit-image's own model classes run unchanged through ransac.ransac."""

import numpy as np
import pytest
from skimage.measure import CircleModel as SkCircle
from skimage.measure import LineModelND

from aerial_ldp import ransac


def test_skimage_line_model_nd_unchanged(line_data):
    pts, truth = line_data
    ours = ransac.ransac(pts, ransac.LineModel, 2, 0.5, rng=0, sampler="exhaustive",
                         stopping=ransac.FixedTrials(300), exhaustive_limit=10**6)
    theirs = ransac.ransac(pts, LineModelND, 2, 0.5, rng=0, sampler="exhaustive",
                           stopping=ransac.FixedTrials(300), exhaustive_limit=10**6)
    assert isinstance(theirs.model, LineModelND)
    assert np.array_equal(theirs.inliers, ours.inliers)
    assert theirs.stats.history == ours.stats.history   # same samples, same consensus sizes
    model, inliers = theirs                              # skimage-style unpacking
    assert np.mean(inliers == truth) > 0.98
    direction = model.direction / np.linalg.norm(model.direction)
    assert abs(direction[1] / direction[0]) == pytest.approx(0.5, abs=0.01)


def test_skimage_failed_estimation_is_skipped():
    # skimage's CircleModel returns a falsy FailedEstimation for collinear samples
    pts = np.array([[0.0, 0], [1, 0], [2, 0], [3, 0], [0, 1], [1, 1]])
    result = ransac.ransac(pts, SkCircle, 3, 0.1, rng=0, sampler="exhaustive", stopping=ransac.FixedTrials())
    st = result.stats
    assert st.trials == 20 and st.degenerate >= 4         # C(4,3) collinear triples at least
    assert st.samples_with_hypotheses + st.degenerate == st.trials


def test_skimage_is_data_valid_and_is_model_valid():
    rng = np.random.default_rng(1)
    x = rng.uniform(0, 10, 60)
    pts = np.column_stack([x, 2 * x])
    calls = {"data": 0, "model": 0}

    def data_ok(sample):
        calls["data"] += 1
        return abs(sample[0, 0] - sample[1, 0]) > 1

    def model_ok(model, sample):
        calls["model"] += 1
        return True

    result = ransac.ransac(pts, LineModelND, 2, 0.01, rng=0, is_data_valid=data_ok, is_model_valid=model_ok,
                           stopping=ransac.FixedTrials(30))
    assert calls["data"] == 30 and calls["model"] == 30 - result.stats.degenerate
    assert result.inliers.all()
