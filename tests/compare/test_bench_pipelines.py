"""The benchmark pipelines' bookkeeping, on a tiny run (peers only)."""

import numpy as np

from pipelines.bench_calibration import coverage_rows, wilson
from pipelines.bench_ld import (
    Record,
    check_targets,
    grid_table,
    parse_solver,
    replace_block,
    run_grid,
    summarise,
)


def _rec(solver, trial, err, t=0.01, view="nadir"):
    return Record(view, 25, 0.5, trial, solver, np.isfinite(err), err, 0.001, t, 12, 12, 0, "")


def test_bench_ld_summarise_counts_success_wrong_and_no_pose():
    recs = [_rec("oracle", i, 1.0) for i in range(4)]
    recs += [_rec("aerial_ldp", 0, 1.0), _rec("aerial_ldp", 1, 1.1),
             _rec("aerial_ldp", 2, np.nan), _rec("aerial_ldp", 3, 2.0)]
    recs += [_rec("pycolmap", 0, 1.0, 0.02), _rec("pycolmap", 1, 50.0, 0.02),
             _rec("pycolmap", 2, 1.0, 0.02), _rec("pycolmap", 3, 1.0, 0.02)]
    rows = {r["solver"]: r for r in summarise(recs)}
    me, peer = rows["aerial_ldp"], rows["pycolmap"]
    assert me["success"] == 0.75 and me["silent_wrong"] == 0.0 and me["no_pose"] == 0.25
    assert peer["success"] == 0.75 and peer["silent_wrong"] == 0.25
    assert me["median_center_m"] == 1.1 and me["ratio_to_oracle"] == 1.1
    assert me["paired_ratio_to_oracle"] == 1.1
    assert me["time_vs_pycolmap"] == 0.5
    (t,) = check_targets(list(rows.values()))
    assert t["success_ok"] and t["silent_wrong_ok"] and t["time_ok"] and not t["accuracy_ok"]


def test_bench_ld_run_grid_same_problems_for_every_solver():
    recs = run_grid(2, solvers=["poselib", "opencv_ap3p"], views=("oblique",), sizes=(25,),
                    ratios=(0.2,), progress=False)
    assert len(recs) == 2 * 3
    by = {}
    for r in recs:
        by.setdefault(r.trial, set()).add(r.n_inliers_true)
    assert all(len(v) == 1 for v in by.values())  # one problem per trial
    rows = summarise(recs)
    assert {r["solver"] for r in rows} == {"oracle", "poselib", "opencv_ap3p"}
    assert all(r["success"] == 1.0 for r in rows)
    assert "| 25 | 0.2 | poselib |" in grid_table(rows, "oblique")


def test_bench_ld_replace_block_only_between_markers():
    text = "a\n<!-- x:begin -->\nold\n<!-- x:end -->\nb\n"
    assert replace_block(text, "x", "new") == "a\n<!-- x:begin -->\nnew\n<!-- x:end -->\nb\n"


def test_bench_calibration_coverage_and_wilson():
    recs = []
    for i in range(20):
        r = _rec("pycolmap", i, 1.0)
        r.d2_center, r.d2_attitude = (1.0, 1.0) if i < 19 else (30.0, 1.0)
        recs.append(r)
    (row,) = coverage_rows(recs)
    assert row["center_coverage"] == 0.95 and row["attitude_coverage"] == 1.0
    lo, hi = wilson(19, 20)
    assert lo < 0.95 < hi and 0 < lo and hi <= 1


def test_bench_ld_parse_solver_variants():
    assert parse_solver("pycolmap") == ("pycolmap", {})
    assert parse_solver("aerial_ldp[ellipse_confidence=0.999,max_trials=50,scoring=count]") == (
        "aerial_ldp", {"ellipse_confidence": 0.999, "max_trials": 50, "scoring": "count"})
