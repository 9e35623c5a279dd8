"""RANSAC/LD's options: the :class:`LDOptions` dataclass, the ``"paper"`` and
``"default"`` presets, the acceptance threshold t of step (5), and how one
:func:`aerial_ldp.locate` call resolves its keywords into options.

References
----------
Fischler & Bolles (1981), Sec. IV.A, inputs (3)-(4) and steps (5)-(6).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np

from aerial_ldp.errors import InputError
from aerial_ldp.ransac.options import SCORINGS, STOPPING_NAMES, Scoring, StoppingName

__all__ = ["LDOptions", "PRESETS", "consensus_threshold"]


@dataclass(frozen=True)
class LDOptions:
    """How :func:`locate` samples, tests, stops and refines.

    Parameters
    ----------
    outlier_prob : float in [0, 1)
        ``1 - w``, the a-priori probability that a 6-tuple is a gross
        mismatch (input (3) of Sec. IV.A). Sets ``k`` (``stopping="paper"``)
        and ``t``.
    confidence : float in (0, 1)
        ``G`` (input (4)): the trial count ``k`` and the ellipse size.
    ellipse_confidence : float or None
        Ellipse quantile of step (4) if it should differ from ``confidence``.
    extension_confidence : float or None
        Ellipse quantile of the least-squares extension test (step 5); None:
        the step (4) quantile (the paper). The default 0.9999 (4.3 sigma):
        with the least-squares covariance the ellipses are tight, a 10 px
        gross error stays far outside, and the good points of the 1 % tail
        that a 3 sigma test drops carry information (measured: median
        centre error / oracle 1.063 -> 1.000, N = 1000, docs/ld.md).
    sigma_default : float
        Expected image error of a tuple that gives none, pixels (the paper's
        one pixel).
    accept_consensus : int, "paper" or None
        ``t``: stop at the first candidate with at least ``t`` members.
        ``"paper"``: :func:`consensus_threshold`; ``None``: never stop early.
    stopping : {"paper", "adaptive", "hypergeometric", "fixed"}
        ``k`` from the a-priori ``w`` (step 6), from ``w`` re-estimated from
        the best consensus, from the exact hypergeometric all-inlier
        probability, or always ``max_trials``; the last three are the
        names (and rules) of :class:`aerial_ldp.ransac.RansacOptions`.
    scoring : {"count", "msac"}
        Largest consensus (the paper) or least truncated Mahalanobis cost
        (as :class:`aerial_ldp.ransac.RansacOptions`).
    local_optimization : bool
        Refine (least squares + extend) every new best candidate while
        sampling (LO-RANSAC); its consensus drives the stopping rule.
    sampler : {"spread", "uniform", "prosac"}
        Quasi-random with spread (step 1), plain uniform, or PROSAC ordering
        by the ``scores`` given to :func:`locate` (falls back to "spread"
        without scores).
    uncertainty : {"analytic", "perturb"}
        Step (3), see :mod:`aerial_ldp.ld.consensus`.
    max_model_px : float or None
        Beyond the paper: a point whose candidate-induced image uncertainty
        (1 sd, pixels) exceeds this does not join that candidate's consensus
        (its ellipse could not tell a 10 px gross error from a good match;
        the least-squares extension brings it back). None: no cap (paper).
    p3p : {"closed", "iterative"}
        App. A closed form or the A.3 iterative solver (Sec. IV.D).
    grid : int
        Strata per image side for the spread sampler.
    min_area_frac, min_shape : float
        Spread criterion (:func:`aerial_ldp.ld.search.spread_accept`).
    max_trials, min_trials : int
        Hard cap and floor on triples.
    max_refinements : int
        Cap on least-squares/extend rounds (the name of
        :class:`aerial_ldp.ransac.RansacOptions`).
    covariance_scale : {"variance_factor", "auto", "apriori", "aposteriori"}
        Scaling of the reported covariance by the variance factor
        ``sigma0^2`` of the final fit (:mod:`aerial_ldp.ld.final`).
        ``"variance_factor"`` (default): scaled when ``sigma0^2 > 1`` (the
        residuals are larger than the expected errors say), and when it is
        significantly below 1 (chi-square test, 1 % two-sided) on a frame
        that is not weak and whose members occupy at least
        ``final.SHRINK_MIN_CELLS`` cells of a 4 x 4 grid over the frame; a
        priori otherwise. ``"auto"`` (paper): a priori
        when ``sigma`` is given, a posteriori otherwise; ``"apriori"`` /
        ``"aposteriori"`` force one (as
        :func:`aerial_ldp.solvers.resection.resection`).
    final_fit : {"settle", "paper"}
        Beyond the paper, ``"settle"`` (default): after the search, least
        squares, extension and refit are iterated to a fixed point with the
        expected errors widened by the robust scale of the consensus
        residuals (at least 1, at most 3; :func:`aerial_ldp.ld.final.settle_consensus`),
        so that a good match whose error is larger than claimed is not
        dropped by the draw of the seed. ``"paper"``: step (5)'s refit loop
        as it ended in the search.
    min_consensus : int >= 4
        Fewest final consensus members that give a pose; below 6 the pose
        is flagged ``weak`` (an honest covariance, but few checks). The paper
        (step 6): 6.
    min_consensus_with_prior : int >= 4
        The same when a navigation ``prior`` is given and agrees with the
        image-only pose (it then stands in for the missing checks).
    use_prior : bool
        Whether :func:`locate` may take a ``prior`` (the paper preset has none).
    prior_min_std_ratio : float >= 0
        A frame that is not weak takes the prior only where it needs it: when
        the image-only std on some axis the prior constrains is at least this
        fraction of the prior's sigma (default 0.3: below it the prior would
        tighten the std by less than 5 %, and a biased prior would still pull
        the pose). 0: always (when it agrees).
    prior_gate : float in (0, 1) or None
        Beyond the paper: when a ``prior`` is given and the search's answer
        is refused (a weak pose that disagrees with the prior, or no
        consensus of ``min_consensus_with_prior`` members), search once more
        keeping only the P3P candidates consistent with the prior: their
        pose within this chi-square quantile of the prior's covariance plus
        their own step (3) covariance (:mod:`aerial_ldp.ld.gate`); the
        second search draws its triples without the image strata (a few
        good points crowded into one or two cells are never drawn from
        three). Default 0.9999; None (the paper preset): no second search.
        A frame whose first search gives a pose is never searched again, so
        a well-determined frame keeps its image-only pose whatever the prior.

    The batch sizes of the search (performance only, no effect on the
    results but through the random stream) are constants of
    :mod:`aerial_ldp.ld.search`.
    """

    outlier_prob: float = 0.5
    confidence: float = 0.99
    ellipse_confidence: float | None = None
    extension_confidence: float | None = 0.9999
    sigma_default: float = 1.0
    accept_consensus: int | str | None = None
    stopping: Literal["paper"] | StoppingName = "hypergeometric"
    scoring: Scoring = "msac"
    local_optimization: bool = True
    sampler: str = "spread"
    uncertainty: str = "analytic"
    max_model_px: float | None = 15.0
    p3p: str = "closed"
    grid: int = 3
    min_area_frac: float = 0.01
    min_shape: float = 0.1
    max_trials: int = 5000
    min_trials: int = 0
    max_refinements: int = 10
    covariance_scale: str = "variance_factor"
    final_fit: str = "settle"
    min_consensus: int = 5
    min_consensus_with_prior: int = 4
    use_prior: bool = True
    prior_min_std_ratio: float = 0.3
    prior_gate: float | None = 0.9999

    def __post_init__(self) -> None:
        if not 0.0 <= float(self.outlier_prob) < 1.0:
            raise InputError(f"`outlier_prob` must be in [0, 1), got {self.outlier_prob!r}")
        if not 0.0 < float(self.confidence) < 1.0:
            raise InputError(f"`confidence` must be in (0, 1), got {self.confidence!r}")
        for name in ("ellipse_confidence", "extension_confidence", "prior_gate"):
            value = getattr(self, name)
            number = isinstance(value, (float, int, np.number)) and not isinstance(value, bool)
            if value is not None and not (number and 0.0 < value < 1.0):
                raise InputError(f"`{name}` must be in (0, 1) or None, got {value!r}")
        if not (np.isfinite(self.sigma_default) and self.sigma_default > 0):
            raise InputError(f"`sigma_default` must be positive, got {self.sigma_default!r}")
        choices = {
            "stopping": ("paper", *STOPPING_NAMES),
            "scoring": SCORINGS,
            "sampler": ("spread", "uniform", "prosac"),
            "uncertainty": ("analytic", "perturb"),
            "p3p": ("closed", "iterative"),
            "covariance_scale": ("variance_factor", "auto", "apriori", "aposteriori"),
            "final_fit": ("settle", "paper"),
        }
        for name, allowed in choices.items():
            if getattr(self, name) not in allowed:
                raise InputError(f"`{name}` must be one of {allowed}, got {getattr(self, name)!r}")
        a = self.accept_consensus
        if not (a is None or a == "paper" or (isinstance(a, (int, np.integer)) and a >= 6)):
            raise InputError(f"`accept_consensus` must be an int >= 6, 'paper' or None, got {a!r}")
        for name in ("min_consensus", "min_consensus_with_prior"):
            value = getattr(self, name)
            if not (isinstance(value, (int, np.integer)) and value >= 4):
                raise InputError(f"`{name}` must be an int >= 4 (three points fit any pose "
                                 f"exactly, a fourth is the first check), got {value!r}")
        if not (np.isfinite(self.prior_min_std_ratio) and self.prior_min_std_ratio >= 0):
            raise InputError(f"`prior_min_std_ratio` must be >= 0, got {self.prior_min_std_ratio!r}")
        for name in ("max_trials", "grid"):
            if int(getattr(self, name)) < 1:
                raise InputError(f"`{name}` must be >= 1, got {getattr(self, name)!r}")

    @classmethod
    def preset(cls, name: str, **overrides) -> "LDOptions":
        """``"paper"`` (Sec. IV.A exactly) or ``"default"``, with overrides."""
        if name not in PRESETS:
            raise InputError(f"`preset` must be one of {tuple(PRESETS)}, got {name!r}")
        return replace(PRESETS[name], **overrides)


PRESETS = {
    "default": LDOptions(),
    # Sec. IV.A as written: fixed k from the given w, accept at the first
    # consensus >= t, consensus size as the score, no local optimisation, the
    # perturbation estimate of step (3); fewer than six members: no pose; the
    # covariance a priori when sigma is given (a posteriori otherwise); no prior.
    "paper": LDOptions(accept_consensus="paper", stopping="paper", scoring="count",
                       local_optimization=False, uncertainty="perturb", max_model_px=None,
                       extension_confidence=None, covariance_scale="auto", final_fit="paper",
                       min_consensus=6, min_consensus_with_prior=6, use_prior=False,
                       prior_gate=None),
}


def consensus_threshold(m: int, w: float) -> int:
    """The acceptance threshold ``t``, "nominally between 7 and m*w" (step 5).

    We take the middle of that range, ``t = ceil((7 + m w) / 2)``, and 7 when
    ``m w <= 7``: half-way keeps a margin for good points outside their
    ellipse (a fraction ``1 - G`` of them) and for ``w`` being only a
    prior, while ``t - 3 >= 4`` more points must agree with a wrong
    candidate by chance (Sec. II.C).

    Examples
    --------
    >>> consensus_threshold(30, 0.8), consensus_threshold(30, 0.6), consensus_threshold(10, 0.5)
    (16, 13, 7)
    """
    mw = m * w
    if mw <= 7:
        return 7
    return int(math.ceil((7 + mw) / 2 - 1e-12))


_FIELDS = frozenset(LDOptions.__dataclass_fields__)


@functools.lru_cache(maxsize=256)
def _options_cached(base: LDOptions, items: tuple) -> LDOptions:
    return replace(base, **{name: value for name, _, value in items})


def _resolve_options(options, outlier_prob, confidence, overrides: dict) -> LDOptions:
    """The :class:`LDOptions` of one :func:`locate` call.

    The presets are frozen and used as they are; a preset with overrides is
    built (and validated) once per distinct set of overrides (keyed with the
    value types too, so ``1`` and ``True`` stay apart) rather than on every
    call: ``dataclasses.replace`` and ``__post_init__`` cost ~0.05 ms, a
    fifteenth of a ``locate`` at N = 25.
    """
    if options is None or isinstance(options, str):
        name = options or "default"
        if name not in PRESETS:
            raise InputError(f"`preset` must be one of {tuple(PRESETS)}, got {name!r}")
        opts = PRESETS[name]
    elif isinstance(options, LDOptions):
        opts = options
    else:
        raise InputError(f"`options` must be an LDOptions or a preset name, got {type(options).__name__}")
    if outlier_prob is not None:
        overrides["outlier_prob"] = outlier_prob
    if confidence is not None:
        overrides["confidence"] = confidence
    if not overrides:
        return opts
    unknown = set(overrides) - _FIELDS
    if unknown:
        raise InputError(f"unknown option(s) {sorted(unknown)}")
    items = tuple(sorted((k, type(v), v) for k, v in overrides.items()))
    try:
        return _options_cached(opts, items)
    except TypeError:  # an unhashable value: build it every time
        return replace(opts, **overrides)
