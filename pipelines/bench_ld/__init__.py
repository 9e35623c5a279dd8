"""The RANSAC/LD benchmark grid (being split: see grid.py)."""

from pipelines.bench_ld.grid import *  # noqa: F401,F403
