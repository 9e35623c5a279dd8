"""Benchmark of the front end on real frame/reference pairs (docs/frontend.md, "Real pairs").

For each real pair of :mod:`pipelines.real_pairs` (a real frame with a known
pose against a reference ortho of another date and/or sensor) and each
matcher setting: landmarks selected from the reference ortho + DEM, the
frame matched from a navigation prior drawn around the true pose, RANSAC/LD
(:func:`aerial_ldp.locate`) on the matches. Reported per pair and matcher:
landmarks visible (true projection inside the frame), matched, correct
(within the pair's tolerance of the true projection), the rejection reasons,
the pose error (centre, m; rotation, deg) and the gross errors left in the
final consensus.

Truth scores only, after the fact; the matcher sees the frame, the camera,
the prior and the database.

Run: ``python -m pipelines.bench_real [--priors 2] [--json] [--cases ngi-qb2,s2]``.

References
----------
Fischler & Bolles (1981), Sec. IV.A, Sec. IV.E.
"""

from __future__ import annotations

import argparse
import json
import time

import cv2
import numpy as np

from aerial_ldp.camera import Pose, heading_pitch_roll
from aerial_ldp.frontend import LandmarkOptions, MatchOptions, NavPrior, select_landmarks
from aerial_ldp.georef.passes import PassOptions, match_and_locate, pose_prior_of

# matcher settings compared (fresh options: min_score follows the similarity); each runs
# as the batch does (aerial_ldp.georef.passes: match, locate, match again from the pose)
# unless it gives its own `passes` (PassOptions; "one pass": the matcher once, RANSAC/LD once)
MATCHERS = {
    "auto (default)": dict(),
    "res off": dict(match_resolution=False),
    "res tol 1.5": dict(resolution_tolerance_px=1.5),
    "res tol 2": dict(resolution_tolerance_px=2.0),
    "one pass": dict(passes=PassOptions.single()),
    "window >= 0": dict(min_search_px=0.0),
    "window >= 8": dict(min_search_px=8.0),
    "window >= 16": dict(min_search_px=16.0),
    "narrow cfog": dict(passes=PassOptions(narrow_similarity="cfog")),
    "wide narrow auto": dict(passes=PassOptions(wide_narrow_similarity=None)),
    "ncc": dict(similarity="ncc"),
    "ncc one pass": dict(similarity="ncc", passes=PassOptions.single()),
    "cfog": dict(similarity="cfog"),
    "cfog 0.3": dict(similarity="cfog", min_score=0.3),
    "cfog+res": dict(similarity="cfog", match_resolution=True),
    "cfog+res+c3": dict(similarity="cfog", match_resolution=True, coarse_candidates=3),
    "cfog+res+c3+mp": dict(similarity="cfog", match_resolution=True, coarse_candidates=3,
                           max_peaks=3),
}
# navigation priors per kind of pair: (centre sigma m, attitude sigma deg)
PRIORS = {"ngi": (30.0, 0.5), "s2": (30.0, 0.1), "synth": (5.0, 2.0), "odm": (5.0, 2.0)}
# the ODM orthos (0.25 m, from one oblique frame each) have small valid areas over
# a DSM of trees and roofs: smaller chips, closer and flatter landmarks
ODM_LANDMARKS = dict(chip_px=65, feature_px=31, min_distance_px=20, max_relief_m=1.5,
                     search_radius_m=15.0)
# the wide prior at UAV height, tried on the synthetic frames (250 m up) and
# the ODM frames (100 m up)
WIDE_PRIOR = (20.0, 6.0)
# the true pose as the prior (`--oracle`): the matcher's ceiling on a pair, what its
# appearance allows once the search is not in the way (the pose is then the prior's)
ORACLE_PRIOR = (0.05, 0.01)


def _positive(text: str) -> float:
    value = float(text)
    if not 0 < value < np.inf:
        raise argparse.ArgumentTypeError(f"{text!r} is not a positive number")
    return value


def draw_prior(pose: Pose, rng, sigma_m: float, sigma_deg: float) -> NavPrior:
    hpr = heading_pitch_roll(pose)
    return NavPrior(pose.center + rng.normal(0, sigma_m, 3),
                    hpr + np.radians(rng.normal(0, sigma_deg, 3)), sigma_m, np.radians(sigma_deg))


def evaluate(case, db, prior: NavPrior, opt: MatchOptions, rng, permanent=None,
             ld_prior: bool = False, passes: PassOptions | None = None) -> dict:
    """Match one frame, solve (:func:`aerial_ldp.georef.passes.match_and_locate`,
    default RANSAC/LD options), and score against the truth.

    ``permanent`` (N,) bool (synthetic pairs): also count the visible permanent
    landmarks and how many of them were matched correctly. ``ld_prior``:
    RANSAC/LD as ``aerial-ldp georef`` runs it, with the navigation prior
    (a weak pose from 4-5 members, docs/ld.md "Honest poses") from 4 matches;
    else without the prior, from 6.
    """
    X = db.points_enu(case.frame)
    # the true image of each landmark: the true pose through the true camera
    truth_uv = (case.truth_camera or case.camera).project(X, case.pose)
    # visible: the true image at least half a coarse template inside the frame (what
    # the matcher can search without its window leaving the frame)
    visible = case.camera.contains(np.nan_to_num(truth_uv, nan=-1e9),
                                   margin=opt.coarse_template_px / 2)
    nav = pose_prior_of(prior) if ld_prior else None
    t0 = time.perf_counter()
    solved = match_and_locate(case.image, case.camera, prior, db, case.frame, match_options=opt,
                              pose_prior=nav, rng=rng, options=passes,
                              camera_sigma=case.camera_sigma)
    t_match = time.perf_counter() - t0
    m, ld = solved.matches, solved.ld
    idx = np.searchsorted(db.ids, m.ids)
    d = m.pixels - truth_uv[idx]
    err = np.linalg.norm(d, axis=1)
    # the pair's tolerance with the truth's own accuracy in pixels at each landmark
    tol = case.tolerance_at(X)[idx]
    correct = err < tol
    # a DEM height error moves the truth along the epipolar line of the frame and the
    # reference's source image, never across it: the part of an error across the line is
    # the matcher's, the part along it may be the DEM's (the height error it implies)
    par = case.epipolar_at(case.frame.crs_from_enu(X), X)[idx]
    with np.errstate(invalid="ignore", divide="ignore"):
        along_unit = par / np.linalg.norm(par, axis=1, keepdims=True)
        across = np.abs(d[:, 0] * along_unit[:, 1] - d[:, 1] * along_unit[:, 0])
        dh = np.sum(d * par, axis=1) / np.sum(par * par, axis=1)  # the height error it implies
    row = {"visible": int(visible.sum()), "matched": len(m), "correct": int(correct.sum()),
           "gross": int((~correct).sum()), "reasons": m.rejection_counts(),
           "match_s": round(t_match, 3), "stats": m.stats, "passes": solved.passes,
           "camera_fit": solved.camera_fit}
    if permanent is not None:
        row["permanent_visible"] = int((visible & permanent).sum())
        row["permanent_correct"] = int((correct & permanent[idx] & visible[idx]).sum())
    if correct.any():
        # calibration of the expected error on the correct matches
        row["err_over_sigma_rms"] = float(np.sqrt(np.mean((err[correct] / m.sigma_px[correct]) ** 2)))
    if len(correct):
        row["median_err_correct_px"] = float(np.median(err[correct])) if correct.any() else None
        if case.reference_los is not None and correct.any():
            row["median_across_correct_px"] = float(np.nanmedian(across[correct]))
    row.update(ok=False, centre_err_m=None, rot_err_deg=None, consensus=0, consensus_gross=0)
    if ld is not None:
        if ld.ok:
            row.update(ok=True,
                       centre_err_m=float(np.linalg.norm(ld.pose.center - case.pose.center)),
                       rot_err_deg=float(np.degrees(ld.pose.rotation_angle_to(case.pose))),
                       consensus=int(ld.num_consensus), weak=bool(ld.weak),
                       consensus_gross=int(np.sum(ld.consensus & ~correct)),
                       consensus_gross_err_px=np.round(err[ld.consensus & ~correct], 1).tolist(),
                       # across the epipolar line (px), and the DEM height error (m) along it
                       consensus_gross_across_px=np.round(
                           across[ld.consensus & ~correct], 2).tolist(),
                       consensus_gross_dh_m=np.round(dh[ld.consensus & ~correct], 2).tolist(),
                       # several peaks of one landmark in the consensus
                       consensus_dup=int(ld.num_consensus - len(np.unique(m.ids[ld.consensus]))),
                       std_centre_m=float(np.linalg.norm([ld.std[k] for k in ("X", "Y", "Z")]))
                       if ld.std else None)
    return row


def run(priors: int = 2, seed: int = 0, cases: list[str] | None = None,
        matchers: list[str] | None = None, count: int = 120, root=None,
        synth_seeds=(0, 1, 2, 3, 4, 5), wide: bool = True, min_distance_px: int = 40,
        ld_prior: bool = False, oracle: bool = False, default_landmarks: bool = False,
        frame_gsd_m: float | None = None) -> dict:
    from data_synth.another_date import permanent_landmarks
    from pipelines.real_odm import odm_cases
    from pipelines.real_pairs import ngi_cases, s2_cases, synthetic_cases

    cv2.setNumThreads(1)
    out = {"pairs": {}, "priors": {k: {"sigma_m": v[0], "sigma_deg": v[1]} for k, v in PRIORS.items()}}
    # the LandmarkOptions of each kind of pair, so that two runs' files can be told apart
    landmark_settings = out["landmarks"] = {}
    wanted = lambda kind: not cases or any(c == kind or c.startswith(kind + " ")  # noqa: E731
                                           for c in cases)
    todo = []
    if wanted("ngi-qb2") or wanted("ngi-ngi"):
        todo += ngi_cases(root, qb2=wanted("ngi-qb2"), across=wanted("ngi-ngi"))
    if wanted("s2"):
        todo += s2_cases(root)
    if wanted("odm"):
        todo += odm_cases(root)
    if wanted("odm-soft"):
        todo += odm_cases(root, soft=True)
    if wanted("odm-pair"):
        todo += odm_cases(root, mosaic=False)
    if wanted("odm-exif"):
        todo += odm_cases(root, exif_prior=True)
    if wanted("odm-dji"):
        todo += odm_cases(root, exif_prior=True, calibration="dji")
    if wanted("odm-approx"):
        todo += odm_cases(root, exif_prior=True, calibration="exif")
    if wanted("synth-date"):
        todo += synthetic_cases(synth_seeds, changed=True)
    if wanted("synth-same"):
        todo += synthetic_cases(synth_seeds[:2], changed=False)
    for case in todo:
        kind = case.name.split()[0]
        # a kind ("odm" is not "odm-pair"), or a pair by the start of its name
        if cases and not any(c == kind or (" " in c and case.name.startswith(c)) for c in cases):
            continue
        lm = dict(count=3 * count if kind.startswith("synth") else count,
                  min_distance_px=min_distance_px)
        if kind.startswith("odm"):
            # `--default-landmarks` and `--frame-gsd-m` measure what a user gets with the
            # landmarks' defaults (but the count), alone or scaled for the frames' pixel,
            # instead of the settings tuned by hand for these mosaics
            lm = (dict(count=200, frame_gsd_m=frame_gsd_m)
                  if default_landmarks or frame_gsd_m is not None
                  else dict(lm, **ODM_LANDMARKS, count=200))
            landmark_settings[kind] = lm
        db = select_landmarks(case.ortho, case.dem, height=case.height,
                              options=LandmarkOptions(**lm))
        permanent = (permanent_landmarks(case.two_dates, db) if hasattr(case, "two_dates")
                     else None)
        levels = [("", PRIORS[kind.split("-")[0]])]
        if (kind.startswith("synth") or kind in ("odm", "odm-pair", "odm-soft")) and wide:
            levels.append((f" wide ({WIDE_PRIOR[0]:g} m, {WIDE_PRIOR[1]:g} deg)", WIDE_PRIOR))
        if oracle:
            levels.append((" oracle (the true pose as the prior)", ORACLE_PRIOR))
        if case.nav is not None:  # the frame's own prior (EXIF), not one drawn
            levels = [(" (EXIF prior)", None)]
        for suffix, level in levels:
            rng = np.random.default_rng([seed, sum(map(ord, case.name))])
            drawn = ([case.nav] if level is None else
                     [draw_prior(case.pose, rng, *level) for _ in range(priors)])
            rows = {}
            for name in matchers or MATCHERS:
                kw = dict(MATCHERS[name])
                passes = kw.pop("passes", None)  # PassOptions; None: the batch's
                opt = MatchOptions(**kw)
                rows[name] = [evaluate(case, db, p, opt, np.random.default_rng(seed + k), permanent,
                                       ld_prior, passes)
                              for k, p in enumerate(drawn)]
            out["pairs"][case.name + suffix] = {"note": case.note, "landmarks": len(db),
                                                "pose_fit_rms_px": case.pose_fit_rms_px,
                                                "tolerance_px": case.tolerance_px, "rows": rows}
    return out


def permanence_table(seeds=(0, 1, 2, 3, 4, 5), count: int = 360) -> list[dict]:
    """Per two-date world: landmarks and permanent ones without and with
    ``LandmarkOptions(permanent=True)`` (RGB reference)."""
    from pyproj import CRS

    from aerial_ldp.io.raster import Raster, to_gray
    from data_synth.another_date import make_two_dates, permanent_landmarks

    out = []
    for seed in seeds:
        two = make_two_dates(size_m=(700.0, 700.0), seed=seed)
        ref = two.reference
        crs = CRS.from_user_input(ref.crs)
        ortho = Raster(to_gray(ref.ortho), ref.ortho_transform, crs)
        dem = Raster(ref.dem, ref.dem_transform, crs)
        plain = select_landmarks(ortho, dem, options=LandmarkOptions(count=count))
        perm = select_landmarks(ortho, dem, options=LandmarkOptions(count=count, permanent=True),
                                colour=ref.ortho)
        out.append({"seed": seed, "landmarks": len(plain),
                    "permanent": int(permanent_landmarks(two, plain).sum()),
                    "landmarks_with_tests": len(perm),
                    "permanent_with_tests": int(permanent_landmarks(two, perm).sum()),
                    "dropped": perm.meta["impermanent_rejected"]})
    return out


def _summary(rows: list[dict]) -> dict:
    """Means over the priors of a pair (counts), medians of the pose errors."""
    n = len(rows)
    ok = [r for r in rows if r["ok"]]
    med = lambda key: float(np.median([r[key] for r in ok])) if ok else float("nan")  # noqa: E731
    calib = [r["err_over_sigma_rms"] for r in rows if "err_over_sigma_rms" in r]
    reasons: dict = {}
    for r in rows:
        for k, v in r["reasons"].items():
            if k != "outside frame":
                reasons[k] = reasons.get(k, 0) + v
    return {
        "visible": sum(r["visible"] for r in rows) / n, "matched": sum(r["matched"] for r in rows) / n,
        "correct": sum(r["correct"] for r in rows) / n, "gross": sum(r["gross"] for r in rows) / n,
        "solved": f"{len(ok)}/{n}", "centre_m": med("centre_err_m"), "std_m": med("std_centre_m"),
        "rot_deg": med("rot_err_deg"),
        "cons_gross": sum(r["consensus_gross"] for r in ok),
        # a false pose: further from the truth than 3 of its own standard deviations
        "false_pose": sum(1 for r in ok if r["centre_err_m"] > 3 * r["std_centre_m"]),
        "permanent": (f"{sum(r['permanent_correct'] for r in rows)}/"
                      f"{sum(r['permanent_visible'] for r in rows)}"
                      if "permanent_visible" in rows[0] else ""),
        "err_sigma": float(np.median(calib)) if calib else float("nan"),
        "reasons": reasons,
    }


_COLUMNS = ("pair", "matcher", "visible", "matched", "correct", "gross", "solved", "centre err m",
            "centre std m", "rot err deg", "gross in consensus", "false pose", "permanent",
            "err/sigma", "rejections (not outside frame)")


def print_table(out: dict, markdown: bool = False) -> None:
    """One row per pair and matcher (means over the priors drawn)."""
    print("priors (centre sigma m, attitude sigma deg): "
          + ", ".join(f"{k} {v['sigma_m']} m {v['sigma_deg']} deg" for k, v in out["priors"].items()))
    rows = []
    for pair, p in out["pairs"].items():
        for name, got in p["rows"].items():
            s = _summary(got)
            rows.append([pair, name, f"{s['visible']:.1f}", f"{s['matched']:.1f}",
                         f"{s['correct']:.1f}", f"{s['gross']:.1f}", s["solved"],
                         f"{s['centre_m']:.2f}", f"{s['std_m']:.2f}", f"{s['rot_deg']:.3f}",
                         str(s["cons_gross"]), str(s["false_pose"]), s["permanent"],
                         f"{s['err_sigma']:.2f}",
                         ", ".join(f"{k} {v}" for k, v in sorted(s["reasons"].items()))])
    if markdown:
        print("| " + " | ".join(_COLUMNS) + " |")
        print("|" + "---|" * len(_COLUMNS))
        for r in rows:
            print("| " + " | ".join(r) + " |")
        return
    widths = [max(len(c), *(len(r[i]) for r in rows)) if rows else len(c)
              for i, c in enumerate(_COLUMNS[:-1])]
    print("  ".join(c.rjust(w) for c, w in zip(_COLUMNS[:-1], widths, strict=True)) + "  rejections")
    for r in rows:
        print("  ".join(v.rjust(w) for v, w in zip(r[:-1], widths, strict=True)) + "  " + r[-1])


def pooled_table(out: dict, markdown: bool = False) -> None:
    """Sums per kind of pair (``ngi-qb2``, ``ngi-ngi``, ``s2``, ``synth-date``,
    ``synth-same``, and their wide-prior rows) and matcher."""
    acc: dict = {}
    for pair, p in out["pairs"].items():
        group = pair.split()[0] + (" wide prior" if "wide" in pair else
                                   " oracle prior" if "oracle" in pair else "")
        for name, rows in p["rows"].items():
            a = acc.setdefault((group, name), dict(runs=0, solved=0, visible=0, correct=0,
                                                   gross=0, cons_gross=0, false_pose=0,
                                                   perm_visible=0, perm_correct=0,
                                                   across=[], dh=[]))
            for r in rows:
                a["runs"] += 1
                a["visible"] += r["visible"]
                a["correct"] += r["correct"]
                a["gross"] += r["gross"]
                a["perm_visible"] += r.get("permanent_visible", 0)
                a["perm_correct"] += r.get("permanent_correct", 0)
                if r["ok"]:
                    a["solved"] += 1
                    a["cons_gross"] += r["consensus_gross"]
                    a["across"] += [x for x in r.get("consensus_gross_across_px", [])
                                    if x == x]  # NaN: no line of sight for the reference
                    a["dh"] += [abs(h) for h in r.get("consensus_gross_dh_m", []) if h == h]
                    a["false_pose"] += int(r["centre_err_m"] > 3 * r["std_centre_m"])
    cols = ("pairs", "matcher", "frames solved", "correct / visible", "gross matches",
            "gross in consensus", "their error across the epipolar line, px",
            "the DEM error along it, m",
            "false poses", "permanent correct / visible")
    lines = []
    for (group, name), a in acc.items():
        perm = (f"{a['perm_correct']}/{a['perm_visible']} ({a['perm_correct'] / a['perm_visible']:.0%})"
                if a["perm_visible"] else "")
        lines.append([group, name, f"{a['solved']}/{a['runs']}", f"{a['correct']}/{a['visible']}",
                      str(a["gross"]), str(a["cons_gross"]),
                      f"{min(a['across']):.1f}-{max(a['across']):.1f}" if a["across"] else "",
                      f"{min(a['dh']):.1f}-{max(a['dh']):.1f}" if a["dh"] else "",
                      str(a["false_pose"]), perm])
    if markdown:
        print("| " + " | ".join(cols) + " |")
        print("|" + "---|" * len(cols))
        for row in lines:
            print("| " + " | ".join(row) + " |")
        return
    widths = [max(len(c), *(len(r[i]) for r in lines)) if lines else len(c)
              for i, c in enumerate(cols)]
    print("  ".join(c.rjust(w) for c, w in zip(cols, widths, strict=True)))
    for row in lines:
        print("  ".join(v.rjust(w) for v, w in zip(row, widths, strict=True)))


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--priors", type=int, default=2, help="Priors drawn per pair.")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--cases", default=None,
                    help="Comma-separated kinds of pair (ngi-qb2, ngi-ngi, s2, odm, odm-pair, "
                         "odm-soft, odm-exif, odm-dji, odm-approx, synth-date, synth-same) or "
                         "pair names "
                         "(\"odm 0018<-mosaic\").")
    ap.add_argument("--matchers", default=None, help=f"Comma-separated, of {', '.join(MATCHERS)}.")
    ap.add_argument("--count", type=int, default=120, help="Landmarks selected per reference.")
    ap.add_argument("--min-distance-px", type=int, default=40,
                    help="Landmark spacing in reference pixels (LandmarkOptions.min_distance_px).")
    ap.add_argument("--no-wide", action="store_true",
                    help=f"Skip the wide prior {WIDE_PRIOR} on the synthetic and ODM frames.")
    ap.add_argument("--oracle", action="store_true",
                    help="Also match every pair from the true pose (0.05 m, 0.01 deg): the "
                         "matcher's ceiling on it, search aside.")
    ap.add_argument("--ld-prior", action="store_true",
                    help="RANSAC/LD as aerial-ldp georef runs it: with the navigation prior, "
                         "from 4 matches (default: no prior, from 6).")
    ap.add_argument("--default-landmarks", action="store_true",
                    help="The ODM pairs with LandmarkOptions' defaults (but count=200), not "
                         "the settings for UAV mosaics (ODM_LANDMARKS).")
    ap.add_argument("--frame-gsd-m", type=_positive, default=None,
                    help="The ODM pairs with LandmarkOptions' defaults (but count=200) scaled "
                         "for frames of this GSD (LandmarkOptions.frame_gsd_m; the DJI frames: "
                         "0.12 m at their centre), not ODM_LANDMARKS.")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--table", default=None, help="Print the table of a --json output file.")
    ap.add_argument("--markdown", action="store_true", help="The table as Markdown.")
    ap.add_argument("--pooled", action="store_true",
                    help="Sums per kind of pair and matcher instead of one row per pair.")
    ap.add_argument("--permanence", action="store_true",
                    help="Only the permanence tests on the two-date worlds.")
    args = ap.parse_args(argv)
    if args.permanence:
        for row in permanence_table():
            print(row)
        return
    if args.table:
        with open(args.table) as fh:
            out = json.load(fh)
        (pooled_table if args.pooled else print_table)(out, args.markdown)
        return
    out = run(args.priors, args.seed, args.cases.split(",") if args.cases else None,
              args.matchers.split(",") if args.matchers else None, args.count,
              wide=not args.no_wide, min_distance_px=args.min_distance_px,
              ld_prior=args.ld_prior, oracle=args.oracle,
              default_landmarks=args.default_landmarks, frame_gsd_m=args.frame_gsd_m)
    if args.json:
        print(json.dumps(out, indent=1, default=str))
        return
    (pooled_table if args.pooled else print_table)(out, args.markdown)


if __name__ == "__main__":
    main()
