"""Options, statistics and result of one RANSAC run (plain dataclasses)."""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

__all__ = ["RansacOptions", "RansacStats", "RansacResult", "StopReason", "Scoring",
           "StoppingName", "SCORINGS", "STOPPING_NAMES"]

# The words shared by the engine and RANSAC/LD (aerial_ldp.ld.LDOptions, which
# adds "paper": k from its a-priori outlier_prob).
Scoring = Literal["count", "msac"]
StoppingName = Literal["adaptive", "hypergeometric", "fixed"]
SCORINGS: tuple[str, ...] = ("count", "msac")
STOPPING_NAMES: tuple[str, ...] = ("adaptive", "hypergeometric", "fixed")


class StopReason(str, enum.Enum):
    """Why the sampling loop ended (``RansacStats.stop_reason``)."""

    ACCEPTED = "accepted"          # a consensus reached options.accept_consensus (t)
    TRIALS = "trials"              # the stopping rule's trial count k was made
    MAX_TRIALS = "max_trials"      # the hard cap options.max_trials was reached
    EXHAUSTED = "exhausted"        # the sampler has no more samples (all combinations)

    def __str__(self) -> str:
        return self.value


@dataclass(frozen=True)
class RansacOptions:
    """How :func:`aerial_ldp.ransac.run` samples, scores, stops and refines.

    Parameters
    ----------
    max_trials : int
        Hard cap on samples drawn, whatever the stopping rule says.
    min_trials : int
        Samples always drawn before the stopping rule may stop the loop
        (does not delay an ``accept_consensus`` acceptance).
    stopping : str or stopping rule
        ``"adaptive"`` (w re-estimated from the best consensus, the default),
        ``"hypergeometric"`` (exact sample probability, as COLMAP/PoseLib),
        ``"fixed"`` (always ``max_trials``), or an instance of
        :class:`~aerial_ldp.ransac.stopping.PaperTrials` (k from a given w),
        :class:`~aerial_ldp.ransac.stopping.AdaptiveTrials`,
        :class:`~aerial_ldp.ransac.stopping.HypergeometricTrials`.
    confidence : float in (0, 1)
        ``z`` for the string stopping rules.
    sampler : str or sampler
        ``"auto"`` (exhaustive when C(N, n) <= ``exhaustive_limit``, else
        uniform), ``"uniform"``, ``"exhaustive"``, or an instance from
        :mod:`aerial_ldp.ransac.samplers` (``QuasiRandomSampler``,
        ``ProsacSampler``, ...).
    exhaustive_limit : int
        Largest C(N, n) for which ``"auto"`` enumerates every combination.
    scoring : {"count", "msac"}
        Consensus size (the paper) or MSAC cost ``sum(min(r**2, T**2))``
        (needs the estimator's ``residuals`` and ``threshold``).
    accept_consensus : int or None
        The paper's ``t``: stop at the first hypothesis whose consensus has
        at least ``t`` members. ``None``: never accept early.
    on_no_consensus : {"largest", "fail"}
        With ``accept_consensus`` set and never reached: use the largest
        consensus found, or fail (the paper's two choices).
    min_consensus : int
        A final consensus smaller than this is a failure (RANSAC/LD: 6).
    refine : bool
        Least-squares refit on the consensus, then extend the consensus with
        every datum consistent with the refit and refit again, until stable
        (Sec. II's second improvement). Needs the estimator's ``refit``.
    max_refinements : int
        Cap on refit/extend rounds.
    batch_size : int or None
        Samples per vectorised batch; ``None`` picks one from ``num_data``.
        Results (stats.trials, the best sample) do not depend on it except
        through the random stream.
    """

    max_trials: int = 10_000
    min_trials: int = 0
    stopping: StoppingName | Any = "adaptive"
    confidence: float = 0.99
    sampler: Any = "auto"
    exhaustive_limit: int = 1000
    scoring: Scoring = "count"
    accept_consensus: int | None = None
    on_no_consensus: str = "largest"
    min_consensus: int = 0
    refine: bool = True
    max_refinements: int = 10
    batch_size: int | None = None


@dataclass
class RansacStats:
    """What one run did.

    Attributes
    ----------
    trials : int
        Samples drawn and tried (including degenerate ones), the paper's k.
    samples_with_hypotheses : int
        Samples that produced at least one hypothesis (Table I's "triples
        considered").
    hypotheses : int
        Hypotheses scored against the data (Table I's "camera positions
        considered"; P3P gives up to four per sample).
    degenerate : int
        Samples skipped: rejected by the estimator's ``valid_samples`` or
        giving no hypothesis (coincident points, ...).
    rejected_by_sampler : int
        Candidate samples a spread criterion refused before they became
        trials (quasi-random sampler); not counted in ``trials``.
    required_trials : float
        The stopping rule's last k (``inf`` until it can be computed).
    best_trial : int or None
        1-based trial at which the finally used consensus was found.
    best_consensus : int
        Size of that consensus before refinement.
    history : list of (trial, consensus size)
        Every improvement of the best consensus, in order.
    refinements : int
        Least-squares refits done in the refine/extend step.
    preempted : int
        Hypotheses a cheap pre-test on a subset of the data (or RANSAC/LD's
        navigation-prior gate) ruled out before the full scoring (counted in
        ``hypotheses`` too).
    num_inliers : int
        Size of the final consensus (after refinement).
    score : float
        Best score (consensus size, or minus the MSAC cost).
    stop_reason : StopReason or None
        Why sampling ended.
    num_data : int
        Number of data ``N``.
    """

    trials: int = 0
    samples_with_hypotheses: int = 0
    hypotheses: int = 0
    degenerate: int = 0
    rejected_by_sampler: int = 0
    required_trials: float = float("inf")
    best_trial: int | None = None
    best_consensus: int = 0
    history: list = field(default_factory=list)
    refinements: int = 0
    preempted: int = 0
    num_inliers: int = 0
    score: float = float("-inf")
    stop_reason: StopReason | None = None
    num_data: int = 0

    @property
    def inlier_ratio(self) -> float:
        """Final consensus size over the number of data (NaN before a run)."""
        return self.num_inliers / self.num_data if self.num_data else float("nan")


@dataclass
class RansacResult:
    """Outcome of a run: ``model``, ``inliers`` (bool mask), ``stats``, ``ok``, ``reason``.

    Unpacks like scikit-image's return value: ``model, inliers = ransac(...)``.
    A run that found nothing usable has ``ok = False``, ``model = None`` and a
    ``reason``; it never raises for that.
    """

    model: Any
    inliers: np.ndarray
    stats: RansacStats
    ok: bool = True
    reason: str = ""

    def __iter__(self):
        yield self.model
        yield self.inliers

    def __bool__(self) -> bool:
        return self.ok
