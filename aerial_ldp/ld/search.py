"""RANSAC/LD steps (1), (2), (5), (6): sampling triples, P3P, acceptance, refinement.

The sampling loop is written for the LDP (it needs P3P's several candidates
per triple, per-candidate covariances and per-point ellipses) but takes its
samplers, stopping rules and statistics from :mod:`aerial_ldp.ransac`.

Triples are drawn in vectorised batches, tested in trial order; in paper
mode (fixed ``k``, accept at ``t``) the counts of triples and camera
positions are exactly those of a one-at-a-time loop: the batch is cut at
the first candidate whose consensus reaches ``t``.

Where the time goes, and what this module does about it (docs/ld.md,
"Speed"): ``p3p_batch`` costs mostly per call, so without early acceptance
P3P solves chunks of triples (64, then 512) while the consensus
is tested in batches of 8, 32, 128 ... of them (an easy problem stops after
the first 8); with the uncertainty cap and N >= 256 a candidate is first
counted on a fixed subset of 64 points and tested on all N only if it could
rival the best (:func:`pretest_floor`); the spread test, the analytic
step (3) + step (4) test of a batch and each local-optimisation round
(least squares + extension test, :mod:`aerial_ldp.ld.refine`) are one
compiled call each (:mod:`aerial_ldp.ld._kernels`), and candidates stay
``(R, t)`` arrays (no :class:`~aerial_ldp.camera.Pose` in the loop).

References
----------
Fischler & Bolles (1981), Sec. IV.A; Sec. II (the second improvement: extend
the consensus with the refined model and refit).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from aerial_ldp.ld import _kernels
from aerial_ldp.ld.consensus import (
    candidate_factor_perturb,
    ellipse_test,
    ellipse_test_analytic,
    near_counts,
)
from aerial_ldp.ld.refine import extension_chi2, refine_lean
from aerial_ldp.camera import Camera
from aerial_ldp.ransac.options import RansacStats, StopReason

# Largest number of triples whose consensus is tested in one vectorised batch
# (performance only): batches grow 8, 32, 128 (8, 16, 32 ... in paper mode),
# so an easy problem stops early; P3P itself solves larger chunks (below).
BATCH_SIZE = 128
# Triples solved by the first P3P call: p3p_batch costs a fixed ~0.4 ms per
# call and little per triple, so one call covers k at 50 % outliers (~35)
# instead of three (8, 16, 32); later calls take 512 (at 80 % outliers k ~ 600).
_FIRST_P3P_CHUNK = 64
_P3P_CHUNK = 512
# Pre-test subset size and its margin (standard deviations of the binomial).
PRETEST_POINTS = 64
PRETEST_SIGMAS = 3.0

__all__ = ["SearchOutcome", "search", "spread_accept", "image_strata", "pretest_subset",
           "pretest_floor"]


def image_strata(pixels: np.ndarray, camera: Camera, grid: int) -> np.ndarray:
    """(N,) label of the ``grid x grid`` image cell each pixel falls in
    (:func:`aerial_ldp.ld._kernels.image_cells`)."""
    return _kernels.image_cells(np.ascontiguousarray(pixels, dtype=float),
                                int(camera.width), int(camera.height), int(grid))


def spread_accept(pixels: np.ndarray, min_area_frac: float, min_shape: float):
    """Spread criterion for triples: not tiny, not near-collinear, in the image.

    A triple passes when its image triangle covers at least ``min_area_frac``
    of the bounding box of all measured pixels and its shape quality
    ``4 sqrt(3) A / (a^2 + b^2 + c^2)`` (1 for an equilateral triangle, 0 for a
    degenerate one) is at least ``min_shape``; tested by
    :func:`aerial_ldp.ld._kernels.spread_ok`.
    """
    span = pixels.max(axis=0) - pixels.min(axis=0)  # np.ptp, without its wrapper
    box = max(float(span[0] * span[1]), 1e-12)
    uv = np.ascontiguousarray(pixels, dtype=float)
    min_area, shape_min = float(min_area_frac * box), float(min_shape)

    def accept_compiled(samples: np.ndarray) -> np.ndarray:
        return _kernels.spread_ok(uv, np.ascontiguousarray(samples, dtype=np.int64),
                                  min_area, shape_min)

    return accept_compiled


@dataclass
class SearchOutcome:
    """What the sampling loop found (before the final refinement)."""

    R: np.ndarray | None
    t: np.ndarray | None
    mask: np.ndarray
    stats: RansacStats
    accepted: bool = False
    refined: tuple | None = None  # (LsqFit, H^-1) of the kept local optimisation
    refined_mask: np.ndarray | None = None
    refine_history: list = field(default_factory=list)


def _mask_of(inside: np.ndarray, row: int, N: int) -> np.ndarray:
    """Consensus of a candidate: its row of the full test, or nobody if it had none."""
    return inside[row] if row >= 0 else np.zeros(N, bool)


def _p3p_inputs(samples, bearings, points_world):
    return bearings[samples], points_world[samples]


def pretest_subset(N: int, opts) -> np.ndarray | None:
    """Fixed subset of the points for the pre-test, or None when it does not pay.

    Only with the uncertainty cap (``max_model_px``; without it every point
    can be inside and nothing bounds the consensus cheaply) and when the
    subset is small against N. Deterministic in N, so the caller's random
    stream (and with it the triples drawn) is the same as without it.
    """
    if opts.max_model_px is None or N < 4 * PRETEST_POINTS:
        return None
    return np.sort(np.random.default_rng(N).choice(N, PRETEST_POINTS, replace=False))


def pretest_floor(support: int, N: int, n_sub: int) -> float:
    """Least subset count a candidate needs to be tested on all N points.

    A candidate with consensus ``c`` has about ``n_sub c / N`` of the subset
    near it (binomial); one that could rival the best-so-far (support ``s``)
    falls ``PRETEST_SIGMAS`` standard deviations below ``n_sub s / N`` with
    probability ~1e-3. Counts of points *near* a candidate bound its
    consensus from above, so the test is conservative. Before any best
    (and always) at least one subset point must be near: a candidate whose
    consensus is a fraction ``q`` of the points fails that with probability
    ``(1 - q)^n_sub`` (0.5 % at q = 8 %, below which P3P sampling needs more
    than 2000 triples per good one and the search cannot finish anyway).
    """
    p = support / N
    mean = n_sub * p
    return max(1.0, mean - PRETEST_SIGMAS * math.sqrt(mean * (1.0 - p)))


def search(points_world, pixels, sigma, camera, opts, p3p_batch, sampler, stopping, chi2, t_accept,
           rng, min_members: int = 6, gate=None):
    """The sampling loop of steps (1)-(6); returns a :class:`SearchOutcome`.

    A new best candidate with at least ``min_members`` members is locally
    optimised (the least consensus that can give a pose, see
    ``LDOptions.min_consensus``).

    ``gate`` (:func:`aerial_ldp.ld.gate.prior_gate`), if given, drops the
    candidates inconsistent with the navigation prior after P3P, before
    their consensus is tested (counted in ``stats.preempted``); the triples
    drawn are those of the same random stream without it.

    Beyond the paper, with the uncertainty cap and N >= 4 ``PRETEST_POINTS``:
    the candidates of a batch are first counted on a fixed subset of
    ``PRETEST_POINTS`` points (:func:`pretest_floor`); only those that could
    rival the best go through the full (M, N) ellipse test. Rejected
    candidates still count as camera positions considered
    (``stats.preempted`` counts them).
    """
    N = len(points_world)
    f, pp = camera.focal_px, camera.principal_point
    norm_xy = (pixels - pp) / f
    bearings = np.empty((N, 3))
    bearings[:, :2] = norm_xy
    bearings[:, 2] = 1.0
    # np.linalg.norm(axis=1)'s own arithmetic (sqrt of add.reduce), without its dispatch
    bearings /= np.sqrt(np.add.reduce(bearings * bearings, axis=1, keepdims=True))
    stats = RansacStats(num_data=N)
    bound = sampler.bind(3, N)
    best_score, best_count = -np.inf, 0
    best_R = best_t = None
    best_mask = np.zeros(N, bool)
    best_lo = None  # (result, mask, history) of the best after local optimisation
    accepted = False
    k_req = stopping.trials(0, N, 3)
    stats.required_trials = k_req
    sub = pretest_subset(N, opts)
    if sub is not None:
        sub_X, sub_uv, sub_s = points_world[sub], pixels[sub], sigma[sub]
    support = 0
    # Accepting at t (paper mode) usually stops within a few triples: there the
    # batches ramp from 8 and P3P solves exactly the batch (the one-at-a-time
    # random stream of the paper's loop, Table I's counts).
    pooled = t_accept is None
    # Consensus batches of 8, 32, 128 ... triples: the first stops an easy
    # problem (k ~ 7 at 20 % outliers), the second covers 50 % (k ~ 35);
    # doubling instead in paper mode.
    grow = 2 if pooled else 1
    first_chunk = min(BATCH_SIZE, _FIRST_P3P_CHUNK)
    pool, pos, n_chunks = (np.zeros((0, 3), int),), 0, 0
    bounds: list[int] = [0]  # bounds[i]: first candidate of trial i of the pool
    msac = opts.scoring == "msac"
    perturb = opts.uncertainty == "perturb"
    chi2_ext = extension_chi2(opts, chi2)
    # The compiled step (3)+(4) test's fixed arguments, converted once per
    # search rather than once per batch (ellipse_test_analytic's wrapper).
    X_c, uv_c = np.ascontiguousarray(points_world, float), np.ascontiguousarray(pixels, float)
    s2_c = np.asarray(sigma, dtype=float) ** 2
    f_c, ppx_c, ppy_c = float(f), float(pp[0]), float(pp[1])
    cap_c = -1.0 if opts.max_model_px is None else float(opts.max_model_px)
    n_batches = 0
    while True:
        budget = opts.max_trials - stats.trials
        if math.isfinite(k_req) and stats.trials >= max(opts.min_trials, math.ceil(k_req - 1e-9)):
            stats.stop_reason = StopReason.TRIALS
            break
        if budget <= 0:
            stats.stop_reason = StopReason.MAX_TRIALS
            break
        want = budget
        if math.isfinite(k_req):
            want = min(want, max(opts.min_trials, math.ceil(k_req - 1e-9)) - stats.trials)
        want = max(1, min(want, BATCH_SIZE, 8 << min(grow * n_batches, 20)))
        n_batches += 1
        if pos >= len(pool[0]):
            # P3P for a chunk of triples at once (its cost is mostly per call);
            # the consensus is still tested batch by batch in trial order below,
            # so the stopping rule sees every improvement as early as before.
            chunk = budget
            if math.isfinite(k_req):
                chunk = min(chunk, max(opts.min_trials, math.ceil(k_req - 1e-9)) - stats.trials)
            chunk = max(want, min(chunk, first_chunk if n_chunks == 0 else _P3P_CHUNK))
            if not pooled:
                chunk = want
            n_chunks += 1
            drawn = bound.draw(chunk, rng)
            stats.rejected_by_sampler = int(getattr(bound, "rejected", 0))
            if len(drawn) == 0:
                stats.stop_reason = StopReason.EXHAUSTED
                break
            Rc, tc, ic = p3p_batch(*_p3p_inputs(drawn, bearings, points_world))
            Rc, tc, ic = np.asarray(Rc, float).reshape(-1, 3, 3), \
                np.asarray(tc, float).reshape(-1, 3), np.asarray(ic, int).reshape(-1)
            order = np.argsort(ic, kind="stable")  # candidates in trial order
            pool, pos = (drawn, Rc[order], tc[order], ic[order]), 0
            bounds = np.searchsorted(pool[3], np.arange(len(drawn) + 1)).tolist()
        drawn, Rc, tc, ic = pool
        take = min(want, len(drawn) - pos)
        lo_c, hi_c = bounds[pos], bounds[pos + take]
        samples = drawn[pos:pos + take]
        R, t, idx = Rc[lo_c:hi_c], tc[lo_c:hi_c], ic[lo_c:hi_c] - pos
        X3 = points_world[samples]
        pos += take
        s3 = sigma[samples]
        M = len(idx)
        if M and sub is None and not perturb and gate is None:
            # Every candidate goes through the full test (no pre-test subset):
            # the general path below with `tested` = all, without its copies.
            # = ellipse_test_analytic(R, t, X3[idx], s3[idx], ..., min_near=4)
            d2 = _kernels.ellipse_analytic(R, t, X3[idx], s3[idx], X_c, uv_c, s2_c, f_c, ppx_c,
                                            ppy_c, float(chi2), cap_c, 4)
            inside = d2 <= chi2
            counts = inside.sum(1)
            scores = -np.minimum(d2, chi2).sum(1) if msac else counts.astype(float)
            row = np.arange(M)
        else:
            counts, scores, inside, row = _test_batch(
                R, t, idx, samples, X3, s3, M, N, sub, sub_X if sub is not None else None,
                sub_uv if sub is not None else None, sub_s if sub is not None else None,
                support, stats, points_world, pixels, sigma, norm_xy, f, pp, chi2, opts,
                p3p_batch, msac, perturb, gate)
        n_samples = len(samples)
        # Paper acceptance: cut the batch at the first candidate reaching t.
        if t_accept is not None and M and np.any(counts >= t_accept):
            m = int(np.argmax(counts >= t_accept))
            s = int(idx[m])
            stats.trials += s + 1
            stats.hypotheses += m + 1
            n_with = len(np.unique(idx[: m + 1]))
            stats.samples_with_hypotheses += n_with
            stats.degenerate += (s + 1) - n_with
            best_R, best_t, best_mask = R[m], t[m], _mask_of(inside, row[m], N)
            best_count, best_score = int(counts[m]), float(scores[m])
            stats.best_trial = stats.trials
            stats.history.append((stats.trials, best_count))
            stats.stop_reason = StopReason.ACCEPTED
            accepted = True
            break
        trials_before = stats.trials
        stats.trials += n_samples
        stats.hypotheses += M
        # idx is sorted (trial order): distinct triples = 1 + changes of idx
        n_with = int(np.count_nonzero(idx[1:] != idx[:-1])) + 1 if M else 0
        stats.samples_with_hypotheses += n_with
        stats.degenerate += n_samples - n_with
        if M and float(scores.max()) > best_score:
            m = int(np.argmax(scores))
            best_R, best_t, best_mask = R[m], t[m], _mask_of(inside, row[m], N)
            best_count, best_score = int(counts[m]), float(scores[m])
            stats.best_trial = trials_before + int(idx[m]) + 1
            stats.history.append((stats.best_trial, best_count))
            # LO on a new best, unless its consensus adds nothing to the best
            # refined consensus (it would refine to the same set).
            novel = best_lo is None or np.any(best_mask & ~best_lo[1])
            if opts.local_optimization and best_count >= min_members and novel:
                lo = refine_lean(points_world, pixels, sigma, camera, (best_R, best_t), best_mask,
                                 chi2_ext, opts.max_refinements, min_members)
                stats.refinements += len(lo[2])
                if lo[0] is not None:
                    lo_count = int(lo[1].sum())
                    if best_lo is None or lo_count >= int(best_lo[1].sum()):
                        best_lo = lo
            support = best_count if best_lo is None else max(best_count, int(best_lo[1].sum()))
            k_req = stopping.trials(support, N, 3)
            stats.required_trials = k_req
    stats.best_consensus = best_count
    stats.score = best_score
    out = SearchOutcome(best_R, best_t, best_mask, stats, accepted=accepted)
    if best_lo is not None:
        out.refined = best_lo[0]
        out.refined_mask, out.refine_history = best_lo[1], best_lo[2]
    return out


def _test_batch(R, t, idx, samples, X3, s3, M, N, sub, sub_X, sub_uv, sub_s, support, stats,
                points_world, pixels, sigma, norm_xy, f, pp, chi2, opts, p3p_batch, msac,
                perturb, gate=None):
    """Steps (3)-(4) of one batch with the prior gate, the pre-test subset and/or the
    perturbation step (3).

    Returns ``(counts, scores, inside, row)``: per candidate its consensus
    size and score (a candidate not tested in full counts 0 with the worst
    MSAC cost), the (tested, N) inside matrix, and each candidate's row of
    it (-1 if not tested).
    """
    counts = np.zeros(M, int)
    scores = np.full(M, -N * chi2 if msac else 0.0)
    tested = np.arange(M)
    if M and gate is not None:
        tested = np.flatnonzero(gate(R, t, X3[idx], s3[idx]))
    if len(tested) and sub is not None:
        floor = pretest_floor(support, N, len(sub))
        near = near_counts(R[tested], t[tested], sub_X, sub_uv, sub_s, f, pp, chi2,
                           opts.max_model_px)
        tested = tested[near >= floor]
    stats.preempted += M - len(tested)
    inside = np.zeros((0, N), bool)
    if len(tested):
        Rk, tk, ik = R[tested], t[tested], idx[tested]
        if perturb:
            def factor(sel, R=Rk, t=tk, idx=ik, samples=samples, X3=X3, s3=s3):
                return candidate_factor_perturb(R[sel], t[sel], idx[sel], norm_xy[samples],
                                                X3, s3, f, p3p_batch)
            inside, d2 = ellipse_test(Rk, tk, factor, points_world, pixels, sigma, f, pp,
                                      chi2, opts.max_model_px, min_near=4)
        else:
            inside, d2 = ellipse_test_analytic(Rk, tk, X3[ik], s3[ik], points_world, pixels,
                                               sigma, f, pp, chi2, opts.max_model_px,
                                               min_near=4)
        counts[tested] = inside.sum(1)
        if msac:
            scores[tested] = -np.minimum(d2, chi2).sum(1)
        else:
            scores[tested] = counts[tested]
    row = np.full(M, -1)
    row[tested] = np.arange(len(tested))
    return counts, scores, inside, row
