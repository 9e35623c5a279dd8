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
from aerial_ldp.frontend.similarity import DESCRIPTOR_MARGIN_PX, cfog, correlate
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


def _search(image: np.ndarray, template: np.ndarray, origin: np.ndarray, radius: np.ndarray,
            similarity: str = "ncc"):
    """Correlate ``template`` (top-left at ``origin``) over +-``radius`` px.

    ``template`` is grey for ``"ncc"`` and the descriptor channels for the
    others; the window's descriptor is computed on the window plus a margin,
    so that it does not depend on the crop.
    Returns (surface, window top-left) or None when the window leaves no room.
    """
    h, w = image.shape
    s = template.shape[0]
    x0, y0 = max(0, origin[0] - radius[0]), max(0, origin[1] - radius[1])
    x1, y1 = min(w, origin[0] + s + radius[0]), min(h, origin[1] + s + radius[1])
    if x1 - x0 < s + 2 or y1 - y0 < s + 2:
        return None
    if similarity == "ncc":
        window = image[y0:y1, x0:x1]
        if window.dtype != np.float32:
            window = window.astype(np.float32)
        return cv2.matchTemplate(window, template, cv2.TM_CCOEFF_NORMED), (x0, y0)
    m = DESCRIPTOR_MARGIN_PX
    xa, ya = max(0, x0 - m), max(0, y0 - m)
    d = cfog(image[ya:min(h, y1 + m), xa:min(w, x1 + m)])
    return correlate(d[y0 - ya:y1 - ya, x0 - xa:x1 - xa], template), (x0, y0)


def _template(chip: np.ndarray, H: np.ndarray, origin, size: int, downsample: int,
              similarity: str) -> tuple[np.ndarray, np.ndarray]:
    """(grey template, template to search with) of ``size`` frame px at ``origin``.

    For a descriptor similarity the chip is warped with a margin of
    ``DESCRIPTOR_MARGIN_PX`` (level pixels) so that the template's channels
    are computed like the window's, then cropped.
    """
    if similarity == "ncc":
        tpl = warp_template(chip, H, origin, size, downsample)
        return tpl, tpl
    m = DESCRIPTOR_MARGIN_PX
    big = warp_template(chip, H, np.asarray(origin) - m * downsample, size + 2 * m * downsample,
                        downsample)
    return big[m:-m, m:-m], cfog(big)[m:-m, m:-m]


def _peak(image: np.ndarray, template: tuple[np.ndarray, np.ndarray], origin: np.ndarray,
          radius: np.ndarray, min_std: float, similarity: str = "ncc", allow_edge: bool = False):
    """Correlation surface of ``template`` and its interior peak, or why there is none.

    ``template`` is (grey, what to search with) from :func:`_template`.
    ``allow_edge``: return the surface even when its maximum is on the border
    (the caller then looks for interior maxima).
    Returns (surface, peak column i, peak row j, window left wx, window top wy)
    or a reason string.
    """
    grey, template = template
    if cv2.meanStdDev(grey)[1][0, 0] < min_std:
        return "flat template"
    got = _search(image, template, origin, radius, similarity)
    if got is None:
        return "search window outside frame"
    surf, (wx, wy) = got
    j, i = np.unravel_index(int(np.argmax(surf)), surf.shape)
    # a peak on the border is a truncated hill: its sub-pixel fit would be wrong
    if not allow_edge and (i in (0, surf.shape[1] - 1) or j in (0, surf.shape[0] - 1)):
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
        # per landmark: [(score, measured base pixel, 3 x 3 patch), ...] of its rivals
        self.alternates: list[list] = [[] for _ in range(n)]


# the smallest fine template a landmark's chip may shrink it to (frame px); measured
# on the real oblique UAV frames (docs/frontend.md, "Matching"): more correct matches,
# the same gross ones in the final consensus
MIN_FINE_PX = 17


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
                  cache: dict, chips: np.ndarray | None = None) -> None:
    """Search landmarks ``idx`` (predicted at ``p``, half-windows ``half``).

    ``chips``: the database's chips as prepared for this frame (blurred to the
    frame's effective resolution); None: ``db.chips``.
    """
    chips = db.chips if chips is None else chips
    # "auto" searches with NCC first (match_frame retries the failures with CFOG)
    sim = "ncc" if opt.similarity == "auto" else opt.similarity
    if len(idx) == 0:
        return
    s = int(opt.template_px)
    factor = _levels(half[idx], opt)
    S_c = -(-opt.coarse_template_px // factor) * factor
    # Chip coverage of both templates at their actual origins. The fine template
    # is later moved with its homography, so the chip region it needs is fixed.
    pi, Hi = p[idx], H[idx]
    f2 = factor[:, None]
    # the fine template shrinks per landmark (3/4, then 1/2 of its side, never
    # below MIN_FINE_PX) where its chip cannot hold it: in an oblique frame the
    # far landmarks' chips appear smaller than the near ones'
    s_k = np.full(len(idx), s)
    covered = np.zeros(len(idx), bool)
    for frac in (1.0, 0.75, 0.5):
        s_try = max(min(s, MIN_FINE_PX), int(round(s * frac)))
        todo = ~covered
        if not todo.any():
            break
        ok = np.zeros(len(idx), bool)
        ok[todo] = template_inside_chip(Hi[todo], np.floor(pi[todo]) - s_try // 2, s_try,
                                        db.chip_px)
        s_k = np.where(ok, s_try, s_k)
        covered |= ok
    coarse = factor > 1
    fits = ~coarse
    # the coarse template shrinks (3/4, then 1/2, never below the fine one) where
    # the chip cannot hold it: an oblique or coarser frame sees more ground per pixel
    for frac in (1.0, 0.75, 0.5):
        S_try = np.maximum(-(-np.ceil(opt.coarse_template_px * frac).astype(int) // factor),
                           -(-s_k // factor)) * factor
        todo = coarse & ~fits
        if not todo.any():
            break
        o_try = f2 * np.round(pi / f2 - (S_try // factor)[:, None] / 2)
        ok = np.zeros(len(idx), bool)
        ok[todo] = template_inside_chip(Hi[todo], o_try[todo], S_try[todo], db.chip_px)
        S_c = np.where(ok, S_try, S_c)
        fits |= ok
    covered &= fits
    st.reason[idx[~covered]] = "chip too small for template"
    K = max(1, int(opt.coarse_candidates))
    for k, f, S, s in zip(idx[covered], factor[covered], S_c[covered], s_k[covered], strict=True):
        # one landmark = a few small OpenCV searches
        pk, f, S, s = p[k], int(f), int(S), int(s)
        chip = chips[k]
        Hk = H[k]
        if f > 1:
            sc = S // f
            o_c = np.round(pk / f - sc / 2).astype(int)  # centred to within f/2 px
            tpl = _template(chip, Hk, o_c * f, S, f, sim)
            radius = np.ceil(half[k] / f).astype(int) + 1
            got = _peak(_level(img, f, cache), tpl, o_c, radius, opt.min_template_std, sim,
                        allow_edge=K > 1)
            if isinstance(got, str):
                st.reason[k] = got
                continue
            surf, i, j, wx, wy = got
            tops = _top_peaks(surf, K, opt.exclusion_px) if K > 1 else [(j, i)]
            if not tops:
                st.reason[k] = "peak at search-window edge"
                continue
            fine_radius = np.array([f // 2 + 2, f // 2 + 2])
            results, why = [], "peak at search-window edge"
            for j_c, i_c in tops:
                shift = f * np.array([wx + i_c - o_c[0], wy + j_c - o_c[1]], float)
                T = np.array([[1.0, 0, shift[0]], [0, 1.0, shift[1]], [0, 0, 1.0]])
                r = _fine(img, chip, T @ Hk, pk + shift, fine_radius, s, opt, sim)
                if isinstance(r, str):
                    why = r
                else:
                    results.append(r)
            if not results:
                st.reason[k] = why
                continue
            results.sort(key=lambda r: -r[0])
            if K > 1:
                amb = _fine_ambiguity(results, opt.exclusion_px)
            else:
                amb = second_peak_ratio(surf, opt.exclusion_px)
        else:
            radius = np.ceil(half[k]).astype(int) + 1
            got = _fine(img, chip, Hk, pk, radius, s, opt, sim, keep=K)
            if isinstance(got, str):
                st.reason[k] = got
                continue
            results = [got] + list(got[4])
            amb = got[3]
        score, meas, patch = results[0][:3]
        st.found[k] = True
        st.patches[k] = patch
        st.score[k] = score
        st.ambiguity[k] = amb
        st.meas_base[k] = meas
        # the rivals, for a matcher that passes several peaks on to RANSAC/LD
        st.alternates[k] = [(r[0], r[1], r[2]) for r in results[1:]
                            if np.max(np.abs(r[1] - meas)) > opt.exclusion_px]


def _top_peaks(surf: np.ndarray, k: int, exclusion_px: int) -> list[tuple[int, int]]:
    """Up to ``k`` interior local maxima (row, col) of a surface, best first, at least
    ``exclusion_px`` apart (Chebyshev); maxima on the border are truncated hills."""
    s = np.asarray(surf, np.float32)
    peaks = (s >= cv2.dilate(s, _K3)) & (s > -1)
    peaks[0, :] = peaks[-1, :] = peaks[:, 0] = peaks[:, -1] = False
    jj, ii = np.nonzero(peaks)
    order = np.argsort(-s[jj, ii])[: 8 * k]  # a few dozen maxima at most
    out: list[tuple[int, int]] = []
    for q in order:
        j, i = int(jj[q]), int(ii[q])
        if all(max(abs(j - a), abs(i - b)) > exclusion_px for a, b in out):
            out.append((j, i))
            if len(out) == k:
                break
    return out


_K3 = np.ones((3, 3), np.uint8)


def _fine(img, chip, Hk, pk, radius, s: int, opt: MatchOptions, sim: str, keep: int = 1):
    """Full-resolution search around ``pk``: (score, measured base pixel, 3 x 3 patch,
    ambiguity, rivals) or a reason. With ``keep`` > 1 the rivals are the next
    interior local maxima, graded the same way."""
    o = np.floor(pk).astype(int) - s // 2
    tpl = _template(chip, Hk, o, s, 1, sim)
    got = _peak(img, tpl, o, radius, opt.min_template_std, sim, allow_edge=keep > 1)
    if isinstance(got, str):
        return got
    surf, i, j, wx, wy = got
    base = pk - o + np.array([wx, wy], float)
    tops = _top_peaks(surf, keep, opt.exclusion_px) if keep > 1 else [(j, i)]
    if not tops:
        return "peak at search-window edge"
    amb = second_peak_ratio(surf, opt.exclusion_px)
    graded = [(float(surf[b, a]), base + [a, b], surf[b - 1:b + 2, a - 1:a + 2]) for b, a in tops]
    return graded[0] + (amb, graded[1:])


def _fine_ambiguity(results: list, exclusion_px: int) -> float:
    """Second-best over best full-resolution score among distinct verified candidates."""
    best = results[0]
    rivals = [r[0] for r in results[1:] if np.max(np.abs(r[1] - best[1])) > exclusion_px]
    if not rivals or best[0] <= 0:
        return 0.0 if best[0] > 0 else 1.0
    return float(min(max(max(rivals), 0.0) / best[0], 1.0))
