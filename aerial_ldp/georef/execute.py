"""The execution loop of a batch: frames run in this process or as Dask tasks.

Each frame is one call of :func:`aerial_ldp.georef.job.run_frame` with its
own small context. On Dask the client reads a finished frame's
:class:`~aerial_ldp.georef.directory.ResultEntry` (a few hundred bytes) from
the result JSON the task wrote last, without building its record: it has no
use for the matches while the batch runs, and a worker that died right after
the frame costs nothing. The task returns the same entry (fetched only when
the JSON cannot be read).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from aerial_ldp.errors import DataFileError, DiskFullError
from aerial_ldp.georef.cluster import dask_client
from aerial_ldp.georef.context import BatchContext
from aerial_ldp.georef.directory import ResultEntry
from aerial_ldp.georef.inputs import frame_name, outputs_for
from aerial_ldp.georef.job import run_frame, single_threaded_libraries
from aerial_ldp.georef.scheduling import TaskFailure, run_tasks
from aerial_ldp.io.result_json import failed_record, read_record, write_record

__all__ = ["execute", "frame_context", "run_frame_entry", "stage"]


def run_frame_entry(frame_path, context: BatchContext) -> ResultEntry:
    """:func:`~aerial_ldp.georef.job.run_frame`, returning the result's entry (a Dask task)."""
    return ResultEntry.of(run_frame(frame_path, context))


def frame_context(context: BatchContext, name: str, fingerprints: dict, nav_entries: dict):
    """The context of one frame: its own nav entry and fingerprint only (small, per task)."""
    entry = nav_entries.get(name)
    return replace(context, nav={} if entry is None else {name: entry},
                   fingerprints={name: fingerprints[name]})


def execute(todo: list[Path], context: BatchContext, fingerprints: dict, nav_entries: dict,
            workers: int, scheduler: str | None, worker_timeout: float, bar=None):
    """Yield ``(path, ResultEntry)`` as frames finish, in this process or on Dask.

    Before the first frame, every process loads (or, without the set-up's
    cache, compiles) the numba kernels, with the progress bar saying so.
    """
    from aerial_ldp.georef.warmup import warm_kernels  # not at import: `python -m` runs it

    if not todo:
        return
    if workers <= 1 and not scheduler:
        stage(bar, "georef: compiling kernels")
        warm_kernels()
        stage(bar, "georef")
        for f in todo:
            record = run_frame(f, frame_context(context, frame_name(f), fingerprints,
                                                nav_entries))
            yield f, ResultEntry.of(record)
        return
    by_name = {frame_name(f): f for f in todo}
    tasks = {name: (str(f), frame_context(context, name, fingerprints, nav_entries))
             for name, f in by_name.items()}
    stage(bar, "georef: starting Dask workers")
    with dask_client(workers, scheduler) as client:
        client.run(single_threaded_libraries)
        stage(bar, "georef: compiling kernels")
        client.run(warm_kernels)
        stage(bar, "georef")
        address = scheduler or client.scheduler.address

        def read_back(name):  # the task wrote its record last: no need to fetch it
            try:
                return ResultEntry.read(Path(context.out_dir) / outputs_for(name)["result"])
            except DataFileError:
                return None

        for name, result in run_tasks(client, run_frame_entry, tasks,
                                      worker_timeout=worker_timeout, address=address,
                                      read_back=read_back):
            f = by_name[name]
            if isinstance(result, TaskFailure):
                if isinstance(result.error, DiskFullError):
                    raise result.error
                result = _task_failed(Path(context.out_dir), f, fingerprints[name], result)
            yield f, result


def _task_failed(out: Path, f: Path, fingerprint: dict, failure: TaskFailure) -> ResultEntry:
    """The entry of a frame whose task never returned; a finished result is never replaced."""
    name = frame_name(f)
    rel = outputs_for(name)["result"]
    record = failed_record(name, str(f), f"worker error: {failure}")
    record.outputs = {"result": rel}
    record.fingerprint = fingerprint
    try:
        on_disk = read_record(out / rel) if (out / rel).exists() else None
    except DataFileError:
        on_disk = None
    if on_disk is not None and on_disk.ok and on_disk.fingerprint == fingerprint:
        return ResultEntry.of(on_disk)
    if on_disk is None or not on_disk.ok:
        write_record(out / rel, record)
    return ResultEntry.of(record)


def stage(bar, text: str) -> None:
    """Say on the progress bar what the batch is doing (before the first frame)."""
    if bar is not None:
        bar.set_description(text)
        bar.refresh()
