"""Selecting landmarks from an orthophoto + DEM: textured and unambiguous.

A good control point for cross correlation (Sec. IV.E) has strong texture in
both directions (a high minimum eigenvalue of the structure tensor, Shi &
Tomasi) and no look-alike within the radius the matcher will search: its
normalised autocorrelation over that radius has no second peak close to the
main one. Heights come from the DEM by bilinear sampling, the local terrain
slope from DEM differences across the chip, chips from the ortho.

References
----------
Fischler & Bolles (1981), Sec. IV.E (landmarks located by cross correlation).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from aerial_ldp.errors import DataFileError, InputError
from aerial_ldp.frontend.database import LandmarkDatabase
from aerial_ldp.frontend.peaks import second_peak_ratio
from aerial_ldp.frontend.resolution import blur_sigma_px
from aerial_ldp.frontend.stability import permanence
from aerial_ldp.geo.dem import sample_dem
from aerial_ldp.io.raster import Raster

__all__ = ["LandmarkOptions", "select_landmarks"]


@dataclass(frozen=True)
class LandmarkOptions:
    """How landmarks are chosen.

    Parameters
    ----------
    count : int
        Landmarks wanted (fewer when the ortho has fewer good points).
    chip_px : int
        Side of the stored chip (ortho pixels); it must cover the matcher's
        coarse template after warping (docs/frontend.md).
    feature_px : int
        Side of the patch whose texture and uniqueness are tested.
    search_radius_m : float
        Radius (CRS units) within which a landmark must be unambiguous.
    max_ambiguity : float
        Reject a candidate whose best off-peak autocorrelation maximum in the
        search radius exceeds this (NCC units, the main peak being 1).
    min_distance_px : int
        Minimum spacing of landmarks (ortho pixels).
    quality : float
        Corner response relative to the strongest one below which candidates
        are dropped (``cv2.goodFeaturesToTrack`` ``qualityLevel``).
    max_relief_m : float or None
        Reject candidates whose terrain over the feature patch departs from a
        plane by more than this (roof edges, walls in the DEM): the matcher
        warps a chip as a plane, so only near-planar patches are located
        exactly. None: 3 ortho pixels (1.5 m at 0.5 m; what matters is the
        parallax in pixels, so a 5 m ortho of mountains may depart by 15 m).
    permanent : bool
        Keep only candidates that look permanent
        (:func:`aerial_ldp.frontend.stability.permanence`: the corner survives
        a 4x coarser scale, the patch is not mostly shadow nor, with colour,
        vegetation), for matching frames of another date.
    """

    count: int = 100
    chip_px: int = 129
    feature_px: int = 41
    search_radius_m: float = 60.0
    max_ambiguity: float = 0.7
    min_distance_px: int = 40
    quality: float = 0.02
    max_relief_m: float | None = None
    permanent: bool = False

    def __post_init__(self) -> None:
        for name in ("count", "chip_px", "feature_px", "min_distance_px"):
            if int(getattr(self, name)) < 1:
                raise InputError(f"`{name}` must be a positive integer")
        if self.chip_px % 2 == 0:
            # an even chip centred on a pixel centre would be off by half a pixel
            raise InputError("`chip_px` must be odd")
        if self.feature_px > self.chip_px:
            raise InputError("`feature_px` must not exceed `chip_px`")
        if not 0 < self.max_ambiguity <= 1:
            raise InputError("`max_ambiguity` must be in (0, 1]")
        if not self.search_radius_m > 0:
            raise InputError("`search_radius_m` must be positive")


def _terrain_plane(dem: Raster, x: np.ndarray, y: np.ndarray, crs, half_m: float, n: int = 5):
    """Height at each point and the least-squares terrain plane over a square.

    Returns (height, dz/dx, dz/dy, max |residual| from the plane) per point;
    NaN where the square leaves the DEM.
    """
    g = np.linspace(-half_m, half_m, n)
    gx, gy = (a.ravel() for a in np.meshgrid(g, g))
    zs = sample_dem(dem, (x[:, None] + gx).ravel(), (y[:, None] + gy).ravel(), crs)
    zs = zs.reshape(len(x), n * n)
    design = np.column_stack([np.ones(n * n), gx, gy])
    coef = zs @ np.linalg.pinv(design).T  # (N, 3): offset, slope x, slope y
    relief = np.max(np.abs(zs - coef @ design.T), axis=1)
    return sample_dem(dem, x, y, crs), coef[:, 1], coef[:, 2], relief


def _candidates(gray: np.ndarray, margin: int, options: LandmarkOptions,
                valid: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    h, w = gray.shape
    mask = np.zeros((h, w), np.uint8)
    if h > 2 * margin and w > 2 * margin:
        mask[margin:h - margin, margin:w - margin] = 255
    if valid is not None:
        # no nodata anywhere in the chip: its edge would be the strongest "corner"
        k = options.chip_px
        inside = cv2.erode(valid.astype(np.uint8), np.ones((k, k), np.uint8),
                           borderType=cv2.BORDER_CONSTANT, borderValue=0)
        mask[inside == 0] = 0
    pts = cv2.goodFeaturesToTrack(gray, maxCorners=20 * options.count, qualityLevel=options.quality,
                                  minDistance=options.min_distance_px, mask=mask, blockSize=7)
    if pts is None:
        return np.zeros((0, 2), int), np.zeros(0)
    ij = np.rint(pts.reshape(-1, 2)).astype(int)  # OpenCV (x, y) of pixel centres
    response = cv2.cornerMinEigenVal(gray, blockSize=7)
    return ij, response[ij[:, 1], ij[:, 0]]


def _spread(xy: np.ndarray, texture: np.ndarray, shape: tuple[int, int], count: int) -> np.ndarray:
    """Order candidates so that the first ``count`` cover the ortho evenly.

    The image is cut into about ``count`` cells; the best candidate of every
    cell comes first, then every cell's second best, and so on (the quasi-random
    spatial spread RANSAC/LD's sampler likes, Sec. IV.A step 1).
    """
    g = max(1, int(np.ceil(np.sqrt(count))))
    h, w = shape
    cell = (np.minimum(xy[:, 1] * g // h, g - 1) * g + np.minimum(xy[:, 0] * g // w, g - 1)).astype(int)
    order = np.lexsort((-texture, cell))
    sorted_cell = cell[order]
    first = np.r_[0, np.flatnonzero(np.diff(sorted_cell)) + 1]
    rank = np.arange(len(order)) - np.repeat(first, np.diff(np.r_[first, len(order)]))
    return order[np.lexsort((-texture[order], rank))]


def _finite_or_none(value: float) -> float | None:
    return round(float(value), 3) if np.isfinite(value) else None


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
        A DEM that does not cover the ortho.

    References
    ----------
    Fischler & Bolles (1981), Sec. IV.E.
    """
    options = options or LandmarkOptions()
    if ortho.crs is None:
        raise InputError(f"ortho {ortho.path!r} has no CRS")
    if dem is None and height is None:
        raise InputError("give a `dem` or a flat `height`")
    gray = ortho.data
    if gray.dtype != np.uint8:
        lo, hi = np.nanpercentile(gray, [0.5, 99.5])
        gray = np.clip((gray - lo) * (255.0 / max(hi - lo, 1e-9)), 0, 255).astype(np.uint8)
    gsd = ortho.gsd
    half_feat = options.feature_px // 2
    radius_px = int(np.ceil(options.search_radius_m / gsd))
    margin = max(options.chip_px // 2 + 2, half_feat + 2)
    valid = None if ortho.nodata is None else (ortho.data != ortho.nodata)
    ij, texture = _candidates(gray, margin, options, valid)
    dropped = {}
    if options.permanent and len(ij):
        keep, dropped = permanence(gray, ij, options.feature_px, colour=colour)
        ij, texture = ij[keep], texture[keep]

    # Uniqueness: NCC of the feature patch over its search neighbourhood.
    g32 = gray.astype(np.float32)
    h, w = gray.shape
    uniq = np.zeros(len(ij))
    for k, (x, y) in enumerate(ij):
        patch = g32[y - half_feat:y + half_feat + 1, x - half_feat:x + half_feat + 1]
        y0, y1 = max(0, y - half_feat - radius_px), min(h, y + half_feat + radius_px + 1)
        x0, x1 = max(0, x - half_feat - radius_px), min(w, x + half_feat + radius_px + 1)
        surface = cv2.matchTemplate(g32[y0:y1, x0:x1], patch, cv2.TM_CCOEFF_NORMED)
        uniq[k] = 1.0 - second_peak_ratio(surface, exclusion_px=3)
    keep = uniq >= 1.0 - options.max_ambiguity
    ij, texture, uniq = ij[keep], texture[keep], uniq[keep]

    centre = ij + 0.5  # continuous (col, row) of the pixel centre
    t = ortho.transform
    x = t.a * centre[:, 0] + t.b * centre[:, 1] + t.c
    y = t.d * centre[:, 0] + t.e * centre[:, 1] + t.f
    c = options.chip_px / 2.0
    if dem is not None:
        z, zx, zy, _ = _terrain_plane(dem, x, y, ortho.crs, 0.5 * options.chip_px * gsd)
        relief = _terrain_plane(dem, x, y, ortho.crs, 0.5 * options.feature_px * gsd)[3]
        if len(z) and np.all(np.isnan(z)):
            raise DataFileError(f"DEM {dem.path!r} does not cover the ortho {ortho.path!r}")
        max_relief = 3.0 * gsd if options.max_relief_m is None else options.max_relief_m
        z = np.where(relief <= max_relief, z, np.nan)
    else:
        z = np.full(len(x), float(height))
        zx = zy = np.zeros(len(x))
    ok = np.isfinite(z) & np.isfinite(zx) & np.isfinite(zy)
    ij, texture, uniq, x, y, z, zx, zy = (a[ok] for a in (ij, texture, uniq, x, y, z, zx, zy))

    order = _spread(ij, texture, gray.shape, options.count)[: options.count]
    ij, texture, uniq, x, y, z, zx, zy = (a[order] for a in (ij, texture, uniq, x, y, z, zx, zy))

    # Chips are ortho slices: chip pixel (u, v) is ortho pixel centre + (u - c, v - c),
    # so the chip axes are the ortho transform's columns (north-up or rotated).
    n = len(ij)
    half = options.chip_px // 2
    if n:
        # one gather of every chip from a strided view of all chip-sized windows
        windows = np.lib.stride_tricks.sliding_window_view(gray, (options.chip_px,) * 2)
        chips = windows[ij[:, 1] - half, ij[:, 0] - half]
    else:
        chips = np.zeros((0, options.chip_px, options.chip_px), np.uint8)
    a_u = np.tile([t.a, t.d, 0.0], (n, 1))
    a_v = np.tile([t.b, t.e, 0.0], (n, 1))
    a_u[:, 2] = zx * a_u[:, 0] + zy * a_u[:, 1]
    a_v[:, 2] = zx * a_v[:, 0] + zy * a_v[:, 1]
    b = np.column_stack([x, y, z]) - c * a_u - c * a_v
    affine = np.stack([a_u, a_v, b], axis=2)
    ids = np.array([f"L{k:04d}" for k in range(n)])
    return LandmarkDatabase(ids, np.column_stack([x, y, z]), ortho.crs, chips, affine,
                            np.full(n, gsd), texture, uniq,
                            {"source_ortho": str(ortho.path),
                             "source_dem": None if dem is None else str(dem.path),
                             "search_radius_m": options.search_radius_m,
                             # the ortho's effective blur (px), for match_resolution
                             "reference_blur_px": _finite_or_none(blur_sigma_px(gray, mask=valid)),
                             **({"impermanent_rejected": dropped} if options.permanent else {})})
