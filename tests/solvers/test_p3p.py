"""App. A: the biquadratic, the legs, and the P3P poses (closed form)."""

import numpy as np
import pytest

from aerial_ldp import solvers
from aerial_ldp.camera import Pose
from tests.solvers._instances import pose_error, random_instances

S = 2 * np.sqrt(3)
COS = 20 / 32


def test_p3p_quartic_paper_example():
    G = solvers.p3p_quartic(S, S, S, COS, COS, COS)
    np.testing.assert_allclose(G, [-0.5625, 3.515625, -5.90625, 3.515625, -0.5625], atol=1e-14)
    np.testing.assert_allclose(np.sort(np.roots(G).real), [0.25, 1, 1, 4], atol=1e-7)


def test_p3p_legs_paper_table():
    legs = solvers.p3p_legs(S, S, S, COS, COS, COS)
    got = sorted(map(tuple, legs.round(10)))
    assert got == sorted([(4, 4, 4), (4, 4, 1), (1, 4, 4), (4, 1, 4)])


def test_p3p_batch_random_round_trip():
    f, X, R, t = random_instances(2000, rng=1)
    out = solvers.p3p_batch(f, X)
    err = pose_error(out.R, out.t, R[out.triple_index], t[out.triple_index])
    best = np.full(len(f), np.inf)
    np.minimum.at(best, out.triple_index, err)
    assert np.all(best < 1e-6)             # the true pose is always among the solutions
    assert np.mean(best < 1e-10) >= 0.99
    assert np.median(best) < 1e-13
    # every solution is a rotation and puts the three points in front
    assert np.allclose(np.einsum("mji,mjk->mik", out.R, out.R), np.eye(3), atol=1e-12)
    x_cam = np.einsum("mij,mkj->mki", out.R, X[out.triple_index]) + out.t[:, None, :]
    assert np.all(x_cam[..., 2] > 0)


def test_p3p_single_matches_batch():
    f, X, R, t = random_instances(20, rng=2)
    out = solvers.p3p_batch(f, X)
    for k in range(len(f)):
        poses = solvers.p3p(f[k], X[k])
        assert all(isinstance(p, Pose) for p in poses)
        assert len(poses) == np.sum(out.triple_index == k) <= 4
        assert min(pose_error(p.R, p.t, R[k], t[k]) for p in poses) < 1e-9


@pytest.mark.parametrize("bad, name", [
    (np.full((2, 3, 3), np.nan), "bearings"),
    (np.ones((2, 3, 2)), "bearings"),
])
def test_p3p_batch_bad_bearings(bad, name):
    X = np.random.default_rng(0).normal(size=(2, 3, 3))
    with pytest.raises(ValueError, match=name):
        solvers.p3p_batch(bad, X)


def test_p3p_batch_zero_bearing():
    f, X, _, _ = random_instances(3, rng=3)
    f[1, 2] = 0.0
    with pytest.raises(ValueError, match="bearings"):
        solvers.p3p_batch(f, X)


def test_p3p_bad_input_names_the_argument():
    f, X, _, _ = random_instances(2, rng=4)
    with pytest.raises(ValueError, match="points_world"):
        solvers.p3p_batch(f, X[:1])
    with pytest.raises(ValueError, match="points_world"):
        solvers.p3p(f[0], X[0, :2])
    with pytest.raises(ValueError, match="method"):
        solvers.p3p(f[0], X[0], method="nope")
    with pytest.raises(ValueError, match="Rab"):
        solvers.p3p_legs(-1.0, 1.0, 1.0, 0.5, 0.5, 0.5)
    with pytest.raises(ValueError, match="cos_ab"):
        solvers.p3p_legs(1.0, 1.0, 1.0, 1.5, 0.5, 0.5)
    with pytest.raises(ValueError, match="cos_ab"):
        solvers.p3p_legs(1.0, 1.0, 1.0, np.nan, 0.5, 0.5)


def test_p3p_empty_batch():
    out = solvers.p3p_batch(np.zeros((0, 3, 3)), np.zeros((0, 3, 3)))
    assert out.R.shape == (0, 3, 3) and out.t.shape == (0, 3) and out.triple_index.shape == (0,)


def test_p3p_bearings_any_length():
    f, X, R, t = random_instances(50, rng=5)
    scaled = f * np.random.default_rng(0).uniform(0.1, 10.0, size=(50, 3, 1))
    a, b = solvers.p3p_batch(f, X), solvers.p3p_batch(scaled, X)
    np.testing.assert_array_equal(a.triple_index, b.triple_index)
    np.testing.assert_allclose(a.R, b.R, atol=1e-12)
