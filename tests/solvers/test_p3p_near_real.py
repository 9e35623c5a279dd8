"""P3P with ``near_real=True``: noisy triples near the danger cylinder (App. A)."""

import numpy as np

from aerial_ldp import solvers
from aerial_ldp.solvers.degeneracy import danger_cylinder_distance
from tests.solvers._instances import pose_error, random_instances

S = 2 * np.sqrt(3)


def _on_cylinder():
    """A nadir camera 1200 m above a point of the danger cylinder of a triangle
    of circumradius 300 m (a double root of A18): points, true R, t, centre."""
    r = 300.0
    ang = np.radians([100.0, 220.0, 340.0])
    X = np.column_stack([r * np.cos(ang), r * np.sin(ang), np.zeros(3)])
    C = np.array([r, 0.0, 1200.0])
    R = np.diag([1.0, -1.0, -1.0])          # looking down
    return X, R, -R @ C, C


def _bearings(X, R, t, tilt_c=0.0):
    """Unit bearings; the one to C turned by ``tilt_c`` rad (image noise)."""
    f = X @ R.T + t
    f /= np.linalg.norm(f, axis=1, keepdims=True)
    f[2] += [tilt_c, 0.0, 0.0]
    return f / np.linalg.norm(f, axis=1, keepdims=True)


def _centre_errors(out, C):
    return np.linalg.norm(-np.einsum("nji,nj->ni", out.R, out.t) - C, axis=1)


def test_p3p_near_real_noisy_double_root_gives_the_truth():
    X, R, t, C = _on_cylinder()
    assert abs(danger_cylinder_distance(X, C)) < 1e-12
    # half a pixel (f = 2000 px) on one bearing turns the double root into a
    # complex pair: the exact system has no real solution near the truth
    f = _bearings(X, R, t, tilt_c=2.5e-4)
    old = solvers.p3p_batch(f[None], X[None], near_real=False)
    new = solvers.p3p_batch(f[None], X[None], near_real=True)
    assert len(old.t) >= 1 and _centre_errors(old, C).min() > 500.0
    err = _centre_errors(new, C)
    assert err.min() < 5.0
    best = int(np.argmin(err))
    angle = np.degrees(np.arccos(np.clip((np.trace(new.R[best] @ R.T) - 1) / 2, -1, 1)))
    assert angle < 0.5
    # the exact solutions are kept as they were
    np.testing.assert_allclose(np.sort(_centre_errors(old, C)), np.sort(err)[1:], rtol=1e-9)


def test_p3p_near_real_single_matches_batch():
    X, R, t, _ = _on_cylinder()
    f = _bearings(X, R, t, tilt_c=5e-4)
    batch = solvers.p3p_batch(f[None], X[None], near_real=True)
    single = solvers.p3p(f, X, near_real=True)
    assert len(single) == len(batch.t)
    for p in single:
        assert min(pose_error(p.R, p.t, batch.R[k], batch.t[k]) for k in range(len(batch.t))) < 1e-9


def test_p3p_near_real_exact_double_root_is_one_solution():
    X, R, t, C = _on_cylinder()
    f = _bearings(X, R, t)
    for near_real in (False, True):
        out = solvers.p3p_batch(f[None], X[None], near_real=near_real)
        err = _centre_errors(out, C)
        assert np.sum(err < 1.0) == 1 and err.min() < 1e-3
        d = np.linalg.norm(out.t[:, None] - out.t[None], axis=2) + np.eye(len(out.t)) * 1e9
        assert d.min() > 1.0                   # no duplicated solution


def test_p3p_near_real_exact_data_keeps_every_solution():
    f, X, R, t = random_instances(2000, rng=21)
    exact = solvers.p3p_batch(f, X, near_real=False)
    both = solvers.p3p_batch(f, X, near_real=True)
    # every exact solution is still there, unchanged
    for k in range(len(f)):
        a = exact.t[exact.triple_index == k]
        b = both.t[both.triple_index == k]
        for v in a:
            assert np.linalg.norm(b - v, axis=1).min() < 1e-12 * (1 + np.linalg.norm(v))
    # and the truth is found to exact-data accuracy
    err = np.full(len(f), np.inf)
    e = pose_error(both.R, both.t, R[both.triple_index], t[both.triple_index])
    np.minimum.at(err, both.triple_index, e)
    assert err.max() < 1e-6 and np.median(err) < 1e-12


def test_p3p_near_real_paper_example_unchanged():
    # Fig. 5: L above the centre of an equilateral triangle, four solutions
    from data_synth.paper_figures import fig5

    fig = fig5()
    a = solvers.p3p_batch(fig.bearings[None], fig.points_world[None], near_real=False)
    b = solvers.p3p_batch(fig.bearings[None], fig.points_world[None], near_real=True)
    assert len(a.t) == len(b.t) == 4
    np.testing.assert_allclose(np.sort(a.t, axis=0), np.sort(b.t, axis=0), atol=1e-12)


def test_p3p_near_real_default_is_off():
    X, R, t, _ = _on_cylinder()
    f = _bearings(X, R, t, tilt_c=2.5e-4)
    default = solvers.p3p_batch(f[None], X[None])
    off = solvers.p3p_batch(f[None], X[None], near_real=False)
    np.testing.assert_array_equal(default.t, off.t)


def test_p3p_near_real_bench_noisy_rows():
    from pipelines.bench_p3p_noisy import format_rows, run

    rows = run(problems=2, per_problem=20, seed=3, views=("nadir",))
    by = {(r["data"], r["solver"].split(",")[-1].strip()): r for r in rows}
    off, on = by[("1 px noise", "near_real=False")], by[("1 px noise", "near_real=True")]
    # the near-real candidates only add solutions
    assert on["solutions_per_triple"] >= off["solutions_per_triple"]
    assert all(on["gives_truth"][k] >= off["gives_truth"][k] for k in off["gives_truth"])
    assert format_rows(rows, markdown=True).startswith("| view |")
