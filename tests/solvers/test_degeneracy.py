"""Degenerate configurations: no solution with a reason, or a warning; never garbage."""

import numpy as np
import pytest

from aerial_ldp import solvers
from aerial_ldp.camera import Pose
from aerial_ldp.solvers.degeneracy import (
    COLLINEAR,
    COPLANAR_CENTRE,
    circumcircle,
    danger_cylinder_distance,
    triple_reasons,
)
from tests.solvers._instances import pose_error

NADIR = np.diag([1.0, -1.0, -1.0])


def _view(pose, X):
    x = pose.transform(X)
    return x / np.linalg.norm(x, axis=1, keepdims=True)


def test_degeneracy_collinear_points_no_solution():
    X = np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 0.0], [3.0, 3.0, 0.0]])
    f = _view(Pose.from_center(NADIR, [0.5, 2.0, 10.0]), X)
    sols = solvers.p3p(f, X)
    assert len(sols) == 0 and sols.reason == COLLINEAR
    assert len(solvers.p3p_iterative(f, X)) == 0
    out = solvers.p3p_batch(f[None], X[None])
    assert len(out.R) == 0 and len(out.triple_index) == 0
    assert triple_reasons(f[None], X[None]) == [COLLINEAR]


def test_degeneracy_centre_in_plane_of_points_no_solution():
    X = np.array([[0.0, 0.0, 0.0], [4.0, 0.0, 0.0], [0.0, 3.0, 0.0]])
    pose = Pose.from_center(np.array([[0.0, 1.0, 0.0], [0.0, 0.0, -1.0], [-1.0, 0.0, 0.0]]),
                            [10.0, 1.0, 0.0])       # looking along -X, in the plane Z = 0
    f = _view(pose, X)
    sols = solvers.p3p(f, X)
    assert len(sols) == 0 and sols.reason == COPLANAR_CENTRE


def test_degeneracy_batch_skips_only_bad_triples():
    good = np.array([[0.0, 0.0, 0.0], [4.0, 0.0, 0.0], [0.0, 3.0, 0.0]])
    bad = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]])
    pose = Pose.from_center(NADIR, [1.0, 1.0, 10.0])
    f = np.stack([_view(pose, good), _view(pose, bad), _view(pose, good)])
    out = solvers.p3p_batch(f, np.stack([good, bad, good]))
    assert set(out.triple_index.tolist()) == {0, 2}
    best = [min(pose_error(R, t, pose.R, pose.t) for R, t, k in zip(out.R, out.t, out.triple_index)
                if k == i) for i in (0, 2)]
    assert max(best) < 1e-9


def test_degeneracy_danger_cylinder_distance():
    X = np.array([[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    centre, radius, normal = circumcircle(X)
    np.testing.assert_allclose(centre, 0.0, atol=1e-15)
    assert radius == pytest.approx(1.0)
    assert danger_cylinder_distance(X, [0.0, 0.0, 5.0]) == pytest.approx(-1.0)
    assert danger_cylinder_distance(X, [0.0, -1.0, 5.0]) == pytest.approx(0.0, abs=1e-15)


def test_degeneracy_danger_cylinder_warns_and_stays_close():
    # centre exactly on the cylinder through A, B, C: two solutions merge
    X = np.array([[1.0, 0.0, 0.0], [-0.5, np.sqrt(3) / 2, 0.0], [-0.5, -np.sqrt(3) / 2, 0.0]]) * 5
    L = np.array([5.0 * np.cos(0.3), 5.0 * np.sin(0.3), 8.0])
    look = -L / np.linalg.norm(L)
    z = look
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    R = np.stack([x, np.cross(z, x), z])
    pose = Pose.from_center(R, L)
    f = _view(pose, X)
    sols = solvers.p3p(f, X)
    assert sols.warnings and "danger cylinder" in sols.warnings[0]
    # the true pose is still found, to the accuracy the conditioning allows
    assert min(pose_error(p.R, p.t, pose.R, pose.t) for p in sols) < 1e-5
