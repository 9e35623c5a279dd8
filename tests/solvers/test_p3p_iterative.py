"""App. A.3: the iterative P3P finds the closed form's solution sets."""

import numpy as np
import pytest

from aerial_ldp import solvers
from aerial_ldp.solvers.degeneracy import danger_cylinder_distance
from tests.solvers._instances import pose_error, random_instances

S = 2 * np.sqrt(3)


def _sets_by_triple(out, n):
    return [np.sort(out.t[out.triple_index == k], axis=0) for k in range(n)]


def test_p3p_iterative_same_solution_sets_as_closed_form():
    f, X, R, t = random_instances(400, rng=11)
    centres = -np.einsum("nji,nj->ni", R, t)
    # away from the danger cylinder, where two roots merge and a sampled
    # search can step over the pair (documented limitation of A.3)
    far = np.array([abs(danger_cylinder_distance(X[k], centres[k])) > 0.05 for k in range(len(X))])
    f, X, R, t = f[far], X[far], R[far], t[far]
    closed = solvers.p3p_batch(f, X)
    iterative = solvers.p3p_iterative_batch(f, X)
    np.testing.assert_array_equal(np.bincount(closed.triple_index, minlength=len(f)),
                                  np.bincount(iterative.triple_index, minlength=len(f)))
    for a, b in zip(_sets_by_triple(closed, len(f)), _sets_by_triple(iterative, len(f))):
        np.testing.assert_allclose(a, b, atol=1e-8)


def test_p3p_iterative_round_trip():
    f, X, R, t = random_instances(50, rng=12)
    errors = [min(pose_error(p.R, p.t, R[k], t[k]) for p in solvers.p3p_iterative(f[k], X[k]))
              for k in range(len(f))]
    assert max(errors) < 1e-6
    assert np.median(errors) < 1e-12


def test_p3p_iterative_paper_example_four_solutions():
    # Fig. 5: equilateral base of side 2 sqrt(3), legs 4, cos = 5/8
    from data_synth.paper_figures import fig5

    fig = fig5()
    poses = solvers.p3p_iterative(fig.bearings, fig.points_world)
    assert len(poses) == 4


def test_p3p_iterative_bad_input():
    f, X, _, _ = random_instances(1, rng=0)
    with pytest.raises(ValueError, match="points_world"):
        solvers.p3p_iterative(f[0], X[0, :2])
    with pytest.raises(ValueError, match="samples"):
        solvers.p3p_iterative_batch(f, X, samples=1)
