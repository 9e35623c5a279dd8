"""Benchmark: the exact frame renderer against simpler ways to make a frame.

One process, OpenCV on one thread, the default 2000 x 2000 px camera (6 in
lens, 76.2 um pixels) at 4,000 ft over a procedural world. Side by side:

* ``exact``      -- :func:`data_synth.render.render_frame` (coarse-to-fine march);
* ``full march`` -- the same ray-surface intersection for every pixel from the
  top of the terrain (no coarse-to-fine start), then the same ortho sampling;
* ``homography`` -- ``cv2.warpPerspective`` of the ortho by the plane homography
  at the scene origin's height (flat-earth: no relief, no occlusion) -- the
  cheap peer, with its geometric error against the exact renderer.

Times are CPU seconds per frame (``time.process_time``, best of ``--repeat``);
figures are quoted as ratios to the exact renderer. Geometric error: pixel
distance between where a ground point is drawn by the peer and where
``Camera.project`` puts it, over a grid of ground points.

Run: ``python -m pipelines.bench_render [--world DIR] [--repeat 3]``.

References
----------
Fischler & Bolles (1981), Sec. IV.E (the frame geometry).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np


def _cpu(fn, repeat: int):
    best, out = np.inf, None
    for _ in range(repeat):
        t0 = time.process_time()
        out = fn()
        best = min(best, time.process_time() - t0)
    return best, out


def _homography_frame(world, camera, pose):
    """Ortho -> frame homography of the plane at the origin's height (ENU z = 0)."""
    from data_synth.render import _prepare  # noqa: F401  (same world cache warm-up)

    # ortho pixel corners -> ENU on z = 0 (grid ~ ENU up to convergence and scale)
    h, w = world.ortho.shape[:2]
    opx = np.array([[0, 0], [w, 0], [w, h], [0, h]], float)
    xy = world.crs_of_ortho_pixel(opx)
    enu = world.frame.enu_from_crs(np.column_stack([xy, np.full(4, world.origin[2])]))
    enu[:, 2] = 0.0
    uv = camera.project(enu, pose)
    H, _ = cv2.findHomography(opx - 0.5, uv - 0.5)
    return cv2.warpPerspective(world.ortho, H, (camera.width, camera.height),
                               flags=cv2.INTER_LINEAR), H


def _full_march_frame(world, camera, pose):
    from data_synth.render import _blurred_ortho, _median_scale, _prepare, trace_pixels

    prep = _prepare(world)
    W, Hh = camera.width, camera.height
    gx, gy = np.meshgrid(np.arange(W) + 0.5, np.arange(Hh) + 0.5)
    hits = trace_pixels(world, camera, pose, np.column_stack([gx.ravel(), gy.ravel()]))
    A = prep.ortho_from_dem
    col, row = hits.dem_index[:, 0], hits.dem_index[:, 1]
    ox = np.nan_to_num(A[0, 0] * col + A[0, 1] * row + A[0, 2], nan=-10).astype(np.float32)
    oy = np.nan_to_num(A[1, 0] * col + A[1, 1] * row + A[1, 2], nan=-10).astype(np.float32)
    ox, oy = ox.reshape(Hh, W), oy.reshape(Hh, W)
    scale = _median_scale(ox, oy)
    ortho = _blurred_ortho(prep, world, 0.5 * np.sqrt(max(scale**2 - 1.0, 0.0)))
    return cv2.remap(ortho, ox, oy, cv2.INTER_LINEAR)


def geometry_error_px() -> float:
    """Max distance (px) between blobs painted at known ground points and their
    ``Camera.project`` positions, over three views of a 400 m world (the test's set-up)."""
    from aerial_ldp.camera import Camera, Pose, rotation_from_heading_pitch_roll
    from data_synth.imagery import SceneOptions
    from data_synth.render import render_frame
    from data_synth.world import make_world

    w = make_world(None, size_m=(400.0, 400.0), gsd_m=0.5, dem_cell_m=2.0, relief_m=40.0,
                   seed=3, scene=SceneOptions(town_fraction=0.0))
    gx, gy = np.meshgrid(np.arange(-150, 151, 25.0), np.arange(-150, 151, 25.0))
    sites = np.column_stack([gx.ravel(), gy.ravel()]) + w.origin[:2]
    yy, xx = np.mgrid[0:w.ortho.shape[0], 0:w.ortho.shape[1]] + 0.5
    img = np.full(yy.shape, 40.0)
    for x, y in w.ortho_pixel(sites):
        img += 200 * np.exp(-((xx - x) ** 2 + (yy - y) ** 2) / (2 * 3.0**2))
    w = w.replace(ortho=np.clip(img, 0, 255).astype(np.uint8))
    cam = Camera(300, 300, 300.0)
    worst = 0.0
    for hpr, c in (((30, 0, 0), (10, -5, 400)), ((10, -25, 5), (10, -5, 350)),
                   ((-70, 20, -10), (0, 20, 300))):
        pose = Pose.from_center(rotation_from_heading_pitch_roll(np.radians(hpr)), c)
        fr = render_frame(w, cam, pose).astype(float)
        uv = cam.project(w.ground_enu(sites), pose)
        for u, v in uv[cam.contains(uv, margin=10)]:
            i0, j0 = int(v), int(u)
            win = np.clip(fr[i0 - 7:i0 + 8, j0 - 7:j0 + 8] - 40, 0, None)
            wy, wx = np.mgrid[i0 - 7:i0 + 8, j0 - 7:j0 + 8] + 0.5
            e = np.hypot((win * wx).sum() / win.sum() - u, (win * wy).sum() / win.sum() - v)
            worst = max(worst, float(e))
    return worst


def run(world_dir: str | None, repeat: int, flight_frames: int) -> dict:
    from aerial_ldp.camera import Camera, Pose, rotation_from_heading_pitch_roll
    from data_synth.effects import Effects
    from data_synth.flight import make_flight
    from data_synth.render import fit_report, render_frame
    from data_synth.world import World, make_world

    cv2.setNumThreads(1)
    tmp = Path(tempfile.mkdtemp(prefix="bench_render_"))
    t0 = time.process_time()
    world = World.load(world_dir) if world_dir else make_world(tmp / "world", seed=0)
    t_world = time.process_time() - t0
    camera = Camera.aerial_default()
    views = {
        "nadir": Pose.from_center(rotation_from_heading_pitch_roll(np.radians([90, 0.5, -0.5])),
                                  [0.0, 0.0, 1219.2]),
        # looking 30 deg forward (east), along the world's long side
        "oblique 30 deg": Pose.from_center(
            rotation_from_heading_pitch_roll(np.radians([90, 30.0, 0.0])), [-900.0, 0.0, 1219.2]),
    }
    t0 = time.process_time()
    fit = fit_report(world)
    t_prep = time.process_time() - t0
    rows = {}
    for name, pose in views.items():
        t_exact, img = _cpu(lambda: render_frame(world, camera, pose), repeat)
        t_fx, _ = _cpu(lambda: render_frame(world, camera, pose, effects=Effects.realistic(),
                                            rng=0), 1)
        t_full, full = _cpu(lambda: _full_march_frame(world, camera, pose), 1)
        t_h, (hom, Hm) = _cpu(lambda: _homography_frame(world, camera, pose), repeat)
        # geometric error of each frame-maker: where ground points land vs Camera.project
        l, b, r, t = world.bounds
        gx, gy = np.meshgrid(np.linspace(l + 50, r - 50, 60), np.linspace(b + 50, t - 50, 30))
        ground = world.ground_enu(np.column_stack([gx.ravel(), gy.ravel()]))
        uv = camera.project(ground, pose)
        ok = camera.contains(uv, margin=1)
        opix = world.ortho_pixel(np.column_stack([gx.ravel(), gy.ravel()]))[ok]
        hom_uv = cv2.perspectiveTransform((opix - 0.5)[None].astype(np.float64), Hm)[0] + 0.5
        err_h = np.linalg.norm(hom_uv - uv[ok], axis=1)
        rows[name] = {"exact_s": t_exact, "exact_with_effects_s": t_fx, "full_march_s": t_full,
                      "homography_s": t_h, "full_vs_exact_px_over_8dn": float(
                          (np.abs(full.astype(int) - img.astype(int)).max(axis=-1) > 8).mean()),
                      "homography_err_px_median": float(np.median(err_h)),
                      "homography_err_px_max": float(err_h.max())}
    t0 = time.perf_counter()
    c0 = time.process_time()
    make_flight(world, tmp / "flight", frames=flight_frames, camera=camera,
                effects=Effects.realistic(), gross={"built_over": 1, "decoys": 1, "clouds": 1},
                seed=0)
    t_flight_cpu = time.process_time() - c0
    t_flight_wall = time.perf_counter() - t0
    return {"world_s": t_world, "prepare_s": t_prep, "fit_error_m": fit.max_error_m,
            "geometry_error_px": geometry_error_px(),
            "views": rows, "flight_frames": flight_frames, "flight_cpu_s": t_flight_cpu,
            "flight_wall_s": t_flight_wall, "world_shape": world.ortho.shape}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--world", help="an existing world directory (default: make the default world)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--flight-frames", type=int, default=6)
    args = ap.parse_args(argv)
    res = run(args.world, args.repeat, args.flight_frames)
    print(f"world {res['world_shape'][1]} x {res['world_shape'][0]} px ortho: made in "
          f"{res['world_s']:.1f} s CPU; renderer set-up {res['prepare_s']:.2f} s; "
          f"ENU->grid fit error {res['fit_error_m'] * 1000:.3f} mm")
    print("| view | exact (s CPU) | + realistic effects | full march / exact | "
          "homography / exact | homography error median / max (px) | pixels where full march and exact differ by > 8 DN |")
    print("|---|---|---|---|---|---|---|")
    for name, r in res["views"].items():
        print(f"| {name} | {r['exact_s']:.2f} | {r['exact_with_effects_s']:.2f} | "
              f"{r['full_march_s'] / r['exact_s']:.2f} | {r['homography_s'] / r['exact_s']:.3f} | "
              f"{r['homography_err_px_median']:.1f} / {r['homography_err_px_max']:.1f} | "
              f"{100 * r['full_vs_exact_px_over_8dn']:.3f} % |")
    print(f"geometry: blobs at known ground points land {res['geometry_error_px']:.3f} px "
          "(max, 3 views) from Camera.project")
    print(f"flight of {res['flight_frames']} frames (2000 x 2000, realistic effects, gross "
          f"sources, TIFF + JSON written): {res['flight_cpu_s']:.1f} s CPU, "
          f"{res['flight_wall_s']:.1f} s wall")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
