"""Trial counts and consensus thresholds of Sec. II.B-C.

Notation of the paper: ``w`` is the probability that a datum is within the
error tolerance of the correct model, ``n`` the size of a minimal sample,
``b = w**n`` the probability that a sample is error free, ``z`` the wanted
probability that at least one of ``k`` samples is error free, and ``t`` the
consensus size that implies the correct model was found.

References
----------
Fischler & Bolles (1981), Sec. II.B (E(k), SD(k), k for a given z) and
Sec. II.C (t - n >= 5).
"""

from __future__ import annotations

import math

from aerial_ldp.errors import InputError

__all__ = [
    "expected_trials",
    "trials_sd",
    "required_trials",
    "required_trials_approx",
    "trial_budget",
    "false_consensus_probability",
    "min_consensus_size",
    "all_inlier_probability",
    "hypergeometric_trials",
]


def _check_w(w: float, name: str = "w") -> float:
    w = float(w)
    if not (math.isfinite(w) and 0.0 < w <= 1.0):
        raise InputError(f"`{name}` must be in (0, 1], got {w!r}")
    return w


def _check_z(z: float, name: str = "z") -> float:
    z = float(z)
    if not (math.isfinite(z) and 0.0 < z < 1.0):
        raise InputError(f"`{name}` must be in (0, 1), got {z!r}")
    return z


def _check_n(n: int, name: str = "n") -> int:
    if isinstance(n, bool) or int(n) != n or n < 1:
        raise InputError(f"`{name}` must be a positive integer, got {n!r}")
    return int(n)


def expected_trials(w: float, n: int) -> float:
    """Expected number of trials to draw one error-free sample, ``E(k) = w**-n``.

    Parameters
    ----------
    w : float in (0, 1]
        Probability that a datum is within the error tolerance of the model.
    n : int >= 1
        Size of a minimal sample.

    Examples
    --------
    >>> expected_trials(0.5, 4)
    16.0
    """
    return _check_w(w) ** -_check_n(n)


def trials_sd(w: float, n: int) -> float:
    """Standard deviation of the number of trials, ``SD(k) = sqrt(1 - w**n) / w**n``.

    Examples
    --------
    >>> round(trials_sd(0.5, 4), 1)
    15.5
    """
    b = _check_w(w) ** _check_n(n)
    return math.sqrt(1.0 - b) / b


def required_trials(w: float, n: int, z: float) -> float:
    """Trials ``k`` such that an error-free sample is drawn with probability ``z``.

    ``(1 - w**n)**k = 1 - z``, so ``k = log(1 - z) / log(1 - w**n)``, returned
    as a float (round it up to get a trial count; see :func:`trial_budget`).
    With ``w = 1`` every sample is error free and ``k = 0``.

    Examples
    --------
    >>> round(required_trials(0.5, 4, 0.9), 1)
    35.7
    """
    b = _check_w(w) ** _check_n(n)
    z = _check_z(z)
    if b >= 1.0:
        return 0.0
    return math.log1p(-z) / math.log1p(-b)


def required_trials_approx(w: float, n: int, z: float) -> float:
    """The paper's approximation for ``w**n << 1``: ``k ~ -log(1 - z) * E(k)``.

    ``-log(0.1) = 2.3`` and ``-log(0.05) = 3.0``: "if z = 0.90 ... k ~ 2.3 E(k);
    if z = 0.95 ... k ~ 3.0 E(k)". (The paper prints ``log(1-z)/E(k)``; the
    derivation ``log(1 - b) ~ -b`` gives the product written here.)
    """
    return -math.log1p(-_check_z(z)) * expected_trials(w, n)


def trial_budget(w: float, n: int, z: float) -> int:
    """Whole number of trials, the RANSAC/LD form ``k = ceil(log(1-G) / log(1-w**n))``.

    Sec. IV.A(6) with the confidence ``G`` in the role of ``z``; at least 1.
    """
    return max(1, math.ceil(required_trials(w, n, z) - 1e-12))


def false_consensus_probability(y: float, t: int, n: int) -> float:
    """``y**(t - n)``: chance that ``t - n`` further data all fit a wrong model (II.C)."""
    y = _check_w(y, "y")
    n = _check_n(n)
    if int(t) != t or t < n:
        raise InputError(f"`t` must be an integer >= n = {n}, got {t!r}")
    return y ** (int(t) - n)


def min_consensus_size(n: int, y: float = 0.5, confidence: float = 0.95) -> int:
    """Smallest acceptable consensus ``t`` with ``y**(t - n) <= 1 - confidence`` (II.C).

    With the paper's ``y < 0.5`` and 95 percent this is ``t = n + 5``: "a value
    of t - n equal to 5 will provide a better than 95 percent probability that
    compatibility with an incorrect model will not occur".

    Examples
    --------
    >>> min_consensus_size(2)
    7
    """
    n = _check_n(n)
    y = _check_w(y, "y")
    confidence = _check_z(confidence, "confidence")
    if y >= 1.0:
        raise InputError("`y` must be below 1 for a finite consensus size")
    extra = math.ceil(math.log1p(-confidence) / math.log(y) - 1e-12)
    return n + max(0, extra)


def all_inlier_probability(num_inliers: int, num_data: int, n: int) -> float:
    """Exact chance that ``n`` data drawn without replacement are all inliers.

    The hypergeometric ``prod_{i<n} (I - i) / (N - i)``; ``w**n`` is its
    with-replacement approximation.
    """
    n = _check_n(n)
    if num_data < n:
        raise InputError(f"`num_data` must be >= n = {n}, got {num_data!r}")
    if not 0 <= num_inliers <= num_data:
        raise InputError(f"`num_inliers` must be in [0, {num_data}], got {num_inliers!r}")
    p = 1.0
    for i in range(n):
        p *= max(0, num_inliers - i) / (num_data - i)
    return p


def hypergeometric_trials(num_inliers: int, num_data: int, n: int, z: float) -> float:
    """Trials for confidence ``z`` with the exact (hypergeometric) sample probability.

    The stopping rule of COLMAP and PoseLib today: ``k = log(1-z) / log(1-p)``
    with ``p`` from :func:`all_inlier_probability`; ``inf`` when ``p = 0``.
    """
    p = all_inlier_probability(num_inliers, num_data, n)
    z = _check_z(z)
    if p <= 0.0:
        return math.inf
    if p >= 1.0:
        return 0.0
    return math.log1p(-z) / math.log1p(-p)
