"""Benchmark: the first frame after set-up against a warm one (no cold start).

A synthetic world, its landmark database and a 3-frame flight (the Sec. IV.E
scenario: 2000 x 2000 px, f = 2000 px, 4,000 ft) are prepared once. Then, each
in a fresh process with its own empty numba cache (``NUMBA_CACHE_DIR``, which
is what a fresh clone has):

- **cold**: ``aerial-ldp georef`` on the frames, no warm-up -- the first frame
  compiles every kernel it touches;
- **after make**: ``python -m aerial_ldp.georef.warmup`` (what ``make venv`` runs),
  then ``aerial-ldp georef`` in a new process -- the first frame loads the
  cached machine code.

The figure is the time from the process start to the first frame's result
JSON (imports, loading the database, the batch's kernel warm-up, the frame:
what a user waits for the first frame) over a warm frame (the median
``total`` of the later frames of the same run, from the result JSONs). Also
shown: the first frame's own ``total``. Target: first frame after make <= 3 x
a warm one.

With ``--clone`` it instead clones the repository's HEAD into a temporary
directory, runs ``make venv`` there (the pip install and the warm-up) and the
georef run with that clone's venv and its own ``__pycache__`` (no
``NUMBA_CACHE_DIR``): the real fresh-clone path, slower to run.

Run: ``.venv/bin/python -m pipelines.bench_cold_start [--out DIR] [--clone]``.

References
----------
Fischler & Bolles (1981), Sec. IV.E (the aerial scenario).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from aerial_ldp.camera import FEET

CAMERA = {"width": 2000, "height": 2000, "focal_px": 2000.0}
ALTITUDE_M = 4000 * FEET
FRAMES = 3
REPO = Path(__file__).resolve().parents[1]


def _prepare(root: Path, seed: int):
    from aerial_ldp.camera import Camera
    from aerial_ldp.frontend import LandmarkOptions, select_landmarks
    from aerial_ldp.io.raster import read_raster
    from data_synth.flight import make_flight
    from data_synth.world import World, make_world

    overlap = 0.8
    width = ALTITUDE_M + (1 - overlap) * ALTITUDE_M * (FRAMES - 1) + 400.0
    if (root / "world" / "world.json").exists():
        world = World.load(root / "world")
    else:
        world = make_world(root / "world", size_m=(width, ALTITUDE_M + 400.0), gsd_m=0.5,
                           dem_cell_m=2.0, relief_m=80.0, seed=seed)
    db_path = root / "landmarks.geojson"
    if not db_path.exists():
        select_landmarks(read_raster(world.ortho_path, what="ortho"),
                         read_raster(world.dem_path, what="DEM"),
                         options=LandmarkOptions(count=300)).save(db_path)
    flight = root / "flight"
    if not (flight / "truth.json").exists():
        make_flight(world, flight, frames=FRAMES, altitude_m=ALTITUDE_M,
                    camera=Camera.from_dict(CAMERA), overlap=overlap, seed=seed)
    names = [e["frame"] for e in json.loads((flight / "nav.json").read_text())["frames"]]
    return world, db_path, [flight / n for n in names], flight


def _run(cmd: list[str], env: dict, cwd: Path | None = None) -> float:
    t = time.perf_counter()
    subprocess.run(cmd, env=env, cwd=cwd, check=True, stdout=subprocess.DEVNULL,
                   stderr=subprocess.PIPE)
    return time.perf_counter() - t


def _georef(python: str, env: dict, world, db, frames, flight, out: Path) -> dict:
    shutil.rmtree(out, ignore_errors=True)
    cmd = [str(Path(python).parent / "aerial-ldp"), "georef", *map(str, frames), "--landmarks", str(db),
           "--camera", str(flight / "camera.json"), "--nav", str(flight / "nav.json"),
           "--dem", str(world.dem_path), "--out", str(out), "--no-progress"]
    start = time.time()
    wall = _run(cmd, env)
    totals, ok = [], []
    for f in frames:
        path = out / "frames" / f"{Path(f).stem}.json"
        rec = json.loads(path.read_text())
        totals.append(rec["timings"]["total"])
        ok.append(rec["status"] == "ok")
    first_done = (out / "frames" / f"{Path(frames[0]).stem}.json").stat().st_mtime - start
    warm = float(np.median(totals[1:]))
    return {"wall_s": wall, "frame_totals_s": totals, "ok": ok, "first_frame_after_start_s":
            first_done, "first_over_warm": first_done / warm}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m pipelines.bench_cold_start")
    parser.add_argument("--out", default=None, help="work directory (default: a temporary one)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--clone", action="store_true",
                        help="measure a real fresh clone + `make venv` instead of an empty cache")
    args = parser.parse_args(argv)
    root = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="bench_cold_"))
    root.mkdir(parents=True, exist_ok=True)
    t = time.perf_counter()
    world, db, frames, flight = _prepare(root, args.seed)
    print(f"prepared {len(frames)} frames in {time.perf_counter() - t:.0f} s ({root})", flush=True)
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    results = {}
    if args.clone:
        clone = root / "clone"
        shutil.rmtree(clone, ignore_errors=True)
        subprocess.run(["git", "clone", "-q", str(REPO), str(clone)], check=True)
        make_s = _run(["make", "venv"], env, cwd=clone)
        python = str(clone / ".venv" / "bin" / "python")
        results["after_make"] = _georef(python, env, world, db, frames, flight, root / "run_clone")
        results["after_make"]["make_venv_s"] = make_s
    else:
        python = sys.executable
        cold_env = dict(env, NUMBA_CACHE_DIR=tempfile.mkdtemp(prefix="nb_cold_", dir=root))
        results["cold"] = _georef(python, cold_env, world, db, frames, flight, root / "run_cold")
        made_env = dict(env, NUMBA_CACHE_DIR=tempfile.mkdtemp(prefix="nb_made_", dir=root))
        warmup_s = _run([python, "-m", "aerial_ldp.georef.warmup"], made_env)
        results["after_make"] = _georef(python, made_env, world, db, frames, flight,
                                        root / "run_made")
        results["after_make"]["warmup_s"] = warmup_s
    (root / "bench_cold_start.json").write_text(json.dumps(results, indent=2))
    print("\n| run (fresh process) | process start -> first frame done s | its own total s | "
          "warm frame s (median) | first / warm | process wall s | frames ok |")
    print("|---|---|---|---|---|---|---|")
    for name, r in results.items():
        tot = r["frame_totals_s"]
        print(f"| {name} | {r['first_frame_after_start_s']:.2f} | {tot[0]:.2f} | "
              f"{np.median(tot[1:]):.2f} | {r['first_over_warm']:.2f} | {r['wall_s']:.1f} | "
              f"{sum(r['ok'])}/{len(r['ok'])} |")
    extra = results["after_make"].get("warmup_s", results["after_make"].get("make_venv_s"))
    print(f"\nset-up step (warm-up or make venv): {extra:.1f} s, paid once")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
