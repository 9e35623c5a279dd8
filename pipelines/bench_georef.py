"""Benchmark of batch georeferencing: per-frame time split and Dask scaling.

Both sides are warmed first (imports, landmark database, DEM: ``warm_worker``;
then one whole frame into a scratch directory: ``_warm_frame``, which pays
numba's cached-code loading and GDAL's and OpenCV's first calls), in this
process for the 1-worker run and on every worker for the cluster.

1. **Per-frame split** on the Sec. IV.E frame (2000 x 2000 px, f = 2000 px,
   4,000 ft): decode, correlation, RANSAC/LD and outputs (footprint, GCP
   GeoTIFF, ortho GeoTIFF, result JSON), from the frame job's own timings,
   median over the frames. The yardstick is the decode of the same frame:
   target georeferencing (correlation + RANSAC/LD) <= 2 x decode.
2. **Scaling**: the same batch (default 12 frames) on 1 worker (in process)
   and on a Dask LocalCluster of 2 worker processes. The cluster is started
   (``aerial_ldp.georef.local_cluster``, as ``--workers 2`` starts it) and its
   workers warmed (``warm_worker``, ``_warm_frame``) before the clock
   (``--scheduler`` path), so the ratio measures the work; the wall time
   with the start-up is reported too. Target >= 1.8 x. A control (a
   pure-Python loop alone and on both workers at once) measures how many
   cores the host actually gives the two workers. A per-stage table
   (1 worker vs inside the Dask workers) shows which stage slows down.

Run: ``.venv/bin/python -m pipelines.bench_georef [--frames 12] [--out DIR]``.
Prints a markdown table (docs/benchmarks.md, section georef).

References
----------
Fischler & Bolles (1981), Sec. IV.E (the aerial scenario).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from pipelines.bench_setup import prepare_flight


# georef_frame's timings: the four stages, the outputs' parts, the whole frame
_STAGES = ("decode", "correlation", "ransac_ld", "gcps_tiff", "ortho", "ortho_tiff", "outputs",
           "total")


def _median(records, key: str) -> float:
    return float(np.median([r.timings.get(key, np.nan) for r in records if r.ok]))


def _spin(n: int = 3_000_000) -> float:
    """A fixed pure-Python CPU load (no memory traffic, no threads): its time, s."""
    t = time.perf_counter()
    acc = 0
    for i in range(n):
        acc += i
    return time.perf_counter() - t


def _host_capacity(client) -> tuple[float, float]:
    """Cores the host really gives two processes: 2 x (alone / concurrent) spin time."""
    alone = min(_spin() for _ in range(3))
    futures = [client.submit(_spin, pure=False) for _ in range(4)]
    together = float(np.mean([f.result() for f in futures]))
    return alone, 2.0 * alone / together


def _warm_frame(path: str, db: str, nav: str, dem: str) -> float:
    """Georeference one frame into a scratch directory (first-call costs); its time, s.

    Loading numba's cached machine code for RANSAC/LD, GDAL's drivers and
    OpenCV's first remap cost 0.2-0.4 s once per process; a real batch pays
    them once per worker, a 12-frame benchmark would count them per side.
    """
    from aerial_ldp.georef import georef_batch

    scratch = tempfile.mkdtemp(prefix="bench_georef_warm_")
    t = time.perf_counter()
    try:
        georef_batch([path], landmarks=db, camera=Path(nav).parent / "camera.json", nav=nav,
                     out_dir=scratch, dem=dem, progress=False)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    return time.perf_counter() - t


def _batch(paths, db, nav, world, out, **kw):
    from aerial_ldp.georef import georef_batch

    shutil.rmtree(out, ignore_errors=True)
    t = time.perf_counter()
    summary = georef_batch(paths, landmarks=db, camera=nav.parent / "camera.json", nav=nav,
                           out_dir=out, dem=world.dem_path, progress=False, **kw)
    return time.perf_counter() - t, summary


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m pipelines.bench_georef")
    parser.add_argument("--frames", type=int, default=12)
    parser.add_argument("--out", default=None, help="work directory (default: a temporary one)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    root = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="bench_georef_"))
    root.mkdir(parents=True, exist_ok=True)
    t = time.perf_counter()
    # a long batch on a small world: 183 m between frames
    flight = prepare_flight(root, args.frames, overlap=0.85, margin_m=500.0, landmarks=400,
                            seed=args.seed)
    world, db, paths, nav = flight.world, flight.landmarks, flight.frames, flight.nav
    print(f"prepared {len(paths)} frames of 2000 x 2000 px in {time.perf_counter() - t:.0f} s "
          f"({root})", flush=True)

    # 1 worker, in process, single-threaded like each Dask worker (one core vs two)
    from aerial_ldp.georef.job import single_threaded_libraries, warm_worker
    from aerial_ldp.io.navigation import read_nav

    single_threaded_libraries()
    # warm this process as the workers are warmed below, so neither side pays loading
    warm_worker(str(db), read_nav(nav).local_frame, str(world.dem_path))
    warm = (str(paths[0]), str(db), str(nav), str(world.dem_path))
    _warm_frame(*warm)
    load_before = os.getloadavg()[0]
    t1, s1 = _batch(paths, db, nav, world, root / "out1")
    # 2 workers: the cluster is started outside the clock, then also timed with start-up
    from dask.distributed import Client

    from aerial_ldp.georef import local_cluster

    t_start = time.perf_counter()
    cluster = local_cluster(2)  # as `aerial-ldp georef --workers 2` starts it
    client = Client(cluster)
    client.run(warm_worker, str(db), read_nav(nav).local_frame, str(world.dem_path))
    client.run(single_threaded_libraries)
    client.run(_warm_frame, *warm)
    startup = time.perf_counter() - t_start
    spin_alone, capacity = _host_capacity(client)
    try:
        t2, s2 = _batch(paths, db, nav, world, root / "out2", scheduler=cluster.scheduler_address)
    finally:
        client.close()
        cluster.close()
    split = {k: float(np.median([r.timings.get(k, np.nan) for r in s1.records if r.ok]))
             for k in ("decode", "correlation", "ransac_ld", "outputs", "total")}
    georef = split["correlation"] + split["ransac_ld"]
    # the same stages timed inside the Dask workers: which one slows down when two run
    stages = [k for k in _STAGES if any(k in r.timings for r in s1.records)]
    split1 = {k: _median(s1.records, k) for k in stages}
    split2 = {k: _median(s2.records, k) for k in stages}
    busy1 = sum(r.timings.get("total", 0.0) for r in s1.records)
    busy2 = sum(r.timings.get("total", 0.0) for r in s2.records)
    result = {
        "frames": len(paths), "ok_1": s1.done, "ok_2": s2.done,
        "split_median_s": split,
        "stages_1_worker_s": split1, "stages_2_workers_s": split2,
        "georef_over_decode": georef / split["decode"],
        "total_over_decode": split["total"] / split["decode"],
        "batch_1_worker_s": t1, "batch_2_workers_s": t2, "cluster_startup_s": startup,
        "speedup_2_workers": t1 / t2, "speedup_2_workers_with_startup": t1 / (t2 + startup),
        # tasks in flight on average, and how much slower each task ran than alone:
        # speedup = concurrency / slowdown, which separates Dask from host load
        "concurrency_2_workers": busy2 / t2, "task_slowdown_2_workers": busy2 / busy1,
        "spin_alone_s": spin_alone, "host_cores_available_to_2_workers": capacity,
        "load_average_1min": [load_before, os.getloadavg()[0]],
        "consensus_median": float(np.median([len(r.consensus_ids) for r in s1.records if r.ok])),
        "matches_median": float(np.median([len(r.matches) for r in s1.records if r.ok])),
    }
    (root / "bench_georef.json").write_text(json.dumps(result, indent=2))
    print()
    print("| per frame (median of %d, 2000 x 2000 px) | s | / decode |" % s1.done)
    print("|---|---|---|")
    for k in ("decode", "correlation", "ransac_ld", "outputs", "total"):
        print(f"| {k} | {split[k]:.3f} | {split[k] / split['decode']:.2f} |")
    print(f"| georeferencing (correlation + RANSAC/LD) | {georef:.3f} | "
          f"{result['georef_over_decode']:.2f} |")
    print()
    print("| stage (median per frame) | 1 worker s | 2 workers s | 2 / 1 |")
    print("|---|---|---|---|")
    for k in stages:
        print(f"| {k} | {split1[k]:.3f} | {split2[k]:.3f} | {split2[k] / split1[k]:.2f} |")
    print()
    print(f"| batch of {len(paths)} frames | wall s | speedup vs 1 worker |")
    print("|---|---|---|")
    print(f"| 1 worker (in process) | {t1:.1f} | 1.00 |")
    print(f"| Dask LocalCluster, 2 workers (running cluster) | {t2:.1f} | "
          f"{result['speedup_2_workers']:.2f} |")
    print(f"| same, counting cluster start-up and warm-up ({startup:.1f} s) | {t2 + startup:.1f} | "
          f"{result['speedup_2_workers_with_startup']:.2f} |")
    print(f"\nDask kept {result['concurrency_2_workers']:.2f} frames in flight on average; each "
          f"ran {result['task_slowdown_2_workers']:.2f} x as long as alone "
          f"(speedup = {result['concurrency_2_workers']:.2f} / "
          f"{result['task_slowdown_2_workers']:.2f})")
    print(f"control: a pure-Python loop ({spin_alone:.3f} s alone) run on both workers at once "
          f"shows {capacity:.2f} of 2 cores available")
    print(f"1-min load average before / after: {load_before:.1f} / {os.getloadavg()[0]:.1f} "
          f"on {os.cpu_count()} cores")
    print(f"matches per frame (median) {result['matches_median']:.0f}, consensus "
          f"{result['consensus_median']:.0f}; frames ok: {s1.done}/{len(paths)} and "
          f"{s2.done}/{len(paths)}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
