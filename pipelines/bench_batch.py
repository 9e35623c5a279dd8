"""Benchmark: a 1,000-frame synthetic batch on Dask -- flat memory, 2 workers against 1.

A synthetic world (0.5 m ortho, 2 m DEM), its landmark database (GeoPackage)
and one flight line of ``--unique`` small frames (500 x 500 px, f = 500 px,
300 m above ground: 0.6 m frame pixels) rendered by ``data_synth``. The batch
is ``--frames`` (1,000) frame files: links to the rendered ones under their own
names, each with its own navigation entry, so every frame is matched, solved
and written (footprint, GCP GeoTIFF, ortho COG, result JSON) as a frame of its
own.

1. One worker in this process (single-threaded libraries, warmed on one frame).
2. The host's own ceiling: two independent processes, each one worker on
   half of the frames, started together (warmed first); their wall time is
   what two cores of this host give without Dask. A shared 2-vCPU host runs
   one busy process faster than each of two (the per-frame CPU time went
   from 142 to 165 ms between two runs), so the speed-up alone swings with
   the host; ``2 workers / ceiling`` is Dask's and the batch's share.
3. A Dask LocalCluster of 2 workers (started and warmed before the clock, as
   ``bench_georef`` does), through ``--scheduler``.

Memory: the resident set of every process, sampled every 0.5 s, reported at
the first 10 % of the frames done and at the end (per-worker and the client).
Client CPU: the user + system CPU seconds of this process (the client, and the
LocalCluster's scheduler it hosts) over the 2-worker run, per frame -- what the
client takes from the cores the workers need; it is measurable on a busy host,
the speed-up is not. Targets: memory flat over the batch; 2 workers >= 1.8 x one.

Run: ``.venv/bin/python -m pipelines.bench_batch [--frames 1000] [--out DIR]
[--only-dask] [--rounds R] [--fsync] [--profile-client PROFILE.html]``. The last lines are markdown
tables for docs/benchmarks.md.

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


def _cpu_s() -> float:
    """User + system CPU seconds of this process so far (all its threads)."""
    t = os.times()
    return t.user + t.system


def _process_cpu(pids) -> list[float]:
    """User + system CPU seconds of each process so far."""
    import psutil

    return [sum(psutil.Process(p).cpu_times()[:2]) for p in pids]


def _thread_cpu() -> dict[str, float]:
    """CPU seconds of each thread of this process, by thread name."""
    import psutil

    names = {t.native_id: t.name for t in threading.enumerate()}
    out: dict[str, float] = {}
    for t in psutil.Process().threads():
        name = names.get(t.id, "other (native)")
        out[name] = out.get(name, 0.0) + t.user_time + t.system_time
    return out


def _batch(frames, db, batch, dem, out: Path, fsync: bool = False, **kw):
    """``georef_batch`` of ``frames`` with the batch's camera and nav, no progress bar."""
    from aerial_ldp.georef import GeorefOptions, georef_batch

    return georef_batch(frames, landmarks=db, camera=batch / "camera.json", nav=batch / "nav.json",
                        out_dir=out, dem=dem, options=GeorefOptions(fsync=fsync), progress=False,
                        **kw)


def _warm(frames, db, batch, dem, out: Path) -> None:
    """A process made ready as a worker is: single-threaded libraries, kernels loaded, one
    frame done (its first decode, ortho and GeoTIFF)."""
    from aerial_ldp.georef.job import single_threaded_libraries
    from aerial_ldp.georef.warmup import warm_kernels

    single_threaded_libraries()
    warm_kernels()
    _batch(frames[:1], db, batch, dem, out)


def _run(frames, db, batch, world, out: Path, sampler: _Sampler, profile: str | None = None,
         fsync: bool = False, **kw):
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
    profiler = None
    if profile:
        from pyinstrument import Profiler

        profiler = Profiler(interval=0.002)
        profiler.start()
    threads = _thread_cpu()
    cpu, t = _cpu_s(), time.perf_counter()
    try:
        s = _batch(frames, db, batch, world.dem_path, out, fsync=fsync, **kw)
    finally:
        wall, cpu = time.perf_counter() - t, _cpu_s() - cpu
        after = _thread_cpu()
        split = {k: v - threads.get(k, 0.0) for k, v in after.items()}
        print("client CPU s by thread: " + ", ".join(
            f"{k} {v:.1f}" for k, v in sorted(split.items(), key=lambda kv: -kv[1]) if v >= 0.05))
        stop.set()
        t_count.join()
        if profiler is not None:
            profiler.stop()
            Path(profile).write_text(profiler.output_html())
            print(profiler.output_text(unicode=False, color=False, show_all=False)[:6000])
    sampler.done = len(frames)
    return wall, cpu, s


def _half(frames, db, batch, dem, out: Path, fsync: bool, start_at: float) -> tuple:
    """One of the ceiling's two processes: warmed, then one worker on ``frames`` from
    ``start_at`` (``time.time()``); returns its start, end and CPU seconds."""
    _warm(frames, db, batch, dem, out.with_name(out.name + "_warm"))
    shutil.rmtree(out, ignore_errors=True)
    time.sleep(max(0.0, start_at - time.time()))
    start, cpu = time.time(), _cpu_s()
    _batch(frames, db, batch, dem, out, fsync=fsync)
    return start, time.time(), _cpu_s() - cpu


def _ceiling(frames, db, batch, dem, root: Path, fsync: bool) -> tuple[float, float]:
    """Wall and CPU seconds of two independent one-worker processes on the two halves."""
    from concurrent.futures import ProcessPoolExecutor
    from multiprocessing import get_context

    half = len(frames) // 2
    start_at = time.time() + 30.0  # after both have imported and warmed up
    with ProcessPoolExecutor(2, mp_context=get_context("spawn")) as pool:
        runs = [pool.submit(_half, part, db, batch, dem, root / f"ceiling{k}", fsync, start_at)
                for k, part in enumerate((frames[:half], frames[half:]))]
        done = [r.result() for r in runs]
    return max(d[1] for d in done) - min(d[0] for d in done), sum(d[2] for d in done)


def _dask_run(frames, db, batch, world, root: Path, args):
    """The batch on a LocalCluster of 2 workers, started and warmed outside the clock."""
    from dask.distributed import Client

    from aerial_ldp.georef import local_cluster

    cluster = local_cluster(2)
    client = Client(cluster)
    try:
        pids = client.run(os.getpid)
        client.run(lambda: _warm(frames, db, batch, world.dem_path, root / f"warm{os.getpid()}"))
        procs = {"client": os.getpid(), **{f"worker{k}": p for k, p in enumerate(pids.values())}}
        worker_cpu0 = _process_cpu(pids.values())
        with _Sampler(procs) as s2:
            t2, cpu2, r2 = _run(frames, db, batch, world, root / "out2", s2,
                                profile=args.profile_client, fsync=args.fsync,
                                scheduler=cluster.scheduler_address)
        worker_cpu = [b - a for a, b in zip(worker_cpu0, _process_cpu(pids.values()))]
    finally:
        client.close()
        cluster.close()
    return t2, cpu2, r2, s2, worker_cpu


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m pipelines.bench_batch")
    parser.add_argument("--frames", type=int, default=1000)
    parser.add_argument("--unique", type=int, default=10, help="frames rendered (then linked)")
    parser.add_argument("--out", default=None)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--only-dask", action="store_true",
                        help="skip the 1-worker run (client CPU per frame only)")
    parser.add_argument("--rounds", type=int, default=1,
                        help="repeat 1 worker / ceiling / 2 workers this often; the speed-ups "
                             "of every round and their median (the host's speed drifts)")
    parser.add_argument("--fsync", action="store_true",
                        help="georef with GeorefOptions(fsync=True) (every file fsynced)")
    parser.add_argument("--profile-client", default=None, metavar="HTML",
                        help="pyinstrument profile of the client over the 2-worker run")
    args = parser.parse_args(argv)
    root = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="bench_batch_"))
    root.mkdir(parents=True, exist_ok=True)
    t = time.perf_counter()
    world, db, frames, batch = _prepare(root, args.frames, args.unique, args.seed)
    print(f"prepared {len(frames)} frames ({args.unique} rendered) in "
          f"{time.perf_counter() - t:.0f} s ({root})", flush=True)

    _warm(frames, db, batch, world.dem_path, root / "warm")
    t1 = cpu1 = r1 = s1 = tc = cpuc = None
    rounds = []
    for k in range(args.rounds):
        if not args.only_dask:
            with _Sampler({"client_and_worker": os.getpid()}) as s1:
                t1, cpu1, r1 = _run(frames, db, batch, world, root / "out1", s1,
                                    fsync=args.fsync)
            print(f"1 worker: {t1:.1f} s, {r1.done}/{len(frames)} ok", flush=True)
            tc, cpuc = _ceiling(frames, db, batch, world.dem_path, root, args.fsync)
            print(f"2 independent processes: {tc:.1f} s, CPU {cpuc:.1f} s", flush=True)
        t2, cpu2, r2, s2, worker_cpu = _dask_run(frames, db, batch, world, root, args)
        rounds.append({"wall_1_s": t1, "wall_ceiling_s": tc, "wall_2_s": t2})
        print(f"round {k + 1}: 2 workers {t2:.1f} s", flush=True)
    n = len(frames)
    print(f"2 workers: {t2:.1f} s, {r2.done}/{n} ok; client CPU {cpu2:.1f} s "
          f"({1e3 * cpu2 / n:.1f} ms per frame); workers' CPU "
          + " + ".join(f"{c:.1f}" for c in worker_cpu) + " s", flush=True)
    if cpu1 is not None:
        print(f"1 worker: CPU {cpu1:.1f} s ({1e3 * cpu1 / n:.1f} ms per frame)")
    result = {"frames": n, "ok_2": r2.done, "wall_2_s": t2, "client_cpu_2_s": cpu2,
              "client_cpu_ms_per_frame": 1e3 * cpu2 / n,
              "worker_cpu_2_s": worker_cpu, "memory_2": s2.summary(n),
              "load_average": os.getloadavg()}
    if t1 is not None:
        result.update({"ok_1": r1.done, "wall_1_s": t1, "cpu_1_s": cpu1, "speedup": t1 / t2,
                       "memory_1": s1.summary(n), "wall_ceiling_s": tc, "cpu_ceiling_s": cpuc,
                       "speedup_ceiling": t1 / tc})
    result["rounds"] = rounds
    (root / "bench_batch.json").write_text(json.dumps(result, indent=2))
    load = "/".join(f"{v:.1f}" for v in result["load_average"])
    print(f"\nload average at the end (1/5/15 min): {load} on {os.cpu_count()} cores")
    print(f"\n| {n} frames of {PX} x {PX} px | wall s | frames/s | speed-up | CPU ms per frame "
          "(workers) | client CPU ms per frame |")
    print("|---|---|---|---|---|---|")
    if t1 is not None:
        print(f"| 1 worker (in process) | {t1:.1f} | {n / t1:.2f} | 1.00 | "
              f"{1e3 * cpu1 / n:.0f} | - |")
        print(f"| ceiling: 2 independent processes, half each | {tc:.1f} | {n / tc:.2f} | "
              f"{t1 / tc:.2f} | {1e3 * cpuc / n:.0f} | - |")
    speedup = f"{t1 / t2:.2f} ({tc / t2:.2f} of the ceiling)" if t1 is not None else "-"
    print(f"| Dask LocalCluster, 2 workers (running cluster) | {t2:.1f} | {n / t2:.2f} | "
          f"{speedup} | {1e3 * sum(worker_cpu) / n:.0f} | {1e3 * cpu2 / n:.1f} |")
    if t1 is not None and len(rounds) > 1:
        print("\n| round | 1 worker s | ceiling s | 2 workers s | speed-up | ceiling's | "
              "2 workers / ceiling |")
        print("|---|---|---|---|---|---|---|")
        for k, r in enumerate(rounds, 1):
            print(f"| {k} | {r['wall_1_s']:.1f} | {r['wall_ceiling_s']:.1f} | {r['wall_2_s']:.1f} | "
                  f"{r['wall_1_s'] / r['wall_2_s']:.2f} | {r['wall_1_s'] / r['wall_ceiling_s']:.2f} "
                  f"| {r['wall_ceiling_s'] / r['wall_2_s']:.2f} |")
        med = np.median([r["wall_1_s"] / r["wall_2_s"] for r in rounds])
        print(f"| median | | | | {med:.2f} | "
              f"{np.median([r['wall_1_s'] / r['wall_ceiling_s'] for r in rounds]):.2f} | "
              f"{np.median([r['wall_ceiling_s'] / r['wall_2_s'] for r in rounds]):.2f} |")
    print("\n| process | RSS MB, first 10 % of frames | RSS MB, last 10 % | peak MB | "
          "growth kB per frame |")
    print("|---|---|---|---|---|")
    runs = [("2 workers", result["memory_2"])]
    if t1 is not None:
        runs.insert(0, ("1 worker", result["memory_1"]))
    for label, summ in runs:
        for k, v in summ.items():
            # first to last 10 %: 80 % of the frames apart
            growth = 1e3 * (v["last_10pct_mb"] - v["first_10pct_mb"]) / (0.8 * n)
            print(f"| {label}: {k.replace('_', ' ')} | {v['first_10pct_mb']:.0f} | "
                  f"{v['last_10pct_mb']:.0f} | {v['peak_mb']:.0f} | {growth:.1f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
