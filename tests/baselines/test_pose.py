"""The Sec. IV.C least-squares pruning heuristic for the LDP."""

from __future__ import annotations

import numpy as np
import pytest

from aerial_ldp.baselines.pose import dlt_pose, lsq_prune_pose
from aerial_ldp.camera import Camera
from data_synth.ldp import make_ldp

CAM = Camera.aerial_default()


def test_lsq_prune_pose_clean_data_puts_the_first_deletion_back():
    p = make_ldp(20, 0.0, rng=0, view="oblique")
    r = lsq_prune_pose(p.points_world, p.pixels, CAM, pose0=p.pose_true)
    assert r.ok and r.kept.all() and r.deleted == []
    assert len(r.steps) == 1 and r.steps[0][1] <= 3.0
    assert np.linalg.norm(r.pose.center - p.pose_true.center) < 10


def test_lsq_prune_pose_deletes_far_gross_errors_one_by_one():
    p = make_ldp(20, n_inliers=15, rng=1)
    r = lsq_prune_pose(p.points_world, p.pixels, CAM, pose0=p.pose_true)
    assert r.ok
    assert sorted(r.deleted) == sorted(np.flatnonzero(~p.is_inlier).tolist())
    assert all(err > 3.0 for _, err in r.steps[:-1]) and r.steps[-1][1] <= 3.0


def test_lsq_prune_pose_is_fooled_by_moderate_gross_errors():
    from pipelines.paper_sec4 import sec4c_problem

    p, uv, inlier, prior = sec4c_problem(15)
    r = lsq_prune_pose(p.points_world, uv, CAM, pose0=prior)
    assert r.ok and np.any(r.kept & ~inlier)             # the paper's failure


def test_lsq_prune_pose_dlt_start_on_clean_data():
    p = make_ldp(30, 0.0, rng=2, view="oblique", relief_m=100.0)
    assert dlt_pose(p.pixels, p.points_world, CAM) is not None
    r = lsq_prune_pose(p.points_world, p.pixels, CAM)
    assert r.ok and np.linalg.norm(r.pose.center - p.pose_true.center) < 10


def test_lsq_prune_pose_bad_input():
    p = make_ldp(10, 0.0, rng=3)
    with pytest.raises(ValueError, match="`pixels`"):
        lsq_prune_pose(p.points_world, p.pixels[:-1], CAM)
    with pytest.raises(ValueError, match="`sigma`"):
        lsq_prune_pose(p.points_world, p.pixels, CAM, sigma=0)
    r = lsq_prune_pose(p.points_world[:4], p.pixels[:4], CAM)
    assert not r.ok and r.reason
