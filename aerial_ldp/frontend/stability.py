"""Landmarks that last: permanent structure rather than what moves, grows or follows the sun.

A landmark chosen in a reference ortho is matched in frames taken another
day, season or year. Corners of vehicles, tree crowns and cast shadows are
the strongest corners of many orthos and the first to change. Three tests use
only what the ortho itself shows (:func:`permanence`):

* **scale persistence**: the corner response must survive area-averaging the
  ortho by ``coarse_factor`` (4): building corners, road junctions, field
  corners do; a car (2 x 4.5 m) or a small bush at 0.5 m shrinks to a pixel;
* **shadow**: the feature patch must not be mostly dark (below a fraction of
  the ortho's median) *and* colourless (low saturation, where colour is
  given): cast shadows move with the sun;
* **vegetation** (colour only): the patch must not be mostly green by the
  excess-green index ``2g - r - b`` of chromatic coordinates: crowns grow,
  fields change with the season (a field's *edge* against a road keeps half of
  its patch non-green and passes).

With a second ortho of another date, :func:`stable_against` keeps only the
landmarks that are found in it at their place (CFOG correlation, robust to
the change of radiometry), which is the most direct test of permanence.

References
----------
Fischler & Bolles (1981), Sec. IV.E (landmarks in reference imagery; changed
terrain is a source of gross errors).
Woebbecke et al. (1995), "Color indices for weed identification under various
soil, residue, and lighting conditions", Trans. ASAE 38(1) (excess green).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from aerial_ldp.errors import InputError

__all__ = ["PermanenceOptions", "permanence", "stable_against"]


@dataclass(frozen=True)
class PermanenceOptions:
    """Thresholds of :func:`permanence` (fractions of the feature patch).

    Parameters
    ----------
    coarse_factor : int
        Area-averaging factor of the scale-persistence test.
    min_persistence : float
        Corner response at the coarse scale over the fine one (each relative
        to its own 99th percentile) below which a candidate is a small blob.
    shadow_max_fraction : float
        Largest fraction of shadow pixels in the patch.
    shadow_level : float
        A pixel darker than this fraction of the ortho's median is dark.
    shadow_max_saturation : float
        ... and, with colour, less saturated than this (HSV S in [0, 1]).
    vegetation_max_fraction : float
        Largest fraction of vegetation pixels (colour only).
    vegetation_exg : float
        Excess green ``2g - r - b`` (chromatic coordinates) above which a
        pixel is vegetation.
    """

    coarse_factor: int = 4
    min_persistence: float = 0.2
    shadow_max_fraction: float = 0.3
    shadow_level: float = 0.55
    shadow_max_saturation: float = 0.35
    vegetation_max_fraction: float = 0.6
    vegetation_exg: float = 0.08

    def __post_init__(self) -> None:
        if int(self.coarse_factor) < 2:
            raise InputError("`coarse_factor` must be an integer >= 2")
        for name in ("shadow_max_fraction", "vegetation_max_fraction", "shadow_level",
                     "shadow_max_saturation"):
            if not 0 <= getattr(self, name) <= 1:
                raise InputError(f"`{name}` must be in [0, 1]")


def _patch_fraction(mask: np.ndarray, ij: np.ndarray, size: int) -> np.ndarray:
    """(N,) fraction of ``mask`` over the ``size`` x ``size`` patch at each (col, row)."""
    frac = cv2.blur(mask.astype(np.float32), (size, size), borderType=cv2.BORDER_REFLECT)
    return frac[ij[:, 1], ij[:, 0]]


def permanence(gray: np.ndarray, ij: np.ndarray, feature_px: int, *,
               colour: np.ndarray | None = None,
               options: PermanenceOptions | None = None) -> tuple[np.ndarray, dict]:
    """Which candidate landmarks look permanent, and why the others do not.

    Parameters
    ----------
    gray : (H, W) uint8 array
        The ortho's grey levels.
    ij : (N, 2) int array
        Candidates (col, row) of pixel centres.
    feature_px : int
        Side of the patch tested.
    colour : (H, W, 3) array or None
        The ortho's RGB, when it has colour.
    options : PermanenceOptions or None

    Returns
    -------
    keep : (N,) bool array
    reasons : dict
        Candidates rejected per test (``small blob``, ``shadow``, ``vegetation``).
    """
    opt = options or PermanenceOptions()
    ij = np.asarray(ij, int).reshape(-1, 2)
    if len(ij) == 0:
        return np.zeros(0, bool), {}
    g = np.asarray(gray, np.float32)
    h, w = g.shape
    f = int(opt.coarse_factor)
    fine = cv2.cornerMinEigenVal(g, blockSize=7)
    coarse_img = cv2.resize(g[: h // f * f, : w // f * f], (w // f, h // f),
                            interpolation=cv2.INTER_AREA)
    coarse = cv2.cornerMinEigenVal(coarse_img, blockSize=5)
    norm_f = max(float(np.percentile(fine, 99)), 1e-9)
    norm_c = max(float(np.percentile(coarse, 99)), 1e-9)
    # the coarse response near the candidate (a 3 x 3 max: f-pixel quantisation)
    coarse_max = cv2.dilate(coarse, np.ones((3, 3), np.uint8))
    cc = np.clip(ij // f, 0, [coarse.shape[1] - 1, coarse.shape[0] - 1])
    persistence = (coarse_max[cc[:, 1], cc[:, 0]] / norm_c) / np.maximum(
        fine[ij[:, 1], ij[:, 0]] / norm_f, 1e-6)
    blob = persistence < opt.min_persistence

    dark = g < opt.shadow_level * float(np.median(g))
    veg = np.zeros(len(ij), bool)
    if colour is not None:
        rgb = np.asarray(colour, np.float32)
        if rgb.shape[:2] != g.shape or rgb.ndim != 3 or rgb.shape[2] < 3:
            raise InputError(f"`colour` must be (H, W, 3) like the grey ortho {g.shape}, "
                             f"got {rgb.shape}")
        rgb = rgb[..., :3]
        mx, mn = rgb.max(axis=2), rgb.min(axis=2)
        sat = (mx - mn) / np.maximum(mx, 1e-6)
        dark &= sat < opt.shadow_max_saturation
        total = np.maximum(rgb.sum(axis=2), 1e-6)
        exg = (2 * rgb[..., 1] - rgb[..., 0] - rgb[..., 2]) / total
        veg = _patch_fraction(exg > opt.vegetation_exg, ij, feature_px) > opt.vegetation_max_fraction
    shadow = _patch_fraction(dark, ij, feature_px) > opt.shadow_max_fraction
    keep = ~(blob | shadow | veg)
    reasons = {"small blob": int(blob.sum()), "shadow": int((shadow & ~blob).sum()),
               "vegetation": int((veg & ~blob & ~shadow).sum())}
    return keep, reasons


def stable_against(database, other, *, search_px: int = 8, min_score: float = 0.4,
                   tolerance_px: float = 1.5, template_px: int = 33):
    """The landmarks of ``database`` found at their place in another ortho.

    Each landmark's chip is resampled on the other ortho's grid (the two
    orthos' georeferencing gives an affine map), correlated by CFOG channels
    over +-``search_px`` other-ortho pixels, and kept when the peak scores at
    least ``min_score``, is not on the window's border and lies within
    ``tolerance_px`` of the median offset of all peaks (the two orthos may be
    misregistered by a common shift).

    Parameters
    ----------
    database : LandmarkDatabase
        Built from the first ortho (chips north-up slices of it).
    other : Raster or RasterWindows
        The other ortho (grey), in the database's CRS: in memory, or open for
        window reads (:func:`aerial_ldp.io.raster.open_windows`), when only
        the window around each landmark is read -- memory bounded by one
        window for an ortho of any size, the same result.

    Returns
    -------
    (LandmarkDatabase, dict)
        The kept landmarks and a summary (``tested``, ``kept``, median offset
        px, reasons).
    """
    from aerial_ldp.frontend.similarity import DESCRIPTOR_MARGIN_PX, cfog, correlate

    if other.crs is not None and database.crs is not None and other.crs != database.crs:
        raise InputError(f"other ortho {other.path!r} is not in the database's CRS; reproject it")
    n = len(database)
    h, w = other.shape
    inv = ~other.transform
    to_px = np.array([[inv.a, inv.b, inv.c], [inv.d, inv.e, inv.f], [0, 0, 1.0]])
    s, m = int(template_px), DESCRIPTOR_MARGIN_PX
    big = s + 2 * m
    offset = np.full((n, 2), np.nan)
    score = np.full(n, np.nan)
    reason = np.full(n, "", dtype=object)
    for k in range(n):  # one small warp + correlation per landmark
        A = database.chip_affine[k]  # chip (u, v, 1) -> CRS (x, y, z)
        px_from_chip = to_px @ np.vstack([A[:2], [0, 0, 1.0]])
        centre = px_from_chip @ [database.chip_px / 2, database.chip_px / 2, 1]
        o = np.floor(centre[:2]).astype(int) - s // 2  # template top-left (other px)
        x0, y0 = o - search_px - m
        x1, y1 = o + s + search_px + m
        if x0 < 0 or y0 < 0 or x1 > w or y1 > h:
            reason[k] = "outside other ortho"
            continue
        # chip -> template grid with its origin at o - m (OpenCV: integer pixel centres)
        T = np.array([[1, 0, -(o[0] - m) - 0.5], [0, 1, -(o[1] - m) - 0.5], [0, 0, 1.0]])
        M = (T @ px_from_chip @ np.array([[1, 0, 0.5], [0, 1, 0.5], [0, 0, 1.0]]))[:2]
        tpl = cv2.warpAffine(database.chips[k].astype(np.float32), M, (big, big),
                             flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        if float(tpl.std()) < 2.0:
            reason[k] = "flat"
            continue
        window = np.asarray(other.window((y0, y1), (x0, x1)), np.float32)
        valid = other.valid_window((y0, y1), (x0, x1))
        if (other.nodata is not None and np.any(window == other.nodata)
                or valid is not None and not valid.all()):
            reason[k] = "nodata in other ortho"
            continue
        surf = correlate(cfog(window)[m:-m, m:-m], cfog(tpl)[m:-m, m:-m])
        j, i = np.unravel_index(int(np.argmax(surf)), surf.shape)
        if i in (0, surf.shape[1] - 1) or j in (0, surf.shape[0] - 1):
            reason[k] = "peak at border"
            continue
        score[k] = surf[j, i]
        offset[k] = (i - search_px, j - search_px)
    found = np.isfinite(score) & (score >= min_score)
    reason[np.isfinite(score) & ~found] = "low score"
    med = np.median(offset[found], axis=0) if found.any() else np.zeros(2)
    near = found & (np.linalg.norm(offset - med, axis=1) <= tolerance_px)
    reason[found & ~near] = "moved"
    keep = np.flatnonzero(near)
    names, counts = np.unique(reason[reason != ""].astype(str), return_counts=True)
    summary = {"tested": n, "kept": int(len(keep)), "median_offset_px": med.round(2).tolist(),
               "reasons": dict(zip(names.tolist(), counts.tolist(), strict=True))}
    return database.subset(keep), summary
