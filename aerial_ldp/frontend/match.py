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

from dataclasses import dataclass, field

import cv2
import numpy as np

from aerial_ldp.camera import Camera
from aerial_ldp.errors import InputError
from aerial_ldp.frontend.database import LandmarkDatabase
from aerial_ldp.frontend.predict import NavPrior, predict
from aerial_ldp.frontend.warp import frame_from_chip, template_inside_chip, warp_template
from aerial_ldp.geo.frame import LocalFrame

__all__ = ["MatchOptions", "Matches", "match_frame", "second_peak_ratio", "subpixel_peaks"]


@dataclass(frozen=True)
class MatchOptions:
    """Matcher settings (pixels are frame pixels unless said otherwise).

    Parameters
    ----------
    template_px : int
        Side of the full-resolution template.
    coarse_template_px : int
        Side (full-resolution pixels) of the template of the coarse stage.
    coarse_radius_px : int
        Largest search radius searched at full resolution; wider windows
        are first searched at 1/2, 1/4, ... resolution so that the radius at
        that resolution is at most this.
    max_downsample : int
        Coarsest level (a power of two).
    n_sigma : float
        Search half-width in standard deviations of the predicted position.
    max_search_px : float
        Cap on the search half-width.
    min_score : float
        Reject peaks with a lower NCC.
    max_ambiguity : float
        Reject when the second peak exceeds this fraction of the best.
    exclusion_px : int
        Radius (pixels of the level searched) around the best peak within
        which other maxima do not count as rivals.
    min_template_std : float
        Reject templates flatter than this (grey levels).
    error_floor_px, error_scale : float
        Expected error ``sqrt(floor^2 + scale^2 (1 - score) / curvature)``,
        with ``curvature`` the smallest principal curvature (1/px^2) of the
        NCC peak (docs/frontend.md: calibration in the benchmark).
    """

    template_px: int = 33
    coarse_template_px: int = 64
    coarse_radius_px: int = 24
    max_downsample: int = 4
    n_sigma: float = 3.0
    max_search_px: float = 400.0
    min_score: float = 0.5
    max_ambiguity: float = 0.85
    exclusion_px: int = 2
    min_template_std: float = 2.0
    error_floor_px: float = 0.1
    error_scale: float = 0.2

    def __post_init__(self) -> None:
        for name in ("template_px", "coarse_template_px", "coarse_radius_px", "max_downsample"):
            if int(getattr(self, name)) < 3:
                raise InputError(f"`{name}` must be an integer >= 3")
        if not 0 <= self.min_score < 1:
            raise InputError("`min_score` must be in [0, 1)")
        if not 0 < self.max_ambiguity <= 1:
            raise InputError("`max_ambiguity` must be in (0, 1]")


@dataclass(frozen=True)
class Matches:
    """Landmarks found in one frame (the 6-tuples of Sec. IV.A) and those not found.

    Attributes
    ----------
    ids : (M,) array of str
    points_world : (M, 3) array
        Ground X, Y, Z in the local ENU frame (m).
    pixels : (M, 2) array
        Measured image x, y (package pixel convention).
    sigma_px : (M,) array
        Expected error of each measured position (px).
    score : (M,) array
        Peak NCC.
    ambiguity : (M,) array
        Second peak / best peak.
    predicted : (M, 2) array
        Where the prior predicted them.
    rejected_ids : (K,) array of str
    rejected_reasons : (K,) array of str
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

    def __len__(self) -> int:
        return len(self.ids)

    def tuples(self) -> np.ndarray:
        """(M, 6) rows ``X, Y, Z, x, y, expected error`` (Sec. IV.A input (1))."""
        return np.column_stack([self.points_world, self.pixels, self.sigma_px])

    def rejection_counts(self) -> dict[str, int]:
        reasons, counts = np.unique(self.rejected_reasons, return_counts=True)
        return dict(zip(reasons.tolist(), counts.tolist()))


def second_peak_ratio(surface: np.ndarray, exclusion_px: int = 2) -> float:
    """Highest local maximum outside the exclusion zone, over the best peak.

    Parameters
    ----------
    surface : (h, w) array
        A correlation surface (NCC).
    exclusion_px : int
        Chebyshev radius around the best peak whose maxima are ignored.

    Returns
    -------
    float
        In [0, 1]: 0 for a unique peak, 1 for a perfect rival.
    """
    s = np.asarray(surface, dtype=np.float32)
    _, best, _, (i, j) = cv2.minMaxLoc(s)
    if best <= 0:
        return 1.0
    # local maxima only: the main lobe's flanks are not rivals
    rivals = np.where(s >= cv2.dilate(s, _KERNEL3), s, np.float32(-1.0))
    rivals[max(0, j - exclusion_px):j + exclusion_px + 1,
           max(0, i - exclusion_px):i + exclusion_px + 1] = -1.0
    second = cv2.minMaxLoc(rivals)[1]
    return float(min(max(second, 0.0) / best, 1.0))


_KERNEL3 = np.ones((3, 3), np.uint8)


# Least-squares fit of a + b x + c y + d x^2 + e x y + f y^2 on the 3 x 3 grid.
_GX, _GY = np.meshgrid([-1.0, 0.0, 1.0], [-1.0, 0.0, 1.0])
_DESIGN = np.column_stack([np.ones(9), _GX.ravel(), _GY.ravel(), _GX.ravel() ** 2,
                           (_GX * _GY).ravel(), _GY.ravel() ** 2])
_FIT = np.linalg.pinv(_DESIGN)


def subpixel_peaks(patches: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Subpixel offsets and curvatures of peaks from their 3 x 3 neighbourhoods.

    Parameters
    ----------
    patches : (N, 3, 3) array
        Correlation values around each integer maximum (row = y).

    Returns
    -------
    offsets : (N, 2) array
        (dx, dy) of the fitted maximum from the centre, clipped to [-1, 1].
    curvature : (N,) array
        Smallest principal curvature of the fitted peak (1/px^2, >= 0).
    """
    P = np.asarray(patches, dtype=float).reshape(-1, 9)
    a, b, c, d, e, f = (P @ _FIT.T).T
    hxx, hxy, hyy = 2 * d, e, 2 * f
    det = hxx * hyy - hxy**2
    peaked = (det > 1e-12) & (hxx < 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        dx = np.where(peaked, (-hyy * b + hxy * c) / det, 0.0)
        dy = np.where(peaked, (hxy * b - hxx * c) / det, 0.0)
    # fall back on separable parabolas where the 2-D fit is not a maximum
    cx = P[:, [3, 4, 5]]
    cy = P[:, [1, 4, 7]]
    den_x = cx[:, 0] - 2 * cx[:, 1] + cx[:, 2]
    den_y = cy[:, 0] - 2 * cy[:, 1] + cy[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        fx = np.where(den_x < 0, 0.5 * (cx[:, 0] - cx[:, 2]) / den_x, 0.0)
        fy = np.where(den_y < 0, 0.5 * (cy[:, 0] - cy[:, 2]) / den_y, 0.0)
    bad = ~peaked | (np.abs(dx) > 1) | (np.abs(dy) > 1)
    dx = np.where(bad, np.clip(fx, -0.5, 0.5), dx)
    dy = np.where(bad, np.clip(fy, -0.5, 0.5), dy)
    tr = hxx + hyy
    disc = np.sqrt(np.maximum((hxx - hyy) ** 2 / 4 + hxy**2, 0.0))
    lam = np.maximum(-(tr / 2 + disc), 0.0)  # smallest curvature of -Hessian
    return np.column_stack([dx, dy]), lam


def _level(frame: np.ndarray, factor: int, cache: dict) -> np.ndarray:
    """The frame area-averaged over ``factor`` x ``factor`` pixel blocks (cached)."""
    if factor not in cache:
        h, w = frame.shape
        hh, ww = (h // factor) * factor, (w // factor) * factor
        src = frame[:hh, :ww]
        if src.dtype != np.float32:
            src = src.astype(np.float32)
        cache[factor] = cv2.resize(src, (ww // factor, hh // factor), interpolation=cv2.INTER_AREA)
    return cache[factor]


def _search(image: np.ndarray, template: np.ndarray, origin: np.ndarray, radius: np.ndarray):
    """Correlate ``template`` (top-left at ``origin``) over +-``radius`` px.

    Returns (surface, window top-left) or None when the window leaves no room.
    """
    h, w = image.shape
    s = template.shape[0]
    x0, y0 = max(0, origin[0] - radius[0]), max(0, origin[1] - radius[1])
    x1, y1 = min(w, origin[0] + s + radius[0]), min(h, origin[1] + s + radius[1])
    if x1 - x0 < s + 2 or y1 - y0 < s + 2:
        return None
    window = image[y0:y1, x0:x1]
    if window.dtype != np.float32:
        window = window.astype(np.float32)
    return cv2.matchTemplate(window, template, cv2.TM_CCOEFF_NORMED), (x0, y0)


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
    X = database.points_enu(frame)
    pred = predict(X, camera, prior, n_sigma=opt.n_sigma)
    A = database.chip_affine_enu(frame)
    H = frame_from_chip(A, camera, prior.pose)
    n, chip_px = len(database), database.chip_px
    half = np.minimum(pred.half_window, opt.max_search_px)
    with np.errstate(invalid="ignore"):
        factor = np.ones(n, int)
        need = np.nanmax(half, axis=1) if n else np.zeros(0)
        while True:
            grow = (need / factor > opt.coarse_radius_px) & (factor < opt.max_downsample)
            if not grow.any():
                break
            factor[grow] *= 2
    s = int(opt.template_px)
    reason = np.full(n, "", dtype=object)
    p = pred.pixels
    visible = np.all(np.isfinite(p), axis=1) & camera.contains(
        np.nan_to_num(p, nan=-1e9), margin=s / 2 + 1)
    reason[~visible] = "outside frame"
    # Chip coverage of both templates at their actual origins. The fine template
    # is later moved with its homography, so the chip region it needs is fixed.
    S_c = -(-opt.coarse_template_px // factor) * factor
    p0 = np.nan_to_num(p)
    f2 = factor[:, None]
    origin_c = f2 * np.round(p0 / f2 - (S_c // factor)[:, None] / 2)
    covered = template_inside_chip(H, np.floor(p0) - s // 2, s, chip_px)
    coarse = factor > 1
    covered[coarse] &= template_inside_chip(H[coarse], origin_c[coarse], S_c[coarse], chip_px)
    reason[visible & ~covered] = "chip too small for template"
    cache: dict = {}

    found = np.zeros(n, bool)
    meas_base = np.zeros((n, 2))
    patches = np.zeros((n, 3, 3))
    score = np.zeros(n)
    ambiguity = np.zeros(n)
    for k in np.flatnonzero(reason == ""):  # one landmark = one small OpenCV search
        pk, f = p[k], int(factor[k])
        chip = database.chips[k]
        Hk = H[k]
        amb = None
        if f > 1:
            sc = int(S_c[k] // f)
            o_c = np.round(pk / f - sc / 2).astype(int)  # centred to within f/2 px
            tpl = warp_template(chip, Hk, o_c * f, int(S_c[k]), f)
            if cv2.meanStdDev(tpl)[1][0, 0] < opt.min_template_std:
                reason[k] = "flat template"
                continue
            radius = np.ceil(half[k] / f).astype(int) + 1
            got = _search(_level(img, f, cache), tpl, o_c, radius)
            if got is None:
                reason[k] = "search window outside frame"
                continue
            surf, (wx, wy) = got
            j, i = np.unravel_index(int(np.argmax(surf)), surf.shape)
            if i in (0, surf.shape[1] - 1) or j in (0, surf.shape[0] - 1):
                reason[k] = "peak at search-window edge"
                continue
            amb = second_peak_ratio(surf, opt.exclusion_px)
            shift = f * np.array([wx + i - o_c[0], wy + j - o_c[1]], float)
            pk = pk + shift
            Hk = np.array([[1.0, 0, shift[0]], [0, 1.0, shift[1]], [0, 0, 1.0]]) @ Hk
            radius = np.array([f // 2 + 2, f // 2 + 2])
        else:
            radius = np.ceil(half[k]).astype(int) + 1
        o = np.floor(pk).astype(int) - s // 2
        tpl = warp_template(chip, Hk, o, s)
        if cv2.meanStdDev(tpl)[1][0, 0] < opt.min_template_std:
            reason[k] = "flat template"
            continue
        got = _search(img, tpl, o, radius)
        if got is None:
            reason[k] = "search window outside frame"
            continue
        surf, (wx, wy) = got
        j, i = np.unravel_index(int(np.argmax(surf)), surf.shape)
        if i in (0, surf.shape[1] - 1) or j in (0, surf.shape[0] - 1):
            reason[k] = "peak at search-window edge"
            continue
        found[k] = True
        patches[k] = surf[j - 1:j + 2, i - 1:i + 2]
        score[k] = surf[j, i]
        ambiguity[k] = second_peak_ratio(surf, opt.exclusion_px) if amb is None else amb
        meas_base[k] = pk + np.array([wx + i - o[0], wy + j - o[1]], float)

    offsets, curvature = subpixel_peaks(patches)
    with np.errstate(divide="ignore", invalid="ignore"):
        sigma = np.sqrt(opt.error_floor_px**2
                        + opt.error_scale**2 * np.maximum(1 - score, 0) / curvature)
    sigma = np.where(np.isfinite(sigma), sigma, np.inf)
    low = found & (score < opt.min_score)
    reason[low] = "low score"
    amb_bad = found & ~low & (ambiguity > opt.max_ambiguity)
    reason[amb_bad] = "ambiguous"
    flat = found & ~low & ~amb_bad & (curvature <= 0)
    reason[flat] = "no peak curvature"
    ok = found & (reason == "")
    return Matches(
        ids=database.ids[ok],
        points_world=X[ok],
        pixels=(meas_base + offsets)[ok],
        sigma_px=sigma[ok],
        score=score[ok],
        ambiguity=ambiguity[ok],
        predicted=p[ok],
        rejected_ids=database.ids[~ok],
        rejected_reasons=reason[~ok].astype(str),
    )
