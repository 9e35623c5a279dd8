"""Similarity measures for template search: raw NCC (the paper's) and a multi-temporal one.

Raw normalised cross correlation of grey values (``"ncc"``) is what Sec. IV.E
describes, and it works when the frame and the reference come from the same
sensor and date. Across dates, seasons and sensors grey values change
non-linearly (another sensor's spectral response, another sun, grown
vegetation) while the *shape* of permanent structure stays. ``"cfog"``
correlates dense gradient-orientation channels instead (Ye et al. 2019,
CFOG: channel features of orientated gradients): the gradient projected on
``bins`` orientations over [0, pi) (unsigned, so a contrast reversal between
sensors keeps its channel), smoothed in space and across orientation, and
normalised per pixel so that only the local structure's orientation pattern
counts, not its contrast. The channels are compared by a zero-mean normalised
correlation summed over all channels (one score in [-1, 1], like NCC).

References
----------
Fischler & Bolles (1981), Sec. IV.E (landmarks located by correlation).
Ye, Bruzzone, Shan, Bovolo, Zhu (2019), "Fast and robust matching for
multimodal remote sensing image registration", IEEE TGRS 57(11).
"""

from __future__ import annotations

import cv2
import numpy as np

__all__ = ["SIMILARITIES", "DESCRIPTOR_MARGIN_PX", "cfog", "correlate"]

SIMILARITIES = ("ncc", "cfog", "auto")
# pixels a descriptor needs beyond a patch (gradient + smoothing support),
# so that a patch's descriptor does not depend on how it was cropped
DESCRIPTOR_MARGIN_PX = 3

_BINS = 9
_THETA = np.pi * np.arange(_BINS) / _BINS
_COS = np.cos(_THETA).astype(np.float32)
_SIN = np.sin(_THETA).astype(np.float32)


def cfog(image: np.ndarray, *, sigma_px: float = 0.8, eps: float | None = None) -> np.ndarray:
    """Dense gradient-orientation channels of a grey patch (CFOG).

    Parameters
    ----------
    image : (h, w) array
        Grey values.
    sigma_px : float
        Spatial Gaussian smoothing of each channel.
    eps : float or None
        Regulariser of the per-pixel normalisation (grey levels per pixel);
        None: 10 % of the patch's mean gradient magnitude, so flat areas stay
        near zero instead of amplifying noise.

    Returns
    -------
    (h, w, 9) float32 array
        Channels for orientations k pi / 9, k = 0..8; each pixel's vector has
        a norm of at most 1.
    """
    g = np.asarray(image, dtype=np.float32)
    # central differences: the Sobel's extra smoothing would blur fine structure
    gx = cv2.filter2D(g, cv2.CV_32F, np.array([[-0.5, 0.0, 0.5]], np.float32),
                      borderType=cv2.BORDER_REPLICATE)
    gy = cv2.filter2D(g, cv2.CV_32F, np.array([[-0.5], [0.0], [0.5]], np.float32),
                      borderType=cv2.BORDER_REPLICATE)
    # one OpenCV pass per orientation (9 bins, not a per-pixel loop): several
    # times faster than broadcasting (h, w, 9) arrays through numpy
    raw = [cv2.GaussianBlur(cv2.absdiff(cv2.addWeighted(gx, float(c), gy, float(s), 0.0), 0.0),
                            (0, 0), sigma_px, borderType=cv2.BORDER_REPLICATE)
           for c, s in zip(_COS, _SIN, strict=True)]
    # smoothing across orientation (circular [1, 2, 1] / 4): an edge between two bins
    chans = [cv2.addWeighted(cv2.addWeighted(raw[k - 1], 0.25, raw[(k + 1) % _BINS], 0.25, 0.0),
                             1.0, raw[k], 0.5, 0.0) for k in range(_BINS)]
    sq = chans[0] * chans[0]
    for c in chans[1:]:
        sq += c * c
    norm = cv2.sqrt(sq)
    if eps is None:
        eps = 0.1 * float(norm.mean()) + 1e-6
    inv = 1.0 / (norm + np.float32(eps))
    ch = np.stack([c * inv for c in chans], axis=2)
    return ch.astype(np.float32, copy=False)


def _box_sums(a: np.ndarray, s: int) -> np.ndarray:
    """Sums of ``a`` (h, w[, C]) over every ``s`` x ``s`` window: (h-s+1, w-s+1[, C])."""
    h, w = a.shape[:2]
    out = cv2.boxFilter(a, -1, (s, s), normalize=False, anchor=(0, 0),
                        borderType=cv2.BORDER_CONSTANT)
    return out.reshape(a.shape)[: h - s + 1, : w - s + 1]


def correlate(window: np.ndarray, template: np.ndarray) -> np.ndarray:
    """Zero-mean normalised correlation of a (multi-channel) template over a window.

    For 2-D inputs this is ``cv2.matchTemplate(..., TM_CCOEFF_NORMED)``. For
    ``C`` channels the means are removed per channel and the normalisation
    is over all channels together: a single score in [-1, 1] per position
    (OpenCV's normalised modes stop at 4 channels).

    Parameters
    ----------
    window : (h, w) or (h, w, C) float32 array
    template : (s, s) or (s, s, C) float32 array

    Returns
    -------
    (h - s + 1, w - s + 1) float32 array
    """
    if window.ndim == 2:
        return cv2.matchTemplate(window, template, cv2.TM_CCOEFF_NORMED)
    s = template.shape[0]
    n = float(s * template.shape[1])
    t0 = template - template.mean(axis=(0, 1), dtype=np.float64).astype(np.float32)
    t_var = float(np.einsum("ijk,ijk->", t0, t0))
    num = cv2.matchTemplate(window, t0, cv2.TM_CCORR)
    s1 = _box_sums(window, s)
    s2 = _box_sums(np.einsum("ijk,ijk->ij", window, window), s)
    w_var = s2 - np.einsum("ijk,ijk->ij", s1, s1) / n
    with np.errstate(divide="ignore", invalid="ignore"):
        out = num / np.sqrt(np.maximum(w_var, 0.0) * t_var)
    return np.where(np.isfinite(out), out, 0.0).astype(np.float32)
