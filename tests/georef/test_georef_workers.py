"""The Dask worker set-up for batches (no profiler, glibc's own mmap threshold) and the
per-stage timings each frame records."""

import os

import dask

from aerial_ldp.georef import GeorefOptions, georef_batch, local_cluster
from aerial_ldp.georef.cluster import _worker_config
from tests.georef.scene import MATCHER, make_scene


def _worker_state() -> dict:
    return {"trim": os.environ.get("MALLOC_TRIM_THRESHOLD_"),
            "omp": os.environ.get("OMP_NUM_THREADS"),
            "profile": bool(dask.config.get("distributed.worker.profile.enabled")),
            "memory_s": dask.utils.parse_timedelta(
                dask.config.get("distributed.worker.memory.monitor-interval"))}


def test_georef_worker_config_drops_the_profiler_and_the_malloc_trim_threshold():
    config = _worker_config()
    env = config["distributed.nanny.pre-spawn-environ"]
    assert config["distributed.worker.profile.enabled"] is False
    # the scheduler in the client's process: no work stealing, a slow watchdog
    assert config["distributed.scheduler.work-stealing"] is False
    assert dask.utils.parse_timedelta(config["distributed.admin.tick.interval"]) == 1.0
    # nothing to replicate, memory checked every second
    assert config["distributed.scheduler.active-memory-manager.start"] is False
    assert dask.utils.parse_timedelta(config["distributed.worker.memory.monitor-interval"]) == 1.0
    assert env["MALLOC_TRIM_THRESHOLD_"] is None
    assert str(env["OMP_NUM_THREADS"]) == "1"  # Dask's one-thread settings are kept


def test_georef_local_cluster_workers_get_the_config():
    from dask.distributed import Client

    with local_cluster(1) as cluster, Client(cluster) as client:
        states = list(client.run(_worker_state).values())
    assert states == [{"trim": None, "omp": "1", "profile": False, "memory_s": 1.0}]
    # the client process's own configuration is left as it was
    assert "MALLOC_TRIM_THRESHOLD_" in dask.config.get("distributed.nanny.pre-spawn-environ")


def test_georef_frame_records_the_time_of_every_output(tmp_path):
    scene = make_scene(tmp_path / "scene", n_frames=1)
    summary = georef_batch(scene.frames, landmarks=scene.landmarks, camera=scene.camera,
                           nav=scene.nav, out_dir=tmp_path / "out", dem=scene.dem, progress=False,
                           options=GeorefOptions(matcher=MATCHER))
    timings = summary.records[0].timings
    assert summary.ok
    assert {"decode", "correlation", "ransac_ld", "gcps_tiff", "ortho", "ortho_tiff",
            "outputs", "total"} <= set(timings)
    parts = timings["gcps_tiff"] + timings["ortho"] + timings["ortho_tiff"]
    assert 0 < parts <= timings["outputs"] <= timings["total"]
