"""Honest poses: do RANSAC/LD's error bars hold on matches whose errors are not what they claim?

Five measurements (issue "honest poses"), each printed as a table:

(0) ``synth``: the peer grid's own problems (1 px noise, ``sigma`` not
    given), 18 cells: the calibration the others are compared with.
(a) ``synth2x``: synthetic LDPs (data_synth.ldp, the peer grid's camera and
    terrain) whose good matches have 2 px errors while ``locate`` is told
    ``sigma = 1 px`` (the matcher's claim is half the truth).
(b) ``real``: real correspondences between two Sentinel-2 dates
    (``../shared/real/sentinel2_t33uuu``): 33 px chips of the reference date
    on a 24 px grid, matched by normalised cross-correlation into six crops
    of the other date (1024 x 1024 and 1024 x 655 px), with the front end's sub-pixel peak, ambiguity
    test and expected error (``aerial_ldp.frontend.peaks``,
    ``MatchOptions``); each crop is a nadir frame 10 km above a flat plane
    (f = 1000 px, a 54 deg field of view; 1 px = 10 m on the ground, image axes = the UTM grid).
    The truth is the target's own georeferencing corrected by the measured
    global misregistration between the dates (SOURCE.md: +0.673, -1.893 px),
    checked against the median residual of the matches. The matches of each
    crop are split at random into disjoint problems of ``--real-n`` matches
    (independent problems from real match errors), told the matcher's sigma.
(c) ``seeds``: the centre over ``rng`` = 0..9 on the same problems (real and
    synth2x): its seed-to-seed standard deviation per axis against the
    standard deviation each run reports.
(d) ``edge``: 5 good correspondences among 25 (pipelines.bench_ld.run_edge):
    success (< 10 m), silent wrong, and how many wrong poses have the truth
    outside their own 99.9 % centre ellipsoid, against pycolmap and PoseLib.
(e) ``prior``: the same 5-of-25 problems with a GNSS-grade navigation prior
    (centre +- 5 m, attitude +- 2 deg per axis, drawn around the truth);
    with ``locate(..., prior=)`` when it takes one.

Coverage of the 95 % interval is counted per axis (|error| <= 1.96 std for
X, Y, Z, heading, pitch, roll) and for the 3-D centre ellipsoid (chi-square
3 dof).

The problem families are modules of this package (``real``, ``synth``,
``edge``; ``common``: a problem, one run, coverage and the tables).

Usage::

    python -m pipelines.bench_honest                       # everything, default sizes
    python -m pipelines.bench_honest --parts real seeds    # some of it
    python -m pipelines.bench_honest --synth-trials 40 --edge-trials 40

References
----------
Fischler & Bolles (1981), Sec. IV.A steps (5)-(6) and Sec. IV.E (standard
deviations of the camera parameters).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from pipelines.bench_honest.common import coverage, coverage_table, run_locate, seed_spread, \
    seeds_table
from pipelines.bench_honest.edge import edge_part, edge_rows_table, moves_table, prior_part
from pipelines.bench_honest.real import load_real_frames, real_problems
from pipelines.bench_honest.synth import synth2x_problems, synth_problems
from pipelines.bench_ld import ROOT, machine_line

PARTS = ("synth", "synth2x", "real", "seeds", "edge", "prior")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--parts", nargs="*", default=list(PARTS), choices=PARTS)
    ap.add_argument("--synth-trials", type=int, default=25,
                    help="problems per synth2x cell (2 views x N 25, 100 x 20, 50 %%)")
    ap.add_argument("--real-n", type=int, nargs="*", default=[30, 60, 100],
                    help="matches per real problem (disjoint groups of each crop)")
    ap.add_argument("--seed-problems", type=int, default=4,
                    help="real problems of each size for the seed spread (and 16 synth2x ones)")
    ap.add_argument("--edge-trials", type=int, default=40, help="5-of-25 problems per view")
    ap.add_argument("--grid-trials", type=int, default=10,
                    help="problems per peer-grid cell for the prior's pull on good frames")
    ap.add_argument("--seed", type=int, default=2026)
    ap.add_argument("--json", type=Path, default=ROOT / "out" / "bench_honest.json")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    out: dict = {"args": {k: str(v) for k, v in vars(args).items()}}
    parts = []
    frames = None
    if {"real", "seeds"} & set(args.parts):
        frames = load_real_frames(args.json.with_name("bench_honest_sentinel2.npz"))
        lines = []
        for k, fr in enumerate(frames):
            c = fr.correct
            ratio = np.linalg.norm(fr.error_px[c], axis=1) / (np.sqrt(2) * fr.sigma[c])
            lines.append(f"| f{k} {fr.crop} | {len(c)} | {int(c.sum())} "
                         f"| {fr.median_shift_px[0]:+.2f}, {fr.median_shift_px[1]:+.2f} "
                         f"| {np.median(fr.sigma[c]):.2f} "
                         f"| {np.sqrt(np.mean(ratio ** 2)):.2f} |")
        parts.append("Sentinel-2 crops: matches, correct ones (within 1.5 px of the "
                     "misregistration), their median residual (px; SOURCE.md: +0.67, -1.89), "
                     "the matcher's median sigma and the RMS of true error / claimed sigma "
                     "per axis:\n\n| crop (col, row, width, height) | matches | correct | median shift "
                     "| median sigma | RMS error / sigma |\n|---|---:|---:|---|---:|---:|\n"
                     + "\n".join(lines) + "\n")
    groups: dict[str, dict] = {}
    if "synth" in args.parts:
        probs = synth_problems(args.grid_trials, args.seed, noise_px=1.0, told=None,
                               sizes=(25, 100, 1000), ratios=(0.2, 0.5, 0.8))
        runs = [run_locate(p, i) for i, p in enumerate(probs)]
        for n in (25, 100, 1000):
            groups[f"synth N={n} (1 px, sigma not given)"] = coverage(
                [r for r in runs if f" N={n} " in r.problem + " "])
        groups["synth all 18 cells"] = coverage(runs)
    if "synth2x" in args.parts:
        probs = synth2x_problems(args.synth_trials, args.seed)
        runs = [run_locate(p, i) for i, p in enumerate(probs)]
        for name in dict.fromkeys(p.name for p in probs):
            groups[name] = coverage([r for r in runs if r.problem == name])
        groups["synth2x all"] = coverage(runs)
    if "real" in args.parts:
        for n in args.real_n:
            for truth in ("complement", "global"):
                probs = real_problems(frames, n, args.seed, truth)
                runs = [run_locate(p, i) for i, p in enumerate(probs)]
                groups[f"real N={n}, {truth} truth"] = coverage(runs)
    if groups:
        out["coverage"] = groups
        parts.append("95 % coverage per axis (|error| <= 1.96 std), of the 3-D centre "
                     "ellipsoid, success and poses with a false member:\n\n"
                     + coverage_table(groups))
    if "seeds" in args.parts:
        probs = (real_problems(frames, 30, args.seed)[:args.seed_problems]
                 + real_problems(frames, 100, args.seed)[:args.seed_problems]
                 + synth2x_problems(2, args.seed))
        rows = seed_spread(probs)
        out["seeds"] = rows
        parts.append("Seed-to-seed spread of the centre (rng = 0..9) against the reported "
                     "std:\n\n" + seeds_table(rows))
    if "edge" in args.parts:
        rows, outside = edge_part(args.edge_trials, args.seed)
        out["edge"] = {"rows": rows, "outside": outside}
        parts.append(f"5 good among 25 ({args.edge_trials} problems per view):\n\n"
                     + edge_rows_table(rows, outside))
    if "prior" in args.parts:
        pgroups, moves = prior_part(args.edge_trials, args.grid_trials, args.seed)
        out["prior"] = {"groups": pgroups, "moves": moves}
        outside = "; ".join(f"{k}: {v['wrong_outside_999']}" for k, v in pgroups.items()
                            if "wrong_outside_999" in v)
        parts.append("5 good among 25 with a GNSS-grade prior (centre 5 m, attitude 2 deg per "
                     "axis, drawn around the truth): coverage and success as above\n\n"
                     + coverage_table(pgroups)
                     + f"\nPoses >= 10 m off with the truth outside their 99.9 % ellipsoid: "
                     f"{outside}.\n\nWell-determined frames (peer-grid problems): how far the "
                     "same prior moves the centre, in units of the std without it:\n\n"
                     + moves_table(moves))
    wall = time.perf_counter() - t0
    command = "python -m pipelines.bench_honest" + "".join(
        f" {a}" for a in (argv if argv is not None else sys.argv[1:]))
    report = f"Command: `{command}` ({wall / 60:.1f} min wall). {machine_line()}.\n\n" \
        + "\n".join(parts)
    print(report)
    out["wall_s"] = wall
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(out, indent=1, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
