"""The matcher's settings, in their own module so the search and the matcher both use them.

References
----------
Fischler & Bolles (1981), Sec. IV.E.
"""

from __future__ import annotations

from dataclasses import dataclass

from aerial_ldp.errors import InputError

__all__ = ["MatchOptions"]


@dataclass(frozen=True)
class MatchOptions:
    """Matcher settings (pixels are frame pixels unless said otherwise).

    Parameters
    ----------
    template_px : int
        Largest side of the full-resolution template.
    coarse_template_px : int
        Largest side (full-resolution pixels) of the template of the coarse
        stage. Both shrink, per frame, to what the chips cover as the frame
        sees them (frame GSD against the chips':
        :func:`aerial_ldp.frontend.match.template_sizes`), so a frame coarser
        than the ortho still fits its templates in the chips.
    coarse_radius_px : int
        Largest search radius searched at full resolution; wider windows
        are first searched at 1/2, 1/4, ... resolution so that the radius at
        that resolution is at most this.
    max_downsample : int
        Coarsest level (a power of two).
    n_sigma : float
        Search half-width in standard deviations of the predicted position.
    max_search_px : float
        Cap on the search half-width.
    min_score : float
        Reject peaks with a lower NCC.
    max_ambiguity : float
        Reject when the second peak exceeds this fraction of the best.
    exclusion_px : int
        Radius (pixels of the level searched) around the best peak within
        which other maxima do not count as rivals.
    min_template_std : float
        Reject templates flatter than this (grey levels).
    error_floor_px, error_scale : float
        Expected error ``sqrt(floor^2 + scale^2 (1 - score) / curvature)``,
        with ``curvature`` the smallest principal curvature (1/px^2) of the
        NCC peak (docs/frontend.md: calibration in the benchmark).
    guide_anchors : int
        Guided matching (0: off). Search this many spread anchor landmarks
        over their full windows first, fit the image homography from their
        predicted to their measured positions (LMedS), and search the others
        around the corrected predictions within the parallax the prior's
        position error can leave. Falls back to full windows when fewer than
        six anchors agree.
    guide_max_residual_px : float
        The anchors' median residual to their homography must not exceed this.
    """

    template_px: int = 33
    coarse_template_px: int = 64
    coarse_radius_px: int = 24
    max_downsample: int = 4
    n_sigma: float = 3.0
    max_search_px: float = 400.0
    min_score: float = 0.5
    max_ambiguity: float = 0.85
    exclusion_px: int = 2
    min_template_std: float = 2.0
    error_floor_px: float = 0.1
    error_scale: float = 0.2
    guide_anchors: int = 12
    guide_max_residual_px: float = 2.0

    def __post_init__(self) -> None:
        for name in ("template_px", "coarse_template_px", "coarse_radius_px", "max_downsample"):
            if int(getattr(self, name)) < 3:
                raise InputError(f"`{name}` must be an integer >= 3")
        if not 0 <= self.min_score < 1:
            raise InputError("`min_score` must be in [0, 1)")
        if not 0 < self.max_ambiguity <= 1:
            raise InputError("`max_ambiguity` must be in (0, 1]")
