"""Sec. III: the ambiguity figures (Figs. 5-7) and non-planar P4P by two triples."""

import numpy as np
import pytest

from aerial_ldp import solvers
from data_synth.paper_figures import fig5, fig6, fig7
from tests.solvers._instances import pose_error


def _matches(found, expected, tol=1e-8):
    """Every expected pose is found and nothing else."""
    assert len(found) == len(expected)
    for q in expected:
        assert min(pose_error(p.R, p.t, q.R, q.t) for p in found) < tol


def test_fig5_four_p3p_solutions():
    fig = fig5()
    np.testing.assert_allclose(sorted(map(tuple, fig.legs.round(9))),
                               sorted([(4, 4, 4), (1, 4, 4), (4, 1, 4), (4, 4, 1)]), atol=1e-12)
    for method in ("triad", "kabsch", "paper"):
        _matches(solvers.p3p(fig.bearings, fig.points_world, method=method), fig.solutions)
    _matches(solvers.p3p_iterative(fig.bearings, fig.points_world), fig.solutions)
    out = solvers.p3p_batch(fig.bearings[None], fig.points_world[None])
    assert len(out.R) == 4


def test_fig6_p4p_two_solutions():
    fig = fig6()
    A, D, L = fig.points_world[0], fig.points_world[3], fig.solutions[0].center
    cos_alpha = (A - L) @ (D - L) / np.linalg.norm(A - L) / np.linalg.norm(D - L)
    assert cos_alpha == pytest.approx(119 / 169, abs=1e-12)
    # four points in general position (not coplanar)
    assert abs(np.linalg.det(fig.points_world[1:] - fig.points_world[0])) > 1.0
    _matches(solvers.p4p(fig.bearings, fig.points_world), fig.solutions)
    _matches(solvers.common_solutions(fig.bearings, fig.points_world), fig.solutions)


def test_fig7_p5p_two_solutions():
    fig = fig7()
    X = fig.points_world
    from itertools import combinations
    for quad in combinations(range(5), 4):   # no four coplanar
        P = X[list(quad)]
        assert abs(np.linalg.det(P[1:] - P[0])) > 1.0
    _matches(solvers.common_solutions(fig.bearings, X), fig.solutions)


def test_p4p_random_unique():
    rng = np.random.default_rng(41)
    from tests.solvers._instances import random_instances
    f3, X3, R, t = random_instances(30, rng=rng)
    for k in range(30):
        # a fourth point off the plane of the first three, in front of the camera
        x4 = np.array([*rng.uniform(-1, 1, 2), 1.0]) * rng.uniform(1, 10)
        X4 = R[k].T @ (x4 - t[k])
        f = np.vstack([f3[k], x4 / np.linalg.norm(x4)])
        X = np.vstack([X3[k], X4])
        sols = solvers.p4p(f, X)
        assert len(sols) >= 1
        assert min(pose_error(p.R, p.t, R[k], t[k]) for p in sols) < 1e-8


def test_p4p_bad_input():
    fig = fig6()
    with pytest.raises(ValueError, match="bearings"):
        solvers.p4p(fig.bearings[:3], fig.points_world)
    with pytest.raises(ValueError, match="points_world"):
        solvers.common_solutions(fig.bearings[:3], fig.points_world[:3])
    with pytest.raises(ValueError, match="triples"):
        solvers.common_solutions(fig.bearings, fig.points_world, [(0, 1, 2)])
