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
                client.close()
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
            client.close()
            cluster.close()
        raise
    client.close()
    cluster.close()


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
    """
    import dask
    import distributed  # noqa: F401 - loads the distributed.* defaults

    env = dict(dask.config.get("distributed.nanny.pre-spawn-environ"))
    env["MALLOC_TRIM_THRESHOLD_"] = None  # None: not set in the worker's environment
    return {"distributed.worker.profile.enabled": False,
            "distributed.nanny.pre-spawn-environ": env}


def local_cluster(workers: int):
    """A Dask ``LocalCluster`` of ``workers`` single-threaded processes set up for frames.

    The caller closes it. Worker settings: :func:`_worker_config`.
    """
    import dask
    from dask.distributed import LocalCluster

    # the workers' own log lines are about Dask's plumbing (a heartbeat to a
    # scheduler that is shutting down...): only with -v; what matters about a
    # frame or a lost worker reaches the client
    verbose = logging.getLogger("aerial_ldp").isEnabledFor(logging.INFO)
    with dask.config.set(_worker_config()), sigint_ignored():
        return LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                            dashboard_address=":0",
                            silence_logs=logging.ERROR if verbose else logging.CRITICAL)
