"""The matcher's settings, in their own module so the search and the matcher both use them.

References
----------
Fischler & Bolles (1981), Sec. IV.E.
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass

import numpy as np

from aerial_ldp.errors import InputError
from aerial_ldp.frontend.similarity import SIMILARITIES

__all__ = ["MatchOptions", "SIMILARITY_DEFAULTS"]


# per similarity: the score below which a peak is rejected and the scale of the
# expected error (calibrated on the correct matches of pipelines.bench_real and
# pipelines.bench_frontend: docs/frontend.md); "auto" grades each landmark by
# the similarity it chose for the frame
SIMILARITY_DEFAULTS = {"ncc": {"min_score": 0.5, "error_scale": 0.2},
                       "cfog": {"min_score": 0.25, "error_scale": 0.15}}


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
        :func:`aerial_ldp.frontend.reach.template_sizes`), so a frame coarser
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
    off_frame_sigma : float
        Also search the landmarks predicted off the frame by up to this many
        of their predicted standard deviations, in the part of their window
        inside the frame (:func:`aerial_ldp.frontend.reach.in_reach`); 0: only
        those predicted inside. Most of them are outside, so each is a likely
        gross error, but a prior a few metres and degrees off a UAV frame puts
        many of those it does see just outside. The passes
        (:class:`aerial_ldp.georef.passes.PassOptions.retry_off_frame_sigma`)
        use it when the prior's own pass gives no pose.
    min_search_px : float
        Floor on the search half-width. A prediction from a well-determined
        pose (a narrow pass) can leave a window of a few pixels, in which no
        rival peak can be seen and the ambiguity and window-edge tests have
        no room: 12 px cut the gross matches in the final consensus of the
        real and two-date pairs from 72 to 43 (docs/frontend.md, "Passes").
    similarity : {"auto", "ncc", "cfog"}
        ``"ncc"``: normalised cross correlation of grey values (the paper's
        correlator). ``"cfog"``: correlation of dense gradient-orientation
        channels (:mod:`.similarity`), made for a reference of another date,
        season or sensor (about 6 x NCC's time). ``"auto"``: NCC; when NCC
        matched fewer than ``auto_ncc_rate`` of the landmarks whose
        correlation peaked inside their window (matched or rejected for a low
        score, ambiguity or no curvature), the frame is matched again with
        CFOG and that result is returned (``Matches.stats["similarity"]``).
    auto_ncc_rate : float
        See ``similarity="auto"`` (0.8: NCC recognised 80-100 % on the same-date
        and same-day frames measured, 11-83 % on frames of another date:
        docs/frontend.md).
    match_resolution : {"auto", True, False}
        Estimate the effective blur of the chips and of the frame
        (:mod:`.resolution`) and blur the sharper to the softer (downsampling
        a frame far sharper than the reference) before correlating. ``"auto"``
        (the default): only by what their difference exceeds
        ``resolution_tolerance_px``, which leaves alone a reference as sharp as
        the frame or nearly, and matches a frame against an ortho far softer
        than it (a national ortho) at the ortho's resolution; True: to the
        softer, always; False: never.
    resolution_tolerance_px : float
        The difference of blur (a Gaussian's sigma, pixels of the grid the
        frame is matched on, in quadrature) ``"auto"`` leaves alone. Measured
        with ``pipelines.bench_real`` (docs/frontend.md, "Matching at the
        resolution both images have").
    coarse_candidates : int
        Local maxima of the coarse level verified at full resolution (best
        first, at least ``exclusion_px`` apart); the best full-resolution score
        wins and the ambiguity is the runner-up's score over it. 1: the coarse
        maximum only (a maximum on the window's border is then rejected).
    max_peaks : int
        Up to this many peaks of an *ambiguous* landmark are passed on as
        separate correspondences (same id and world point, each with its score
        and expected error) instead of rejecting it; 1: rejected.
    reference_blur_px : float or None
        Effective blur of the reference chips (chip pixels); None: the
        database's ``meta["reference_blur_px"]``, else estimated from the chips.
    min_score : float or None
        Reject peaks with a lower score; None: ``SIMILARITY_DEFAULTS`` (0.5
        for NCC, 0.25 for CFOG, whose scores run lower: docs/frontend.md;
        with ``"auto"`` each pass takes its own). ``dataclasses.replace``
        keeps a resolved value: pass None again when changing ``similarity``.
    max_ambiguity : float
        Reject when the second peak exceeds this fraction of the best.
    exclusion_px : int
        Radius (pixels of the level searched) around the best peak within
        which other maxima do not count as rivals.
    min_template_std : float
        Reject templates flatter than this (grey levels).
    error_floor_px, error_scale : float (error_scale None: ``SIMILARITY_DEFAULTS``)
        Expected error ``sqrt(floor^2 + scale^2 (1 - score) / curvature)``,
        with ``curvature`` the smallest principal curvature (1/px^2) of the
        correlation peak (docs/frontend.md: calibration in the benchmarks).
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
    min_search_px: float = 12.0
    off_frame_sigma: float = 0.0
    min_score: float | None = None
    max_ambiguity: float = 0.85
    exclusion_px: int = 2
    min_template_std: float = 2.0
    error_floor_px: float = 0.1
    error_scale: float | None = None
    guide_anchors: int = 12
    guide_max_residual_px: float = 2.0
    similarity: str = "auto"
    auto_ncc_rate: float = 0.8
    match_resolution: bool | str = "auto"
    resolution_tolerance_px: float = 1.0
    coarse_candidates: int = 1
    max_peaks: int = 1
    reference_blur_px: float | None = None

    def __post_init__(self) -> None:
        if self.similarity not in SIMILARITIES:
            raise InputError(f"`similarity` must be one of {SIMILARITIES}, got {self.similarity!r}")
        for name in ("coarse_candidates", "max_peaks"):
            if int(getattr(self, name)) < 1:
                raise InputError(f"`{name}` must be an integer >= 1")
        # "auto" leaves them unresolved: each of its passes takes its similarity's
        for name in ("min_score", "error_scale"):
            if getattr(self, name) is None and self.similarity != "auto":
                object.__setattr__(self, name, SIMILARITY_DEFAULTS[self.similarity][name])
        for name in ("template_px", "coarse_template_px", "coarse_radius_px"):
            if int(getattr(self, name)) < 3:
                raise InputError(f"`{name}` must be an integer >= 3")
        d = int(self.max_downsample)
        if d < 1 or d & (d - 1):
            raise InputError("`max_downsample` must be a power of two (1: no coarse level)")
        if not 0 <= self.min_search_px <= self.max_search_px:
            raise InputError("`min_search_px` must be in [0, max_search_px]")
        if isinstance(self.match_resolution, np.bool_):
            object.__setattr__(self, "match_resolution", bool(self.match_resolution))
        if not (isinstance(self.match_resolution, bool) or self.match_resolution == "auto"):
            raise InputError("`match_resolution` must be 'auto', True or False, got "
                             f"{self.match_resolution!r}")
        tol = self.resolution_tolerance_px
        if not (isinstance(tol, numbers.Real) and not isinstance(tol, bool)
                and np.isfinite(tol) and tol >= 0):
            raise InputError(f"`resolution_tolerance_px` must be a finite number >= 0, got {tol!r}")
        if not self.off_frame_sigma >= 0:
            raise InputError("`off_frame_sigma` must be >= 0")
        if self.min_score is not None and not 0 <= self.min_score < 1:
            raise InputError("`min_score` must be in [0, 1)")
        if not 0 <= self.auto_ncc_rate <= 1:
            raise InputError("`auto_ncc_rate` must be in [0, 1]")
        if not 0 < self.max_ambiguity <= 1:
            raise InputError("`max_ambiguity` must be in (0, 1]")
