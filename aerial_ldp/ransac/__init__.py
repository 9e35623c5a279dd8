"""The RANSAC paradigm of Sec. II, model-agnostic.

Two entry points:

``ransac(data, model_class, min_samples, residual_threshold, *, rng=None, **options)``
    scikit-image style. ``model_class.from_estimate(*data)`` returns a model or a
    falsy failure; ``model.residuals(*data)`` one value per datum. Runs
    scikit-image's own classes (``skimage.measure.LineModelND``) unchanged and
    this package's :class:`LineModel`, :class:`CircleModel`, :class:`PlaneModel`
    on a vectorised path.

``run(estimator, options: RansacOptions = None, rng=None) -> RansacResult``
    the general engine; the estimator supplies everything problem-specific.

Estimator protocol (duck-typed, as PoseLib's estimators)
-------------------------------------------------------
``sample_size : int``
    n, the data in a minimal sample.
``num_data : int``
    N.
``fit_minimal(samples (K, n) int) -> (models, sample_index (M,) int)``
    Minimal fits of a batch of K samples. ``models`` is a batch of M
    hypotheses (M may exceed K: P3P gives up to four per sample, each a
    separate candidate; a degenerate sample gives none) in any container the
    estimator's other methods accept -- an (M, ...) array, a list, or
    anything with a ``take`` method below. ``sample_index[j]`` is the row of
    ``samples`` hypothesis j came from.
``inliers(models) -> (M, N) bool``
    Per-hypothesis, per-datum consensus decision in one vectorised call (the
    estimator decides: per-point error ellipses, a threshold, ...).
``residuals(models) -> (M, N) float`` and ``threshold : float``
    Needed for MSAC scoring (cost ``sum(min(r**2, threshold**2))``); without
    ``inliers`` the consensus is ``residuals <= threshold``.
``refit(mask (N,) bool, model) -> model or falsy`` (optional)
    Least-squares fit on a consensus (``model`` is the starting point);
    falsy (None, False, a failed estimate) when it fails.
``refit_inliers(model) -> (N,) bool`` (required with ``refit``)
    Consensus of a refit model, for "extend the consensus and refit until
    stable" (Sec. II, second improvement).
``valid_samples(samples (K, n)) -> (K,) bool`` (optional)
    False for a degenerate or poorly spread sample: skipped, counted in
    ``stats.degenerate``, still a trial.
``take(models, index) -> model or models`` (optional)
    Select from a batch; ``index`` is an int or an int array. The default
    indexes an array and picks items from a list.

Options (:class:`RansacOptions`) choose the sampler (uniform, exhaustive --
picked automatically when C(N, n) <= ``exhaustive_limit`` -- quasi-random with a
spread criterion, PROSAC), the stopping rule (the paper's k from a given w,
adaptive, hypergeometric, fixed), the scoring (consensus count or MSAC), the
paper's acceptance threshold ``t`` (``accept_consensus``) and what to do when it
is never reached (``on_no_consensus``: "largest" or "fail"). Statistics
(:class:`RansacStats`) count trials, samples that produced hypotheses (Table I's
"triples considered"), hypotheses ("camera positions considered"), degenerate
samples, the consensus history, refinements and the stop reason.

Formulas of Sec. II.B-C: :func:`expected_trials`, :func:`trials_sd`,
:func:`required_trials`, :func:`trial_budget`, :func:`min_consensus_size`,
:func:`hypergeometric_trials`. See docs/ransac.md.
"""

from aerial_ldp.ransac.engine import run
from aerial_ldp.ransac.facade import ModelEstimator, ransac
from aerial_ldp.ransac.formulas import (
    all_inlier_probability,
    expected_trials,
    false_consensus_probability,
    hypergeometric_trials,
    min_consensus_size,
    required_trials,
    required_trials_approx,
    trial_budget,
    trials_sd,
)
from aerial_ldp.ransac.models import CircleModel, FailedEstimate, LineModel, PlaneModel
from aerial_ldp.ransac.options import RansacOptions, RansacResult, RansacStats, StopReason
from aerial_ldp.ransac.samplers import (
    ExhaustiveSampler,
    ProsacSampler,
    QuasiRandomSampler,
    UniformSampler,
)
from aerial_ldp.ransac.stopping import AdaptiveTrials, FixedTrials, HypergeometricTrials, PaperTrials

__all__ = [
    "run", "ransac", "ModelEstimator",
    "RansacOptions", "RansacResult", "RansacStats", "StopReason",
    "LineModel", "CircleModel", "PlaneModel", "FailedEstimate",
    "UniformSampler", "ExhaustiveSampler", "QuasiRandomSampler", "ProsacSampler",
    "PaperTrials", "AdaptiveTrials", "HypergeometricTrials", "FixedTrials",
    "expected_trials", "trials_sd", "required_trials", "required_trials_approx",
    "trial_budget", "min_consensus_size", "false_consensus_probability",
    "all_inlier_probability", "hypergeometric_trials",
]
