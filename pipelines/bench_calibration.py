"""Uncertainty calibration: does the reported covariance cover the truth 95 % of the time?

On the problems of the benchmark grid (pipelines.bench_ld: nadir and 30 deg
oblique, N in {25, 100, 1000}, outliers {0.2, 0.5, 0.8}; ``--trials-per-cell``
each, 12 by default -> 216 trials), for every trial where a solver returns a
pose with a covariance, the squared Mahalanobis distance of the true centre
under the reported 3 x 3 centre covariance, and of the true attitude (the
rotation vector ``theta`` with ``R_true = Exp(theta) R_est``) under the
attitude block, are compared with the 95 % quantile of chi-square with 3 dof.
Coverage should be 93-97 %. pycolmap's covariance (converted to the same
ordering, aerial_ldp.compare.pycolmap_adapter) is measured on the same trials,
and the oracle's (maximum likelihood on the true inliers, a-priori 1 px) as a
check of the procedure.

Usage::

    python -m pipelines.bench_calibration                  # print the table
    python -m pipelines.bench_calibration --write-docs     # and update docs/benchmarks.md

References
----------
Fischler & Bolles (1981), Sec. IV.A step (5) and IV.E (standard deviations of
the camera parameters).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np
from scipy.stats import chi2

from aerial_ldp.compare import DEFAULT_THRESHOLD_PX
from pipelines.bench_ld import (
    OUTLIER_RATIOS,
    ROOT,
    SIZES,
    VIEWS,
    Record,
    machine_line,
    problem_rng,
    run_problem,
    write_docs_block,
)
from data_synth.ldp import make_ldp

Q95 = float(chi2.ppf(0.95, 3))


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95 % Wilson score interval of a binomial proportion k / n."""
    if n == 0:
        return float("nan"), float("nan")
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return c - h, c + h


def run(trials_per_cell: int, *, solvers, seed: int, threshold_px: float, confidence: float,
        max_iterations: int, sigma_given: bool) -> list[Record]:
    """All grid cells, ``trials_per_cell`` problems each, trials offset from the grid's."""
    records: list[Record] = []
    for view in VIEWS:
        for n in SIZES:
            for ratio in OUTLIER_RATIOS:
                for trial in range(trials_per_cell):
                    # trial numbers from 1000 up: other problems than bench_ld's own
                    p = make_ldp(n, ratio, view=view,
                                 rng=problem_rng(seed, view, n, ratio, 1000 + trial))
                    recs = run_problem(p, solvers, view=view, n=n, ratio=ratio, trial=trial,
                                       threshold_px=threshold_px, confidence=confidence,
                                       max_iterations=max_iterations)
                    records += recs
                    if sigma_given and "aerial_ldp" in solvers:
                        # the same solve told the expected error (a-priori covariance)
                        extra = run_problem(p, ["aerial_ldp"], view=view, n=n, ratio=ratio,
                                            trial=trial, threshold_px=threshold_px,
                                            confidence=confidence,
                                            max_iterations=max_iterations,
                                            locate_kwargs={"sigma": p.sigma_px})[1:]
                        for r in extra:
                            r.solver = "aerial_ldp (sigma=1 px given)"
                        records += extra
        print(f"  {view} done", file=sys.stderr, flush=True)
    return records


def coverage_rows(records: list[Record]) -> list[dict]:
    rows = []
    names = list(dict.fromkeys(r.solver for r in records))
    for name in names:
        recs = [r for r in records if r.solver == name]
        with_cov = [r for r in recs if np.isfinite(r.d2_center) and np.isfinite(r.d2_attitude)]
        n = len(with_cov)
        kc = sum(r.d2_center <= Q95 for r in with_cov)
        ka = sum(r.d2_attitude <= Q95 for r in with_cov)
        rows.append({
            "solver": name, "trials": len(recs), "with_covariance": n,
            "center_coverage": kc / n if n else float("nan"),
            "center_ci": wilson(kc, n),
            "attitude_coverage": ka / n if n else float("nan"),
            "attitude_ci": wilson(ka, n),
            "median_d2_center": float(np.median([r.d2_center for r in with_cov])) if n else np.nan,
            "median_d2_attitude": float(np.median([r.d2_attitude for r in with_cov])) if n else np.nan,
        })
    return rows


def common_trials(records: list[Record]) -> list[Record]:
    """The records of the problems on which every solver reported a covariance."""
    key = lambda r: (r.view, r.n, r.outlier_ratio, r.trial)  # noqa: E731
    names = set(r.solver for r in records)
    have: dict[tuple, set] = {}
    for r in records:
        if np.isfinite(r.d2_center) and np.isfinite(r.d2_attitude):
            have.setdefault(key(r), set()).add(r.solver)
    keep = {k for k, v in have.items() if v == names}
    return [r for r in records if key(r) in keep]


def by_size_table(records: list[Record]) -> str:
    names = list(dict.fromkeys(r.solver for r in records))
    head = "| solver | " + " | ".join(f"N = {n}: centre / attitude" for n in SIZES) + " |\n"
    head += "|---|" + "---:|" * len(SIZES) + "\n"
    body = []
    for name in names:
        cells = []
        for n in SIZES:
            (row,) = coverage_rows([r for r in records if r.solver == name and r.n == n]) or [None]
            cells.append("-" if row is None or not row["with_covariance"] else
                         f"{100 * row['center_coverage']:.0f}% / "
                         f"{100 * row['attitude_coverage']:.0f}% ({row['with_covariance']})")
        body.append(f"| {name} | " + " | ".join(cells) + " |")
    return head + "\n".join(body) + "\n"


def table(rows: list[dict]) -> str:
    med = chi2.ppf(0.5, 3)
    head = ("| solver | trials | with covariance | centre coverage (95 % CI) "
            "| attitude coverage (95 % CI) | median d^2 centre | median d^2 attitude |\n"
            "|---|---:|---:|---:|---:|---:|---:|\n")
    body = []
    for r in rows:
        if not r["with_covariance"]:
            body.append(f"| {r['solver']} | {r['trials']} | 0 | - | - | - | - |")
            continue
        body.append(
            f"| {r['solver']} | {r['trials']} | {r['with_covariance']} "
            f"| {100 * r['center_coverage']:.1f}% ({100 * r['center_ci'][0]:.1f}-"
            f"{100 * r['center_ci'][1]:.1f}) "
            f"| {100 * r['attitude_coverage']:.1f}% ({100 * r['attitude_ci'][0]:.1f}-"
            f"{100 * r['attitude_ci'][1]:.1f}) "
            f"| {r['median_d2_center']:.2f} | {r['median_d2_attitude']:.2f} |")
    return head + "\n".join(body) + f"\n\n(chi-square 3 dof: 95 % quantile {Q95:.2f}, " \
        f"median {med:.2f}.)\n"


def plot(records: list[Record], path: Path) -> Path:
    """Empirical CDF of d^2 against chi-square(3), centre and attitude."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    x = np.linspace(0, 20, 400)
    names = list(dict.fromkeys(r.solver for r in records))
    for ax, key, title in [(axes[0], "d2_center", "centre"), (axes[1], "d2_attitude", "attitude")]:
        ax.plot(x, chi2.cdf(x, 3), "k--", lw=1, label="chi-square, 3 dof")
        for name in names:
            d2 = np.sort([getattr(r, key) for r in records
                          if r.solver == name and np.isfinite(getattr(r, key))])
            if d2.size:
                ax.step(d2, np.arange(1, d2.size + 1) / d2.size, where="post", label=name)
        ax.axvline(Q95, color="grey", lw=0.8)
        ax.set_xlim(0, 20)
        ax.set_xlabel("squared Mahalanobis distance of the truth")
        ax.set_title(f"{title}: empirical CDF")
    axes[0].set_ylabel("fraction of trials")
    axes[1].legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> int:
    from pipelines.bench_ld import available_solvers

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--trials-per-cell", type=int, default=12,
                    help="problems per grid cell (18 cells; default 12 -> 216 trials)")
    ap.add_argument("--solvers", nargs="*", default=None)
    ap.add_argument("--threshold-px", type=float, default=DEFAULT_THRESHOLD_PX)
    ap.add_argument("--confidence", type=float, default=0.99)
    ap.add_argument("--max-iterations", type=int, default=10000)
    ap.add_argument("--seed", type=int, default=2026)
    ap.add_argument("--variant", action="append", default=[], metavar="KEY=VALUE[,...]",
                    help="also run aerial_ldp with these LDOptions overrides (repeatable)")
    ap.add_argument("--no-sigma-variant", action="store_true",
                    help="skip aerial_ldp told sigma = 1 px (a-priori covariance)")
    ap.add_argument("--json", type=Path, default=ROOT / "out" / "bench_calibration.json")
    ap.add_argument("--write-docs", action="store_true")
    ap.add_argument("--docs-dir", type=Path, default=ROOT / "docs",
                    help="where benchmarks.md and img/ are (default: this checkout's docs/)")
    args = ap.parse_args(argv)

    solvers = args.solvers
    if solvers is None:
        solvers = [s for s in available_solvers() if s in ("aerial_ldp", "pycolmap")]
    solvers = solvers + [f"aerial_ldp[{v}]" for v in args.variant]
    t0 = time.perf_counter()
    records = run(args.trials_per_cell, solvers=solvers, seed=args.seed,
                  threshold_px=args.threshold_px, confidence=args.confidence,
                  max_iterations=args.max_iterations, sigma_given=not args.no_sigma_variant)
    wall = time.perf_counter() - t0
    rows = coverage_rows(records)
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps({"wall_s": wall, "rows": rows,
                                     "records": [asdict(r) for r in records]}, indent=1))
    command = "python -m pipelines.bench_calibration" + "".join(
        f" {a}" for a in (argv if argv is not None else sys.argv[1:]))
    n_trials = args.trials_per_cell * len(VIEWS) * len(SIZES) * len(OUTLIER_RATIOS)
    common = common_trials(records)
    n_common = len({(r.view, r.n, r.outlier_ratio, r.trial) for r in common})
    report = (f"Command: `{command}` ({n_trials} trials over the 18 grid cells, "
              f"{wall / 60:.1f} min wall). {machine_line()}.\n\n"
              "All trials (a solver without a pose or covariance is left out of its "
              "own row):\n\n" + table(rows)
              + f"\nOn the {n_common} trials where every solver reported a covariance:\n\n"
              + table(coverage_rows(common))
              + "\nBy N, all trials (centre / attitude coverage, trials with a covariance):"
              "\n\n" + by_size_table(records))
    print(report)
    if args.write_docs:
        png = plot(records, args.docs_dir / "img" / "bench_calibration.png")
        write_docs_block("bench_calibration", report + f"\n![calibration](img/{png.name})\n",
                         args.docs_dir / "benchmarks.md")
        print(f"updated docs and {png}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
