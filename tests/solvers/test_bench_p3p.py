"""pipelines.bench_p3p runs end to end on a few instances, peers included."""

import numpy as np

from pipelines import bench_p3p


def test_bench_p3p_instances_in_view_and_depth():
    f, X, R, t = bench_p3p.instances(200, rng=0)
    x_cam = np.einsum("nij,nkj->nki", R, X) + t[:, None, :]
    assert np.all((x_cam[..., 2] >= 1.0 - 1e-9) & (x_cam[..., 2] <= 10.0 + 1e-9))
    assert np.all(np.abs(x_cam[..., :2] / x_cam[..., 2:]) <= 1.0 + 1e-12)
    np.testing.assert_allclose(np.linalg.norm(f, axis=2), 1.0)


def test_bench_p3p_run_small():
    rows = bench_p3p.run(n=300, seed=1, iterative_n=50)
    names = [r["solver"] for r in rows]
    assert any(n.startswith("poselib") for n in names)
    assert sum(n.startswith("cv2.solveP3P") for n in names) == 2
    for r in rows:
        assert r["found"] >= 0.99, r
    text = bench_p3p.format_rows(rows, markdown=True)
    assert text.startswith("| solver |") and "p3p_batch per triple" in text
