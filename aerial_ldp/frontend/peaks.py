"""Grading a correlation peak: its sub-pixel position, sharpness and ambiguity.

References
----------
Fischler & Bolles (1981), Sec. IV.E (landmarks located by cross correlation,
some wrongly: the ambiguity grades how likely a match is a gross error).
"""

from __future__ import annotations

import cv2
import numpy as np

__all__ = ["second_peak_ratio", "subpixel_peaks"]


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
