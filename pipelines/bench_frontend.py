"""Benchmark of the cross-correlation front end (docs/benchmarks.md, "frontend").

Measured on a procedural world (``data_synth.make_world``) with frames from
the Sec. IV.E camera (2000 x 2000 px, 6 in lens, 4,000 ft) rendered exactly
(``data_synth.render.render_frame``), navigation priors with GPS/INS-like
errors (tens of metres, a few degrees):

* accuracy on clean frames: RMS error of the inlier matches (error < 3 px)
  against the truth projection, the gross-error count, and the calibration of
  the expected error (RMS error / RMS predicted sigma);
* the gross-error rate per gross-error source (each switched on alone), when
  ``data_synth`` provides them;
* time per frame for 25 and for 100 landmarks, excluding decode (the frame is
  already a grey array), median of repeats.

The peer is the same matcher searching every landmark's whole window at full
resolution (no coarse level, no guidance): times are quoted as ratios to it;
the unguided coarse-to-fine search is measured beside both.

Truth is used only here, to score matches after the fact.

Run: ``python -m pipelines.bench_frontend [--frames 3] [--repeats 5] [--gross-only]``.

References
----------
Fischler & Bolles (1981), Sec. IV.E.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from aerial_ldp.camera import FEET, Camera, Pose, heading_pitch_roll, rotation_from_heading_pitch_roll
from aerial_ldp.frontend import (LandmarkDatabase, LandmarkOptions, MatchOptions, NavPrior,
                                 match_frame, select_landmarks)
from aerial_ldp.frontend.match import _FRAME_BLUR
from aerial_ldp.io.raster import read_raster, to_gray

GROSS_PX = 3.0


@dataclass
class Shot:
    pose: Pose
    prior: NavPrior
    image: np.ndarray


def make_prior(pose: Pose, rng, sigma_m: float, sigma_deg: float) -> NavPrior:
    """A prior drawn from the stated sigmas around the true pose."""
    rng = np.random.default_rng(rng)
    hpr = heading_pitch_roll(pose)
    return NavPrior(pose.center + rng.normal(0, sigma_m, 3),
                    hpr + np.radians(rng.normal(0, sigma_deg, 3)), sigma_m, np.radians(sigma_deg))


def random_pose(world, rng, altitude_m: float) -> Pose:
    rng = np.random.default_rng(rng)
    hpr = np.radians([rng.uniform(0, 360), rng.normal(0, 2), rng.normal(0, 2)])
    ground = float(np.nanmean(world.dem))
    c = np.r_[rng.normal(0, 20, 2), ground - world.frame.origin[2] + altitude_m]
    return Pose.from_center(rotation_from_heading_pitch_roll(hpr), c)


def visible_subset(db: LandmarkDatabase, frame, camera: Camera, prior: NavPrior, count: int,
                   rng) -> LandmarkDatabase:
    """``count`` landmarks predicted well inside the frame (from the prior only)."""
    uv = camera.project(db.points_enu(frame), prior.pose)
    inside = np.flatnonzero(camera.contains(uv, margin=150))
    rng = np.random.default_rng(rng)
    pick = rng.choice(inside, size=min(count, len(inside)), replace=False)
    return db.subset(np.sort(pick))


def score_matches(m, camera: Camera, pose: Pose) -> dict:
    err = np.linalg.norm(m.pixels - camera.project(m.points_world, pose), axis=1)
    inl = err < GROSS_PX
    return {"matched": len(m), "gross": int((~inl).sum()),
            "inlier_sq": (err[inl] ** 2).tolist(), "sigma_sq": (m.sigma_px[inl] ** 2).tolist(),
            "within_2sigma": int(np.sum(err[inl] < 2 * m.sigma_px[inl]))}


def timed(fn, repeats: int) -> tuple[float, float]:
    """Median wall-clock and process CPU seconds of ``fn()``."""
    wall, cpu = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return float(np.median(wall)), float(np.median(cpu))


SOURCES = ("built_over", "removed", "decoy", "decoy_shaded", "cloud")
# a decoy's copy reaches offset + cover + feather (~120 m) from its site: keep other
# sites out of it, or one decoy's copy would wipe out another's landmark
DECOY_SEPARATION_M = 160.0
# as in Sec. IV.E: each landmark on its own over its full window, best peak reported
PAPER_CORRELATOR = MatchOptions(similarity="ncc", max_ambiguity=1.0, guide_anchors=0)


def gross_rates(world, db, camera, rng, *, sites: int = 10, clouds: int = 4,
                sigma_m: float = 20.0, sigma_deg: float = 2.0) -> dict:
    """Per gross-error source (each alone, one frame each): what the matcher does
    at the affected landmarks, with the default options and as the paper's correlator.
    """
    from functools import partial

    from data_synth.gross import add_clouds, pick_sites, plant_built_over, plant_decoys, plant_removed
    from data_synth.render import render_frame

    # decoy_shaded: the true site also half under a cloud's shadow, so the copy correlates better
    plant = {"built_over": plant_built_over, "removed": plant_removed, "decoy": plant_decoys,
             "decoy_shaded": partial(plant_decoys, shade=0.5)}
    out = {}
    for source in SOURCES:
        pose = random_pose(world, rng, 4000 * FEET)
        prior = make_prior(pose, rng, sigma_m, sigma_deg)
        sub = visible_subset(db, world.frame, camera, prior, 100, rng)
        if source == "cloud":
            image = to_gray(render_frame(world, camera, pose))
            image, _, alpha = add_clouds(image, clouds, rng)
            uv = camera.project(sub.points_enu(world.frame), pose)
            ij = np.clip(uv.astype(int), 0, [camera.width - 1, camera.height - 1])
            affected = set(sub.ids[alpha[ij[:, 1], ij[:, 0]] > 0.5].tolist())
        else:
            sep = DECOY_SEPARATION_M if source.startswith("decoy") else 60.0
            where = pick_sites(world, sites, rng, candidates=sub.xyz[:, :2], min_separation_m=sep)
            changed, events = plant[source](world, where, rng)
            image = to_gray(render_frame(changed, camera, pose))
            d = np.hypot(sub.xyz[:, None, 0] - where[None, :, 0], sub.xyz[:, None, 1] - where[None, :, 1])
            affected = set(sub.ids[np.argmin(d, axis=0)].tolist())
        row = {"affected": len(affected)}
        for name, opt in (("default", MatchOptions()), ("unguided", MatchOptions(guide_anchors=0)),
                          ("paper correlator", PAPER_CORRELATOR)):
            m = match_frame(image, camera, prior, sub, world.frame, options=opt)
            err = np.linalg.norm(m.pixels - camera.project(m.points_world, pose), axis=1)
            hit = np.isin(m.ids, list(affected))
            row[name] = {"gross": int(np.sum(hit & (err >= GROSS_PX))),
                         "correct": int(np.sum(hit & (err < GROSS_PX))),
                         "rejected": int(np.isin(m.rejected_ids, list(affected)).sum()),
                         "reasons": {str(k): int(c) for k, c in zip(*np.unique(
                             m.rejected_reasons[np.isin(m.rejected_ids, list(affected))],
                             return_counts=True), strict=True)},
                         "gross_elsewhere": int(np.sum(~hit & (err >= GROSS_PX))),
                         "matched_elsewhere": int(np.sum(~hit))}
        out[source] = row
    return out


def run(frames: int = 3, repeats: int = 5, seed: int = 0, work: str | None = None,
        sigma_m: float = 20.0, sigma_deg: float = 2.0, gross_only: bool = False) -> dict:
    from data_synth.render import render_frame
    from data_synth.world import make_world

    # one thread: small matchTemplate calls only lose to OpenCV's thread pool on a
    # shared machine, and the figures are per core
    cv2.setNumThreads(1)
    work_dir = Path(work or tempfile.mkdtemp(prefix="bench_frontend_"))
    camera = Camera.aerial_default()
    altitude = 4000 * FEET
    t0 = time.perf_counter()
    world = make_world(work_dir / "world", size_m=(1800.0, 1800.0), seed=seed)
    db = select_landmarks(read_raster(work_dir / "world" / "ortho.tif", what="ortho"),
                          read_raster(work_dir / "world" / "dem.tif", what="DEM"),
                          options=LandmarkOptions(count=400))
    setup_s = time.perf_counter() - t0
    rng = np.random.default_rng(seed)
    shots = []
    for _ in range(frames):
        pose = random_pose(world, rng, altitude)
        # gross_only draws the same poses and priors (the same random stream) unrendered
        image = None if gross_only else to_gray(render_frame(world, camera, pose))
        shots.append(Shot(pose, make_prior(pose, rng, sigma_m, sigma_deg), image))
    if gross_only:
        out = {"setup_s": setup_s, "landmarks_in_db": len(db), "frames": frames,
               "prior": {"sigma_m": sigma_m, "sigma_deg": sigma_deg}, "variants": {}}
        out["gross_sources"] = gross_rates(world, db, camera, rng, sigma_m=sigma_m,
                                           sigma_deg=sigma_deg)
        return out

    variants = {"guided (default)": MatchOptions(),
                # the default before match_resolution "auto": no blur estimated
                "guided, resolution off": MatchOptions(match_resolution=False),
                "coarse-to-fine, unguided": MatchOptions(guide_anchors=0),
                "full-res only (peer)": MatchOptions(guide_anchors=0, coarse_radius_px=10_000)}
    out = {"setup_s": setup_s, "landmarks_in_db": len(db), "frames": frames,
           "prior": {"sigma_m": sigma_m, "sigma_deg": sigma_deg}, "variants": {}}
    for name, opt in variants.items():
        acc = {"matched": 0, "gross": 0, "inlier_sq": [], "sigma_sq": [], "within_2sigma": 0}
        t = {25: [], 100: []}
        for k, shot in enumerate(shots):
            for count in (25, 100):
                sub = visible_subset(db, world.frame, camera, shot.prior, count, seed + k)
                def run_once(shot=shot, sub=sub, opt=opt):
                    # as a frame's first pass: its effective blur estimated (the later
                    # passes over the same frame reuse it)
                    _FRAME_BLUR.clear()
                    return match_frame(shot.image, camera, shot.prior, sub, world.frame,
                                       options=opt)
                t[count].append(timed(run_once, repeats))
                if count == 100:
                    s = score_matches(run_once(), camera, shot.pose)
                    for key in acc:
                        acc[key] += s[key]
        n_in = len(acc["inlier_sq"])
        out["variants"][name] = {
            "matched": acc["matched"], "gross": acc["gross"],
            "inlier_rms_px": float(np.sqrt(np.mean(acc["inlier_sq"]))) if n_in else None,
            "sigma_rms_px": float(np.sqrt(np.mean(acc["sigma_sq"]))) if n_in else None,
            "within_2sigma": acc["within_2sigma"] / max(n_in, 1),
            "ms_25": 1e3 * float(np.median([w for w, _ in t[25]])),
            "ms_100": 1e3 * float(np.median([w for w, _ in t[100]])),
            "cpu_ms_25": 1e3 * float(np.median([c for _, c in t[25]])),
            "cpu_ms_100": 1e3 * float(np.median([c for _, c in t[100]])),
        }
    out["gross_sources"] = gross_rates(world, db, camera, rng, sigma_m=sigma_m, sigma_deg=sigma_deg)
    peer = out["variants"]["full-res only (peer)"]
    ours = out["variants"]["guided (default)"]
    out["ratio_time_100"] = ours["ms_100"] / peer["ms_100"]
    out["ratio_time_25"] = ours["ms_25"] / peer["ms_25"]
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=3)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--work", default=None, help="Directory for the world (default: a temp dir).")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--gross-only", action="store_true",
                    help="Only the gross-error sources (same random stream as the full run).")
    args = ap.parse_args(argv)
    out = run(args.frames, args.repeats, args.seed, args.work, gross_only=args.gross_only)
    if args.json:
        print(json.dumps(out, indent=1))
        return
    print(f"world + {out['landmarks_in_db']} landmarks: {out['setup_s']:.1f} s; {out['frames']} frames; "
          f"prior sigma {out['prior']['sigma_m']} m, {out['prior']['sigma_deg']} deg")
    print(f"{'variant':24s} {'matched':>7s} {'gross':>5s} {'inl RMS px':>10s} {'sigma RMS':>9s} "
          f"{'<2sigma':>7s} {'ms/25':>7s} {'ms/100':>7s} {'cpu/25':>7s} {'cpu/100':>7s}")
    for name, v in out["variants"].items():
        print(f"{name:24s} {v['matched']:7d} {v['gross']:5d} {v['inlier_rms_px']:10.3f} "
              f"{v['sigma_rms_px']:9.3f} {v['within_2sigma']:7.2f} {v['ms_25']:7.1f} {v['ms_100']:7.1f} "
              f"{v['cpu_ms_25']:7.1f} {v['cpu_ms_100']:7.1f}")
    if out["variants"]:
        print(f"time ratio default / full-res: 25 lm {out['ratio_time_25']:.2f}, "
              f"100 lm {out['ratio_time_100']:.2f}")
    print("gross-error sources (each alone, one frame, 100 landmarks): at the affected landmarks "
          "gross / correct / rejected; elsewhere gross / matched")
    for source, row in out["gross_sources"].items():
        cells = "  ".join(
            f"{name}: {v['gross']}/{v['correct']}/{v['rejected']} ({v['gross'] / max(row['affected'], 1):.0%} gross)"
            f", elsewhere {v['gross_elsewhere']}/{v['matched_elsewhere']}"
            + (f" {v['reasons']}" if v["reasons"] else "")
            for name, v in row.items() if name != "affected")
        print(f"  {source:10s} affected {row['affected']:3d}  {cells}")


if __name__ == "__main__":
    main()
