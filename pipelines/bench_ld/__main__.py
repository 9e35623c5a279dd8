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
import sys
import time
from dataclasses import asdict
from pathlib import Path

from aerial_ldp.compare import DEFAULT_THRESHOLD_PX
from pipelines.bench_ld.docs import ROOT, code_version, machine_line, write_docs_block
from pipelines.bench_ld.grid import (ERROR_PREFIX, OUTLIER_RATIOS, PEER_NAMES, SIZES, VIEW_VIEW,
                                     VIEWS, available_solvers, run_edge, run_grid)
from pipelines.bench_ld.summary import check_targets, summarise
from pipelines.bench_ld.tables import edge_table, grid_table, plot, targets_table


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m pipelines.bench_ld",
                                 description=__doc__.split("\n\n")[0])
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
