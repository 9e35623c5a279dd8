"""The execution loop of a batch: frames run in this process or as Dask tasks.

Each frame is one call of :func:`aerial_ldp.georef.job.run_frame` with its
own small context. On Dask a task runs a few small frames in a row
(:func:`frames_per_task`): what Dask costs per task (the scheduler's
transitions and messages, in the client's process for a LocalCluster, and
the worker's) is then paid once for them. The client reads a finished
frame's :class:`~aerial_ldp.georef.directory.ResultEntry` (a few hundred
bytes) from the result JSON the task wrote last, without building its
record: it has no use for the matches while the batch runs, and a worker
that died right after the frames costs nothing. The task returns the same
entries (fetched only when a JSON cannot be read). A task retried after its
worker died skips the frames the dead worker finished
(:func:`~aerial_ldp.georef.job.reusable_result`).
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
from aerial_ldp.georef.scheduling import TaskFailure, cluster_threads, run_tasks
from aerial_ldp.io.result_json import failed_record, read_record, write_record

__all__ = ["execute", "frame_context", "run_frames_entries", "frames_per_task", "stage"]

# A task is about this many frame pixels (at most MAX_FRAMES_PER_TASK frames): a
# 500 x 500 px frame takes ~0.15 s, against a few ms of Dask's per task
TASK_PIXELS = 1_000_000
MAX_FRAMES_PER_TASK = 8
# ... and every worker gets at least this many tasks, so that they finish together
MIN_TASKS_PER_WORKER = 8


def frames_per_task(frames: int, workers: int, frame_pixels: int) -> int:
    """Frames each Dask task runs: ~``TASK_PIXELS`` of frames, one for large frames.

    Never so many that a worker gets fewer than ``MIN_TASKS_PER_WORKER``
    tasks (load balance, and the progress bar's steps).
    """
    by_size = max(1, min(MAX_FRAMES_PER_TASK, round(TASK_PIXELS / max(frame_pixels, 1))))
    by_count = max(1, frames // (max(workers, 1) * MIN_TASKS_PER_WORKER))
    return int(min(by_size, by_count))


def run_frames_entries(frame_paths, contexts) -> list[ResultEntry]:
    """:func:`~aerial_ldp.georef.job.run_frame` on each frame, returning their entries (a Dask task)."""
    return [ResultEntry.of(run_frame(f, c)) for f, c in zip(frame_paths, contexts)]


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
    stage(bar, "georef: starting Dask workers")
    with dask_client(workers, scheduler) as client:
        client.run(single_threaded_libraries)
        stage(bar, "georef: compiling kernels")
        client.run(warm_kernels)
        stage(bar, "georef")
        address = scheduler or client.scheduler.address
        names = list(by_name)
        k = frames_per_task(len(names), cluster_threads(client) or workers,
                            int(context.camera.width) * int(context.camera.height))
        chunks = {names[i]: names[i:i + k] for i in range(0, len(names), k)}
        tasks = {key: ([str(by_name[n]) for n in group],
                       [frame_context(context, n, fingerprints, nav_entries) for n in group])
                 for key, group in chunks.items()}

        def read_back(key):  # the task wrote the records last: no need to fetch them
            try:
                return [ResultEntry.read(Path(context.out_dir) / outputs_for(n)["result"])
                        for n in chunks[key]]
            except DataFileError:
                return None

        for key, result in run_tasks(client, run_frames_entries, tasks,
                                     worker_timeout=worker_timeout, address=address,
                                     read_back=read_back):
            if isinstance(result, TaskFailure):
                if isinstance(result.error, DiskFullError):
                    raise result.error
                result = [_task_failed(Path(context.out_dir), by_name[n], fingerprints[n], result)
                          for n in chunks[key]]
            for name, entry in zip(chunks[key], result):
                yield by_name[name], entry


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
