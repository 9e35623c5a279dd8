"""Honest poses: do RANSAC/LD's error bars hold on matches whose errors are not what they claim?

Five measurements (issue "honest poses"), each printed as a table:

(0) ``synth``: the peer grid's own problems (1 px noise, ``sigma`` not
    given), 18 cells: the calibration the others are compared with.
(a) ``synth2x``: synthetic LDPs (data_synth.ldp, the peer grid's camera and
    terrain) whose good matches have 2 px errors while ``locate`` is told
    ``sigma = 1 px`` (the matcher's claim is half the truth).
(b) ``real``: real correspondences between two Sentinel-2 dates
    (``../shared/real/sentinel2_t33uuu``): 33 px chips of the reference date
    on a 24 px grid, matched by normalised cross-correlation into 1024 x 1024
    crops of the other date, with the front end's sub-pixel peak, ambiguity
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
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
from scipy.stats import chi2

from aerial_ldp.camera import Camera, Pose, heading_pitch_roll
from aerial_ldp.frontend import MatchOptions
from aerial_ldp.io.raster import read_raster
from aerial_ldp.frontend.peaks import second_peak_ratio, subpixel_peaks
from aerial_ldp.ld import locate
from aerial_ldp.solvers.resection import resection
from data_synth.ldp import make_ldp
from pipelines.bench_ld import ROOT, VIEWS, machine_line, problem_rng, run_edge, summarise

PARTS = ("synth", "synth2x", "real", "seeds", "edge", "prior")
AXES = ("X", "Y", "Z", "heading", "pitch", "roll")
Z95 = 1.959963984540054
Q95_3 = float(chi2.ppf(0.95, 3))
Q999_3 = float(chi2.ppf(0.999, 3))

# --------------------------------------------------------------------------- real data

SENTINEL = "sentinel2_t33uuu"
REF_FILE = "ref_S2A_20160608T153121_T33UUU_sub.jp2"
TGT_FILE = "tgt_S2A_20160529T153631_T33UUU_sub.jp2"
# SOURCE.md: target against reference, whole-window NCC (clear window), pixels (x, y).
MISREGISTRATION_PX = np.array([0.673, -1.893])
CORRECT_PX = 1.5  # SOURCE.md: a correspondence is correct within ~1.5 px of the shift
FRAME_PX = 1024
ALTITUDE_M = 10000.0
GSD_M = 10.0
# Crop origins (target pixels, col, row) inside the area both dates cover.
FRAME_ORIGINS = ((0, 449), (832, 449), (0, 1473), (832, 1473))


def real_dir() -> Path:
    """``../shared/real`` beside the repository root, else ``/work/shared/real``."""
    here = ROOT.parent / "shared" / "real"
    return here if here.is_dir() else Path("/work/shared/real")


@dataclass
class RealFrame:
    """The matches of one crop of the target date, with the truth."""

    origin: tuple[int, int]
    camera: Camera
    pose_true: Pose
    points_world: np.ndarray  # (M, 3) UTM grid minus the crop centre, Z = 0
    pixels: np.ndarray        # (M, 2) measured, frame pixels
    sigma: np.ndarray         # (M,) the matcher's expected error, px
    score: np.ndarray         # (M,) NCC
    error_px: np.ndarray      # (M, 2) measured minus true (misregistration removed)
    median_shift_px: np.ndarray = field(default_factory=lambda: np.zeros(2))

    @property
    def correct(self) -> np.ndarray:
        return np.linalg.norm(self.error_px, axis=1) <= CORRECT_PX


def match_real_frame(ref, tgt, origin, *, spacing: int = 24, radius: int = 24,
                     options: MatchOptions | None = None) -> RealFrame:
    """NCC matches of reference chips into one crop of the target date.

    The chip of each grid landmark is searched in a window of +-``radius`` px
    around the position the target's georeferencing predicts; the peak is
    graded as the front end grades it (sub-pixel fit, second-peak ratio,
    ``error_floor_px`` / ``error_scale`` expected error).
    """
    # this matcher is NCC (cv2.matchTemplate below): its score floor and error scale
    opt = options or MatchOptions(similarity="ncc")
    half = opt.template_px // 2
    c0, r0 = origin
    frame = tgt.data[r0:r0 + FRAME_PX, c0:c0 + FRAME_PX].astype(np.float32)
    ref_img = ref.data.astype(np.float32)
    cam = Camera(FRAME_PX, FRAME_PX, ALTITUDE_M / GSD_M)
    # frame pixel (continuous) -> UTM of the target's georeferencing
    t = tgt.transform
    e_ul, n_ul = t.c + t.a * c0, t.f + t.e * r0
    e_mid, n_mid = e_ul + GSD_M * FRAME_PX / 2, n_ul - GSD_M * FRAME_PX / 2
    # landmarks: reference pixel centres of a grid over the crop's footprint
    g = np.arange(radius + half + 1, FRAME_PX - radius - half - 1, spacing) + 0.5
    fu, fv = np.meshgrid(g, g)
    fu, fv = fu.ravel(), fv.ravel()
    col_r, row_r = ref.pixel_from_xy(e_ul + GSD_M * fu, n_ul - GSD_M * fv)
    ci, ri = np.floor(col_r).astype(int), np.floor(row_r).astype(int)
    H, W = ref_img.shape
    keep = (ci - half >= 0) & (ri - half >= 0) & (ci + half < W) & (ri + half < H)
    pts, pix, sig, sco, pred = [], [], [], [], []
    for u, v, i, j in zip(fu[keep], fv[keep], ci[keep], ri[keep], strict=True):
        tpl = ref_img[j - half:j + half + 1, i - half:i + half + 1]
        if (tpl == 0).any() or tpl.std() < opt.min_template_std:
            continue  # outside the swath, or flat
        # the landmark is the chip's centre pixel; its predicted frame pixel
        E, N = ref.transform @ (i + 0.5, j + 0.5)
        pu, pv = (E - e_ul) / GSD_M, (n_ul - N) / GSD_M
        x0, y0 = int(np.floor(pu)) - half - radius, int(np.floor(pv)) - half - radius
        x1, y1 = x0 + 2 * (half + radius) + 1, y0 + 2 * (half + radius) + 1
        if x0 < 0 or y0 < 0 or x1 > FRAME_PX or y1 > FRAME_PX:
            continue
        win = frame[y0:y1, x0:x1]
        if (win == 0).any():
            continue
        surf = cv2.matchTemplate(win, tpl, cv2.TM_CCOEFF_NORMED)
        _, best, _, (bx, by) = cv2.minMaxLoc(surf)
        if best < opt.min_score or not (0 < bx < surf.shape[1] - 1 and 0 < by < surf.shape[0] - 1):
            continue
        if second_peak_ratio(surf, opt.exclusion_px) > opt.max_ambiguity:
            continue
        off, curv = subpixel_peaks(surf[by - 1:by + 2, bx - 1:bx + 2][None])
        with np.errstate(divide="ignore"):
            s = float(np.sqrt(opt.error_floor_px ** 2
                              + opt.error_scale ** 2 * (1 - best) / max(curv[0], 1e-12)))
        # template centre (its centre pixel's centre) in continuous frame pixels
        mu, mv = x0 + bx + off[0, 0] + half + 0.5, y0 + by + off[0, 1] + half + 0.5
        pts.append((E - e_mid, N - n_mid, 0.0))
        pix.append((mu, mv))
        pred.append((pu, pv))
        sig.append(s)
        sco.append(best)
    pts, pix, pred = np.array(pts), np.array(pix), np.array(pred)
    resid = pix - pred
    # the truth: the target's georeferencing shifted by the misregistration
    # (x east, y down: a +x / -y shift of the image content moves the centre
    # -x east / -y north, see the docstring of true_pose_of_frame)
    pose = true_pose_of_frame(MISREGISTRATION_PX)
    err = resid - MISREGISTRATION_PX
    good = np.linalg.norm(err, axis=1) <= CORRECT_PX
    med = np.median(resid[good], axis=0) if good.any() else np.full(2, np.nan)
    return RealFrame(origin, cam, pose, pts, pix, np.array(sig), np.array(sco), err, med)


def true_pose_of_frame(shift_px: np.ndarray) -> Pose:
    """Nadir pose of a crop whose image content sits ``shift_px`` from its georeferencing.

    Camera axes x = east, y = south, z = down; a landmark at (E, N) relative
    to the crop centre projects to ``(E - Cx) / 10 + 512`` etc. (1 px = 10 m at any altitude: f = H / 10 m);; content
    shifted by (+dx, +dy) px means the centre is at (-10 dx, +10 dy) m.
    """
    R = np.diag([1.0, -1.0, -1.0])
    C = np.array([-GSD_M * shift_px[0], GSD_M * shift_px[1], ALTITUDE_M])
    return Pose.from_center(R, C)


_FIELDS = ("X", "uv", "s", "q", "e", "m")


def load_real_frames(cache: Path | None = None, *, spacing: int = 24,
                     radius: int = 24) -> list[RealFrame]:
    """The matches of every crop (cached as .npz next to the JSON output).

    The cache is used only if it was made with the same crops, grid spacing
    and search radius (and this module's matcher: delete it after changing
    :func:`match_real_frame`).
    """
    key = np.array([spacing, radius, *np.ravel(FRAME_ORIGINS)], dtype=float)
    if cache is not None and cache.exists():
        z = np.load(cache, allow_pickle=False)
        if "key" in z and np.array_equal(z["key"], key):
            return [RealFrame(origin, Camera(FRAME_PX, FRAME_PX, ALTITUDE_M / GSD_M),
                              true_pose_of_frame(MISREGISTRATION_PX),
                              *(z[f"{k}_{name}"] for name in _FIELDS))
                    for k, origin in enumerate(FRAME_ORIGINS)]
    base = real_dir() / SENTINEL
    ref = read_raster(base / REF_FILE, what="reference image")
    tgt = read_raster(base / TGT_FILE, what="target image")
    frames = [match_real_frame(ref, tgt, o, spacing=spacing, radius=radius)
              for o in FRAME_ORIGINS]
    if cache is not None:
        cache.parent.mkdir(parents=True, exist_ok=True)
        arrays = {f"{k}_{name}": v for k, fr in enumerate(frames)
                  for name, v in zip(_FIELDS, (fr.points_world, fr.pixels, fr.sigma, fr.score,
                                               fr.error_px, fr.median_shift_px), strict=True)}
        np.savez_compressed(cache, key=key, **arrays)
    return frames


@dataclass
class Problem:
    """One pose problem: correspondences, the sigma told to locate, the truth."""

    name: str
    points_world: np.ndarray
    pixels: np.ndarray
    sigma: np.ndarray | float | None
    camera: Camera
    pose_true: Pose
    is_good: np.ndarray
    true_sigma_px: np.ndarray | float
    # uncertainty of the truth itself (real data, complement truth): (6, 6) in
    # (X, Y, Z, theta) and (6,) standard deviations of X, Y, Z, heading, pitch, roll
    truth_cov: np.ndarray | None = None
    truth_std: np.ndarray | None = None


def real_problems(frames: list[RealFrame], n: int, seed: int,
                  truth: str = "complement") -> list[Problem]:
    """Disjoint random groups of ``n`` matches per frame (each match used once).

    ``truth="global"``: the frame's georeferencing corrected by the global
    misregistration (SOURCE.md). The two dates also differ by a small
    frame-level distortion (per-frame shifts of 0.02-0.1 px from the global
    one, a rotation of a few microradians), which no estimate from a subset
    can see; ``truth="complement"`` takes instead the least-squares pose of
    the frame's other correct matches (those more than a template away from
    every member of the group, so that no image pixel is shared), whose own
    covariance (a posteriori) is added to the estimate's when coverage is
    counted: the subset and its complement are independent measurements.
    """
    out = []
    half = MatchOptions().template_px
    for k, fr in enumerate(frames):
        order = np.random.default_rng([seed, k]).permutation(len(fr.pixels))
        for g in range(len(order) // n):
            idx = np.sort(order[g * n:(g + 1) * n])
            pose, cov, std = fr.pose_true, None, None
            if truth == "complement":
                d = np.abs(fr.pixels[:, None, :] - fr.pixels[None, idx, :]).max(axis=2)
                rest = fr.correct & (d.min(axis=1) > half)
                fit = resection(fr.pixels[rest], fr.points_world[rest], fr.camera, fr.pose_true,
                                sigma=fr.sigma[rest], covariance_scale="aposteriori")
                pose, cov = fit.pose, fit.covariance
                std = np.array([fit.std[a] for a in AXES])
            out.append(Problem(f"real N={n} f{k} g{g}", fr.points_world[idx], fr.pixels[idx],
                               fr.sigma[idx], fr.camera, pose, fr.correct[idx],
                               np.linalg.norm(fr.error_px[idx], axis=1) / np.sqrt(2), cov, std))
    return out


def synth_problems(trials: int, seed: int, *, noise_px: float = 2.0, told=1.0,
                   sizes=(25, 100), ratios=(0.2, 0.5)) -> list[Problem]:
    """Peer-grid LDPs with ``noise_px`` on the good matches; locate is told ``told`` (px or None)."""
    out = []
    tag = "synth" if noise_px == 1.0 else f"synth{noise_px:g}x"
    for view in VIEWS:
        for n in sizes:
            for ratio in ratios:
                for trial in range(trials):
                    p = make_ldp(n, ratio, view=view, noise_px=noise_px,
                                 rng=problem_rng(seed + 7, view, n, ratio, trial))
                    out.append(Problem(f"{tag} {view} N={n} out={ratio}", p.points_world,
                                       p.pixels, told, p.camera, p.pose_true, p.is_inlier,
                                       noise_px))
    return out


def synth2x_problems(trials: int, seed: int, sizes=(25, 100), ratios=(0.2, 0.5)) -> list[Problem]:
    """2 px noise on the good matches; locate is told 1 px (the claim is half the truth)."""
    return synth_problems(trials, seed, noise_px=2.0, told=1.0, sizes=sizes, ratios=ratios)


# --------------------------------------------------------------------------- measuring


@dataclass
class Run:
    """One locate call on one problem."""

    problem: str
    seed: int
    ok: bool
    weak: bool
    center: np.ndarray | None
    error: np.ndarray | None      # (6,) estimate - truth: X, Y, Z (m), heading, pitch, roll (rad)
    std: np.ndarray | None        # (6,) reported
    d2_center: float
    consensus: int
    false_members: int
    good: int
    sigma0: float
    info: dict = field(default_factory=dict)


def _angle_diff(a, b):
    return np.angle(np.exp(1j * (np.asarray(a) - np.asarray(b))))


def run_locate(p: Problem, seed: int, **kw) -> Run:
    """``locate`` on one problem (told ``p.sigma``), compared with the truth."""
    res = locate(p.points_world, p.pixels, p.camera, sigma=p.sigma, rng=seed, **kw)
    good = int(np.count_nonzero(p.is_good))
    weak = bool(getattr(res, "weak", False))
    info = {k: getattr(res, k) for k in ("variance_factor", "covariance_source") if hasattr(res, k)}
    if not res.ok:
        return Run(p.name, seed, False, weak, None, None, None, np.nan, 0, 0, good, np.nan,
                   {"reason": res.reason, **info})
    e = np.empty(6)
    e[:3] = res.center - p.pose_true.center
    e[3:] = _angle_diff(heading_pitch_roll(res.pose), heading_pitch_roll(p.pose_true))
    s = np.array([res.std[k] for k in AXES])
    cov_c = res.covariance[:3, :3]
    if p.truth_std is not None:  # the truth's own error, independent of the estimate's
        s = np.sqrt(s ** 2 + p.truth_std ** 2)
        cov_c = cov_c + p.truth_cov[:3, :3]
    ec = -e[:3]
    try:
        d2 = float(ec @ np.linalg.solve(cov_c, ec))
    except np.linalg.LinAlgError:
        d2 = np.inf
    return Run(p.name, seed, True, weak, res.center.copy(), e, s, d2, res.num_consensus,
               int(np.count_nonzero(res.consensus & ~p.is_good)), good, float(res.sigma0), info)


def coverage(runs: list[Run]) -> dict:
    """Per-axis 95 % coverage, ellipsoid coverage, success and false members."""
    got = [r for r in runs if r.ok]
    out = {"problems": len(runs), "poses": len(got)}
    if not got:
        return out
    E = np.array([r.error for r in got])
    S = np.array([r.std for r in got])
    inside = np.abs(E) <= Z95 * S
    out.update({f"cov_{a}": float(inside[:, i].mean()) for i, a in enumerate(AXES)})
    d2 = np.array([r.d2_center for r in got])
    out["cov_ellipsoid"] = float(np.mean(d2 <= Q95_3))
    out["success"] = float(np.mean([np.linalg.norm(r.error[:3]) < 10 for r in got])) * len(got) / len(runs)
    # real data: a "false" member is > 1.5 px from the truth (it may be within its claimed sigma)
    out["with_false"] = float(np.mean([r.false_members > 0 for r in got]))
    out["median_sigma0"] = float(np.nanmedian([r.sigma0 for r in got]))
    out["weak"] = int(sum(r.weak for r in got))
    out["median_err_over_std"] = [float(v) for v in np.median(np.abs(E) / S, axis=0)]
    return out


def seed_spread(problems: list[Problem], seeds=range(10), **kw) -> list[dict]:
    """Per problem: seed-to-seed std of the centre vs the median reported std."""
    rows = []
    for p in problems:
        runs = [run_locate(p, s, **kw) for s in seeds]
        got = [r for r in runs if r.ok]
        if len(got) < 2:
            rows.append({"problem": p.name, "poses": len(got)})
            continue
        C = np.array([r.center for r in got])
        spread = C.std(axis=0, ddof=1)
        rep = np.median(np.array([r.std[:3] for r in got]), axis=0)
        sizes = sorted({r.consensus for r in got})
        rows.append({"problem": p.name, "poses": len(got), "spread": spread.tolist(),
                     "reported": rep.tolist(), "ratio": (spread / rep).tolist(),
                     "consensus_sizes": sizes,
                     "max_move_over_std": float(np.max(np.abs(C - C.mean(0)) / rep))})
    return rows


def edge_part(trials: int, seed: int) -> tuple[list[dict], dict]:
    """5 good among 25: the bench_ld edge rows plus the 99.9 % ellipsoid test."""
    recs = run_edge(trials, solvers=["aerial_ldp", "pycolmap", "poselib"], seed=seed)
    rows = summarise(recs)
    wrong_outside = {}
    for r in recs:
        if r.solver == "oracle" or not np.isfinite(r.center_err_m) or r.center_err_m < 10:
            continue
        key = (r.view, r.solver)
        w = wrong_outside.setdefault(key, [0, 0])
        w[0] += 1
        w[1] += int(not (np.isfinite(r.d2_center) and r.d2_center <= Q999_3))
    return rows, {f"{v} {s}": {"wrong": w[0], "truth_outside_999": w[1]}
                  for (v, s), w in wrong_outside.items()}


PRIOR_SIGMA_M, PRIOR_SIGMA_DEG = 5.0, 2.0  # GNSS-grade: the 5 m and 2 deg


def gnss_prior(pose: Pose, rng: np.random.Generator, sigma_m: float = PRIOR_SIGMA_M,
               sigma_deg: float = PRIOR_SIGMA_DEG):
    """A navigation prior drawn around the truth: centre +- sigma_m, attitude +- sigma_deg."""
    from aerial_ldp.ld import PosePrior

    s_a = np.radians(sigma_deg)
    return PosePrior(center=pose.center + rng.normal(0, sigma_m, 3), center_sigma=np.full(3, sigma_m),
                     hpr=heading_pitch_roll(pose) + rng.normal(0, s_a, 3), hpr_sigma=np.full(3, s_a))


def edge_problems(trials: int, seed: int) -> list[tuple[Problem, object]]:
    """pipelines.bench_ld.run_edge's 5-of-25 problems, each with a GNSS-grade prior."""
    out = []
    for view in VIEWS:
        for trial in range(trials):
            p = make_ldp(25, view=view, n_inliers=5,
                         rng=np.random.default_rng([seed, 99, VIEWS.index(view), trial]))
            prob = Problem(f"5 of 25 {view}", p.points_world, p.pixels, None, p.camera,
                           p.pose_true, p.is_inlier, 1.0)
            out.append((prob, gnss_prior(p.pose_true, np.random.default_rng([seed, 98, trial]))))
    return out


def prior_part(trials: int, grid_trials: int, seed: int) -> tuple[dict, list[dict]]:
    """(e): 5-of-25 with the prior; and how far the prior moves well-determined poses."""
    groups = {}
    for view in VIEWS:
        pairs = [pp for pp in edge_problems(trials, seed) if pp[0].name.endswith(view)]
        groups[f"5 of 25 {view}, no prior"] = coverage(
            [run_locate(p, t, max_trials=10000) for t, (p, _) in enumerate(pairs)])
        runs = [run_locate(p, t, prior=q, max_trials=10000) for t, (p, q) in enumerate(pairs)]
        c = coverage(runs)
        c["wrong_outside_999"] = sum(r.ok and np.linalg.norm(r.error[:3]) >= 10
                                     and not r.d2_center <= Q999_3 for r in runs)
        groups[f"5 of 25 {view}, prior 5 m / 2 deg"] = c
    moves = []
    for view in VIEWS:
        for n in (25, 100, 1000):
            for ratio in (0.2, 0.5):
                m, ratio_sp, used = [], [], 0
                for trial in range(grid_trials):
                    p = make_ldp(n, ratio, view=view, rng=problem_rng(seed, view, n, ratio, trial))
                    a = locate(p.points_world, p.pixels, p.camera, rng=trial)
                    b = locate(p.points_world, p.pixels, p.camera, rng=trial,
                               prior=gnss_prior(p.pose_true, np.random.default_rng([seed, 97, trial])))
                    if a.ok and b.ok:
                        s = np.array([a.std[k] for k in AXES[:3]])
                        m.append(np.abs(b.center - a.center) / s)
                        used += bool(b.prior_used)
                        ratio_sp.append(s / PRIOR_SIGMA_M)
                m = np.array(m)
                moves.append({"cell": f"{view} N={n} out={ratio}", "problems": len(m),
                              "prior_used": used,
                              "median_std_over_prior": float(np.median(ratio_sp)) if len(m) else np.nan,
                              "median_move_over_std": float(np.median(m)) if len(m) else np.nan,
                              "max_move_over_std": float(m.max()) if len(m) else np.nan})
    return groups, moves


def moves_table(rows: list[dict]) -> str:
    head = ("| cell | problems | prior used | median std / prior sigma "
            "| median move / std (X, Y, Z) | largest move / std |\n"
            "|---|---:|---:|---:|---:|---:|\n")
    return head + "\n".join(f"| {r['cell']} | {r['problems']} | {r['prior_used']} "
                            f"| {r['median_std_over_prior']:.3f} "
                            f"| {r['median_move_over_std']:.3f} "
                            f"| {r['max_move_over_std']:.3f} |" for r in rows) + "\n"


# --------------------------------------------------------------------------- output


def _pct(x) -> str:
    return "-" if x is None or not np.isfinite(x) else f"{100 * x:.0f}%"


def coverage_table(groups: dict[str, dict]) -> str:
    head = ("| problems | poses | X | Y | Z | heading | pitch | roll | centre ellipsoid "
            "| success (< 10 m) | with a false member | weak | median sigma0 |\n"
            "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n")
    body = []
    for name, c in groups.items():
        if not c.get("poses"):
            body.append(f"| {name} | 0 / {c['problems']} |" + " - |" * 11)
            continue
        body.append(f"| {name} | {c['poses']} / {c['problems']} | "
                    + " | ".join(_pct(c[f"cov_{a}"]) for a in AXES)
                    + f" | {_pct(c['cov_ellipsoid'])} | {_pct(c['success'])} "
                    f"| {_pct(c['with_false'])} | {c['weak']} | {c['median_sigma0']:.2f} |")
    return head + "\n".join(body) + "\n"


def seeds_table(rows: list[dict]) -> str:
    head = ("| problem | poses | spread X / Y / Z (m) | reported std X / Y / Z (m) "
            "| spread / std | consensus sizes |\n|---|---:|---|---|---|---|\n")
    body = []
    for r in rows:
        if "spread" not in r:
            body.append(f"| {r['problem']} | {r['poses']} | - | - | - | - |")
            continue
        body.append(f"| {r['problem']} | {r['poses']} | "
                    + " / ".join(f"{v:.2f}" for v in r["spread"]) + " | "
                    + " / ".join(f"{v:.2f}" for v in r["reported"]) + " | "
                    + " / ".join(f"{v:.2f}" for v in r["ratio"])
                    + f" | {', '.join(map(str, r['consensus_sizes']))} |")
    ratios = np.array([r["ratio"] for r in rows if "ratio" in r])
    if len(ratios):
        body.append("| **largest over the problems** | | | | **"
                    + " / ".join(f"{v:.2f}" for v in ratios.max(axis=0)) + "** | |")
    return head + "\n".join(body) + "\n"


def edge_rows_table(rows: list[dict], outside: dict) -> str:
    head = ("| view | solver | problems | success (< 10 m) | silent wrong | no pose "
            "| wrong with the truth outside its 99.9 % ellipsoid |\n"
            "|---|---|---:|---:|---:|---:|---:|\n")
    body = []
    for r in sorted(rows, key=lambda r: (r["view"], r["solver"])):
        if r["solver"] == "oracle":
            continue
        o = outside.get(f"{r['view']} {r['solver']}", {"wrong": 0, "truth_outside_999": 0})
        body.append(f"| {r['view']} | {r['solver']} | {r['trials']} | {_pct(r['success'])} "
                    f"| {_pct(r['silent_wrong'])} | {_pct(r['no_pose'])} "
                    f"| {o['truth_outside_999']} of {o['wrong']} |")
    return head + "\n".join(body) + "\n"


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
            lines.append(f"| f{k} {fr.origin} | {len(c)} | {int(c.sum())} "
                         f"| {fr.median_shift_px[0]:+.2f}, {fr.median_shift_px[1]:+.2f} "
                         f"| {np.median(fr.sigma[c]):.2f} "
                         f"| {np.sqrt(np.mean(ratio ** 2)):.2f} |")
        parts.append("Sentinel-2 crops: matches, correct ones (within 1.5 px of the "
                     "misregistration), their median residual (px; SOURCE.md: +0.67, -1.89), "
                     "the matcher's median sigma and the RMS of true error / claimed sigma "
                     "per axis:\n\n| crop (col, row) | matches | correct | median shift "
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
