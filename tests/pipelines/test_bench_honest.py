"""pipelines.bench_honest: real Sentinel-2 matches and their truth, the coverage counts."""

from __future__ import annotations

import numpy as np
import pytest

from aerial_ldp.io.raster import read_raster
from pipelines.bench_honest import common as bh
from pipelines.bench_honest import real
from tests.real_data import real_dir


@pytest.fixture(scope="module")
def frame():
    base = real_dir() / real.SENTINEL
    ref = read_raster(base / real.REF_FILE, what="reference image")
    tgt = read_raster(base / real.TGT_FILE, what="target image")
    return real.match_real_frame(ref, tgt, real.CROPS[0], spacing=48)


def test_real_matches_find_the_sources_misregistration(frame):
    assert len(frame.pixels) > 80
    assert frame.correct.mean() > 0.85
    # SOURCE.md: +0.673, -1.893 px (whole-window NCC) between the dates
    assert np.all(np.abs(frame.median_shift_px - real.MISREGISTRATION_PX) < 0.1)
    # the truth reproduces every measured pixel up to its error
    proj = frame.camera.project(frame.points_world, frame.pose_true)
    assert np.allclose(proj + frame.error_px, frame.pixels, atol=1e-6)
    assert np.all(frame.sigma > 0) and np.all(frame.score >= 0.5)


def test_complement_truth_uses_none_of_the_groups_matches(frame):
    probs = real.real_problems([frame], 20, seed=1)
    assert len(probs) == len(frame.pixels) // 20
    for p in probs[:3]:
        assert p.truth_cov.shape == (6, 6) and np.all(p.truth_std > 0)
        # the complement's pose is close to the global truth (1 px = 10 m)
        assert np.linalg.norm(p.pose_true.center - frame.pose_true.center) < 5.0
    glob = real.real_problems([frame], 20, seed=1, truth="global")
    assert all(g.truth_cov is None and g.pose_true is frame.pose_true for g in glob)
    idx = [set(map(tuple, p.pixels)) for p in probs]
    assert all(not (a & b) for i, a in enumerate(idx) for b in idx[i + 1:])  # disjoint


def test_coverage_counts_per_axis():
    def run(err, std):
        return bh.Run("p", 0, True, False, np.zeros(3), np.asarray(err, float),
                      np.asarray(std, float), float(np.sum(np.asarray(err[:3]) ** 2)), 10, 0,
                      10, 1.0)
    runs = [run([0.5] * 6, [1.0] * 6), run([3.0, 0, 0, 0, 0, 0], [1.0] * 6)]
    c = bh.coverage(runs + [bh.Run("p", 0, False, False, None, None, None, np.nan, 0, 0, 10,
                                   np.nan)])
    assert c["problems"] == 3 and c["poses"] == 2
    assert c["cov_X"] == 0.5 and c["cov_Y"] == 1.0
    assert c["cov_ellipsoid"] == 0.5          # d^2 = 0.75 and 9 against 7.81
    assert np.isclose(c["success"], 2 / 3)


def test_coverage_carries_wilson_intervals_and_the_table_prints_them():
    runs = [bh.Run("p", 0, True, False, np.zeros(3), np.zeros(6), np.ones(6), 0.0, 10, 0, 10,
                   1.0) for _ in range(44)]
    c = bh.coverage(runs)
    lo, hi = c["ci_X"]
    assert c["cov_X"] == 1.0 and np.isclose(hi, 1.0) and 0.91 < lo < 0.93   # 44 of 44: 92-100 %
    assert "100 (92-100)" in bh.coverage_table({"all": c})
