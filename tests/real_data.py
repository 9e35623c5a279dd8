"""Where the real data sets are: ``../shared/real`` beside the repository root.

Worktrees live at ``/work/wt-*`` and the main checkout at ``/work/main``, so
the path is resolved from this file up to the repository root, then
``../shared/real``, falling back to ``/work/shared/real``. Tests read the data
in place (never copied into the repository).
"""

from __future__ import annotations

from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def real_dir() -> Path:
    """The directory of the real data sets (each with its SOURCE.md)."""
    beside = REPO.parent / "shared" / "real"
    return beside if beside.is_dir() else Path("/work/shared/real")
