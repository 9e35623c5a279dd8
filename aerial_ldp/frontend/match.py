"""Cross-correlation matching of landmark chips against a frame.

For each landmark: predict its pixel and search window from the navigation
prior (:mod:`.predict`), warp its chip into frame geometry by the predicted
local homography (:mod:`.warp`), correlate (normalised cross correlation,
``cv2.matchTemplate`` with ``TM_CCOEFF_NORMED``), locate the peak to a
fraction of a pixel (2-D quadratic fit on the 3 x 3 around the maximum) and
grade it: its score (peak NCC), its ambiguity (highest other local maximum
over the peak, outside a small exclusion zone) and an expected error (px).
Wide windows are searched coarse-to-fine: first on the frame and the
template both area-averaged by a power of two (the whole window), then at
full resolution around the coarse peak.

The output is the list of 6-tuples of Sec. IV.A: ground X, Y, Z (local ENU),
image x, y and the expected error. The matcher reads only the frame, the
prior and the landmark database: it cannot see the truth.

References
----------
Fischler & Bolles (1981), Sec. IV.A (the 6-tuples) and Sec. IV.E (landmarks
located by cross correlation, with gross errors).
"""

from __future__ import annotations

import hashlib
import threading

from dataclasses import dataclass, field, replace

import cv2
import numpy as np

from aerial_ldp.camera import Camera
from aerial_ldp.errors import InputError
from aerial_ldp.frontend._search import _State, _search_batch
from aerial_ldp.frontend.database import LandmarkDatabase
from aerial_ldp.frontend.match_options import MatchOptions
# the peak grading lives in its own module; its names stay importable from here
from aerial_ldp.frontend.peaks import second_peak_ratio, subpixel_peaks
from aerial_ldp.frontend.predict import NavPrior, predict
# what of the landmarks and their templates the frame holds; importable from here too
from aerial_ldp.frontend.reach import chip_to_frame_scale, in_reach, template_sizes
from aerial_ldp.frontend.control import control_covariance_px, largest_sigma
from aerial_ldp.frontend.resolution import BlurPlan, blur_sigma_px, matching_blur
from aerial_ldp.frontend.warp import frame_from_chip
from aerial_ldp.geo.frame import LocalFrame

__all__ = ["Matches", "in_reach", "match_frame", "template_sizes"]


@dataclass(frozen=True)
class Matches:
    """Landmarks found in one frame (the 6-tuples of Sec. IV.A) and those not found.

    Attributes
    ----------
    ids : (M,) array of str
        With ``max_peaks`` > 1 an ambiguous landmark's id appears once per peak.
    points_world : (M, 3) array
        Ground X, Y, Z in the local ENU frame (m).
    pixels : (M, 2) array
        Measured image x, y (package pixel convention).
    sigma_px : (M,) array
        Expected error of each measured position (px): the correlation's own
        and the landmark's ground uncertainty seen from the frame (the largest
        variance of ``control_cov_px``), in quadrature.
    score : (M,) array
        Peak NCC.
    ambiguity : (M,) array
        Second peak / best peak.
    predicted : (M, 2) array
        Where the prior predicted them.
    rejected_ids : (K,) array of str
    rejected_reasons : (K,) array of str
    rejected_scores : (K,) array
        Best score each rejected landmark reached (NaN: never correlated).
    stats : dict
        How the frame was searched (``guided``, anchors, ...).
    control_cov_px : (M, 2, 2) array or None
        The landmark's own ground uncertainty seen from the frame, px^2
        (:func:`aerial_ldp.frontend.control.control_covariance_px`); its
        largest variance is the part of ``sigma_px`` that is not the
        correlation's.
    """

    ids: np.ndarray
    points_world: np.ndarray
    pixels: np.ndarray
    sigma_px: np.ndarray
    score: np.ndarray
    ambiguity: np.ndarray
    predicted: np.ndarray
    rejected_ids: np.ndarray = field(default_factory=lambda: np.zeros(0, str))
    rejected_reasons: np.ndarray = field(default_factory=lambda: np.zeros(0, str))
    rejected_scores: np.ndarray = field(default_factory=lambda: np.zeros(0))
    stats: dict = field(default_factory=dict)
    control_cov_px: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.ids)

    def tuples(self) -> np.ndarray:
        """(M, 6) rows ``X, Y, Z, x, y, expected error`` (Sec. IV.A input (1))."""
        return np.column_stack([self.points_world, self.pixels, self.sigma_px])

    def rejection_counts(self) -> dict[str, int]:
        reasons, counts = np.unique(self.rejected_reasons, return_counts=True)
        return dict(zip(reasons.tolist(), counts.tolist(), strict=True))

    def diagnostics(self) -> dict:
        """What a user needs to see why a frame matched badly (JSON-ready).

        ``rejections``: counts per reason; ``rejected``: each landmark that was
        predicted inside the frame but not matched, with its reason and the
        best score it reached (None: never correlated); ``scores``: median and
        best score of the matches; ``search``: how the frame was searched
        (:attr:`stats`).
        """
        inside = self.rejected_reasons != "outside frame"
        best = [None if not np.isfinite(v) else round(float(v), 3)
                for v in np.asarray(self.rejected_scores, float)[inside]] \
            if len(self.rejected_scores) == len(self.rejected_ids) else [None] * int(inside.sum())
        return {
            "rejections": self.rejection_counts(),
            "rejected": [{"id": str(i), "reason": str(r), "best_score": b} for i, r, b in
                         zip(self.rejected_ids[inside], self.rejected_reasons[inside], best,
                             strict=True)],
            "scores": ({"median": round(float(np.median(self.score)), 3),
                        "best": round(float(np.max(self.score)), 3)} if len(self) else {}),
            "search": _jsonable(self.stats),
        }


def _jsonable(value):
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, (np.floating, float)):
        return float(value) if np.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    return value


def _spread_pick(uv: np.ndarray, quality: np.ndarray, camera: Camera, k: int) -> np.ndarray:
    """Indices of ``k`` points spread over the image (a 4 x 4 grid), best first per cell."""
    g = 4
    cell = (np.clip(uv[:, 1] * g // camera.height, 0, g - 1) * g
            + np.clip(uv[:, 0] * g // camera.width, 0, g - 1)).astype(int)
    order = np.lexsort((-quality, cell))
    first = np.r_[0, np.flatnonzero(np.diff(cell[order])) + 1]
    rank = np.arange(len(order)) - np.repeat(first, np.diff(np.r_[first, len(order)]))
    return order[np.lexsort((-quality[order], rank))][:k]


def _guide(anchors: np.ndarray, st: _State, X: np.ndarray, camera: Camera, prior: NavPrior,
           opt: MatchOptions):
    """Image homography prior prediction -> measured, from the anchors (LMedS).

    A pose error moves every landmark's image by the same homography except
    for the parallax of its height: a centre error dC shifts a point at depth D
    by ``f dC / D``, so points whose depths differ by dD from the anchors' keep
    ``f |dC| |dD| / D^2`` (plus the radial term of a vertical error), which
    sizes each guided search window (``n_sigma`` prior sigmas).
    Returns (H (3, 3), radius (N,), inliers) or None when the anchors disagree.
    """
    good = anchors[st.found[anchors] & (st.score[anchors] >= opt.min_score)
                   & (st.ambiguity[anchors] <= opt.max_ambiguity)]
    if len(good) < 6:
        return None
    # as predict() projects them (a landmark past the lens's fold extended, not NaN)
    x_cam = prior.pose.transform(X)
    uv = camera.project_camera(x_cam, beyond_fold="extend")
    src = uv[good].astype(np.float64)
    dst = st.meas_base[good]
    Hm, mask = cv2.findHomography(src, dst, cv2.LMEDS)
    if Hm is None or mask is None or int(mask.sum()) < 6:
        return None
    q = np.c_[src, np.ones(len(src))] @ Hm.T
    resid = np.linalg.norm(q[:, :2] / q[:, 2:3] - dst, axis=1)[mask.ravel() > 0]
    if np.median(resid) > opt.guide_max_residual_px:
        return None
    depth = x_cam[:, 2]
    d_ref = float(np.median(depth[good[mask.ravel() > 0]]))
    r_img = np.linalg.norm(uv - camera.principal_point, axis=1)
    sh = float(np.hypot(prior.sigma_center_m[0], prior.sigma_center_m[1]))
    sv = float(prior.sigma_center_m[2])
    with np.errstate(invalid="ignore"):
        parallax = (camera.focal_px * sh + r_img * sv) * np.abs(depth - d_ref) / depth**2
    radius = opt.n_sigma * np.nan_to_num(parallax, nan=0.0) + 2 * float(np.max(resid)) + 3
    return Hm, radius, int(mask.sum())


def match_frame(frame_image: np.ndarray, camera: Camera, prior: NavPrior,
                database: LandmarkDatabase, frame: LocalFrame, *,
                options: MatchOptions | None = None) -> Matches:
    """Locate the database's landmarks in one frame by cross correlation.

    Parameters
    ----------
    frame_image : (H, W) array
        The grey frame (``H, W = camera.height, camera.width``).
    camera : Camera
    prior : NavPrior
        Navigation prior of the frame (local ENU of ``frame``).
    database : LandmarkDatabase
    frame : LocalFrame
        The local ENU solving frame the prior and the output are in.
    options : MatchOptions or None

    Returns
    -------
    Matches
        The 6-tuples of Sec. IV.A and the rejected landmarks with reasons.

    Raises
    ------
    InputError
        A frame whose size does not match the camera.

    References
    ----------
    Fischler & Bolles (1981), Sec. IV.A, Sec. IV.E.
    """
    opt = options or MatchOptions()
    img = np.asarray(frame_image)
    if img.ndim != 2 or img.shape != (camera.height, camera.width):
        raise InputError(f"`frame_image` has shape {img.shape} but the camera is "
                         f"{camera.height} x {camera.width} (rows x cols)")
    if opt.similarity == "auto":
        return _match_auto(img, camera, prior, database, frame, opt)
    X = database.points_enu(frame)
    H = frame_from_chip(database.chip_affine_enu(frame), camera, prior.pose, X)
    chips = None
    plan = None
    if opt.match_resolution:
        plan = _blur_plan(img, database, H, camera, opt)
        if plan.downsample > 1:
            return _match_downsampled(img, camera, prior, database, frame, opt, plan)
        img, chips = _apply_blur(img, database.chips, plan)
    pred = predict(X, camera, prior, n_sigma=opt.n_sigma)
    n = len(database)
    p = pred.pixels.copy()
    half = np.clip(pred.half_window, opt.min_search_px, opt.max_search_px)
    st = _State(n)
    visible = np.all(np.isfinite(p), axis=1) & camera.contains(
        np.nan_to_num(p, nan=-1e9), margin=opt.template_px / 2 + 1)
    # with the options' own template, as `visible` (not the frame's smaller one below)
    st.reason[~in_reach(p, pred.half_window, camera, opt)] = "outside frame"
    sizes = template_sizes(H[visible], database.chip_px, opt)
    if sizes != (opt.template_px, opt.coarse_template_px):
        opt = replace(opt, template_px=sizes[0], coarse_template_px=sizes[1])
    cache: dict = {}
    todo = np.flatnonzero(st.reason == "")
    stats = {"guided": False}
    if opt.guide_anchors and len(todo) > 2 * opt.guide_anchors and np.nanmax(half[todo]) > opt.coarse_radius_px:
        anchors = _spread_pick(p[todo], database.uniqueness[todo], camera, opt.guide_anchors)
        anchors = todo[anchors]
        _search_batch(anchors, img, database, H, p, half, opt, st, cache, chips)
        guide = _guide(anchors, st, X, camera, prior, opt)
        if guide is not None:
            H_img, radius, inliers = guide
            rest = np.setdiff1d(todo, anchors)
            q = np.c_[p[rest], np.ones(len(rest))] @ H_img.T
            moved = q[:, :2] / q[:, 2:3]
            shift = moved - p[rest]
            T = np.tile(np.eye(3), (len(rest), 1, 1))
            T[:, :2, 2] = shift
            H[rest] = T @ H[rest]  # the chip follows its landmark's new prediction
            p[rest] = moved
            half[rest] = radius[rest, None]
            stats = {"guided": True, "anchors": len(anchors), "anchor_inliers": int(inliers)}
            todo = rest
        else:
            stats = {"guided": False, "anchors": len(anchors), "reason": "anchors disagree"}
            todo = np.setdiff1d(todo, anchors)
    _search_batch(todo, img, database, H, p, half, opt, st, cache, chips)
    if plan is not None:
        stats["resolution"] = plan.as_dict()
    n_min = np.full(n, opt.min_score)
    n_scale = np.full(n, opt.error_scale)
    found, meas_base, patches, score, ambiguity, reason = (
        st.found, st.meas_base, st.patches, st.score, st.ambiguity, st.reason)
    p = pred.pixels

    offsets, curvature = subpixel_peaks(patches)
    with np.errstate(divide="ignore", invalid="ignore"):
        sigma = np.sqrt(opt.error_floor_px**2
                        + n_scale**2 * np.maximum(1 - score, 0) / curvature)
    sigma = np.where(np.isfinite(sigma), sigma, np.inf)
    low = found & (score < n_min)
    reason[low] = "low score"
    amb_bad = found & ~low & (ambiguity > opt.max_ambiguity)
    reason[amb_bad] = "ambiguous"
    flat = found & ~low & ~amb_bad & (curvature <= 0)
    reason[flat] = "no peak curvature"
    ok = found & (reason == "")
    rows = np.flatnonzero(ok)
    pixels = meas_base + offsets
    if opt.max_peaks > 1:
        # an ambiguous landmark passes its plausible peaks on as separate
        # correspondences (same world point): RANSAC/LD's consensus picks at most
        # one of them, the others are gross errors it rejects (Sec. IV.A)
        # its own peak must be gradeable too (a curvature, a finite expected error)
        multi = np.flatnonzero(amb_bad & (curvature > 0) & np.isfinite(sigma))
        extra = [(k, r) for k in multi for r in st.alternates[k][: opt.max_peaks - 1]]
        if extra:
            k_extra = np.array([k for k, _ in extra])
            off_e, curv_e = subpixel_peaks(np.array([r[2] for _, r in extra]))
            sc_e = np.array([r[0] for _, r in extra])
            with np.errstate(divide="ignore", invalid="ignore"):
                sig_e = np.sqrt(opt.error_floor_px**2
                                + n_scale[k_extra]**2 * np.maximum(1 - sc_e, 0) / curv_e)
            good = np.isfinite(sig_e) & (curv_e > 0) & (sc_e >= n_min[k_extra])
            k_extra, sc_e, sig_e = k_extra[good], sc_e[good], sig_e[good]
            px_e = (np.array([r[1] for _, r in extra]) + off_e)[good]
            reason[multi] = ""
            ok = found & (reason == "")
            rows = np.r_[np.flatnonzero(ok), k_extra]
            pixels = np.vstack([pixels, px_e])
            sigma = np.r_[sigma, sig_e]
            score = np.r_[score, sc_e]
            ambiguity = np.r_[ambiguity, ambiguity[k_extra]]
            stats["multi_peak_landmarks"] = int(len(multi))
            stats["extra_peaks"] = int(len(k_extra))
            pick = np.r_[np.flatnonzero(ok), len(found) + np.arange(len(k_extra))]
        else:
            pick = rows
    else:
        pick = rows
    # the landmark's own ground uncertainty, seen from the prior's pose
    control = control_covariance_px(X[rows], camera, prior.pose,
                                    float(database.meta.get("ortho_sigma_m") or 0.0),
                                    database.height_sigma_m[rows])
    control = np.where(np.isfinite(control), control, 0.0)
    return Matches(
        ids=database.ids[rows],
        points_world=X[rows],
        pixels=pixels[pick],
        sigma_px=np.hypot(sigma[pick], largest_sigma(control)),
        control_cov_px=control,
        score=score[pick],
        ambiguity=ambiguity[pick],
        predicted=p[rows],
        rejected_ids=database.ids[~ok],
        rejected_reasons=reason[~ok].astype(str),
        rejected_scores=np.where(found, st.score, np.nan)[~ok],
        stats=stats,
    )


# rejections that say the similarity did not recognise the place
_SIMILARITY_FAILURES = ("low score", "ambiguous", "no peak curvature")


def _match_auto(img, camera: Camera, prior: NavPrior, database: LandmarkDatabase,
                frame: LocalFrame, opt: MatchOptions) -> Matches:
    """``similarity="auto"``: NCC; when NCC matched fewer than ``opt.auto_ncc_rate``
    of the landmarks whose correlation peaked inside their window (matched, or
    rejected for a low score, ambiguity or no curvature), the frame is of another
    date or sensor than the reference and is matched again, wholly, with CFOG
    (guidance included).

    A frame of the reference's own date and sensor costs NCC's time; one of
    another date costs NCC's plus CFOG's, and keeps none of NCC's matches (on the
    real pairs NCC's accepted peaks held gross errors of 4-16 px that CFOG's
    did not: docs/frontend.md).
    """
    first = match_frame(img, camera, prior, database, frame, options=replace(opt, similarity="ncc"))
    # the rate counts the landmarks whose correlation peaked inside their window:
    # an edge peak is as often a window clipped by the frame's border
    matched = len(set(first.ids.tolist()))
    failed = int(np.isin(first.rejected_reasons, _SIMILARITY_FAILURES).sum())
    rate = matched / max(matched + failed, 1)
    if rate >= opt.auto_ncc_rate:
        return replace(first, stats=dict(first.stats, similarity="ncc", ncc_rate=round(rate, 3)))
    second = match_frame(img, camera, prior, database, frame, options=replace(opt, similarity="cfog"))
    return replace(second, stats=dict(second.stats, similarity="cfog", ncc_rate=round(rate, 3)))


# frame fingerprint -> its effective blur: the passes over one frame estimate it once
# (a frame full size and downsampled: two entries; frames in flight on a threaded worker)
_FRAME_BLUR: dict = {}
_FRAME_BLUR_LOCK = threading.Lock()
_FRAME_BLUR_SIZE = 32


def _frame_blur(img: np.ndarray, side: int = 192) -> float:
    """The frame's effective blur (px), pooled over 3 x 3 patches of ``side`` px spread
    over it (the whole frame when it is smaller than 3 x 3 of them).

    Its optics and motion blur are much the same all over: the patches (5-7 ms)
    agree with a central 1024 x 1024 crop (13-36 ms, more than a narrow pass's
    correlation) within 0.1 px on the real frames of the benchmarks, sharp and
    blurred by 1 and 2 px; a whole 2000 x 2000 frame costs ~0.1 s.
    """
    h, w = img.shape
    # keyed by content (a 1/49 sample of the pixels), not identity: an array may be reused
    sample = np.ascontiguousarray(img[::7, ::7])
    key = (img.shape, img.dtype.str, hashlib.blake2b(sample.data, digest_size=16).digest())
    with _FRAME_BLUR_LOCK:
        blur = _FRAME_BLUR.get(key)
    if blur is None:
        if min(h, w) < 3 * side:
            blur = blur_sigma_px(img)
        else:
            ys = np.linspace(0, h - side, 5)[1:-1].astype(int)
            xs = np.linspace(0, w - side, 5)[1:-1].astype(int)
            blur = blur_sigma_px(np.stack([img[y:y + side, x:x + side] for y in ys for x in xs]))
        with _FRAME_BLUR_LOCK:
            while len(_FRAME_BLUR) >= _FRAME_BLUR_SIZE:
                _FRAME_BLUR.pop(next(iter(_FRAME_BLUR)))
            _FRAME_BLUR[key] = blur
    return blur


def _blur_plan(img: np.ndarray, database: LandmarkDatabase, H: np.ndarray, camera: Camera,
               opt: MatchOptions) -> BlurPlan:
    """Effective blurs of chips and frame, and how to meet at the coarser."""
    ref = opt.reference_blur_px
    if ref is None:
        ref = database.meta.get("reference_blur_px")
    if ref is None:
        # a fixed spread subset keeps this cheap on big databases
        ref = blur_sigma_px(database.chips[:: max(1, len(database) // 64)])
    frame_blur = _frame_blur(img)
    scale = chip_to_frame_scale(H, database.chip_px)
    uv = (H @ np.array([database.chip_px / 2.0, database.chip_px / 2.0, 1.0]))
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = uv[:, :2] / uv[:, 2:3]
    seen = camera.contains(np.nan_to_num(uv, nan=-1e9)) & np.isfinite(scale)
    s = float(np.median(scale[seen])) if seen.any() else float("nan")
    tolerance = opt.resolution_tolerance_px if opt.match_resolution == "auto" else 0.0
    return matching_blur(float(ref), frame_blur, s, tolerance_px=tolerance)


def _apply_blur(img: np.ndarray, chips: np.ndarray, plan: BlurPlan):
    """(frame, chips) blurred as ``plan`` says (chips None when left alone)."""
    if plan.frame_sigma_px > 0:
        img = cv2.GaussianBlur(img.astype(np.float32), (0, 0), plan.frame_sigma_px)
    if plan.chip_sigma_px <= 0 or len(chips) == 0:
        return img, None
    # chips as the channels of one image: one OpenCV call per 128 chips (the most
    # channels the binding takes), not per chip
    stack = np.moveaxis(chips.astype(np.float32), 0, 2)
    out = np.concatenate([
        cv2.GaussianBlur(np.ascontiguousarray(stack[:, :, k:k + 128]), (0, 0), plan.chip_sigma_px)
        .reshape(stack.shape[:2] + (-1,)) for k in range(0, stack.shape[2], 128)], axis=2)
    return img, np.moveaxis(out, 2, 0)


def _match_downsampled(img: np.ndarray, camera: Camera, prior: NavPrior,
                       database: LandmarkDatabase, frame: LocalFrame, opt: MatchOptions,
                       plan: BlurPlan) -> Matches:
    """Match on the frame area-averaged by ``plan.downsample`` (a frame far sharper
    than the reference), then scale pixels and expected errors back.

    Area-averaging by ``d`` maps continuous pixel ``x`` to ``x / d`` (corner
    origin), so the camera becomes ``f / d``, ``c / d`` (same distortion).
    """
    d = plan.downsample
    h, w = (img.shape[0] // d) * d, (img.shape[1] // d) * d
    small = cv2.resize(img[:h, :w].astype(np.float32), (w // d, h // d), interpolation=cv2.INTER_AREA)
    # the distortion coefficients act on normalised coordinates: they stay
    cam_d = Camera(w // d, h // d, camera.focal_px / d, camera.principal_point / d,
                   model=camera.model,
                   focal_y=None if camera.focal_y is None else camera.focal_y / d,
                   distortion=camera.distortion)
    m = match_frame(small, cam_d, prior, database, frame, options=opt)
    stats = dict(m.stats, downsample=d, resolution_full=plan.as_dict())
    return replace(m, pixels=m.pixels * d, sigma_px=m.sigma_px * d, predicted=m.predicted * d,
                   control_cov_px=None if m.control_cov_px is None else m.control_cov_px * d * d,
                   stats=stats)
