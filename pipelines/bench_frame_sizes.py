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
    args = parser.parse_args(argv)
    from aerial_ldp.georef import georef_batch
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
        warm = root / f"warm_{px}{args.tag}"
        shutil.rmtree(warm, ignore_errors=True)
        georef_batch(frames[:1], landmarks=db, camera=flight / "camera.json", nav=flight / "nav.json",
                  out_dir=warm, dem=world.dem_path, options=options, progress=False)
        out = root / f"out_{px}{args.tag}"
        shutil.rmtree(out, ignore_errors=True)
        s = georef_batch(frames, landmarks=db, camera=flight / "camera.json", nav=flight / "nav.json",
                      out_dir=out, dem=world.dem_path, options=options, progress=False)
        ok = [r for r in s.records if r.ok]
        split = {k: float(np.median([r.timings.get(k, np.nan) for r in ok])) if ok else np.nan
                 for k in _KEYS}
        rows.append({"px": px, "ok": len(ok), "frames": len(frames),
                     "reasons": [r.reason for r in s.records if not r.ok],
                     "matches": float(np.median([len(r.matches) for r in ok])) if ok else 0,
                     "consensus": float(np.median([len(r.consensus_ids) for r in ok])) if ok else 0,
                     "split_s": split, "total_over_decode": split["total"] / split["decode"]})
        print(json.dumps(rows[-1]), flush=True)
    (root / f"bench_frame_sizes{args.tag}.json").write_text(json.dumps(rows, indent=2))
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
