"""The batch manifest (``manifest.json``): every frame with its status, reason and outputs.

The manifest is a summary for the user and for ``aerial-ldp report``; a
rerun trusts the result JSONs, not the manifest. So while a batch runs it is
rewritten at most every :attr:`Manifest.every_s` seconds (a rewrite costs
the whole file: after every frame that is quadratic in the batch's size),
and always at the start, at the end and when the batch stops (Ctrl-C, an
error): after a kill it may lag the result JSONs by that much.
"""

from __future__ import annotations

import time
from pathlib import Path

from aerial_ldp.georef.directory import ResultEntry
from aerial_ldp.georef.inputs import MANIFEST, MANIFEST_SCHEMA, frame_name
from aerial_ldp.io.atomic import json_list_item, write_json_with_list
from aerial_ldp.io.result_json import FrameRecord

__all__ = ["STATUSES", "Manifest", "manifest_entry"]

STATUSES = ("done", "done_with_warnings", "failed", "pending")


def _status(result: ResultEntry) -> str:
    if not result.ok:
        return "failed"
    return "done_with_warnings" if result.warnings else "done"


def manifest_entry(path, result: ResultEntry | FrameRecord | None, skipped: bool = False) -> dict:
    """The manifest's entry of the frame at ``path``: pending without a result."""
    if result is None:
        return {"frame": frame_name(path), "image": str(path), "status": "pending",
                "reason": "", "outputs": {}}
    if isinstance(result, FrameRecord):
        result = ResultEntry.of(result)
    return {"frame": result.frame, "image": str(path), "status": _status(result),
            "reason": result.reason, "warnings": list(result.warnings),
            "outputs": result.outputs, "skipped": skipped, "weak": result.weak}


class Manifest:
    """The manifest of a run in ``out``: its entries, written now or throttled.

    Each entry is encoded once (:meth:`set`); a write joins the texts. The
    throttle also keeps the writes under 2 % of the time: the interval is at
    least 50 times the last write's duration (a manifest of 10,000 frames is
    megabytes).

    Parameters
    ----------
    out : Path
        The output directory.
    extra : dict
        Batch-wide keys (CRS, local frame, landmarks, camera, DEM, batch outputs).
    every_s : float
        :meth:`write_soon` rewrites the file at most this often.
    """

    def __init__(self, out: Path, extra: dict, every_s: float = 1.0) -> None:
        self.out, self.extra, self.every_s = Path(out), extra, every_s
        self._status: dict[str, str] = {}
        self._text: dict[str, str] = {}
        self._written = float("-inf")
        self._took = 0.0

    def set(self, name: str, entry: dict) -> None:
        """Put the frame's :func:`manifest_entry` (written at the next write)."""
        self._status[name] = entry["status"]
        self._text[name] = json_list_item(entry)

    def status(self, name: str) -> str:
        return self._status[name]

    def write(self) -> Path:
        """Write the manifest now (atomically); returns its path."""
        start = time.monotonic()
        names = sorted(self._text)
        counts = {s: 0 for s in STATUSES}
        for name in names:
            counts[self._status[name]] += 1
        path = write_json_with_list(self.out / MANIFEST,
                                    {"schema": MANIFEST_SCHEMA, **self.extra, "counts": counts},
                                    "frames", (self._text[n] for n in names))
        self._written = time.monotonic()
        self._took = self._written - start
        return path

    def write_soon(self) -> None:
        """Write the manifest if the last write is old enough (:class:`Manifest`)."""
        if time.monotonic() - self._written >= max(self.every_s, 50.0 * self._took):
            self.write()
