"""Where the real data of ``../shared/real/`` is, read in place (never copied into the repo).

The real pairs' licences (see each ``SOURCE.md``) keep them out of the
repository: tests read them from ``../shared/real`` beside the repository root
(worktrees live beside it too), falling back on ``/work/shared/real``.
"""

from __future__ import annotations

from pathlib import Path

_BESIDE_REPO = Path(__file__).resolve().parents[1].parent / "shared" / "real"
REAL_ROOT = _BESIDE_REPO if _BESIDE_REPO.is_dir() else Path("/work/shared/real")
