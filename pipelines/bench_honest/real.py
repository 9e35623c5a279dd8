"""Real correspondences between two Sentinel-2 dates, split into disjoint pose problems.

``../shared/real/sentinel2_t33uuu``: 33 px chips of the reference date on a
24 px grid, matched by normalised cross-correlation into six crops of the
other date (four of 1024 x 1024 px, two of 1024 x 655), with the front end's sub-pixel peak, ambiguity test and
expected error (``aerial_ldp.frontend.peaks``, ``MatchOptions``); each crop
is a nadir frame 10 km above a flat plane (f = 1000 px, a 54 deg field of
view; 1 px = 10 m on the ground, image axes = the UTM grid).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from aerial_ldp.camera import Camera, Pose
from aerial_ldp.frontend import MatchOptions
from aerial_ldp.frontend.peaks import second_peak_ratio, subpixel_peaks
from aerial_ldp.io.raster import read_raster
from aerial_ldp.solvers.resection import resection
from pipelines.bench_honest.common import AXES, Problem
from pipelines.bench_ld import ROOT

SENTINEL = "sentinel2_t33uuu"
REF_FILE = "ref_S2A_20160608T153121_T33UUU_sub.jp2"
TGT_FILE = "tgt_S2A_20160529T153631_T33UUU_sub.jp2"
# SOURCE.md: target against reference, whole-window NCC (clear window), pixels (x, y).
MISREGISTRATION_PX = np.array([0.673, -1.893])
CORRECT_PX = 1.5  # SOURCE.md: a correspondence is correct within ~1.5 px of the shift
ALTITUDE_M = 10000.0
GSD_M = 10.0
# Crops (target pixels: col, row of the upper-left corner, width, height) inside
# the area both dates cover (target columns 0-1856, rows 449-3152): two columns
# of 1024 x 1024 frames and, below them, two 1024 x 655 strips.
CROPS = ((0, 449, 1024, 1024), (832, 449, 1024, 1024), (0, 1473, 1024, 1024),
         (832, 1473, 1024, 1024), (0, 2497, 1024, 655), (832, 2497, 1024, 655))


def real_dir() -> Path:
    """``../shared/real`` beside the repository root, else ``/work/shared/real``."""
    here = ROOT.parent / "shared" / "real"
    return here if here.is_dir() else Path("/work/shared/real")


@dataclass
class RealFrame:
    """The matches of one crop of the target date, with the truth."""

    crop: tuple[int, int, int, int]  # col, row, width, height (target pixels)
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


def match_real_frame(ref, tgt, crop, *, spacing: int = 24, radius: int = 24,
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
    c0, r0, width, height = crop
    frame = tgt.data[r0:r0 + height, c0:c0 + width].astype(np.float32)
    ref_img = ref.data.astype(np.float32)
    cam = Camera(width, height, ALTITUDE_M / GSD_M)
    # frame pixel (continuous) -> UTM of the target's georeferencing
    t = tgt.transform
    e_ul, n_ul = t.c + t.a * c0, t.f + t.e * r0
    e_mid, n_mid = e_ul + GSD_M * width / 2, n_ul - GSD_M * height / 2
    # landmarks: reference pixel centres of a grid over the crop's footprint
    edge = radius + half + 1
    fu, fv = np.meshgrid(np.arange(edge, width - edge, spacing) + 0.5,
                         np.arange(edge, height - edge, spacing) + 0.5)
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
        if x0 < 0 or y0 < 0 or x1 > width or y1 > height:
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
    return RealFrame(crop, cam, pose, pts, pix, np.array(sig), np.array(sco), err, med)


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
    key = np.array([spacing, radius, *np.ravel(CROPS)], dtype=float)
    if cache is not None and cache.exists():
        z = np.load(cache, allow_pickle=False)
        if "key" in z and np.array_equal(z["key"], key):
            return [RealFrame(crop, Camera(crop[2], crop[3], ALTITUDE_M / GSD_M),
                              true_pose_of_frame(MISREGISTRATION_PX),
                              *(z[f"{k}_{name}"] for name in _FIELDS))
                    for k, crop in enumerate(CROPS)]
    base = real_dir() / SENTINEL
    ref = read_raster(base / REF_FILE, what="reference image")
    tgt = read_raster(base / TGT_FILE, what="target image")
    frames = [match_real_frame(ref, tgt, o, spacing=spacing, radius=radius)
              for o in CROPS]
    if cache is not None:
        cache.parent.mkdir(parents=True, exist_ok=True)
        arrays = {f"{k}_{name}": v for k, fr in enumerate(frames)
                  for name, v in zip(_FIELDS, (fr.points_world, fr.pixels, fr.sigma, fr.score,
                                               fr.error_px, fr.median_shift_px), strict=True)}
        np.savez_compressed(cache, key=key, **arrays)
    return frames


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
