"""5 good correspondences among 25 (the peer grid's edge case), with and without a navigation prior."""

from __future__ import annotations

import numpy as np

from aerial_ldp.camera import Pose, heading_pitch_roll
from aerial_ldp.ld import PosePrior, locate
from data_synth.ldp import make_ldp
from pipelines.bench_calibration import wilson
from pipelines.bench_honest.common import AXES, Q999_3, Problem, coverage, pct, run_locate
from pipelines.bench_ld import VIEWS, problem_rng, run_edge, summarise


def edge_part(trials: int, seed: int) -> tuple[list[dict], dict]:
    """5 good among 25: the bench_ld edge rows plus the 99.9 % ellipsoid test.

    Per (view, solver): the wrong poses (>= 10 m) and those of them whose
    truth is outside their own 99.9 % centre ellipsoid; and over all poses,
    how many have the truth outside it (0.1 % expected of a calibrated
    covariance), with the Wilson 95 % interval of that rate.
    """
    recs = run_edge(trials, solvers=["aerial_ldp", "pycolmap", "poselib"], seed=seed)
    rows = summarise(recs)
    counts: dict[tuple, list[int]] = {}
    for r in recs:
        if r.solver == "oracle" or not np.isfinite(r.center_err_m):
            continue
        w = counts.setdefault((r.view, r.solver), [0, 0, 0, 0])
        outside = not (np.isfinite(r.d2_center) and r.d2_center <= Q999_3)
        wrong = r.center_err_m >= 10
        w[0] += wrong
        w[1] += wrong and outside
        w[2] += 1
        w[3] += outside
    return rows, {f"{v} {s}": {"wrong": w[0], "truth_outside_999": w[1], "poses": w[2],
                               "outside_999_all": w[3], "outside_999_ci": wilson(w[3], w[2])}
                  for (v, s), w in counts.items()}


PRIOR_SIGMA_M, PRIOR_SIGMA_DEG = 5.0, 2.0  # GNSS-grade: the 5 m and 2 deg


def gnss_prior(pose: Pose, rng: np.random.Generator, sigma_m: float = PRIOR_SIGMA_M,
               sigma_deg: float = PRIOR_SIGMA_DEG):
    """A navigation prior drawn around the truth: centre +- sigma_m, attitude +- sigma_deg."""
    s_a = np.radians(sigma_deg)
    return PosePrior(center=pose.center + rng.normal(0, sigma_m, 3), center_sigma=np.full(3, sigma_m),
                     hpr=heading_pitch_roll(pose) + rng.normal(0, s_a, 3), hpr_sigma=np.full(3, s_a))


def edge_problems(trials: int, seed: int) -> list[tuple[Problem, object]]:
    """pipelines.bench_ld.run_edge's 5-of-25 problems, each with a GNSS-grade prior."""
    out = []
    for view in VIEWS:
        for trial in range(trials):
            p = make_ldp(25, view=view, n_inliers=5,
                         rng=np.random.default_rng([seed, 99, VIEWS.index(view), trial]))
            prob = Problem(f"5 of 25 {view}", p.points_world, p.pixels, None, p.camera,
                           p.pose_true, p.is_inlier, 1.0)
            out.append((prob, gnss_prior(p.pose_true, np.random.default_rng([seed, 98, trial]))))
    return out


def prior_part(trials: int, grid_trials: int, seed: int) -> tuple[dict, list[dict]]:
    """(e): 5-of-25 with the prior; and how far the prior moves well-determined poses."""
    groups = {}
    for view in VIEWS:
        pairs = [pp for pp in edge_problems(trials, seed) if pp[0].name.endswith(view)]
        groups[f"5 of 25 {view}, no prior"] = coverage(
            [run_locate(p, t, max_trials=10000) for t, (p, _) in enumerate(pairs)])
        runs = [run_locate(p, t, prior=q, max_trials=10000) for t, (p, q) in enumerate(pairs)]
        c = coverage(runs)
        c["wrong_outside_999"] = sum(r.ok and np.linalg.norm(r.error[:3]) >= 10
                                     and not r.d2_center <= Q999_3 for r in runs)
        groups[f"5 of 25 {view}, prior 5 m / 2 deg"] = c
    moves = []
    for view in VIEWS:
        for n in (25, 100, 1000):
            for ratio in (0.2, 0.5):
                m, ratio_sp, used = [], [], 0
                for trial in range(grid_trials):
                    p = make_ldp(n, ratio, view=view, rng=problem_rng(seed, view, n, ratio, trial))
                    a = locate(p.points_world, p.pixels, p.camera, rng=trial)
                    b = locate(p.points_world, p.pixels, p.camera, rng=trial,
                               prior=gnss_prior(p.pose_true, np.random.default_rng([seed, 97, trial])))
                    if a.ok and b.ok:
                        s = np.array([a.std[k] for k in AXES[:3]])
                        m.append(np.abs(b.center - a.center) / s)
                        used += bool(b.prior_used)
                        ratio_sp.append(s / PRIOR_SIGMA_M)
                m = np.array(m)
                moves.append({"cell": f"{view} N={n} out={ratio}", "problems": len(m),
                              "prior_used": used,
                              "median_std_over_prior": float(np.median(ratio_sp)) if len(m) else np.nan,
                              "median_move_over_std": float(np.median(m)) if len(m) else np.nan,
                              "max_move_over_std": float(m.max()) if len(m) else np.nan})
    return groups, moves


def moves_table(rows: list[dict]) -> str:
    head = ("| cell | problems | prior used | median std / prior sigma "
            "| median move / std (X, Y, Z) | largest move / std |\n"
            "|---|---:|---:|---:|---:|---:|\n")
    return head + "\n".join(f"| {r['cell']} | {r['problems']} | {r['prior_used']} "
                            f"| {r['median_std_over_prior']:.3f} "
                            f"| {r['median_move_over_std']:.3f} "
                            f"| {r['max_move_over_std']:.3f} |" for r in rows) + "\n"


def edge_rows_table(rows: list[dict], outside: dict) -> str:
    head = ("| view | solver | problems | success (< 10 m) | silent wrong | no pose "
            "| wrong with the truth outside its 99.9 % ellipsoid "
            "| all poses with the truth outside it (95 % interval) |\n"
            "|---|---|---:|---:|---:|---:|---:|---:|\n")
    body = []
    for r in sorted(rows, key=lambda r: (r["view"], r["solver"])):
        if r["solver"] == "oracle":
            continue
        o = outside.get(f"{r['view']} {r['solver']}")
        if o is None:
            o = {"wrong": 0, "truth_outside_999": 0, "poses": 0, "outside_999_all": 0,
                 "outside_999_ci": (np.nan, np.nan)}
        lo, hi = o["outside_999_ci"]
        body.append(f"| {r['view']} | {r['solver']} | {r['trials']} | {pct(r['success'])} "
                    f"| {pct(r['silent_wrong'])} | {pct(r['no_pose'])} "
                    f"| {o['truth_outside_999']} of {o['wrong']} "
                    f"| {o['outside_999_all']} of {o['poses']} ({100 * lo:.1f}-{100 * hi:.1f} %) |")
    return head + "\n".join(body) + "\n"
