"""A batch's output directory: one run at a time, its leftovers, the frames finished in it.

The directory is the batch's state. Its ``frames/*.json`` results say which
frames are finished and what produced them (their fingerprints), whichever
run wrote them; the batch exports are rebuilt from all of them. A run holds
the directory's lock (:func:`aerial_ldp.io.atomic.output_lock`) from before
it removes the leftovers of a killed run until its last write.
"""

from __future__ import annotations

import contextlib
import json
import logging
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

from aerial_ldp.errors import DataFileError
from aerial_ldp.georef.fingerprint import changes
from aerial_ldp.georef.inputs import FRAMES_DIR
from aerial_ldp.io.atomic import check_writable_dir, output_lock, remove_leftovers
from aerial_ldp.io.jsonfile import read_json
from aerial_ldp.io.result_json import SCHEMA, FrameRecord, failed_record, read_record

__all__ = ["claim", "read_results", "complete", "output_problems", "reuse",
           "check_same_local_frame", "ResultEntry", "RecordsOnDisk"]

log = logging.getLogger("aerial_ldp.georef")

# the directories this package writes into (its leftovers are looked for only there)
_OWN_DIRS = (".", FRAMES_DIR, "colmap")


def _own_dirs(out: Path) -> list[Path]:
    return [out / d for d in _OWN_DIRS]


@contextlib.contextmanager
def claim(out_dir) -> Iterator[Path]:
    """Create/check ``out_dir``, take its lock and remove a killed run's leftovers.

    On a clean exit the leftovers are looked for again: a frame retried after
    its worker died leaves the dead worker's temporary files.

    Raises
    ------
    DataFileError
        The directory is not writable.
    OutputLockedError
        Another run holds it (the message names the holder).
    """
    out = check_writable_dir(out_dir)
    with output_lock(out):
        gone = remove_leftovers(_own_dirs(out))
        if gone:
            log.info("removed %d temporary files of an interrupted run", len(gone))
        yield out
        remove_leftovers(_own_dirs(out))


@dataclass
class ResultEntry:
    """What a batch keeps of a frame's result while it runs (the record stays on disk).

    Status, reason, warnings, outputs, fingerprint and local frame: a few
    hundred bytes, where the record (every match) is tens of kB. The batch
    exports and :class:`RecordsOnDisk` read the records back from the
    result JSONs.
    """

    frame: str
    image: str
    status: str
    reason: str = ""
    warnings: list[str] = field(default_factory=list)
    outputs: dict = field(default_factory=dict)
    fingerprint: dict = field(default_factory=dict)
    local_frame: dict | None = None
    weak: bool = False
    output_bytes: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    @classmethod
    def read(cls, path) -> "ResultEntry":
        """The entry of the result JSON at ``path``, without building its record (the matches).

        Raises
        ------
        DataFileError
            Unreadable, or not a frame result.
        """
        d = read_json(path, None, "result `{path}` cannot be read: {error}")
        try:
            if d.get("schema") != SCHEMA:
                raise KeyError("schema")
            return cls(frame=d["frame"], image=d["image"], status=d["status"],
                       reason=d.get("reason", ""), warnings=list(d.get("warnings") or []),
                       outputs=dict(d.get("outputs") or {}),
                       fingerprint=d.get("fingerprint") or {}, local_frame=d.get("local_frame"),
                       weak=bool((d.get("stats") or {}).get("weak", False)),
                       output_bytes=dict(d.get("output_bytes") or {}))
        except (AttributeError, KeyError, TypeError):
            raise DataFileError(f"result `{path}` is not an aerial_ldp frame result") from None

    @classmethod
    def of(cls, record: FrameRecord) -> "ResultEntry":
        return cls(frame=record.frame, image=record.image, status=record.status,
                   reason=record.reason, warnings=list(record.warnings),
                   outputs=dict(record.outputs), fingerprint=record.fingerprint,
                   local_frame=record.local_frame, weak=bool(record.stats.get("weak", False)),
                   output_bytes=dict(record.output_bytes))


class RecordsOnDisk(Sequence):
    """The frames' records, read from their result JSONs on access (one at a time).

    Parameters
    ----------
    out : Path
        The batch's output directory.
    entries : list of ResultEntry
        The frames, in order; each is read from ``out / outputs["result"]``
        (a frame whose task failed after an earlier run finished it reads
        as its failure, not as the earlier result).
    """

    def __init__(self, out: Path, entries: list[ResultEntry]) -> None:
        self.out = Path(out)
        self._entries = list(entries)

    def __len__(self) -> int:
        return len(self._entries)

    def _read(self, entry: ResultEntry) -> FrameRecord:
        path = self.out / entry.outputs.get("result", f"{FRAMES_DIR}/{entry.frame}.json")
        record = read_record(path)
        if record.status != entry.status or record.fingerprint != entry.fingerprint:
            # a task that failed on the cluster left an older finished result in place
            record = failed_record(entry.frame, entry.image, entry.reason,
                                   outputs=dict(entry.outputs), fingerprint=entry.fingerprint)
        return record

    def __getitem__(self, index):
        if isinstance(index, slice):
            return [self._read(e) for e in self._entries[index]]
        return self._read(self._entries[index])


def read_results(out: Path) -> dict[str, ResultEntry]:
    """Every readable frame result in ``out/frames``, by frame name (entries, not records)."""
    found = {}
    for path in sorted((Path(out) / FRAMES_DIR).glob("*.json")):
        try:
            record = read_record(path)
        except DataFileError:
            continue  # not a result (or unreadable): redone if it is a frame of the run
        found[record.frame] = ResultEntry.of(record)
    return found


def complete(out: Path, record: FrameRecord | ResultEntry | None) -> bool:
    """A solved record whose every listed output exists, with the size it was written with."""
    return record is not None and record.ok and not output_problems(out, record)


def output_problems(out: Path, record: FrameRecord | ResultEntry) -> list[str]:
    """What is wrong with the outputs a result lists: missing, or not the size written.

    Writes are not fsynced by default (:func:`aerial_ldp.io.atomic.durable_writes`):
    after a crash of the machine a file can be there with fewer bytes (ext4
    and XFS leave a renamed, unsynced file empty), which the sizes catch.
    Results written before the sizes were recorded are checked for presence.
    """
    sizes = record.output_bytes
    problems = []
    for kind, rel in record.outputs.items():
        try:
            size = (Path(out) / rel).stat().st_size
        except OSError:
            problems.append(f"{kind} missing")
            continue
        if kind in sizes and size != sizes[kind]:
            problems.append(f"{kind} has {size} of its {sizes[kind]} bytes")
    return problems


def reuse(out: Path, record, fingerprint: dict, *,
          force_since_ns: int | None = None) -> tuple[object, list[str]]:
    """``(record, [])`` if ``record`` can stand for this run, else ``(None, why)``.

    Parameters
    ----------
    record : FrameRecord, ResultEntry or None
        The frame's result found in the directory (returned as it is).
    fingerprint : dict
        What the frame would be made from now.
    force_since_ns : int, optional
        ``--force``: only a result written after this time (``time_ns``), i.e.
        by this very run, stands.

    Returns
    -------
    record (the one given) or None, list of str
        The reasons are empty for a frame never done before.
    """
    if record is None:
        return None, []
    if not record.ok:
        return None, ["failed before"]
    problems = output_problems(out, record)
    if problems:
        return None, problems
    if force_since_ns is not None:
        path = Path(out) / record.outputs.get("result", f"{FRAMES_DIR}/{record.frame}.json")
        if not path.exists() or path.stat().st_mtime_ns < force_since_ns:
            return None, ["--force"]
    diff = changes(record.fingerprint, fingerprint)
    return (None, [f"{d} changed" for d in diff]) if diff else (record, [])


def check_same_local_frame(out: Path, records, local_frame: dict) -> None:
    """Refuse a run whose local frame differs from the finished frames' in ``out``.

    The batch exports (the COLMAP model above all) need one frame for all.
    """
    key = json.dumps(local_frame, sort_keys=True)
    others = sorted({json.dumps(r.local_frame, sort_keys=True) for r in records
                     if r.ok and r.local_frame is not None} - {key})
    if others:
        raise DataFileError(
            f"output directory `{out}` holds frames solved in another local frame "
            f"({others[0]}) than this run's ({key}); use another --out, or the same nav "
            "local_frame / --crs")
