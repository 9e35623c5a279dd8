"""The RANSAC/LD benchmark grid: aerial_ldp against pycolmap, PoseLib and OpenCV.

Every solver runs on the same synthetic LDPs (data_synth.ldp) in this one
process, with the same pixel threshold, confidence and iteration cap:

* the Sec. IV.E camera (f = 2000 px, 2000 x 2000) at 4,000 ft over terrain of
  +-30 m relief, looking straight down and 30 deg oblique;
* N in {25, 100, 1000} correspondences, outlier ratio in {0.2, 0.5, 0.8},
  1 px noise on the good ones, gross errors uniform in the image and
  >= 10 px from the truth;
* ``--trials`` problems per cell (default 30).

Per cell and solver: success (a pose whose centre is < 10 m from the truth),
wrong (a pose returned that is >= 10 m off; aerial_ldp's ``ok=False`` counts
as no pose), silent wrong (a wrong pose whose own 99.9 % centre ellipsoid
does not hold the truth: a solver without a covariance has every wrong pose
silent), median centre and rotation error over the successes, the
ratio of the median centre error to the oracle's on the same trials, and the
median time and its ratio to pycolmap's. The edge case of 5 good
correspondences among 25 is run alongside.

Usage::

    python -m pipelines.bench_ld                     # full grid, print tables
    python -m pipelines.bench_ld --trials 5          # quick look
    python -m pipelines.bench_ld --write-docs        # also update docs/benchmarks.md
                                                     # and docs/img/bench_ld_*.png

References
----------
Fischler & Bolles (1981), Sec. IV.A (RANSAC/LD), IV.D (synthetic LDPs),
IV.E (the aerial camera).
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from aerial_ldp.compare import (DEFAULT_THRESHOLD_PX, PEERS, PeerResult, estimate_pose, oracle,
                                 rotation_error_vector)
from data_synth.ldp import make_ldp

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs" / "benchmarks.md"

VIEWS = ("nadir", "oblique")
SIZES = (25, 100, 1000)
OUTLIER_RATIOS = (0.2, 0.5, 0.8)
SUCCESS_M = 10.0
# chi-square, 3 dof, 99.9 %: a wrong pose whose covariance holds the truth is not silent
Q999_3 = 16.266236196238129
PEER_NAMES = ("pycolmap", "poselib", "opencv_ap3p", "opencv_magsac")
VIEW_VIEW = {"nadir": "nadir", "oblique": "oblique 30 deg"}
ERROR_PREFIX = "raised "


@dataclass
class Record:
    """One solver on one problem."""

    view: str
    n: int
    outlier_ratio: float
    trial: int
    solver: str
    ok: bool
    center_err_m: float  # nan without a pose
    rot_err_rad: float
    time_s: float
    n_inliers_true: int
    n_consensus: int
    false_inliers: int
    reason: str
    # squared Mahalanobis distances of the truth under the reported covariance
    d2_center: float = float("nan")
    d2_attitude: float = float("nan")
    case: str = "grid"  # or "edge" (5 good among 25)


def available_solvers() -> list[str]:
    """aerial_ldp first if ``locate`` imports, then the peers."""
    names = []
    try:
        from aerial_ldp.ld import locate  # noqa: F401

        names.append("aerial_ldp")
    except ImportError:
        pass
    return names + [n for n in PEER_NAMES if n in PEERS]


def parse_solver(name: str) -> tuple[str, dict]:
    """``'aerial_ldp[ellipse_confidence=0.999]'`` -> ``('aerial_ldp', {...: 0.999})``.

    A bracketed suffix names a ``locate`` variant (LDOptions overrides); values
    are parsed as numbers where they can be.
    """
    if "[" not in name:
        return name, {}
    base, rest = name.split("[", 1)
    kwargs = {}
    for item in rest.rstrip("]").split(","):
        key, value = item.split("=", 1)
        try:
            kwargs[key.strip()] = int(value) if value.strip().isdigit() else float(value)
        except ValueError:
            kwargs[key.strip()] = value.strip()
    return base, kwargs


def _order(name: str) -> tuple[int, str]:
    base = parse_solver(name)[0]
    ranks = {n: i for i, n in enumerate(["aerial_ldp", *PEER_NAMES, "oracle"])}
    return ranks.get(base, 99), name


def problem_rng(seed: int, view: str, n: int, ratio: float, trial: int) -> np.random.Generator:
    """A generator per problem: a cell's trials do not depend on the grid's shape."""
    return np.random.default_rng([seed, VIEWS.index(view), n, int(round(ratio * 100)), trial])


def _mahalanobis(cov: np.ndarray | None, pose_est, pose_true) -> tuple[float, float]:
    if cov is None or pose_est is None or not np.all(np.isfinite(cov)):
        return float("nan"), float("nan")
    e_c = pose_true.center - pose_est.center
    e_r = rotation_error_vector(pose_est, pose_true)
    try:
        d2c = float(e_c @ np.linalg.solve(cov[:3, :3], e_c))
        d2r = float(e_r @ np.linalg.solve(cov[3:, 3:], e_r))
    except np.linalg.LinAlgError:
        return float("nan"), float("nan")
    return d2c, d2r


def run_problem(problem, solvers, *, view, n, ratio, trial, threshold_px, confidence,
                max_iterations, locate_kwargs=None) -> list[Record]:
    """The oracle and every solver on one problem."""
    recs = []
    truth = problem.pose_true
    for name in ["oracle", *solvers]:
        if name == "oracle":
            res = oracle(problem.points_world, problem.pixels, problem.camera,
                         problem.is_inlier, truth, sigma_px=problem.sigma_px)
        else:
            base, kw = parse_solver(name)
            if base == "aerial_ldp":
                kw = {**(locate_kwargs or {}), **kw}
            t0 = time.perf_counter()
            try:
                res = estimate_pose(base, problem.points_world, problem.pixels, problem.camera,
                                    threshold_px=threshold_px, confidence=confidence,
                                    max_iterations=max_iterations, seed=trial, **kw)
            except Exception as exc:  # a crash is a result too: counted, not fatal
                res = PeerResult.failure(base, problem.n_points,
                                         f"{ERROR_PREFIX}{type(exc).__name__}: {exc}",
                                         time.perf_counter() - t0)
        has_pose = bool(res.ok) and res.pose is not None
        c_err = float(np.linalg.norm(res.pose.center - truth.center)) if has_pose else np.nan
        r_err = float(res.pose.rotation_angle_to(truth)) if has_pose else np.nan
        d2c, d2r = _mahalanobis(res.covariance, res.pose, truth) if has_pose else (np.nan,) * 2
        recs.append(Record(view, n, ratio, trial, name, has_pose, c_err, r_err, res.time_s,
                           problem.n_inliers, int(res.inliers.sum()),
                           int((res.inliers & ~problem.is_inlier).sum()), res.reason,
                           d2c, d2r))
    return recs


def run_grid(trials: int, *, solvers=None, views=VIEWS, sizes=SIZES, ratios=OUTLIER_RATIOS,
             threshold_px=DEFAULT_THRESHOLD_PX, confidence=0.99, max_iterations=10000,
             seed=2026, locate_kwargs=None, progress=True) -> list[Record]:
    solvers = available_solvers() if solvers is None else list(solvers)
    records: list[Record] = []
    for view in views:
        for n in sizes:
            for ratio in ratios:
                t0 = time.perf_counter()
                for trial in range(trials):
                    p = make_ldp(n, ratio, view=view, rng=problem_rng(seed, view, n, ratio, trial))
                    records += run_problem(p, solvers, view=view, n=n, ratio=ratio, trial=trial,
                                           threshold_px=threshold_px, confidence=confidence,
                                           max_iterations=max_iterations,
                                           locate_kwargs=locate_kwargs)
                if progress:
                    print(f"  cell {view:8s} N={n:5d} outliers={ratio:.1f}: "
                          f"{time.perf_counter() - t0:6.1f} s", file=sys.stderr, flush=True)
    return records


def run_edge(trials: int, *, solvers=None, views=VIEWS, threshold_px=DEFAULT_THRESHOLD_PX,
             confidence=0.99, max_iterations=10000, seed=2026,
             locate_kwargs=None) -> list[Record]:
    """5 good correspondences among 25: too few for a trustworthy resection."""
    solvers = available_solvers() if solvers is None else list(solvers)
    records: list[Record] = []
    for view in views:
        for trial in range(trials):
            rng = np.random.default_rng([seed, 99, VIEWS.index(view), trial])
            p = make_ldp(25, view=view, n_inliers=5, rng=rng)
            recs = run_problem(p, solvers, view=view, n=25, ratio=0.8, trial=trial,
                               threshold_px=threshold_px, confidence=confidence,
                               max_iterations=max_iterations, locate_kwargs=locate_kwargs)
            for r in recs:
                r.case = "edge"
            records += recs
    return records


# ----------------------------------------------------------------------------- summary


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


# ----------------------------------------------------------------------------- output


def _pct(x: float) -> str:
    return "-" if not np.isfinite(x) else f"{100 * x:.0f}%"


def _num(x: float, fmt: str = ".2f") -> str:
    return "-" if not np.isfinite(x) else format(x, fmt)


def _no_pose(row: dict) -> str:
    if row.get("raised", 0.0) > 0:
        return f"{_pct(row['no_pose'])} ({_pct(row['raised'])} raised)"
    return _pct(row["no_pose"])


def grid_table(rows: list[dict], view: str) -> str:
    head = ("| N | outliers | solver | success | wrong (silent) | no pose | median centre err (m) "
            "| / oracle | median rot err (mrad) | median time (ms) | time / pycolmap |\n"
            "|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|\n")
    body = []
    for row in sorted((r for r in rows if r["view"] == view),
                      key=lambda r: (r["n"], r["outlier_ratio"], _order(r["solver"]))):
        name = f"**{row['solver']}**" if row["solver"] == "aerial_ldp" else row["solver"]
        body.append(
            f"| {row['n']} | {row['outlier_ratio']:.1f} | {name} | {_pct(row['success'])} "
            f"| {_pct(row['wrong'])} ({_pct(row['silent_wrong'])}) | {_no_pose(row)} "
            f"| {_num(row['median_center_m'])} | {_num(row['ratio_to_oracle'], '.3f')} "
            f"| {_num(row['median_rot_mrad'], '.3f')} | {_num(row['median_time_ms'], '.1f')} "
            f"| {_num(row['time_vs_pycolmap'])} |")
    return head + "\n".join(body) + "\n"


def targets_table(targets: list[dict]) -> str:
    head = ("| view | N | outliers | success >= best peer | silent wrong = 0 "
            "| median centre err <= 1.05 x oracle's (median of per-trial ratios) "
            "| time <= pycolmap |\n"
            "|---|---:|---:|---|---|---|---|\n")
    mark = {True: "yes", False: "**no**"}
    body = [
        f"| {VIEW_VIEW[t['view']]} | {t['n']} | {t['outlier_ratio']:.1f} "
        f"| {mark[t['success_ok']]} ({_pct(t['success'])} vs {_pct(t['best_peer_success'])}) "
        f"| {mark[t['silent_wrong_ok']]} ({_pct(t['silent_wrong'])}) "
        f"| {mark[t['accuracy_ok']]} ({_num(t['ratio_to_oracle'], '.3f')}; paired "
        f"{_num(t['paired_ratio_to_oracle'], '.3f')}) "
        f"| {mark[t['time_ok']]} ({_num(t['time_vs_pycolmap'])}) |"
        for t in sorted(targets, key=lambda t: (t["view"], t["n"], t["outlier_ratio"]))]
    return head + "\n".join(body) + "\n"


def edge_table(rows: list[dict]) -> str:
    head = ("| view | solver | trials | no pose (declined) | success | wrong (silent) "
            "| median centre err of successes (m) |\n|---|---|---:|---:|---:|---:|---:|\n")
    body = [
        f"| {VIEW_VIEW[r['view']]} | {r['solver']} | {r['trials']} | {_no_pose(r)} "
        f"| {_pct(r['success'])} | {_pct(r['wrong'])} ({_pct(r['silent_wrong'])}) "
        f"| {_num(r['median_center_m'])} |"
        for r in sorted(rows, key=lambda r: (r["view"], _order(r["solver"])))]
    return head + "\n".join(body) + "\n"


def plot(rows: list[dict], path_prefix: Path) -> list[Path]:
    """Success (+ silent wrong, hatched), centre error / oracle and time / pycolmap per cell."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    solvers = sorted({r["solver"] for r in rows if r["solver"] != "oracle"}, key=_order)
    cells = sorted({(r["n"], r["outlier_ratio"]) for r in rows})
    labels = [f"{n}\n{int(100 * q)}%" for n, q in cells]
    metrics = [("success", "success (solid) and silent wrong (hatched)", None),
               ("ratio_to_oracle", "median centre error / oracle", 1.05),
               ("time_vs_pycolmap", "median time / pycolmap", 1.0)]
    fig, axes = plt.subplots(len(metrics), 2, figsize=(12, 9.5), sharex=True)
    x = np.arange(len(cells))
    width = 0.8 / max(len(solvers), 1)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for col, view in enumerate(VIEWS):
        for row_i, (key, title, target) in enumerate(metrics):
            ax = axes[row_i, col]
            for k, s in enumerate(solvers):
                by = {(r["n"], r["outlier_ratio"]): r for r in rows
                      if r["view"] == view and r["solver"] == s}
                y = np.array([by[c][key] if c in by else np.nan for c in cells])
                xs = x + (k - (len(solvers) - 1) / 2) * width
                ax.bar(xs, y, width, color=colors[k % len(colors)], label=s if col == 0 and
                       row_i == 0 else None)
                if key == "success":
                    wrong = np.array([by[c]["silent_wrong"] if c in by else np.nan
                                      for c in cells])
                    ax.bar(xs, wrong, width, bottom=y, color="none",
                           edgecolor=colors[k % len(colors)], hatch="////", lw=0)
            if target is not None:
                ax.axhline(target, color="k", lw=0.8, ls="--")
            if key != "success":
                ax.set_yscale("log")
            ax.set_title(f"{VIEW_VIEW[view]}: {title}", fontsize=10)
            ax.set_xticks(x, labels, fontsize=8)
    fig.legend(loc="upper center", ncol=len(solvers), fontsize=9, frameon=False)
    axes[-1, 0].set_xlabel("N / outlier ratio")
    axes[-1, 1].set_xlabel("N / outlier ratio")
    fig.tight_layout(rect=(0, 0, 1, 0.96))
    path = path_prefix.with_name(path_prefix.name + "_grid.png")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return [path]


def replace_block(text: str, tag: str, body: str) -> str:
    """Replace what lies between ``<!-- tag:begin -->`` and ``<!-- tag:end -->``."""
    begin, end = f"<!-- {tag}:begin -->", f"<!-- {tag}:end -->"
    i, j = text.find(begin), text.find(end)
    if i < 0 or j < i:
        raise RuntimeError(f"markers {begin} ... {end} not found in {DOCS}")
    return text[: i + len(begin)] + "\n" + body.rstrip() + "\n" + text[j:]


def write_docs_block(tag: str, body: str, path: Path = DOCS) -> None:
    """Update one generated block of docs/benchmarks.md (re-read just before writing)."""
    text = path.read_text()
    path.write_text(replace_block(text, tag, body))


def code_version() -> str:
    """The commit the code ran from ('+ local changes' when the checkout is dirty).

    A snapshot without .git (``git archive``) names its commit in the
    AERIAL_LDP_COMMIT environment variable.
    """
    import os
    import subprocess

    if os.environ.get("AERIAL_LDP_COMMIT"):
        return os.environ["AERIAL_LDP_COMMIT"]
    try:
        head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],
                              capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain",
                                "--untracked-files=no", "--", "aerial_ldp", "data_synth",
                                "pipelines"], capture_output=True, text=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return head + (" + local changes" if dirty else "")


def machine_line() -> str:
    import cv2
    import poselib
    import pycolmap

    # the commit goes into the JSON record only: docs carry the command, not the commit
    return (f"Python {platform.python_version()}, numpy "
            f"{np.__version__}, pycolmap {pycolmap.__version__}, PoseLib "
            f"{poselib.__version__}, OpenCV {cv2.__version__}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--trials", type=int, default=30, help="problems per cell (default 30)")
    ap.add_argument("--edge-trials", type=int, default=30,
                    help="problems per view for the 5-of-25 edge case (0: skip)")
    ap.add_argument("--solvers", nargs="*", default=None,
                    help="subset of: aerial_ldp " + " ".join(PEER_NAMES))
    ap.add_argument("--variant", action="append", default=[], metavar="KEY=VALUE[,...]",
                    help="also run aerial_ldp with these LDOptions overrides "
                         "(repeatable), e.g. ellipse_confidence=0.999")
    ap.add_argument("--views", nargs="*", default=list(VIEWS))
    ap.add_argument("--sizes", nargs="*", type=int, default=list(SIZES))
    ap.add_argument("--outliers", nargs="*", type=float, default=list(OUTLIER_RATIOS))
    ap.add_argument("--threshold-px", type=float, default=DEFAULT_THRESHOLD_PX)
    ap.add_argument("--confidence", type=float, default=0.99)
    ap.add_argument("--max-iterations", type=int, default=10000)
    ap.add_argument("--seed", type=int, default=2026)
    ap.add_argument("--json", type=Path, default=ROOT / "out" / "bench_ld.json")
    ap.add_argument("--write-docs", action="store_true",
                    help="update the generated blocks of docs/benchmarks.md and docs/img/")
    ap.add_argument("--docs-dir", type=Path, default=ROOT / "docs",
                    help="where benchmarks.md and img/ are (default: this checkout's docs/)")
    args = ap.parse_args(argv)

    solvers = available_solvers() if args.solvers is None else args.solvers
    solvers = solvers + [f"aerial_ldp[{v}]" for v in args.variant]
    print(f"solvers: {', '.join(solvers)}; {args.trials} trials per cell", file=sys.stderr)
    t0 = time.perf_counter()
    records = run_grid(args.trials, solvers=solvers, views=args.views, sizes=args.sizes,
                       ratios=args.outliers, threshold_px=args.threshold_px,
                       confidence=args.confidence, max_iterations=args.max_iterations,
                       seed=args.seed)
    edge = (run_edge(args.edge_trials, solvers=solvers, views=args.views,
                     threshold_px=args.threshold_px, confidence=args.confidence,
                     max_iterations=args.max_iterations, seed=args.seed)
            if args.edge_trials > 0 else [])
    wall = time.perf_counter() - t0
    rows, edge_rows = summarise(records), summarise(edge)
    targets = check_targets(rows)
    variant_targets = {s: check_targets(rows, s) for s in solvers if s.startswith("aerial_ldp[")}

    raised = [asdict(r) for r in records + edge if r.reason.startswith(ERROR_PREFIX)]
    for r in raised:
        print(f"  {r['solver']} raised on {r['view']} N={r['n']} outliers={r['outlier_ratio']} "
              f"trial={r['trial']}: {r['reason'][:200]}", file=sys.stderr)
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps({
        "args": {k: (str(v) if isinstance(v, Path) else v) for k, v in vars(args).items()},
        "wall_s": wall, "commit": code_version(), "machine": machine_line(), "rows": rows, "edge": edge_rows,
        "targets": targets, "edge_targets": check_targets(edge_rows), "records": [asdict(r) for r in records + edge]}, indent=1))

    command = "python -m pipelines.bench_ld" + "".join(
        f" {a}" for a in (argv if argv is not None else sys.argv[1:]))
    parts = [f"Command: `{command}` ({args.trials} trials per cell, threshold "
             f"{args.threshold_px:g} px, confidence {args.confidence:g}, at most "
             f"{args.max_iterations} iterations; {wall / 60:.1f} min wall). {machine_line()}.\n"]
    if targets:
        parts.append("Targets for aerial_ldp (its defaults), per cell:\n\n"
                     + targets_table(targets))
    for name, vt in variant_targets.items():
        parts.append(f"Targets for the variant `{name}`:\n\n" + targets_table(vt))
    for view in args.views:
        parts.append(f"**{VIEW_VIEW[view]}**\n\n" + grid_table(rows, view))
    if edge_rows:
        parts.append(f"Edge case, 5 good correspondences among 25 ({args.edge_trials} "
                     "problems per view):\n\n" + edge_table(edge_rows)
                     + "\nTargets for aerial_ldp on the edge case:\n\n"
                     + targets_table(check_targets(edge_rows)))
    report = "\n".join(parts)
    print(report)
    if args.write_docs:
        pngs = plot(rows, args.docs_dir / "img" / "bench_ld")
        figs = "\n".join(f"![{p.stem}](img/{p.name})" for p in pngs)
        write_docs_block("bench_ld", report + "\n" + figs + "\n",
                         args.docs_dir / "benchmarks.md")
        print(f"updated {args.docs_dir} and {', '.join(map(str, pngs))}", file=sys.stderr)
    print(f"wall {wall:.0f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
