"""Benchmark: frames of 1000, 2000 and 4000 px georeferenced with default options.

One synthetic world (0.5 m ortho, 2 m DEM) and its landmark database; for each
frame size a 2-frame flight at 4,000 ft through the same field of view
(``f`` = the frame width in px, so the GSD is 1.22, 0.61 and 0.30 m), rendered
by ``data_synth``; then ``georef_batch`` with default options (footprint, GCP
GeoTIFF, ortho GeoTIFF at the frame's GSD). Reported per size: frames
georeferenced, matches, consensus, the per-frame time split from
``georef_frame``'s own timings (median), and the whole frame's time over its
decode (target for 2000 px: <= 2.5 x).

Run: ``.venv/bin/python -m pipelines.bench_frame_sizes [--sizes 1000 2000 4000] [--out DIR]``.
``--variants default no-cog gdal-threads-2 --rounds 3`` runs those product
options in interleaved rounds on the same frames (the load of a shared host
falls on all alike) and prints each run's total / decode. ``--clock cpu``
times every stage in this process's CPU time instead of wall time (steadier
on a loaded host; GDAL's extra threads add to it, they do not shorten it).

References
----------
Fischler & Bolles (1981), Sec. IV.E (the aerial scenario).
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from aerial_ldp.camera import FEET

ALTITUDE_M = 4000 * FEET
FRAMES = 2
_KEYS = ("decode", "correlation", "ransac_ld", "gcps_tiff", "ortho", "ortho_tiff", "outputs",
         "total")
# product options by variant name (--variants)
VARIANTS = {"default": {}, "no-cog": {"cog": False}, "gdal-threads-2": {"gdal_threads": 2}}


def _world(root: Path, seed: int, db_format: str = "gpkg"):
    from data_synth.world import World, make_world

    width = ALTITUDE_M + 0.3 * ALTITUDE_M * (FRAMES - 1) + 400.0
    if (root / "world" / "world.json").exists():
        world = World.load(root / "world")
    else:
        world = make_world(root / "world", size_m=(width, ALTITUDE_M + 400.0), gsd_m=0.5,
                           dem_cell_m=2.0, relief_m=80.0, seed=seed)
    db = root / f"landmarks.{db_format}"
    if not db.exists():
        from aerial_ldp.frontend.landmark_tiles import build_landmarks
        from aerial_ldp.frontend.landmarks import LandmarkOptions

        build_landmarks(world.ortho_path, db, dem=world.dem_path,
                        options=LandmarkOptions(count=300), progress=False)
    return world, db


def _flight(world, root: Path, px: int, seed: int, frames: int = FRAMES):
    from aerial_ldp.camera import Camera
    from data_synth.flight import make_flight

    flight = root / (f"flight_{px}" if frames == FRAMES else f"flight_{px}_{frames}")
    if not (flight / "truth.json").exists():
        make_flight(world, flight, frames=frames, altitude_m=ALTITUDE_M,
                    camera=Camera(px, px, float(px)), overlap=0.7, seed=seed)
    names = [e["frame"] for e in json.loads((flight / "nav.json").read_text())["frames"]]
    return [flight / n for n in names], flight


def _cpu_clock() -> None:
    """Make the per-frame job's stage timings CPU time of this process (all its threads)."""
    import types

    from aerial_ldp.georef import job

    job.time = types.SimpleNamespace(**{**{k: getattr(time, k) for k in dir(time)
                                           if not k.startswith("_")},
                                        "perf_counter": time.process_time})


def _run(frames, flight, world, db, out: Path, options) -> dict:
    from aerial_ldp.georef import georef_batch

    shutil.rmtree(out, ignore_errors=True)
    s = georef_batch(frames, landmarks=db, camera=flight / "camera.json", nav=flight / "nav.json",
                     out_dir=out, dem=world.dem_path, options=options, progress=False)
    ok = [r for r in s.records if r.ok]
    split = {k: float(np.median([r.timings.get(k, np.nan) for r in ok])) if ok else np.nan
             for k in _KEYS}
    return {"ok": len(ok), "frames": len(frames), "reasons": [r.reason for r in s.records if not r.ok],
            "matches": float(np.median([len(r.matches) for r in ok])) if ok else 0,
            "consensus": float(np.median([len(r.consensus_ids) for r in ok])) if ok else 0,
            "split_s": split, "total_over_decode": split["total"] / split["decode"]}


def _variants_table(px: int, runs: dict) -> None:
    print(f"\n| {px} px frame, median of {len(next(iter(runs.values())))} runs | decode s | "
          "correlation s | GCP tiff s | ortho s | ortho tiff s | total s | "
          "total / decode (each run) | products / decode (each run) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name, rs in runs.items():
        med = {k: float(np.median([r["split_s"][k] for r in rs])) for k in _KEYS}
        prod = [(r["split_s"]["gcps_tiff"] + r["split_s"]["ortho"] + r["split_s"]["ortho_tiff"])
                / r["split_s"]["decode"] for r in rs]
        print(f"| {name} | " + " | ".join(f"{med[k]:.3f}" for k in (
            "decode", "correlation", "gcps_tiff", "ortho", "ortho_tiff", "total"))
            + " | " + ", ".join(f"{r['total_over_decode']:.2f}" for r in rs)
            + " | " + ", ".join(f"{p:.2f}" for p in prod) + " |")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m pipelines.bench_frame_sizes")
    parser.add_argument("--sizes", type=int, nargs="+", default=[1000, 2000, 4000])
    parser.add_argument("--out", default=None, help="work directory (default: a temporary one)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--db-format", choices=["gpkg", "geojson"], default="gpkg",
                        help="landmark database layout (geojson: also readable by older code)")
    parser.add_argument("--compress", default=None, help="GeoTIFF compression (default: the default)")
    parser.add_argument("--no-cog", action="store_true", help="plain tiled GeoTIFF orthos")
    parser.add_argument("--frames", type=int, default=FRAMES, help="frames per size")
    parser.add_argument("--tag", default="", help="suffix of the output directories and JSON")
    parser.add_argument("--variants", nargs="+", choices=sorted(VARIANTS), default=None,
                        help="product options to compare in interleaved rounds")
    parser.add_argument("--rounds", type=int, default=3, help="rounds of --variants")
    parser.add_argument("--clock", choices=["wall", "cpu"], default="wall",
                        help="time the stages in wall time or in this process's CPU time")
    args = parser.parse_args(argv)
    if args.clock == "cpu":
        _cpu_clock()
    from aerial_ldp.georef.job import single_threaded_libraries

    single_threaded_libraries()  # one core, as one Dask worker
    root = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="bench_sizes_"))
    root.mkdir(parents=True, exist_ok=True)
    world, db = _world(root, args.seed, args.db_format)
    extra = {}
    if args.compress is not None:
        extra["compress"] = args.compress
    if args.no_cog:
        extra["cog"] = False
    from aerial_ldp.georef import GeorefOptions

    options = GeorefOptions(**extra)
    rows = []
    for px in args.sizes:
        t = time.perf_counter()
        frames, flight = _flight(world, root, px, args.seed, args.frames)
        print(f"{px} px: {len(frames)} frames rendered in {time.perf_counter() - t:.0f} s", flush=True)
        # warm this process on the first frame (first-call costs), then time both
        _run(frames[:1], flight, world, db, root / f"warm_{px}{args.tag}", options)
        if args.variants:
            runs = {name: [] for name in args.variants}
            for k in range(args.rounds):
                for name in args.variants:
                    opts = GeorefOptions(**{**extra, **VARIANTS[name]})
                    row = _run(frames, flight, world, db, root / f"out_{px}_{name}{args.tag}", opts)
                    runs[name].append(dict(row, px=px, variant=name, round=k))
                    print(json.dumps(runs[name][-1]), flush=True)
            rows.extend(r for rs in runs.values() for r in rs)
            _variants_table(px, runs)
            continue
        rows.append(dict(_run(frames, flight, world, db, root / f"out_{px}{args.tag}", options),
                         px=px))
        print(json.dumps(rows[-1]), flush=True)
    (root / f"bench_frame_sizes{args.tag}.json").write_text(json.dumps(rows, indent=2))
    if args.variants:
        return 0
    print("\n| frame | ok | matches | consensus | decode s | correlation s | RANSAC/LD s | "
          "GCP tiff s | ortho s | ortho tiff s | total s | total / decode |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        sp = r["split_s"]
        print(f"| {r['px']} px | {r['ok']}/{r['frames']} | {r['matches']:.0f} | {r['consensus']:.0f} | "
              + " | ".join(f"{sp[k]:.3f}" for k in ("decode", "correlation", "ransac_ld", "gcps_tiff",
                                                    "ortho", "ortho_tiff", "total"))
              + f" | {r['total_over_decode']:.2f} |")
    for r in rows:
        if r["reasons"]:
            print(f"{r['px']} px failures: {r['reasons']}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
