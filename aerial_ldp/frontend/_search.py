"""The matcher's template searches: one small OpenCV NCC search per landmark, coarse to fine.

Fills a :class:`_State` batch by batch for :func:`aerial_ldp.frontend.match.match_frame`.

References
----------
Fischler & Bolles (1981), Sec. IV.E.
"""

from __future__ import annotations

import cv2
import numpy as np

from aerial_ldp.frontend.database import LandmarkDatabase
from aerial_ldp.frontend.match_options import MatchOptions
from aerial_ldp.frontend.peaks import second_peak_ratio
from aerial_ldp.frontend.warp import template_inside_chip, warp_template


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


def _peak(image: np.ndarray, template: np.ndarray, origin: np.ndarray, radius: np.ndarray,
          min_std: float):
    """Correlation surface of ``template`` and its interior peak, or why there is none.

    Returns (surface, peak column i, peak row j, window left wx, window top wy)
    or a reason string.
    """
    if cv2.meanStdDev(template)[1][0, 0] < min_std:
        return "flat template"
    got = _search(image, template, origin, radius)
    if got is None:
        return "search window outside frame"
    surf, (wx, wy) = got
    j, i = np.unravel_index(int(np.argmax(surf)), surf.shape)
    # a peak on the border is a truncated hill: its sub-pixel fit would be wrong
    if i in (0, surf.shape[1] - 1) or j in (0, surf.shape[0] - 1):
        return "peak at search-window edge"
    return surf, i, j, wx, wy


class _State:
    """Per-landmark search results, filled in batches."""

    def __init__(self, n: int) -> None:
        self.found = np.zeros(n, bool)
        self.meas_base = np.zeros((n, 2))
        self.patches = np.zeros((n, 3, 3))
        self.score = np.zeros(n)
        self.ambiguity = np.zeros(n)
        self.reason = np.full(n, "", dtype=object)


def _levels(half: np.ndarray, opt: MatchOptions) -> np.ndarray:
    """(N,) downsampling factor of each landmark's coarse search (1: none)."""
    factor = np.ones(len(half), int)
    need = np.max(half, axis=1)
    while True:
        grow = (need / factor > opt.coarse_radius_px) & (factor < opt.max_downsample)
        if not grow.any():
            return factor
        factor[grow] *= 2


def _search_batch(idx: np.ndarray, img: np.ndarray, db: LandmarkDatabase, H: np.ndarray,
                  p: np.ndarray, half: np.ndarray, opt: MatchOptions, st: _State,
                  cache: dict) -> None:
    """Search landmarks ``idx`` (predicted at ``p``, half-windows ``half``)."""
    if len(idx) == 0:
        return
    s = int(opt.template_px)
    factor = _levels(half[idx], opt)
    S_c = -(-opt.coarse_template_px // factor) * factor
    # Chip coverage of both templates at their actual origins. The fine template
    # is later moved with its homography, so the chip region it needs is fixed.
    pi, Hi = p[idx], H[idx]
    f2 = factor[:, None]
    origin_c = f2 * np.round(pi / f2 - (S_c // factor)[:, None] / 2)
    covered = template_inside_chip(Hi, np.floor(pi) - s // 2, s, db.chip_px)
    coarse = factor > 1
    covered[coarse] &= template_inside_chip(Hi[coarse], origin_c[coarse], S_c[coarse], db.chip_px)
    st.reason[idx[~covered]] = "chip too small for template"
    for k, f, S in zip(idx[covered], factor[covered], S_c[covered], strict=True):
        # one landmark = one small OpenCV search
        pk, f, S = p[k], int(f), int(S)
        chip = db.chips[k]
        Hk = H[k]
        amb = None
        if f > 1:
            sc = S // f
            o_c = np.round(pk / f - sc / 2).astype(int)  # centred to within f/2 px
            tpl = warp_template(chip, Hk, o_c * f, S, f)
            radius = np.ceil(half[k] / f).astype(int) + 1
            got = _peak(_level(img, f, cache), tpl, o_c, radius, opt.min_template_std)
            if isinstance(got, str):
                st.reason[k] = got
                continue
            surf, i, j, wx, wy = got
            amb = second_peak_ratio(surf, opt.exclusion_px)
            shift = f * np.array([wx + i - o_c[0], wy + j - o_c[1]], float)
            pk = pk + shift
            Hk = np.array([[1.0, 0, shift[0]], [0, 1.0, shift[1]], [0, 0, 1.0]]) @ Hk
            radius = np.array([f // 2 + 2, f // 2 + 2])
        else:
            radius = np.ceil(half[k]).astype(int) + 1
        o = np.floor(pk).astype(int) - s // 2
        tpl = warp_template(chip, Hk, o, s)
        got = _peak(img, tpl, o, radius, opt.min_template_std)
        if isinstance(got, str):
            st.reason[k] = got
            continue
        surf, i, j, wx, wy = got
        st.found[k] = True
        st.patches[k] = surf[j - 1:j + 2, i - 1:i + 2]
        st.score[k] = surf[j, i]
        st.ambiguity[k] = second_peak_ratio(surf, opt.exclusion_px) if amb is None else amb
        st.meas_base[k] = pk + np.array([wx + i - o[0], wy + j - o[1]], float)
