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
from aerial_ldp.frontend.landmark_options import LandmarkOptions
from aerial_ldp.frontend.match_options import MatchOptions

__all__ = ["chip_to_frame_scale", "frame_gsd_m", "in_reach", "landmark_density_warning",
           "landmark_sizes_warning", "template_sizes"]

# a frame this much finer or coarser than the landmarks were sized for is told so
_SIZES_WARNING = 1.5
# cos(75 deg): an axis further from the vertical than this has no meaningful centre pixel
_MIN_COS_TILT = float(np.cos(np.radians(75.0)))
# LandmarkOptions' default sizes: the ones stated for frames of the ortho's pixel
_DEFAULT_SIZES = {k: getattr(LandmarkOptions(), k)
                  for k in ("chip_px", "feature_px", "min_distance_px")}
# a frame with fewer landmarks than this predicted in it is told so: RANSAC/LD needs 4,
# and a consensus worth its standard deviations some 10-20 (the paper's Sec. IV.E frame
# has 25); the suggested database has about 30 in such a frame
_FEW_LANDMARKS = 12
_LANDMARKS_WANTED = 30


def chip_to_frame_scale(H: np.ndarray, chip_px: int) -> np.ndarray:
    """(N,) frame pixels per chip pixel at each chip's centre (sqrt |det| of the warp's Jacobian)."""
    c = chip_px / 2.0
    q = H @ np.array([c, c, 1.0])
    w = q[:, 2]
    x = q[:, :2] / w[:, None]
    J = (H[:, :2, :2] - x[:, :, None] * H[:, 2:3, :2]) / w[:, None, None]
    with np.errstate(invalid="ignore"):
        return np.sqrt(np.abs(np.linalg.det(J)))


def frame_gsd_m(camera: Camera, pose, ground_z: float) -> float:
    """The frame's ground pixel at its centre, m (NaN: its axis does not meet the ground).

    Where the optical axis meets the horizontal plane at ``ground_z``, the
    side of the square of equal area a pixel covers there:
    ``slant / (f * sqrt(cos(theta)))``, ``theta`` the axis's angle from the
    vertical, ``f`` the geometric mean of the focal lengths (px). NaN beyond
    75 deg from the vertical, where the frame's centre says little of where
    its landmarks lie.

    Parameters
    ----------
    camera : Camera
    pose : Pose
        ``cam_from_world`` in a local ENU frame (up is +z).
    ground_z : float
        The ground's height in that frame (e.g. the median of the landmarks in view).

    Returns
    -------
    float
        Metres, or NaN.
    """
    axis = pose.R.T @ np.array([0.0, 0.0, 1.0])
    down = -axis[2]
    height = pose.center[2] - float(ground_z)
    if not (np.isfinite(height) and height > 0 and down > _MIN_COS_TILT):
        return float("nan")
    slant = height / down
    f = np.sqrt(camera.focal_px * (camera.focal_y or camera.focal_px))
    return float(slant / (f * np.sqrt(down)))


def landmark_sizes_warning(gsd_m: float, meta: dict) -> str | None:
    """A user's next step when a frame's pixel is far from what the landmarks were sized for.

    ``gsd_m``: the frame's ground pixel at its centre (:func:`frame_gsd_m`);
    ``meta``: the database's metadata, whose ``sizes`` say the frames' pixel
    its chips, patches and spacing were scaled for (``frame_gsd_m``) or the
    ortho's own (``ortho_gsd_m``). None within 1.5x either way, for a
    database that does not record its sizes, and for one whose sizes the
    user chose without saying for which frames (not the defaults, no
    ``frame_gsd_m``: what they suit is theirs to know).
    """
    sizes = meta.get("sizes") or {}
    if sizes.get("frame_gsd_m") is None and any(
            sizes.get(k) not in (None, v) for k, v in _DEFAULT_SIZES.items()):
        return None
    built_for = sizes.get("frame_gsd_m") or sizes.get("ortho_gsd_m")
    if not (built_for and np.isfinite(gsd_m) and gsd_m > 0):
        return None
    ratio = built_for / gsd_m
    if 1.0 / _SIZES_WARNING < ratio < _SIZES_WARNING:
        return None
    whose = "" if sizes.get("frame_gsd_m") else ", the ortho's pixel"
    return (f"landmarks: this frame's ground pixel at its centre is {gsd_m:.2g} m, "
            f"{max(ratio, 1 / ratio):.1f}x {'finer' if ratio > 1 else 'coarser'} than the "
            f"frames the landmark database was sized for ({built_for:.2g} m{whose}): "
            f"`aerial-ldp landmarks ... --frame-gsd-m {gsd_m:.2g}` sizes its chips, patches "
            "and spacing for it")


def landmark_density_warning(in_frame: int, in_database: int) -> str | None:
    """A user's next step when a frame has few landmarks predicted inside it.

    ``in_frame``: the landmarks predicted inside the frame (matched or rejected
    for anything but "outside frame"); ``in_database``: the database's. None
    from 12 landmarks on. A database of a large ortho with the default count
    spreads its landmarks thin over it: the suggested count puts about 30 in
    a frame like this one.
    """
    if in_frame >= _FEW_LANDMARKS or in_database <= 0:
        return None
    if in_frame == 0:
        return ("landmarks: none of the database's landmarks is predicted inside this frame "
                "(is the frame over the landmarks' ortho, and its navigation right?)")
    count = int(np.ceil(in_database * _LANDMARKS_WANTED / in_frame / 10.0) * 10)
    return (f"landmarks: only {in_frame} of the database's {in_database} landmarks are "
            f"predicted inside this frame: a denser database (`aerial-ldp landmarks ... "
            f"--count {count}`; if the database is already short of its count, what its "
            "note names, e.g. --frame-gsd-m) gives it about 30")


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
