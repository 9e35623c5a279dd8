"""The model-agnostic RANSAC loop of Sec. II.

sample -> minimal fit (several hypotheses per sample allowed) -> consensus ->
accept at ``t`` or keep the best -> stop by rule -> least-squares refit on the
consensus -> extend the consensus with the data consistent with the refit and
refit again until stable. Everything problem-specific comes from an
*estimator* (see :mod:`aerial_ldp.ransac` for the protocol); samples are drawn
and scored in vectorised batches, but the trial count, the accepted sample and
every statistic are those of the one-sample-at-a-time loop the paper states.
"""

from __future__ import annotations

import math

import numpy as np

from aerial_ldp.errors import InputError
from aerial_ldp.ransac.options import SCORINGS, RansacOptions, RansacResult, RansacStats, StopReason
from aerial_ldp.ransac.samplers import make_sampler
from aerial_ldp.ransac.stopping import make_stopping

__all__ = ["run"]

_BATCH_ELEMENTS = 1 << 21       # hypotheses x data evaluated per batch


def _take(estimator, models, index):
    """Hypotheses ``index`` (an int or an int array) of a batch."""
    if hasattr(estimator, "take"):
        return estimator.take(models, index)
    if isinstance(models, (list, tuple)) and np.ndim(index):
        return [models[int(i)] for i in index]
    return models[index]


def _inliers(estimator, models) -> np.ndarray:
    if hasattr(estimator, "inliers"):
        return np.asarray(estimator.inliers(models), dtype=bool)
    return np.asarray(estimator.residuals(models)) <= estimator.threshold


def _score(estimator, models, msac: bool):
    """Masks (M, N), scores (M,) (higher is better) and consensus sizes (M,)."""
    if msac:
        r = np.asarray(estimator.residuals(models), dtype=float)
        thr = float(estimator.threshold)
        mask = r <= thr
        score = -np.minimum(r * r, thr * thr).sum(axis=1)
    else:
        mask = _inliers(estimator, models)
        score = None
    counts = np.count_nonzero(mask, axis=1)
    return mask, (counts.astype(float) if score is None else score), counts


def _failed(model) -> bool:
    if model is None:
        return True
    if isinstance(model, np.ndarray):
        return False
    return not bool(model)


def _check_options(options: RansacOptions) -> None:
    for name in ("max_trials", "min_trials", "max_refinements", "min_consensus", "exhaustive_limit"):
        value = getattr(options, name)
        if isinstance(value, bool) or int(value) != value or value < 0:
            raise InputError(f"`{name}` must be a non-negative integer, got {value!r}")
    if options.scoring not in SCORINGS:
        raise InputError(f"`scoring` must be 'count' or 'msac', got {options.scoring!r}")
    if options.on_no_consensus not in ("largest", "fail"):
        raise InputError(f"`on_no_consensus` must be 'largest' or 'fail', got {options.on_no_consensus!r}")
    if options.accept_consensus is not None and options.accept_consensus < 1:
        raise InputError(f"`accept_consensus` must be >= 1 or None, got {options.accept_consensus!r}")
    if options.batch_size is not None and options.batch_size < 1:
        raise InputError(f"`batch_size` must be >= 1 or None, got {options.batch_size!r}")


def run(estimator, options: RansacOptions | None = None, rng=None) -> RansacResult:
    """Run RANSAC on an estimator (the general entry point).

    Parameters
    ----------
    estimator : object
        Implements the estimator protocol of :mod:`aerial_ldp.ransac`:
        ``sample_size``, ``num_data``, ``fit_minimal(samples)``, ``inliers``
        and/or ``residuals`` + ``threshold``, optionally ``refit``,
        ``refit_inliers``, ``valid_samples``, ``take``.
    options : RansacOptions, optional
    rng : seed or numpy Generator, optional

    Returns
    -------
    RansacResult
        ``model`` (the estimator's model type), ``inliers`` (N,) bool,
        ``stats`` (RansacStats), ``ok`` and ``reason``.
    """
    options = options or RansacOptions()
    _check_options(options)
    rng = np.random.default_rng(rng)
    n, N = int(estimator.sample_size), int(estimator.num_data)
    if n < 1:
        raise InputError(f"`sample_size` must be >= 1, got {n}")
    if N < n:
        raise InputError(f"`num_data` ({N}) is smaller than the sample size ({n})")
    msac = options.scoring == "msac"
    if msac and not hasattr(estimator, "residuals"):
        raise InputError("`scoring` 'msac' needs an estimator with residuals() and threshold")
    rule = make_stopping(options.stopping, options.confidence)
    sampler = make_sampler(options.sampler, n, N, options.exhaustive_limit)
    t_accept = options.accept_consensus
    batch = options.batch_size or max(1, min(4096, _BATCH_ELEMENTS // max(N, 1)))
    stats = RansacStats(num_data=N)

    k = stats.required_trials = rule.trials(0, N, n)
    best_model = best_mask = None
    best_score = -math.inf
    accepted = False

    def budget() -> int:
        want = max(options.min_trials, math.ceil(k - 1e-9)) if math.isfinite(k) else math.inf
        return int(min(options.max_trials, want))

    while True:
        limit = budget()
        if stats.trials >= limit:
            stats.stop_reason = StopReason.TRIALS if limit < options.max_trials else StopReason.MAX_TRIALS
            break
        samples = np.asarray(sampler.draw(min(batch, limit - stats.trials), rng), dtype=np.int64)
        stats.rejected_by_sampler = sampler.rejected
        K = len(samples)
        if K == 0:
            stats.stop_reason = StopReason.EXHAUSTED
            break
        valid = np.ones(K, bool) if not hasattr(estimator, "valid_samples") else \
            np.asarray(estimator.valid_samples(samples), dtype=bool)
        where = np.flatnonzero(valid)
        models, sidx, M = None, np.empty(0, np.int64), 0
        if len(where):
            models, sidx = estimator.fit_minimal(samples[where])
            sidx = where[np.asarray(sidx, dtype=np.int64)]
            M = len(sidx)
        per_sample = np.bincount(sidx, minlength=K)
        # Per sample: its best hypothesis (score, index), and whether it reaches t.
        s_best = np.full(K, -math.inf)
        h_best = np.full(K, -1, np.int64)
        if M:
            if np.any(np.diff(sidx) < 0):
                order = np.argsort(sidx, kind="stable")
                models, sidx = _take(estimator, models, order), sidx[order]
            masks, scores, counts = _score(estimator, models, msac)
            eligible = scores.copy()
            first_acc = K
            if t_accept is not None and np.any(counts >= t_accept):
                first_acc = int(sidx[np.argmax(counts >= t_accept)])
                at_acc = sidx == first_acc
                eligible[at_acc & (counts < t_accept)] = -math.inf
            # best hypothesis of each sample (first one on ties)
            rank = np.lexsort((np.arange(M), -eligible, sidx))
            start = np.r_[True, sidx[rank][1:] != sidx[rank][:-1]]
            h_best[sidx[rank][start]] = rank[start]
            s_best[sidx[rank][start]] = eligible[rank][start]
        else:
            first_acc = K
        # Sequential scan: improving samples, the accepting sample, the budget.
        prefix = np.maximum.accumulate(np.r_[best_score, s_best])[:-1]
        events = [int(p) for p in np.flatnonzero((s_best > prefix)[:first_acc])]
        if first_acc < K:
            events.append(first_acc)
        consumed, stop = None, None
        for p in events:
            limit = budget()
            if stats.trials + p + 1 > limit:           # the loop had already stopped
                consumed = limit - stats.trials
                break
            h = int(h_best[p])
            best_model, best_mask = _take(estimator, models, h), masks[h].copy()
            best_score = float(s_best[p])
            stats.best_trial, stats.best_consensus = stats.trials + p + 1, int(counts[h])
            stats.history.append((stats.best_trial, stats.best_consensus))
            if p == first_acc:
                consumed, stop, accepted = p + 1, StopReason.ACCEPTED, True
                break
            k = rule.trials(stats.best_consensus, N, n)
            stats.required_trials = k
        if consumed is None:
            consumed = max(int(events[-1]) + 1 if events else 0, min(K, budget() - stats.trials))
        done = slice(0, consumed)
        stats.trials += consumed
        stats.degenerate += int(np.count_nonzero(per_sample[done] == 0))
        stats.samples_with_hypotheses += int(np.count_nonzero(per_sample[done]))
        stats.hypotheses += int(per_sample[done].sum())
        if stop is not None:
            stats.stop_reason = stop
            break

    stats.score = best_score
    if best_model is None:
        return RansacResult(None, np.zeros(N, bool), stats, False,
                            f"no hypothesis in {stats.trials} trials ({stats.degenerate} degenerate samples)")
    if t_accept is not None and not accepted and options.on_no_consensus == "fail":
        return RansacResult(None, np.zeros(N, bool), stats, False,
                            f"no consensus of {t_accept} in {stats.trials} trials "
                            f"(largest {stats.best_consensus})")

    model, mask = best_model, best_mask
    if options.refine and hasattr(estimator, "refit"):
        for _ in range(options.max_refinements):
            new = estimator.refit(mask, model)
            if _failed(new):
                break
            new_mask = np.asarray(estimator.refit_inliers(new), dtype=bool)
            stats.refinements += 1
            if np.count_nonzero(new_mask) < n:         # the refit lost its support
                break
            stable = np.array_equal(new_mask, mask)
            model, mask = new, new_mask
            if stable:
                break
    stats.num_inliers = int(np.count_nonzero(mask))
    if stats.num_inliers < options.min_consensus:
        return RansacResult(model, mask, stats, False,
                            f"consensus of {stats.num_inliers} is below min_consensus={options.min_consensus}")
    return RansacResult(model, mask, stats)
