"""How landmarks are chosen: :class:`LandmarkOptions`.

References
----------
Fischler & Bolles (1981), Sec. IV.E (landmarks located by cross correlation).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from aerial_ldp.errors import InputError

__all__ = ["LandmarkOptions", "search_radius_of"]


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
    search_radius_m : float or None
        Radius (m on the ground) within which a landmark must be
        unambiguous. None: 60 m, at most 256 ortho pixels
        (:func:`search_radius_of`): on a 6 cm UAV ortho 16 m, where 60 m
        (960 px) made the look-alike test 16 x slower (258 s against 16 s
        for a 36 MP ortho) and left 56 landmarks of 100 instead of 83; a
        UAV prior's windows are 15-20 m.
    max_ambiguity : float
        Reject a candidate whose best off-peak autocorrelation maximum in the
        search radius exceeds this (NCC units, the main peak being 1).
    min_distance_px : int
        Minimum spacing of landmarks (ortho pixels); half of it is the side of
        the cells of which only the strongest corner is a candidate.
    quality : float
        Corner response relative to the strongest candidate below which
        candidates are dropped (as ``cv2.goodFeaturesToTrack``'s ``qualityLevel``).
    max_relief_m : float or None
        Reject candidates whose terrain over the feature patch departs from a
        plane by more than this (roof edges, walls in the DEM): the matcher
        warps a chip as a plane, so only near-planar patches are located
        exactly. None: 3 ortho pixels (1.5 m at 0.5 m; what matters is the
        parallax in pixels, so a 5 m ortho of mountains may depart by 15 m).
    relief_fill : float
        When fewer than ``count`` landmarks pass the relief rule (a DSM of
        roofs and trees), the rest are taken from the candidates whose relief
        is within this many times ``max_relief_m``, after every planar one
        and never displacing one; each carries its roughness in
        ``height_sigma_m``, so it weighs less. 1 (the default): none.
        Measured with ``pipelines.bench_real`` at 2 (docs/benchmarks.md):
        30-40 % more correct matches and better poses on the NGI pairs, one
        more UAV frame located with the defaults, but DEM height errors of
        10-15 m among the added landmarks put 5 near misses into the NGI
        frames' final consensus sets, which held none.
    permanent : bool
        Keep only candidates that look permanent
        (:func:`aerial_ldp.frontend.stability.permanence`: the corner survives
        a 4x coarser scale, the patch is not mostly shadow nor, with colour,
        vegetation), for matching frames of another date.
    candidates_per_cell : int
        How many of the strongest candidates of each spread cell (the ortho
        cut into about ``count`` cells) are tested for uniqueness and relief.
    deeper_per_cell : int
        A spread cell none of whose ``candidates_per_cell`` strongest passes
        the tests has its strongest ``deeper_per_cell`` tested (a soft ortho,
        whose small patches mostly have look-alikes; the cost is only where a
        cell is empty). At most ``candidates_per_cell``: no second round
        (:attr:`depth`).
    tile_px : int
        Side of the tiles the ortho is read and processed in (rounded up to
        the ortho's own blocks); memory is bounded by this, not the ortho.
    ortho_sigma_m : float
        The ortho's stated horizontal accuracy (standard deviation per axis,
        m; 0: exact), recorded in the database: a landmark's position is the
        ortho's, so a pose is no better than it
        (:mod:`aerial_ldp.frontend.control`).
    dem_sigma_m : float
        The DEM's stated vertical accuracy (m; 0: exact apart from its
        roughness under each feature, which every landmark's
        ``height_sigma_m`` holds anyway).
    frame_gsd_m : float or None
        The ground sample distance the frames will have (m, at the frame's
        centre). ``chip_px``, ``feature_px`` and ``min_distance_px`` are
        stated for frames of the ortho's own pixel; the matcher's templates
        are a fixed number of *frame* pixels, so for frames finer or coarser
        than the ortho the three are scaled by ``frame_gsd_m`` / the ortho's
        pixel (:meth:`for_frames`; the ratio within 1/4 to 4, the feature
        patch no smaller than 25 px, what the uniqueness test needs). None:
        as stated. A UAV frame at 0.12 m over a 0.25 m ortho: 63 px chips,
        25 px patches, 19 px apart (docs/benchmarks.md, "Landmarks for the
        frames' pixel").
    """

    count: int = 100
    chip_px: int = 129
    feature_px: int = 41
    search_radius_m: float | None = None
    max_ambiguity: float = 0.7
    min_distance_px: int = 40
    quality: float = 0.02
    max_relief_m: float | None = None
    relief_fill: float = 1.0
    permanent: bool = False
    candidates_per_cell: int = 24
    deeper_per_cell: int = 96
    tile_px: int = 2048
    ortho_sigma_m: float = 0.0
    dem_sigma_m: float = 0.0
    frame_gsd_m: float | None = None

    def __post_init__(self) -> None:
        for name in ("count", "chip_px", "feature_px", "min_distance_px", "candidates_per_cell",
                     "tile_px"):
            if int(getattr(self, name)) < 1:
                raise InputError(f"`{name}` must be a positive integer")
        if self.chip_px % 2 == 0:
            # an even chip centred on a pixel centre would be off by half a pixel
            raise InputError("`chip_px` must be odd")
        if self.feature_px > self.chip_px:
            raise InputError("`feature_px` must not exceed `chip_px`")
        if not 0 < self.max_ambiguity <= 1:
            raise InputError("`max_ambiguity` must be in (0, 1]")
        if not self.relief_fill >= 1:
            raise InputError("`relief_fill` must be >= 1 (1: no fill)")
        if self.search_radius_m is not None and not 0 < self.search_radius_m < np.inf:
            raise InputError("`search_radius_m` must be a positive finite number")
        for name in ("ortho_sigma_m", "dem_sigma_m"):
            if not (np.isfinite(getattr(self, name)) and getattr(self, name) >= 0):
                raise InputError(f"`{name}` must be a finite non-negative number of metres")
        if self.frame_gsd_m is not None and not 0 < self.frame_gsd_m < np.inf:
            raise InputError("`frame_gsd_m` must be a positive finite number of metres")

    def for_frames(self, ortho_gsd_m: float) -> "LandmarkOptions":
        """These options with their pixel sizes scaled for frames of ``frame_gsd_m``.

        ``chip_px``, ``feature_px`` and ``min_distance_px`` times
        ``r = frame_gsd_m / ortho_gsd_m`` (within 1/4 to 4): the chip (odd)
        still holds the coarse template as the frame sees it, the feature
        patch (odd, at least 25 px or ``feature_px`` if smaller) what the
        fine template covers. Without ``frame_gsd_m``: these options.

        Parameters
        ----------
        ortho_gsd_m : float
            The ortho's pixel, m.

        Returns
        -------
        LandmarkOptions
            With the scaled sizes and ``frame_gsd_m`` None (applied).

        Raises
        ------
        InputError
            ``ortho_gsd_m`` not a positive number (with ``frame_gsd_m``).
        """
        r = self._ratio(ortho_gsd_m)
        if r is None:
            return self
        feature = max(min(self.feature_px, _MIN_FEATURE_PX), _odd(self.feature_px * r))
        chip = max(_odd(feature), _odd(self.chip_px * r))
        return replace(self, chip_px=chip, feature_px=feature,
                       min_distance_px=max(1, int(round(self.min_distance_px * r))),
                       frame_gsd_m=None)


    @property
    def depth(self) -> int:
        """Candidates per spread cell the second round reaches: ``deeper_per_cell``,
        at least ``candidates_per_cell``."""
        return max(int(self.candidates_per_cell), int(self.deeper_per_cell))

    def sized_for(self, ortho_gsd_m: float) -> float | None:
        """The frames' pixel (m) :meth:`for_frames` sizes for: ``frame_gsd_m`` within 1/4
        to 4 times ``ortho_gsd_m`` (what the database records); None without it."""
        r = self._ratio(ortho_gsd_m)
        return None if r is None else r * float(ortho_gsd_m)

    def _ratio(self, ortho_gsd_m: float) -> float | None:
        if self.frame_gsd_m is None:
            return None
        if not (np.isfinite(ortho_gsd_m) and ortho_gsd_m > 0):
            raise InputError(f"the ortho's pixel ({ortho_gsd_m!r} m) must be positive to size "
                             "the landmarks for `frame_gsd_m`")
        return float(np.clip(self.frame_gsd_m / ortho_gsd_m, 0.25, 4.0))


# the smallest feature patch frame_gsd_m scales to: below it the texture and uniqueness
# tests see too few pixels (measured with pipelines.bench_real on the odm-soft pairs, 65 px
# chips 20 px apart: 21 px patches 3 of 8 frames located, 25 px 5 of 8)
_MIN_FEATURE_PX = 25


def _odd(x: float) -> int:
    """``x`` rounded, then up to the next odd integer if even (a chip centred on a pixel)."""
    n = int(round(x))
    return n if n % 2 else n + 1


def search_radius_of(options: LandmarkOptions, gsd_m: float) -> float:
    """The look-alike test's radius, m: ``search_radius_m``, or 60 m at most 256 pixels of
    ``gsd_m`` metres."""
    if options.search_radius_m is not None:
        return float(options.search_radius_m)
    return min(60.0, 256.0 * float(gsd_m))
