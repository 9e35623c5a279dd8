"""The README's main job (``make demo``): a whole georeferencing run on built-in data.

1. The paper's Sec. II reproductions (the E(k) table and Fig. 1), briefly.
2. A synthetic world (orthophoto + surface model GeoTIFFs, UTM 10N).
3. A landmark database built from it (``aerial-ldp landmarks``).
4. A flight line of 8 frames heading east (``data_synth.flight``), rendered
   from the world with its planted gross-error sources; the navigation priors
   are the true poses perturbed by GPS/INS-sized errors (10 m, 1 deg), and
   the truth is kept for the comparison.
5. ``aerial-ldp georef`` on a Dask LocalCluster of 2 workers, with the
   pycolmap comparison.
6. ``aerial-ldp report``; the page's path is printed.

Everything goes under ``--out`` (default ``./demo_out``); a rerun resumes
(finished frames are skipped). Runs in well under 5 minutes on 2 cores.

References
----------
Fischler & Bolles (1981), Sec. II (Fig. 1), Sec. IV.A and IV.E.
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
import time
from pathlib import Path

from click.testing import CliRunner

# the demo's flight is the paper's Sec. IV.E scenario: 2000 x 2000 px frames
# through a 6 in lens (76.2 um pixels, f = 2000 px) from 4,000 ft, ~2 ft/px
FRAMES = 8
OVERLAP = 0.67
ALTITUDE_M = 4000 * 0.3048
CAMERA = {"width": 2000, "height": 2000, "focal_mm": 152.4, "pixel_pitch_um": 76.2}
WORLD = {"size_m": (4500.0, 2000.0), "gsd_m": 0.5, "dem_cell_m": 2.0, "relief_m": 150.0}
NAV_SIGMA_M, NAV_SIGMA_DEG = 10.0, 1.0


def _cli(args: list[str], *, check: bool = True) -> int:
    from aerial_ldp.cli.main import cli

    print(f"$ aerial-ldp {' '.join(shlex.quote(a) for a in args)}", flush=True)
    result = CliRunner().invoke(cli, args, catch_exceptions=False)
    if result.output:
        print(result.output.rstrip())
    if check and result.exit_code != 0:
        raise SystemExit(f"demo step failed (exit {result.exit_code})")
    return result.exit_code


def make_flight(world, out: Path, seed: int = 0):
    """The demo's flight line (``data_synth.flight.make_flight``): frames, camera.json,
    nav.json (priors with ``NAV_SIGMA_M`` / ``NAV_SIGMA_DEG`` errors) and truth.json."""
    from aerial_ldp.camera import Camera
    from data_synth.flight import make_flight as synth_flight

    if (out / "truth.json").exists():  # a rerun keeps the rendered frames
        names = [e["frame"] for e in json.loads((out / "nav.json").read_text())["frames"]]
    else:
        names = synth_flight(world, out, frames=FRAMES, altitude_m=ALTITUDE_M,
                             camera=Camera.from_dict(CAMERA), overlap=OVERLAP,
                             nav_sigma_m=NAV_SIGMA_M, nav_sigma_deg=NAV_SIGMA_DEG,
                             seed=seed).names
    return [out / n for n in names], out / "nav.json", out / "truth.json"


def main(argv: list[str] | None = None) -> int:
    """``python -m pipelines.demo [--out DIR] [--workers N] [--seed S]``."""
    parser = argparse.ArgumentParser(prog="python -m pipelines.demo", description=__doc__.split("\n")[0])
    parser.add_argument("--out", default="demo_out", help="output directory (default ./demo_out)")
    parser.add_argument("--workers", type=int, default=2, help="Dask workers (default 2)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    return run_demo(args.out, workers=args.workers, seed=args.seed)


def run_demo(out, *, workers: int = 2, seed: int = 0) -> int:
    """The whole demo into ``out``; returns the exit status of the georef step."""
    out = Path(out).resolve()
    t0 = time.perf_counter()

    print("== Sec. II: the RANSAC paradigm", flush=True)
    _cli(["paper", "trials"], check=False)
    _cli(["paper", "fig1"], check=False)

    print("\n== a synthetic world (ortho + surface model, UTM 10N)", flush=True)
    from data_synth.world import World, make_world

    world_dir = out / "world"
    if (world_dir / "world.json").exists():
        world = World.load(world_dir)
    else:
        world = make_world(world_dir, seed=seed, **WORLD)
    print(f"world: {world_dir} ({WORLD['size_m'][0]:.0f} x {WORLD['size_m'][1]:.0f} m)")

    print("\n== the landmark database", flush=True)
    db = out / "landmarks"
    if not (out / "landmarks.gpkg").exists():
        _cli(["landmarks", str(world.ortho_path), "--dem", str(world.dem_path), "--out", str(db),
              "--count", "400"])

    print(f"\n== a flight line of {FRAMES} frames (rendered)", flush=True)
    frames, nav, truth = make_flight(world, out / "flight", seed=seed)
    print(f"frames: {out / 'flight'}")

    print(f"\n== georeferencing on {workers} Dask workers", flush=True)
    georef_dir = out / "georef"
    status = _cli(["georef", *map(str, frames), "--landmarks", str(out / "landmarks.gpkg"),
                   "--camera", str(out / "flight" / "camera.json"), "--nav", str(nav),
                   "--dem", str(world.dem_path), "--out", str(georef_dir),
                   "--workers", str(workers), "--compare-colmap", "--truth", str(truth),
                   "--seed", str(seed), "--no-progress"], check=False)
    table = georef_dir / "compare_colmap.txt"
    if table.exists():
        print("\nRANSAC/LD vs pycolmap on the same matches (errors against the truth):")
        print(table.read_text().rstrip())

    print("\n== the report", flush=True)
    _cli(["report", str(georef_dir)])
    page = georef_dir / "report.html"
    print(f"\nreport: {page}")
    print(f"open it with: xdg-open {page}")
    print(f"demo finished in {time.perf_counter() - t0:.0f} s")
    return status


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
