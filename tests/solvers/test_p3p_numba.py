"""p3p_batch's compiled kernel against the numpy reference (tests/solvers/_reference.py)."""

import numpy as np
import pytest

from aerial_ldp import solvers
from aerial_ldp.solvers import p3p_kernels
from data_synth.paper_figures import fig5
from tests.solvers._instances import pose_error, random_instances
from tests.solvers._reference import p3p_batch_reference
from tests.solvers.test_p3p_near_real import _bearings, _on_cylinder


@pytest.fixture(scope="module", autouse=True)
def _compiled():
    # load the kernel from numba's cache (or compile it) once, not inside a test
    p3p_kernels.warm_up()


def _assert_same(f, X, near_real, atol=1e-10):
    ref_kk, ref_R, ref_t = p3p_batch_reference(f, X, near_real=near_real)
    out = solvers.p3p_batch(f, X, near_real=near_real)
    # the same solutions of the same triples, in the same order
    np.testing.assert_array_equal(out.triple_index, ref_kk)
    np.testing.assert_allclose(out.R, ref_R, rtol=0, atol=atol)
    np.testing.assert_allclose(out.t, ref_t, rtol=0, atol=atol)
    return out


@pytest.mark.parametrize("near_real", [False, True])
def test_p3p_numba_matches_numpy_on_random_instances(near_real):
    f, X, R, t = random_instances(10_000, rng=1)
    out = _assert_same(f, X, near_real)
    best = np.full(len(f), np.inf)
    np.minimum.at(best, out.triple_index, pose_error(out.R, out.t, R[out.triple_index],
                                                      t[out.triple_index]))
    assert np.all(best < 1e-6)


@pytest.mark.parametrize("near_real", [False, True])
def test_p3p_numba_matches_numpy_on_fig5(near_real):
    # the paper's App. A example: side 2 sqrt(3), cos 20/32, legs (4, 4, 4)
    # and the three others from the double root through A27
    fig = fig5()
    out = _assert_same(fig.bearings[None], fig.points_world[None], near_real, atol=1e-12)
    assert len(out.R) == 4
    for pose in fig.solutions:
        assert min(pose_error(R, t, pose.R, pose.t) for R, t in zip(out.R, out.t, strict=True)) < 1e-9


def test_p3p_numba_matches_numpy_near_real_double_root():
    # a noisy double root: the near-real Levenberg-Marquardt branch
    X, R, t, C = _on_cylinder()
    f = np.stack([_bearings(X, R, t, tilt_c=d) for d in (0.0, 2.5e-4, -2.5e-4, 1e-3)])
    Xs = np.repeat(X[None], len(f), axis=0)
    for near_real in (False, True):
        _assert_same(f, Xs, near_real)
    out = solvers.p3p_batch(f, Xs, near_real=True)
    centre = -np.einsum("nji,nj->ni", out.R, out.t)
    assert np.min(np.linalg.norm(centre[out.triple_index == 1] - C, axis=1)) < 20.0


def test_p3p_numba_degenerate_triples_give_no_rows():
    f, X, _, _ = random_instances(3, rng=6)
    X[1] = [[0.0, 0.0, 5.0], [1.0, 1.0, 5.0], [2.0, 2.0, 5.0]]           # collinear
    f[2] = [[1.0, 0.0, 1.0], [0.0, 0.0, 1.0], [-1.0, 0.0, 1.0]]          # coplanar bearings
    out = _assert_same(f, X, False)
    assert set(out.triple_index.tolist()) == {0}


def test_p3p_numba_any_array_layout():
    f, X, _, _ = random_instances(40, rng=7)
    ref = solvers.p3p_batch(f, X)
    # lists, Fortran order, strided views: converted, then the same kernel
    for args in ((f.tolist(), X.tolist()), (np.asfortranarray(f), np.asfortranarray(X)),
                 (np.repeat(f, 2, axis=2)[:, :, ::2], X)):
        out = solvers.p3p_batch(*args)
        np.testing.assert_array_equal(out.triple_index, ref.triple_index)
        np.testing.assert_array_equal(out.R, ref.R)
    ro = f.copy()
    ro.setflags(write=False)          # read-only: copied, not a new specialisation
    np.testing.assert_array_equal(solvers.p3p_batch(ro, X).R, ref.R)
    assert len(p3p_kernels.solve_batch.signatures) == 1
    f32 = f.astype(np.float32)
    out, ref = solvers.p3p_batch(f32, X), solvers.p3p_batch(f32.astype(float), X)
    np.testing.assert_array_equal(out.R, ref.R)


@pytest.mark.parametrize("where, name", [("bearings", "bearings"), ("points", "points_world")])
def test_p3p_numba_non_finite_names_the_argument(where, name):
    f, X, _, _ = random_instances(4, rng=8)
    (f if where == "bearings" else X)[2, 1, 0] = np.inf
    with pytest.raises(ValueError, match=f"`{name}` contains NaN or infinite"):
        solvers.p3p_batch(f, X)
    # both bad: the bearings are named first, as in the reference
    f[0, 0, 0] = X[0, 0, 0] = np.nan
    with pytest.raises(ValueError, match="`bearings`"):
        solvers.p3p_batch(f, X)


def test_p3p_numba_bad_arguments():
    f, X, _, _ = random_instances(3, rng=9)
    f[2, 0] = 0.0
    with pytest.raises(ValueError, match="`bearings` contains a zero-length"):
        solvers.p3p_batch(f, X)
    with pytest.raises(ValueError, match="points_world"):
        solvers.p3p_batch(f[:2], X)
    with pytest.raises(TypeError, match="backend"):
        solvers.p3p_batch(f, X, backend="numpy")      # one implementation: no backends


def test_p3p_numba_kernel_reports_short_outputs():
    f, X, _, _ = random_instances(2, rng=10)
    R, t, kk = np.empty((1, 3, 3)), np.empty((1, 3)), np.empty(1, dtype=np.intp)
    n = p3p_kernels.solve_batch(f, X, False, p3p_kernels.PARAMS, R, t, kk)
    assert n == -2                     # solve() then retries with room for every candidate
    kk2, R2, _ = p3p_kernels.solve(f, X)
    assert len(kk2) >= 2 and R2.shape == (len(kk2), 3, 3)


def test_p3p_numba_threads_share_the_kernel():
    # nogil kernel, scratch per call: concurrent calls give the serial results
    from concurrent.futures import ThreadPoolExecutor

    f, X, _, _ = random_instances(400, rng=11)
    parts = [(f[i::4].copy(), X[i::4].copy()) for i in range(4)]
    serial = [solvers.p3p_batch(a, b) for a, b in parts]
    with ThreadPoolExecutor(max_workers=2) as pool:
        threaded = list(pool.map(lambda ab: solvers.p3p_batch(*ab), parts))
    for s, t in zip(serial, threaded, strict=True):
        np.testing.assert_array_equal(s.triple_index, t.triple_index)
        np.testing.assert_array_equal(s.R, t.R)
