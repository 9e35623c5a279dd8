"""What of the landmarks and their templates a frame holds, before any correlation.

How large a landmark's chip appears in the frame (:func:`chip_to_frame_scale`),
the template sides the frame's chips hold (:func:`template_sizes`), and which
landmarks the frame may show, predicted inside it or near enough off its edge
(:func:`in_reach`).

References
----------
Fischler & Bolles (1981), Sec. IV.E (the landmarks the prior puts in view).
"""

from __future__ import annotations

import numpy as np

from aerial_ldp.camera import Camera
from aerial_ldp.frontend.match_options import MatchOptions

__all__ = ["chip_to_frame_scale", "chip_scale_warning", "in_reach", "template_sizes"]

# a frame this much finer or coarser than the landmarks were built for is told so
_SCALE_WARNING = 1.5


def chip_to_frame_scale(H: np.ndarray, chip_px: int) -> np.ndarray:
    """(N,) frame pixels per chip pixel at each chip's centre (sqrt |det| of the warp's Jacobian)."""
    c = chip_px / 2.0
    q = H @ np.array([c, c, 1.0])
    w = q[:, 2]
    x = q[:, :2] / w[:, None]
    J = (H[:, :2, :2] - x[:, :, None] * H[:, 2:3, :2]) / w[:, None, None]
    with np.errstate(invalid="ignore"):
        return np.sqrt(np.abs(np.linalg.det(J)))


def chip_scale_warning(scale: float, meta: dict) -> str | None:
    """A user's next step when a frame sees the chips far from the size they were made for.

    ``scale``: frame pixels per chip pixel (median over the frame's landmarks,
    ``Matches.stats["chip_to_frame_scale"]``); ``meta``: the database's
    metadata (its ``sizes``). None when the chips suit the frame (within 1.5x
    either way of what the database was built for).
    """
    sizes = meta.get("sizes") or {}
    ortho_gsd = sizes.get("ortho_gsd_m")
    built_for = sizes.get("frame_gsd_m") or ortho_gsd
    if not (np.isfinite(scale) and scale > 0):
        return None
    # the scale the database's sizes assumed: 1 for the ortho's own pixel
    expected = ortho_gsd / built_for if ortho_gsd and built_for else 1.0
    ratio = scale / expected
    if 1.0 / _SCALE_WARNING < ratio < _SCALE_WARNING:
        return None
    how = "finer" if ratio > 1 else "coarser"
    gsd = (f" {ortho_gsd / scale:.2g}" if ortho_gsd else " (the frames' pixel, m)")
    return (f"landmarks: this frame is {max(ratio, 1 / ratio):.1f}x {how} than the landmark "
            f"database was built for (each chip pixel {scale:.2f} frame pixels): a database "
            f"built with `aerial-ldp landmarks ... --frame-gsd-m{gsd}` has chips, patches and "
            "spacing sized for it")


def template_sizes(H: np.ndarray, chip_px: int, opt: MatchOptions) -> tuple[int, int]:
    """Template and coarse-template sides for one frame, from how large its chips appear.

    A chip of ``chip_px`` ortho pixels appears ``chip_px * s`` frame pixels
    wide, ``s`` the frame-from-chip scale at the chip centre (square root of
    the homography's Jacobian determinant, median over the landmarks). An
    axis-aligned template fits inside it in any rotation up to that side /
    sqrt(2); 2 px are kept for the warp's interpolation. The options' sizes
    are the upper limits (a 2000 px frame at 0.61 m over a 0.5 m ortho keeps
    them: 129 x 0.82 / sqrt(2) = 74 px).

    Parameters
    ----------
    H : (N, 3, 3) array
        Frame-from-chip homographies of the visible landmarks.
    chip_px : int
    opt : MatchOptions

    Returns
    -------
    (template_px, coarse_template_px)
    """
    if len(H) == 0:
        return int(opt.template_px), int(opt.coarse_template_px)
    scale = chip_to_frame_scale(H, chip_px)
    fit = int(np.floor(chip_px * float(np.nanmedian(scale)) / np.sqrt(2.0))) - 2
    coarse = max(3, min(int(opt.coarse_template_px), fit))
    return max(3, min(int(opt.template_px), coarse)), coarse


def in_reach(pixels: np.ndarray, half_window: np.ndarray, camera: Camera,
             opt: MatchOptions) -> np.ndarray:
    """(N,) bool: the landmark may be in the frame, its template inside it.

    Inside the frame, ``opt.template_px / 2 + 1`` from its border, or predicted
    off it by at most ``opt.off_frame_sigma`` predicted standard deviations
    (and the search half-width) on each axis. A prior a few metres and degrees
    off moves a UAV frame's predictions by more than the template, and where
    the reference covers only the frame's edge (an ortho of another oblique
    view) most of the landmarks the frame shows can be predicted just off it;
    such a landmark is searched in the part of its window inside the frame.

    Parameters
    ----------
    pixels : (N, 2) array
        Predicted positions (NaN: behind the camera).
    half_window : (N, 2) array
        The predictions' ``opt.n_sigma``-sigma half-widths, px
        (:attr:`Prediction.half_window`).
    camera : Camera
    opt : MatchOptions
    """
    p = np.nan_to_num(np.asarray(pixels, float), nan=-1e9)
    w = np.asarray(half_window, float)
    reach = np.minimum(opt.off_frame_sigma * w / opt.n_sigma,
                       np.clip(w, opt.min_search_px, opt.max_search_px))
    m = opt.template_px / 2 + 1
    lo, hi = np.array([m, m]), np.array([camera.width - m, camera.height - m])
    # how far the prediction is from the nearest template centre inside the frame
    gap = np.abs(np.clip(p, lo, hi) - p)
    return np.all(np.isfinite(pixels), axis=1) & np.all(gap <= reach, axis=1)
