"""The RANSAC/LD benchmark grid: aerial_ldp against pycolmap, PoseLib and OpenCV.

``python -m pipelines.bench_ld`` runs it (``__main__``: the command line and
the report); ``grid`` holds the problems and the runs, ``summary`` the rows
and the targets, ``tables`` the markdown tables and the figure, ``docs`` the
generated blocks of docs/benchmarks.md and the machine line (also used by
``bench_calibration`` and ``bench_honest``).
"""

from pipelines.bench_ld.docs import ROOT, code_version, machine_line, replace_block, write_docs_block
from pipelines.bench_ld.grid import (OUTLIER_RATIOS, PEER_NAMES, SIZES, VIEWS, Record,
                                     available_solvers, parse_solver, problem_rng, run_edge,
                                     run_grid, run_problem)
from pipelines.bench_ld.summary import check_targets, summarise
from pipelines.bench_ld.tables import edge_table, grid_table, plot, targets_table

__all__ = ["ROOT", "code_version", "machine_line", "replace_block", "write_docs_block",
           "OUTLIER_RATIOS", "PEER_NAMES", "SIZES", "VIEWS", "Record", "available_solvers",
           "parse_solver", "problem_rng", "run_edge", "run_grid", "run_problem", "check_targets",
           "summarise", "edge_table", "grid_table", "plot", "targets_table"]
