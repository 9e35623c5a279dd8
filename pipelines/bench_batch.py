"""Benchmark: a 1,000-frame synthetic batch on Dask -- flat memory, 2 workers against 1.

A synthetic world (0.5 m ortho, 2 m DEM), its landmark database (GeoPackage)
and one flight line of ``--unique`` small frames (500 x 500 px, f = 500 px,
300 m above ground: 0.6 m frame pixels) rendered by ``data_synth``. The batch
is ``--frames`` (1,000) frame files: links to the rendered ones under their own
names, each with its own navigation entry, so every frame is matched, solved
and written (footprint, GCP GeoTIFF, ortho COG, result JSON) as a frame of its
own.

1. One worker in this process (single-threaded libraries, warmed on one frame).
2. A Dask LocalCluster of 2 workers (started and warmed before the clock, as
   ``bench_georef`` does), through ``--scheduler``.

Memory: the resident set of every process, sampled every 0.5 s, reported at
the first 10 % of the frames done and at the end (per-worker and the client).
Targets: memory flat over the batch; 2 workers >= 1.8 x one.

Run: ``.venv/bin/python -m pipelines.bench_batch [--frames 1000] [--out DIR]``.

References
----------
Fischler & Bolles (1981), Sec. IV.A, IV.E.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

ALTITUDE_M = 300.0
PX = 500


def _prepare(root: Path, n_frames: int, unique: int, seed: int):
    from aerial_ldp.camera import Camera
    from aerial_ldp.frontend.landmark_tiles import build_landmarks
    from aerial_ldp.frontend.landmarks import LandmarkOptions
    from data_synth.flight import make_flight
    from data_synth.world import World, make_world

    if (root / "world" / "world.json").exists():
        world = World.load(root / "world")
    else:
        world = make_world(root / "world", size_m=(1500.0, 700.0), gsd_m=0.5, dem_cell_m=2.0,
                           relief_m=40.0, seed=seed)
    db = root / "landmarks.gpkg"
    if not db.exists():
        build_landmarks(world.ortho_path, db, dem=world.dem_path,
                        options=LandmarkOptions(count=600, min_distance_px=30), progress=False)
    flight = root / "flight"
    if not (flight / "truth.json").exists():
        make_flight(world, flight, frames=unique, altitude_m=ALTITUDE_M,
                    camera=Camera(PX, PX, float(PX)), overlap=0.6, seed=seed)
    nav = json.loads((flight / "nav.json").read_text())
    batch = root / f"batch_{n_frames}"
    if not (batch / "nav.json").exists():
        batch.mkdir(parents=True, exist_ok=True)
        entries = []
        for k in range(n_frames):
            src = nav["frames"][k % unique]
            name = f"f{k:05d}{Path(src['frame']).suffix}"
            link = batch / name
            if not link.exists():
                os.symlink(flight / src["frame"], link)
            entries.append({**src, "frame": name})
        shutil.copy(flight / "camera.json", batch / "camera.json")
        (batch / "nav.json").write_text(json.dumps({**nav, "frames": entries}))
    frames = sorted(p for p in batch.iterdir() if p.name.startswith("f") and p.is_symlink())
    return world, db, frames, batch


class _Sampler:
    """RSS of given processes every ``every`` s, with the number of frames done then."""

    def __init__(self, pids: dict[str, int], every: float = 0.5) -> None:
        import psutil

        self.procs = {k: psutil.Process(p) for k, p in pids.items()}
        self.every, self.done, self.rows = every, 0, []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        while not self._stop.is_set():
            row = {"done": self.done}
            for k, p in self.procs.items():
                try:
                    row[k] = p.memory_info().rss / 1e6
                except Exception:  # noqa: BLE001 - a process gone: no sample
                    row[k] = np.nan
            self.rows.append(row)
            self._stop.wait(self.every)

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join()

    def summary(self, total: int) -> dict:
        out = {}
        for k in self.procs:
            early = [r[k] for r in self.rows if 0 < r["done"] <= max(1, total // 10)]
            late = [r[k] for r in self.rows if r["done"] >= total - max(1, total // 10)]
            out[k] = {"first_10pct_mb": float(np.nanmax(early)) if early else np.nan,
                      "last_10pct_mb": float(np.nanmax(late)) if late else np.nan,
                      "peak_mb": float(np.nanmax([r[k] for r in self.rows]))}
        return out


def _run(frames, db, batch, world, out: Path, sampler: _Sampler, **kw):
    from aerial_ldp.georef import GeorefOptions, georef_batch

    shutil.rmtree(out, ignore_errors=True)
    # frames done: the result files as they appear
    stop = threading.Event()

    def count():
        d = out / "frames"
        while not stop.is_set():
            if d.exists():
                sampler.done = sum(1 for p in d.iterdir() if p.suffix == ".json")
            stop.wait(0.5)

    t_count = threading.Thread(target=count, daemon=True)
    t_count.start()
    t = time.perf_counter()
    try:
        s = georef_batch(frames, landmarks=db, camera=batch / "camera.json", nav=batch / "nav.json",
                         out_dir=out, dem=world.dem_path, options=GeorefOptions(), progress=False,
                         **kw)
    finally:
        stop.set()
        t_count.join()
    sampler.done = len(frames)
    return time.perf_counter() - t, s


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m pipelines.bench_batch")
    parser.add_argument("--frames", type=int, default=1000)
    parser.add_argument("--unique", type=int, default=10, help="frames rendered (then linked)")
    parser.add_argument("--out", default=None)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    root = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="bench_batch_"))
    root.mkdir(parents=True, exist_ok=True)
    t = time.perf_counter()
    world, db, frames, batch = _prepare(root, args.frames, args.unique, args.seed)
    print(f"prepared {len(frames)} frames ({args.unique} rendered) in "
          f"{time.perf_counter() - t:.0f} s ({root})", flush=True)

    from dask.distributed import Client

    from aerial_ldp.georef import georef_batch, local_cluster
    from aerial_ldp.georef.job import single_threaded_libraries
    from aerial_ldp.georef.warmup import warm_kernels

    single_threaded_libraries()
    warm_kernels()
    georef_batch(frames[:1], landmarks=db, camera=batch / "camera.json", nav=batch / "nav.json",
                 out_dir=root / "warm", dem=world.dem_path, progress=False)
    with _Sampler({"client_and_worker": os.getpid()}) as s1:
        t1, r1 = _run(frames, db, batch, world, root / "out1", s1)
    print(f"1 worker: {t1:.1f} s, {r1.done}/{len(frames)} ok", flush=True)

    cluster = local_cluster(2)
    client = Client(cluster)
    try:
        client.run(single_threaded_libraries)
        client.run(warm_kernels)
        pids = client.run(os.getpid)
        client.run(lambda: georef_batch(frames[:1], landmarks=db, camera=batch / "camera.json",
                                        nav=batch / "nav.json", out_dir=root / f"warm{os.getpid()}",
                                        dem=world.dem_path, progress=False) and None)
        procs = {"client": os.getpid(), **{f"worker{k}": p for k, p in enumerate(pids.values())}}
        with _Sampler(procs) as s2:
            t2, r2 = _run(frames, db, batch, world, root / "out2", s2,
                          scheduler=cluster.scheduler_address)
    finally:
        client.close()
        cluster.close()
    print(f"2 workers: {t2:.1f} s, {r2.done}/{len(frames)} ok", flush=True)
    result = {"frames": len(frames), "ok_1": r1.done, "ok_2": r2.done, "wall_1_s": t1,
              "wall_2_s": t2, "speedup": t1 / t2, "memory_1": s1.summary(len(frames)),
              "memory_2": s2.summary(len(frames)), "load_average": os.getloadavg()}
    (root / "bench_batch.json").write_text(json.dumps(result, indent=2))
    print(f"\n| {len(frames)} frames of {PX} x {PX} px | wall s | frames/s | speed-up |")
    print("|---|---|---|---|")
    print(f"| 1 worker (in process) | {t1:.1f} | {len(frames) / t1:.2f} | 1.00 |")
    print(f"| Dask LocalCluster, 2 workers (running cluster) | {t2:.1f} | {len(frames) / t2:.2f} | "
          f"{t1 / t2:.2f} |")
    print("\n| process | RSS MB, first 10 % of frames | RSS MB, last 10 % | peak MB |")
    print("|---|---|---|---|")
    for label, summ in (("1 worker", result["memory_1"]), ("2 workers", result["memory_2"])):
        for k, v in summ.items():
            print(f"| {label}: {k} | {v['first_10pct_mb']:.0f} | {v['last_10pct_mb']:.0f} | "
                  f"{v['peak_mb']:.0f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
