"""Stopping rules: how many trials before giving up (Sec. II.B).

A rule is a frozen dataclass with ``trials(best_inliers, num_data, n) -> float``,
the number of trials ``k`` it wants given the best consensus so far. The
engine stops once ``trials >= max(min_trials, ceil(k))`` (capped at
``max_trials``) and re-asks the rule whenever the best consensus improves.

* :class:`PaperTrials`: the paper's k from an a-priori ``w`` -- ``required_trials``
  for a given ``z`` (the RANSAC/LD budget ``ceil(log(1-G)/log(1-w**n))``), or
  ``E(k) + num_sd * SD(k)`` ("exceed E(k) by one or two standard deviations"),
  or (:class:`FixedTrials`) a fixed ``k``. It ignores the consensus found.
* :class:`AdaptiveTrials`: the same formula with ``w`` re-estimated as the best
  consensus over ``N``.
* :class:`HypergeometricTrials`: the exact probability that a sample drawn
  without replacement is all inliers (as COLMAP and PoseLib).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from aerial_ldp.errors import InputError
from aerial_ldp.ransac import formulas

__all__ = ["PaperTrials", "AdaptiveTrials", "HypergeometricTrials", "FixedTrials", "make_stopping"]


@dataclass(frozen=True)
class PaperTrials:
    """k from an a-priori inlier probability ``w`` (Sec. II.B).

    Exactly one of ``z`` (k = log(1-z)/log(1-w**n)) or ``num_sd``
    (k = E(k) + num_sd * SD(k)) is used; ``z`` wins if both are given.
    """

    w: float
    z: float | None = 0.99
    num_sd: float | None = None

    def __post_init__(self):
        formulas._check_w(self.w)
        if self.z is not None:
            formulas._check_z(self.z)
        elif self.num_sd is None:
            raise InputError("`z` or `num_sd` must be given")

    def trials(self, best_inliers: int, num_data: int, n: int) -> float:
        if self.z is not None:
            return formulas.required_trials(self.w, n, self.z)
        return formulas.expected_trials(self.w, n) + self.num_sd * formulas.trials_sd(self.w, n)


@dataclass(frozen=True)
class FixedTrials:
    """Exactly ``k`` trials (or up to ``max_trials`` when ``None``)."""

    k: int | None = None

    def trials(self, best_inliers: int, num_data: int, n: int) -> float:
        return math.inf if self.k is None else float(self.k)


@dataclass(frozen=True)
class AdaptiveTrials:
    """k = log(1-z)/log(1-w**n) with w = best consensus / N, updated as it grows."""

    z: float = 0.99

    def __post_init__(self):
        formulas._check_z(self.z)

    def trials(self, best_inliers: int, num_data: int, n: int) -> float:
        if best_inliers <= 0:
            return math.inf
        return formulas.required_trials(best_inliers / num_data, n, self.z)


@dataclass(frozen=True)
class HypergeometricTrials:
    """k = log(1-z)/log(1-p), p the exact chance of an all-inlier sample."""

    z: float = 0.99

    def __post_init__(self):
        formulas._check_z(self.z)

    def trials(self, best_inliers: int, num_data: int, n: int) -> float:
        return formulas.hypergeometric_trials(min(best_inliers, num_data), num_data, n, self.z)


def make_stopping(spec, confidence: float):
    """A stopping rule from a name (``adaptive``, ``hypergeometric``, ``fixed``) or an instance."""
    if isinstance(spec, str):
        formulas._check_z(confidence, "confidence")
        if spec == "adaptive":
            return AdaptiveTrials(confidence)
        if spec == "hypergeometric":
            return HypergeometricTrials(confidence)
        if spec == "fixed":
            return FixedTrials()
        raise InputError(f"`stopping` must be 'adaptive', 'hypergeometric', 'fixed' or a rule, got {spec!r}")
    if not hasattr(spec, "trials"):
        raise InputError(f"`stopping` must be a name or have a trials() method, got {spec!r}")
    return spec
