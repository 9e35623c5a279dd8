"""Frames on a Dask cluster that loses workers: retried, waited for, stopped clearly.

Each task carries everything its frames need (no scattered data: a
scattered object dies with the workers that hold it, and every task that
needs it fails "already forgotten"). When a worker dies, the scheduler runs
its tasks again on the others (up to ``distributed.scheduler.allowed-failures``
deaths per task, then ``KilledWorker``); ``retries`` covers a task that raised.
When no worker is left, the client waits ``worker_timeout`` seconds for one
to come back (a nanny restarting it, a new ``dask worker``), then stops with
:class:`~aerial_ldp.errors.ClusterError`. A task can finish and its worker die
before the client fetched the result: Dask then computes it again, once a
worker is back. ``read_back(name)`` lets the caller take a finished task's
result from where the task put it (a frame's result JSON, on the shared file
system) instead of fetching it from the worker at all.
"""

from __future__ import annotations

import time
import uuid
from concurrent.futures import CancelledError
from typing import Callable, Iterator

from aerial_ldp.errors import ClusterError

__all__ = ["run_tasks", "TaskFailure", "cluster_threads"]


class TaskFailure:
    """A task that did not return: its exception (``KilledWorker``, or what it raised)."""

    def __init__(self, error: BaseException):
        self.error = error

    def __str__(self) -> str:
        return f"{type(self.error).__name__}: {self.error}"


def _nthreads(client, timeout: float = 5.0) -> dict:
    """``{worker: threads}`` the scheduler knows; empty when it does not answer within
    ``timeout`` s (a sync call without a timeout could hold the batch forever)."""
    try:
        return client.nthreads(callback_timeout=timeout)
    except TimeoutError:
        return {}


def _workers(client) -> int:
    """Workers the scheduler knows (0 when it does not answer)."""
    return len(_nthreads(client))


def cluster_threads(client) -> int:
    """Task threads over the scheduler's workers (0 when it does not answer)."""
    return int(sum(_nthreads(client).values()))


def _error_of(future, status: str, timeout: float) -> BaseException:
    """What a task in state ``error`` raised, or why a ``cancelled`` one stopped."""
    if status != "error":
        return CancelledError(f"task {future.key} was cancelled on the scheduler")
    try:
        error = future.exception(timeout=timeout)
    except TimeoutError:
        error = None
    if error is None:
        return RuntimeError(f"task {future.key} failed; its error could not be fetched "
                            f"within {timeout:g} s")
    return error


def run_tasks(client, fn: Callable, tasks: dict[str, tuple], *, retries: int = 2,
              worker_timeout: float = 60.0, poll: float = 0.5, address: str = "",
              read_back: Callable | None = None,
              fetch_timeout: float = 5.0) -> Iterator[tuple[str, object]]:
    """Submit ``fn(*args)`` per task and yield ``(name, result)`` as they finish.

    A task that did not return yields a :class:`TaskFailure` as its result.

    Parameters
    ----------
    client : distributed.Client
    fn : callable
    tasks : dict
        ``{name: args}``.
    retries : int
        Dask's ``retries=`` of every task.
    worker_timeout : float
        Seconds to wait while the cluster has no worker at all.
    address : str
        The scheduler's address, for the messages.
    read_back : callable, optional
        ``read_back(name)``: a finished task's result read from where the
        task stored it, or None to fetch it from the worker (within
        ``fetch_timeout`` seconds, else Dask computes it again).

    Raises
    ------
    ClusterError
        No worker for ``worker_timeout`` seconds, or the scheduler is lost;
        tasks not finished are cancelled.
    """
    from distributed import as_completed
    from distributed.comm.core import CommClosedError

    run = uuid.uuid4().hex[:8]
    names = list(tasks)
    # one graph update for all the tasks (a submit per task costs a round of its own)
    submitted = client.map(fn, *zip(*tasks.values()), key=[f"georef-{n}-{run}" for n in names],
                           pure=False, retries=retries) if names else []
    futures = dict(zip(submitted, names))
    pending = set(futures)
    # as_completed follows each future once; a wait() on every pending future per
    # completion would cost the client O(frames) per frame
    finished = as_completed(submitted)
    alone_since = None
    quiet_since = time.monotonic()
    try:
        while pending:
            done = finished.next_batch(block=False)
            if not done:
                time.sleep(min(poll, 0.05))
                if time.monotonic() - quiet_since < poll:
                    continue
            quiet_since = time.monotonic()
            for future in done:
                name = futures[future]
                status = future.status
                if status in ("error", "cancelled"):
                    pending.discard(future)
                    yield name, TaskFailure(_error_of(future, status, fetch_timeout))
                    continue
                if status != "finished":
                    # lost with its worker between finishing and now ("lost", or
                    # "pending" again): Dask computes it again once a worker is
                    # back; a blocking wait for it here would outlast the workers
                    finished.add(future)
                    continue
                result = read_back(name) if read_back is not None else None
                if result is None:
                    try:
                        result = future.result(timeout=fetch_timeout)
                    except TimeoutError:
                        finished.add(future)  # its worker died: Dask computes it again
                        continue
                pending.discard(future)
                future.release()  # the worker may drop its copy
                yield name, result
            if done:
                continue
            try:
                n = _workers(client)
            except (CommClosedError, OSError) as error:
                raise ClusterError(f"lost the Dask scheduler at {address}: {error}; "
                                   "rerun to resume") from None
            if n:
                alone_since = None
            elif alone_since is None:
                alone_since = time.monotonic()
            elif time.monotonic() - alone_since > worker_timeout:
                raise ClusterError(
                    f"no Dask worker left on the scheduler at {address} for "
                    f"{worker_timeout:g} s; {len(pending)} frames not done (start workers "
                    "and rerun to resume)")
    finally:
        if pending:
            client.cancel(list(pending))
