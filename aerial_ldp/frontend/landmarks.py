"""Selecting landmarks from an orthophoto + DEM: textured and unambiguous.

A good control point for cross correlation (Sec. IV.E) has strong texture in
both directions (a high minimum eigenvalue of the structure tensor, Shi &
Tomasi) and no look-alike within the radius the matcher will search: its
normalised autocorrelation over that radius has no second peak close to the
main one. Heights, chip planes and relief come from the DEM
(:mod:`aerial_ldp.frontend.terrain`), chips from the ortho.

References
----------
Fischler & Bolles (1981), Sec. IV.E (landmarks located by cross correlation).
"""

from __future__ import annotations

import os
import cv2
import numpy as np

from aerial_ldp.errors import InputError
from aerial_ldp.frontend.database import LandmarkDatabase
from aerial_ldp.frontend.landmark_choice import (require_sized, spread_cells, top_per_group,
                                                 accept_candidates, candidate_counts,
                                                 choose_landmarks, rule_failures, to_score,
                                                 unscored)
from aerial_ldp.frontend.landmark_options import LandmarkOptions, search_radius_of
from aerial_ldp.frontend.ortho_source import refuse_untagged_collar
from aerial_ldp.frontend.grey_levels import stretch_of, to_gray_u8
from aerial_ldp.frontend.peaks import second_peak_ratio
from aerial_ldp.frontend.resolution import blur_sigma_px
from aerial_ldp.frontend.stability import permanence
from aerial_ldp.frontend.terrain import (build_chip_affine, candidate_terrain, check_dem_covers,
                                         warn_coarse_dem)
from aerial_ldp.geo.crs import ground_pixel_m, require_metre_heights
from aerial_ldp.io.raster import Raster

__all__ = ["LandmarkOptions", "select_landmarks", "corner_response", "detect_window",
           "candidate_scores", "accept_candidates", "rule_failures", "choose_landmarks",
           "to_score", "unscored",
           "candidate_counts", "cut_chips", "to_gray_u8", "stretch_of", "select_halo_px",
           "database_meta", "height_sigma_of", "no_candidates", "add_counts", "nms_cell_px"]


def corner_response(gray: np.ndarray) -> np.ndarray:
    """(H, W) float32 minimum-eigenvalue (Shi-Tomasi) corner response, 7 px blocks.

    ``cv2.cornerMinEigenVal``'s quantity and scale, computed with direct
    (not running-sum) filters so that a pixel's value depends only on its
    neighbourhood, bit for bit: a tile with a halo gives the same responses as
    the whole ortho (``tests/frontend/test_landmark_tiles.py``).
    """
    g = np.asarray(gray)
    scale = 1.0 / (4.0 * 7.0 * (255.0 if g.dtype == np.uint8 else 1.0))
    dx = cv2.Sobel(g, cv2.CV_32F, 1, 0, ksize=3, scale=scale, borderType=cv2.BORDER_REFLECT_101)
    dy = cv2.Sobel(g, cv2.CV_32F, 0, 1, ksize=3, scale=scale, borderType=cv2.BORDER_REFLECT_101)
    box = np.ones(7, np.float32)

    def _sum(a):
        return cv2.sepFilter2D(a, cv2.CV_32F, box, box, borderType=cv2.BORDER_REFLECT_101)

    a, b, c = _sum(dx * dx), _sum(dx * dy), _sum(dy * dy)
    a *= 0.5
    c *= 0.5
    return (a + c) - np.sqrt((a - c) ** 2 + b * b)


def select_halo_px(options: LandmarkOptions, gsd: float) -> int:
    """Pixels a tile's window must extend beyond the cells it owns (detection, uniqueness)."""
    radius_px = int(np.ceil(search_radius_of(options, gsd) / gsd))
    # also a half chip: the nodata test erodes the valid mask by a chip
    return max(options.feature_px // 2 + radius_px, options.chip_px // 2 + 1) + 8


def nms_cell_px(options: LandmarkOptions) -> int:
    """Side of the cells of which only the strongest corner is a candidate: half the
    minimum distance (the distance itself is enforced between the landmarks chosen)."""
    return max(1, int(options.min_distance_px) // 2)


def _margin(options: LandmarkOptions) -> int:
    return max(options.chip_px // 2 + 2, options.feature_px // 2 + 2)


def detect_window(window: np.ndarray, origin: tuple[int, int], owned: tuple[int, int, int, int],
                  shape: tuple[int, int], options: LandmarkOptions,
                  valid: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Candidate corners of the cells a tile owns, strongest first per spread cell.

    Parameters
    ----------
    window : (h, w) uint8 array
        Grey ortho pixels ``[r0, r0 + h) x [c0, c0 + w)``; it must reach
        :func:`select_halo_px` beyond ``owned`` (or the ortho's edge).
    origin : (r0, c0)
        Ortho pixel of ``window[0, 0]``.
    owned : (row0, row1, col0, col1)
        Ortho pixel rows/columns of the ``min_distance_px`` cells this tile owns.
    shape : (H, W)
        The whole ortho's shape.
    options : LandmarkOptions
    valid : (h, w) bool array or None
        False on the ortho's nodata: no candidate whose chip holds any (the
        edge of the data would be the strongest "corner").

    Returns
    -------
    dict
        ``col``, ``row`` (ortho pixel indices), ``texture``: the local maxima
        of the corner response that are strongest in their
        ``min_distance_px`` cell (one per cell), of which the
        ``candidates_per_cell`` strongest of each spread cell are kept.
    """
    require_sized(options)
    r0, c0 = origin
    H, W = shape
    d = nms_cell_px(options)
    response = corner_response(window)
    peak = (response == cv2.dilate(response, np.ones((3, 3), np.uint8))) & (response > 0)
    if valid is not None:
        k = options.chip_px
        inside = cv2.erode(valid.astype(np.uint8), np.ones((k, k), np.uint8),
                           borderType=cv2.BORDER_CONSTANT, borderValue=0)
        peak &= inside > 0
    m = _margin(options)
    a0, a1 = max(owned[0], m), min(owned[1], H - m)
    b0, b1 = max(owned[2], m), min(owned[3], W - m)
    if a1 <= a0 or b1 <= b0:
        return no_candidates()
    sub = peak[a0 - r0:a1 - r0, b0 - c0:b1 - c0]
    rows, cols = np.nonzero(sub)
    rows += a0
    cols += b0
    texture = response[rows - r0, cols - c0].astype(np.float64)
    # one per min_distance cell (the strongest), on a grid fixed to the ortho's pixel 0
    index = rows.astype(np.int64) * W + cols
    keep = top_per_group((rows // d).astype(np.int64) * (W // d + 1) + cols // d, texture, index, 1)
    rows, cols, texture, index = rows[keep], cols[keep], texture[keep], index[keep]
    keep = top_per_group(spread_cells(cols, rows, shape, options.count), texture, index,
                          options.depth)
    return {"col": cols[keep].astype(np.int64), "row": rows[keep].astype(np.int64),
            "texture": texture[keep]}


def no_candidates() -> dict[str, np.ndarray]:
    return {"col": np.zeros(0, np.int64), "row": np.zeros(0, np.int64), "texture": np.zeros(0)}


def candidate_scores(window: np.ndarray, origin: tuple[int, int], cols: np.ndarray,
                     rows: np.ndarray, gsd: float, options: LandmarkOptions,
                     colour: np.ndarray | None = None) -> tuple[dict[str, np.ndarray], dict]:
    """Per-candidate scores on the ortho, and the counts of the permanence test's rejections.

    ``uniqueness`` (1 - second / best NCC peak): the NCC of the ``feature_px``
    patch over a neighbourhood of radius ``search_radius_m`` (clipped to the
    ortho, so a tile with its halo sees the same pixels as the whole ortho);
    the highest other local maximum outside a 3 px exclusion zone is the
    look-alike. With ``options.permanent``, ``permanent``
    (:func:`aerial_ldp.frontend.stability.permanence` on the window, with
    ``colour`` (h, w, 3) when the ortho has it).
    """
    r0, c0 = origin
    g32 = window.astype(np.float32)
    h, w = window.shape
    half_feat = options.feature_px // 2
    radius_px = int(np.ceil(search_radius_of(options, gsd) / gsd))
    uniq = np.zeros(len(cols))
    for k, (x, y) in enumerate(zip(cols - c0, rows - r0, strict=True)):
        patch = g32[y - half_feat:y + half_feat + 1, x - half_feat:x + half_feat + 1]
        y0, y1 = max(0, y - half_feat - radius_px), min(h, y + half_feat + radius_px + 1)
        x0, x1 = max(0, x - half_feat - radius_px), min(w, x + half_feat + radius_px + 1)
        surface = cv2.matchTemplate(g32[y0:y1, x0:x1], patch, cv2.TM_CCOEFF_NORMED)
        uniq[k] = 1.0 - second_peak_ratio(surface, exclusion_px=3)
    scores = {"uniqueness": uniq}
    dropped: dict = {}
    if options.permanent:
        ij = np.column_stack([cols - c0, rows - r0])
        keep, dropped = permanence(window, ij, options.feature_px, colour=colour)
        scores["permanent"] = keep if len(ij) else np.zeros(0, bool)
    return scores, dropped


def cut_chips(window: np.ndarray, origin: tuple[int, int], cols: np.ndarray, rows: np.ndarray,
              chip_px: int) -> np.ndarray:
    """(N, P, P) north-up ortho slices centred on each ortho pixel (one strided gather)."""
    half = chip_px // 2
    if len(cols) == 0:
        return np.zeros((0, chip_px, chip_px), window.dtype)
    windows = np.lib.stride_tricks.sliding_window_view(window, (chip_px, chip_px))
    return windows[rows - origin[0] - half, cols - origin[1] - half]


def select_landmarks(ortho: Raster, dem: Raster | None = None, *, height: float | None = None,
                     options: LandmarkOptions | None = None,
                     colour: np.ndarray | None = None) -> LandmarkDatabase:
    """Build a landmark database from an orthophoto and a DEM (or a flat height).

    Parameters
    ----------
    ortho : Raster
        Grey orthophoto with a CRS (north-up or rotated; any affine transform).
    dem : Raster or None
        Heights; may be in another CRS. None: flat terrain at ``height``.
    height : float or None
        Terrain height when there is no DEM.
    options : LandmarkOptions
        With ``frame_gsd_m``, its sizes are scaled for those frames first
        (:meth:`LandmarkOptions.for_frames`).
    colour : (H, W, 3) array or None
        The ortho's RGB, for the vegetation and shadow tests of
        ``options.permanent``.

    Returns
    -------
    LandmarkDatabase
        In the ortho's CRS; up to ``options.count`` landmarks.

    Raises
    ------
    InputError
        Ortho without a CRS, neither DEM nor height.
    DataFileError
        A DEM that does not cover the ortho; an ortho without nodata or mask
        whose data a collar of 0 or 255 surrounds (give the Raster its ``nodata``).

    References
    ----------
    Fischler & Bolles (1981), Sec. IV.E.
    """
    options = options or LandmarkOptions()
    if ortho.crs is None:
        raise InputError(f"ortho {ortho.path!r} has no CRS")
    if dem is None and height is None:
        raise InputError("give a `dem` or a flat `height`")
    if dem is not None and dem.crs is not None:
        require_metre_heights(dem.crs, f"DEM `{dem.path}`")
    data = ortho.data
    step = max(1, int(np.ceil(max(data.shape) / 1024)))
    valid = ortho.valid()
    if ortho.nodata is None and ortho.mask is None:
        # as the tiled builder (OrthoSource.open): set the Raster's nodata to take it
        refuse_untagged_collar(data[..., ::step, ::step], ortho.path, option=None)
    gray = to_gray_u8(data, stretch_of(data[::step, ::step],
                                       None if valid is None else valid[::step, ::step]))
    shape = gray.shape
    # CRS units per pixel for the geometry, metres for the rules in metres
    gsd, gsd_m = ortho.gsd, ground_pixel_m(ortho.transform, ortho.crs, shape)
    frame_gsd_m, options = options.sized_for(gsd_m), options.for_frames(gsd_m)
    # the whole ortho as one tile: the tiled builder runs these same steps per tile
    found = detect_window(gray, (0, 0), (0, shape[0], 0, shape[1]), shape, options, valid)
    found.update(candidate_terrain(found["col"], found["row"], ortho.transform, ortho.crs, gsd,
                                   dem, height, options, ground_gsd_m=gsd_m))
    check_dem_covers(found, dem, ortho.path)  # before any candidate is scored
    found.update(unscored(len(found["col"]), options))
    scored, dropped = np.zeros(len(found["col"]), bool), {}
    for _ in range(2):  # the cells' strongest, then deeper where they all failed
        todo = to_score(found, scored, shape, options, gsd_m)
        if not todo.any():
            break
        scores, more = candidate_scores(gray, (0, 0), found["col"][todo], found["row"][todo],
                                        gsd_m, options, colour)
        for k, v in scores.items():
            found[k][todo] = v
        scored |= todo
        dropped = add_counts(dropped, more)
    if dem is not None:
        warn_coarse_dem(dem.path, dem.transform, dem.crs, dem.data.shape, gsd_m, options)
    counts: dict = {}
    pick = choose_landmarks(found, shape, options, gsd_m, counts)
    sel = {k: v[pick] for k, v in found.items()}
    chips = cut_chips(gray, (0, 0), sel["col"], sel["row"], options.chip_px)
    return LandmarkDatabase(
        np.array([f"L{k:04d}" for k in range(len(pick))]),
        np.column_stack([sel["x"], sel["y"], sel["z"]]), ortho.crs, chips,
        build_chip_affine(ortho.transform, sel["x"], sel["y"], sel["z"], sel["zx"], sel["zy"],
                          options.chip_px),
        np.full(len(pick), gsd), sel["texture"], sel["uniqueness"],
        database_meta(ortho.path, None if dem is None else dem.path, options,
                      blur_sigma_px(gray, mask=valid), dropped, counts,
                      dem_crs=None if dem is None else dem.crs, gsd_m=gsd_m,
                      frame_gsd_m=frame_gsd_m),
        height_sigma_of(sel, options))


def height_sigma_of(chosen: dict, options: LandmarkOptions) -> np.ndarray:
    """(N,) each landmark's height standard deviation, m: the DEM's stated
    accuracy and its roughness under the feature (:func:`candidate_terrain`)."""
    return np.hypot(options.dem_sigma_m, chosen["roughness"])


def database_meta(ortho_path, dem_path, options: LandmarkOptions, blur_px: float,
                  dropped: dict, candidates: dict | None = None, dem_crs=None,
                  gsd_m: float | None = None, frame_gsd_m: float | None = None) -> dict:
    """The database's metadata: its sources, the reference of its heights (the DEM's: a
    vertical CRS, or ``"ellipsoidal"`` for a 2-D one), the search radius, the ortho's
    blur, what the permanence test dropped, what became of the candidates
    (:func:`candidate_counts`), the sizes used (``options`` after
    :meth:`~LandmarkOptions.for_frames`; ``frame_gsd_m`` the frames' pixel they were
    scaled for, or None). ``gsd_m``: the ortho's pixel in metres, for the search
    radius's default (:func:`search_radius_of`)."""
    from aerial_ldp.geo.crs import height_label, vertical_of

    # absolute: georef finds the DEM from wherever it runs, the database from wherever it lies
    return {"source_ortho": os.path.abspath(ortho_path) if ortho_path else None,
            "source_dem": None if dem_path is None else os.path.abspath(dem_path),
            # the heights are the DEM's own: georef brings the navigation's into them
            "height_reference": height_label(None if dem_crs is None else vertical_of(dem_crs)),
            "search_radius_m": (options.search_radius_m if gsd_m is None
                                else search_radius_of(options, gsd_m)),
            # the stated accuracies of the sources (frontend/control.py)
            "ortho_sigma_m": options.ortho_sigma_m, "dem_sigma_m": options.dem_sigma_m,
            # the ortho's effective blur (px), for match_resolution
            "reference_blur_px": _finite_or_none(blur_px),
            "sizes": {"chip_px": int(options.chip_px), "feature_px": int(options.feature_px),
                      "min_distance_px": int(options.min_distance_px),
                      "frame_gsd_m": None if frame_gsd_m is None else round(float(frame_gsd_m), 6),
                      "ortho_gsd_m": None if gsd_m is None else round(float(gsd_m), 6)},
            **({"impermanent_rejected": dropped} if options.permanent else {}),
            **({"candidates": candidates} if candidates is not None else {})}


def _finite_or_none(value: float) -> float | None:
    return round(float(value), 3) if np.isfinite(value) else None


def add_counts(total: dict, more: dict) -> dict:
    """Per-reason counts summed (the permanence test's, over tiles)."""
    return {k: int(total.get(k, 0)) + int(more.get(k, 0)) for k in {*total, *more}}
