"""The generated blocks of docs/benchmarks.md, and the version and machine lines of a run.

Shared by the benchmarks that write their tables into docs/benchmarks.md
(``bench_ld``, ``bench_calibration``, ``bench_honest``).
"""

from __future__ import annotations

import platform
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs" / "benchmarks.md"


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
