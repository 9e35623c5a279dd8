"""The benchmark grid's summary: one row per cell and solver, and the issue's targets per cell."""

from __future__ import annotations

import numpy as np

from pipelines.bench_ld.grid import ERROR_PREFIX, PEER_NAMES, Q999_3, SUCCESS_M, Record


def _median(x) -> float:
    x = np.asarray(x, dtype=float)
    return float(np.median(x)) if x.size else float("nan")


def summarise(records: list[Record]) -> list[dict]:
    """One row per (view, N, outlier ratio, solver)."""
    by_cell: dict[tuple, dict[str, list[Record]]] = {}
    for r in records:
        by_cell.setdefault((r.view, r.n, r.outlier_ratio), {}).setdefault(r.solver, []).append(r)
    rows = []
    for (view, n, ratio), solvers in by_cell.items():
        oracle_err = {r.trial: r.center_err_m for r in solvers.get("oracle", [])}
        colmap_time = _median([r.time_s for r in solvers.get("pycolmap", [])])
        for name, recs in solvers.items():
            err = np.array([r.center_err_m for r in recs])
            good = np.isfinite(err) & (err < SUCCESS_M)
            wrong = np.isfinite(err) & (err >= SUCCESS_M)
            covered = np.array([np.isfinite(r.d2_center) and r.d2_center <= Q999_3 for r in recs],
                               dtype=bool)
            succ_trials = [r.trial for r, g in zip(recs, good) if g]
            med_c = _median(err[good])
            med_o = _median([oracle_err[t] for t in succ_trials if t in oracle_err])
            paired = _median([e / oracle_err[t] for t, e in zip(succ_trials, err[good])
                              if oracle_err.get(t, 0) > 0])
            med_t = _median([r.time_s for r in recs])
            rows.append({
                "view": view, "n": n, "outlier_ratio": ratio, "solver": name,
                "trials": len(recs),
                "success": float(good.mean()),
                "wrong": float(wrong.mean()),
                "silent_wrong": float((wrong & ~covered).mean()),
                "no_pose": float((~np.isfinite(err)).mean()),
                "median_center_m": med_c,
                "median_rot_mrad": 1e3 * _median([r.rot_err_rad for r, g in zip(recs, good) if g]),
                "ratio_to_oracle": med_c / med_o if med_o > 0 else float("nan"),
                "paired_ratio_to_oracle": paired,
                "median_time_ms": 1e3 * med_t,
                "time_vs_pycolmap": med_t / colmap_time if colmap_time > 0 else float("nan"),
                "false_inliers": float(np.mean([r.false_inliers for r in recs])),
                "raised": float(np.mean([r.reason.startswith(ERROR_PREFIX) for r in recs])),
            })
    return rows


def check_targets(rows: list[dict], solver: str = "aerial_ldp") -> list[dict]:
    """The issue's four targets, per cell, for ``solver``."""
    cells: dict[tuple, dict[str, dict]] = {}
    for row in rows:
        cells.setdefault((row["view"], row["n"], row["outlier_ratio"]), {})[row["solver"]] = row
    out = []
    for key, by in cells.items():
        if solver not in by:
            continue
        me = by[solver]
        peers = [by[p] for p in PEER_NAMES if p in by]
        best_peer = max((p["success"] for p in peers), default=float("nan"))
        colmap = by.get("pycolmap")
        out.append({
            "view": key[0], "n": key[1], "outlier_ratio": key[2],
            "success": me["success"], "best_peer_success": best_peer,
            "success_ok": me["success"] >= best_peer,
            "silent_wrong": me["silent_wrong"], "silent_wrong_ok": me["silent_wrong"] == 0.0,
            "ratio_to_oracle": me["ratio_to_oracle"],
            "paired_ratio_to_oracle": me["paired_ratio_to_oracle"],
            "accuracy_ok": bool(me["ratio_to_oracle"] <= 1.05),
            "time_vs_pycolmap": me["time_vs_pycolmap"],
            "time_ok": bool(colmap is not None and me["time_vs_pycolmap"] <= 1.0),
        })
    return out
