"""The Dask side of a batch: a LocalCluster set up for frames, or a running scheduler.

``workers > 1`` starts a ``LocalCluster`` of that many single-threaded
worker processes (their settings: :func:`_worker_config`); ``scheduler=ADDRESS``
connects to a running one. Either is closed quietly when the batch stops
early (Ctrl-C, no worker, a full disk).
"""

from __future__ import annotations

import contextlib
import logging

from aerial_ldp.georef.interrupt import sigint_ignored

__all__ = ["dask_client", "local_cluster"]


@contextlib.contextmanager
def dask_client(workers: int, scheduler: str | None):
    from dask.distributed import Client

    if scheduler:
        client = Client(scheduler, timeout="30s")
        try:
            yield client
        except BaseException:
            with _dask_quiet():
                _close_within(client)
            raise
        client.close()
        return
    cluster = local_cluster(workers)
    client = Client(cluster)
    try:
        yield client
    except BaseException:
        # stopped (Ctrl-C, no worker, a full disk): the workers are busy and get
        # killed after Dask's grace period, which it would report as a warning
        with _dask_quiet():
            _close_within(client)
            cluster.close()
        raise
    client.close()
    cluster.close()


def _close_within(client, timeout: float = 10.0) -> None:
    """Close ``client`` after a stop without letting the close hang or replace the
    reason for the stop (a cluster that lost its workers may not answer)."""
    try:
        client.close(timeout=timeout)
    except Exception:  # noqa: BLE001 - the stop's own error is the one to report
        pass


@contextlib.contextmanager
def _dask_quiet():
    """Dask's own log lines below ERROR held back (its shutdown after a stop)."""
    logger = logging.getLogger("distributed")
    level = logger.level
    logger.setLevel(logging.ERROR)
    try:
        yield
    finally:
        logger.setLevel(level)


def _worker_config() -> dict:
    """Dask settings for the LocalCluster's worker processes (docs/georef.md, Speed).

    - No statistical profiler: it samples the task thread every 10 ms for
      the dashboard, taking the GIL and a core share from the frame job.
    - No ``MALLOC_TRIM_THRESHOLD_``: Dask sets it to 64 kB, which turns
      off glibc's adaptive mmap threshold, so every large temporary of the
      ortho and the GeoTIFF writers is a fresh mmap with page faults (2.3 x
      the minor faults of a plain process on the same frames). The other
      variables (one OpenMP/MKL/OpenBLAS thread) stay.
    - A quieter scheduler (it runs in the client's process and takes a core
      share from the two workers of a 2-core machine): no work stealing (every
      frame costs about the same, and the scheduler hands the queued tasks
      out as workers free up), the event-loop watchdog every second instead
      of every 20 ms, the system monitor every 2 s and without its disk
      counters, no active memory manager (it manages replicas of results;
      a frame's result is one small entry); with no dashboard
      (:func:`local_cluster`), 6 % of a core idle becomes 1.2 %.
    - Each worker checks its memory against Dask's pause / terminate
      thresholds every second instead of every 100 ms (0.5 % of a core idle
      instead of 1 %).
    """
    import dask
    import distributed  # noqa: F401 - loads the distributed.* defaults

    env = dict(dask.config.get("distributed.nanny.pre-spawn-environ"))
    env["MALLOC_TRIM_THRESHOLD_"] = None  # None: not set in the worker's environment
    return {"distributed.worker.profile.enabled": False,
            "distributed.nanny.pre-spawn-environ": env,
            "distributed.scheduler.work-stealing": False,
            "distributed.admin.tick.interval": "1s",
            "distributed.admin.system-monitor.interval": "2s",
            "distributed.admin.system-monitor.disk": False,
            "distributed.scheduler.active-memory-manager.start": False,
            "distributed.worker.memory.monitor-interval": "1s"}


def local_cluster(workers: int):
    """A Dask ``LocalCluster`` of ``workers`` single-threaded processes set up for frames.

    The caller closes it. Settings: :func:`_worker_config`. No dashboard: its
    port would be a random one nobody is told (a scheduler started with
    ``dask scheduler`` for ``--scheduler`` has its own), and it costs the
    client's process CPU all along.
    """
    import dask
    from dask.distributed import LocalCluster

    # the workers' own log lines are about Dask's plumbing (a heartbeat to a
    # scheduler that is shutting down...): only with -v; what matters about a
    # frame or a lost worker reaches the client
    verbose = logging.getLogger("aerial_ldp").isEnabledFor(logging.INFO)
    with dask.config.set(_worker_config()), sigint_ignored():
        return LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                            # a free port for the scheduler's HTTP server (/health);
                            # without the dashboard's pages and their periodic work
                            dashboard_address=":0", scheduler_kwargs={"dashboard": False},
                            silence_logs=logging.ERROR if verbose else logging.CRITICAL)
