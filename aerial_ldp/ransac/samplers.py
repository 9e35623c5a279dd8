"""Minimal-sample generators: uniform, exhaustive, quasi-random, PROSAC.

A sampler is a frozen description (its parameters); :meth:`bind` gives the
stateful generator for one run, whose ``draw(count, rng)`` returns a
``(K, n)`` int array of distinct indices per row, ``K <= count`` (``K <
count`` only once the sampler is exhausted). Rows need not be sorted.

* :class:`UniformSampler`: n distinct data uniformly at random (Sec. II).
* :class:`ExhaustiveSampler`: every combination once, in random order (the
  21 pairs of Sec. II.D); ``"auto"`` picks it when C(N, n) is small.
* :class:`QuasiRandomSampler`: random samples filtered by a problem-supplied
  spread criterion, optionally one datum per stratum (RANSAC/LD, Sec. IV.A(1):
  "a quasirandom method that ensures a reasonable spatial distribution").
* :class:`ProsacSampler`: PROSAC ordering by a per-datum quality score
  (Chum & Matas 2005): samples come from a growing set of the best data.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from itertools import combinations, islice
from typing import Callable

import numba
import numpy as np

from aerial_ldp.errors import InputError

__all__ = [
    "UniformSampler",
    "ExhaustiveSampler",
    "QuasiRandomSampler",
    "ProsacSampler",
    "make_sampler",
]


def distinct_indices(rng: np.random.Generator, count: int, n: int, upper) -> np.ndarray:
    """``(count, n)`` rows of distinct integers in ``[0, upper)`` (Floyd's algorithm).

    ``upper`` is a scalar or a ``(count,)`` array (one range per row); O(count * n**2)
    work, no Python loop over rows.
    """
    upper = np.broadcast_to(np.asarray(upper, dtype=np.int64), (count,))
    out = np.empty((count, n), dtype=np.int64)
    for step in range(n):
        j = upper - n + step                         # candidate range [0, j]
        pick = (rng.random(count) * (j + 1)).astype(np.int64)
        if step:
            clash = (out[:, :step] == pick[:, None]).any(axis=1)
            pick = np.where(clash, j, pick)
        out[:, step] = pick
    return out


class _Bound:
    """Per-run sampler state; subclasses implement ``draw``."""

    rejected = 0
    total: int | None = None                         # distinct samples, if finite

    def draw(self, count: int, rng: np.random.Generator) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError


@dataclass(frozen=True)
class UniformSampler:
    """n distinct data, uniformly at random, independently per trial."""

    def bind(self, sample_size: int, num_data: int) -> _Bound:
        return _UniformState(sample_size, num_data)


class _UniformState(_Bound):
    def __init__(self, n, num_data):
        self.n, self.num_data = n, num_data

    def draw(self, count, rng):
        return distinct_indices(rng, count, self.n, self.num_data)


@dataclass(frozen=True)
class ExhaustiveSampler:
    """Every one of the C(N, n) combinations exactly once.

    Parameters
    ----------
    shuffle : bool
        Random order (default), so that an early stop is not biased towards
        the first data; ``False``: lexicographic order.
    """

    shuffle: bool = True

    def bind(self, sample_size: int, num_data: int) -> _Bound:
        return _ExhaustiveState(sample_size, num_data, self.shuffle)


class _ExhaustiveState(_Bound):
    def __init__(self, n, num_data, shuffle):
        self.total = math.comb(num_data, n)
        self._all = None
        self._it = combinations(range(num_data), n)
        self.n, self.shuffle, self.pos = n, shuffle, 0

    def draw(self, count, rng):
        if self.shuffle:
            if self._all is None:
                self._all = np.array(list(self._it), dtype=np.int64).reshape(-1, self.n)
                rng.shuffle(self._all)
            rows = self._all[self.pos:self.pos + count]
        else:
            rows = np.array(list(islice(self._it, count)), dtype=np.int64).reshape(-1, self.n)
        self.pos += len(rows)
        return rows


@dataclass(frozen=True)
class QuasiRandomSampler:
    """Random samples that satisfy a problem-supplied spread criterion.

    Parameters
    ----------
    accept : callable, optional
        ``accept(samples (K, n) int) -> (K,) bool``: True for a sample with a
        reasonable spread (e.g. a triangle that is not tiny or near-collinear
        in the image). Refused candidates never become trials; they are
        counted in ``RansacStats.rejected_by_sampler``.
    strata : (N,) int array, optional
        A stratum label per datum (e.g. an image grid cell). Each sample then
        takes its n data from n distinct strata, chosen uniformly.
    max_rounds : int
        Candidate rounds without one accepted sample after which the sampler
        counts as exhausted (no acceptable sample exists, or nearly so).
    """

    accept: Callable[[np.ndarray], np.ndarray] | None = None
    strata: np.ndarray | None = field(default=None, compare=False)
    max_rounds: int = 50

    def bind(self, sample_size: int, num_data: int) -> _Bound:
        return _QuasiState(self, sample_size, num_data)


class _QuasiState(_Bound):
    def __init__(self, spec, n, num_data):
        self.spec, self.n, self.num_data = spec, n, num_data
        self.rejected = 0
        if spec.strata is not None:
            labels = np.asarray(spec.strata)
            if labels.shape != (num_data,):
                raise InputError(f"`strata` must have shape ({num_data},), got {labels.shape}")
            self.order, self.starts, self.counts = _strata_layout(labels)
            if len(self.starts) < n:
                raise InputError(f"`strata` has {len(self.starts)} strata, fewer than the sample size {n}")

    def _candidates(self, count, rng):
        if self.spec.strata is None:
            return distinct_indices(rng, count, self.n, self.num_data)
        # One call for the doubles that distinct_indices (n calls of `count`)
        # and the within-stratum picks (one (count, n) call) would take, in
        # the same order: the generator hands them out consecutively, so the
        # samples are exactly those of the numpy version (_strata_candidates_numpy).
        u = rng.random(2 * self.n * count)
        return _strata_candidates(u, count, self.n, self.order, self.starts, self.counts)

    def draw(self, count, rng):
        if self.spec.accept is None:
            return self._candidates(count, rng)
        kept, have, idle = [], 0, 0
        while have < count and idle < self.spec.max_rounds:
            cand = self._candidates(2 * (count - have), rng)
            ok = np.asarray(self.spec.accept(cand), dtype=bool)
            if ok.shape != (len(cand),):
                raise InputError(f"`accept` must return a ({len(cand)},) bool array, got shape {ok.shape}")
            good = cand[ok][: count - have]
            n_ok = int(np.count_nonzero(ok))
            self.rejected += len(cand) - n_ok
            if not kept and len(good) == count:  # the usual case: one round
                return good
            idle = 0 if n_ok else idle + 1
            kept.append(good)
            have += len(good)
        return np.concatenate(kept) if kept else np.empty((0, self.n), np.int64)


def _strata_layout(labels: np.ndarray):
    """Data sorted by stratum (stable), the start and size of each stratum.

    ``np.unique``'s layout; for small non-negative integer labels (image
    cells) the same arrays from a ``bincount``.
    """
    if labels.dtype.kind in "iu" and len(labels):
        ok, order, starts, counts = _counting_layout(np.ascontiguousarray(labels, dtype=np.int64),
                                                     4 * len(labels) + 64)
        if ok:
            return order, starts, counts
    order = np.argsort(labels, kind="stable")
    _, starts, counts = np.unique(labels[order], return_index=True, return_counts=True)
    return order, starts, counts


@numba.njit(cache=True, nogil=True)
def _counting_layout(labels, limit):  # pragma: no cover - compiled
    """:func:`_strata_layout` by a stable counting sort, for labels in ``[0, limit)``.

    A stable counting sort orders the data as ``argsort(kind="stable")``;
    returns ``ok=False`` (and empty arrays) for a label outside the range.
    """
    N = labels.shape[0]
    empty = np.empty(0, np.int64)
    hi = 0
    for i in range(N):
        if labels[i] < 0 or labels[i] >= limit:
            return False, empty, empty, empty
        hi = max(hi, labels[i])
    per = np.zeros(hi + 1, np.int64)
    for i in range(N):
        per[labels[i]] += 1
    first = np.empty(hi + 1, np.int64)
    n_present, acc = 0, 0
    for b in range(hi + 1):
        first[b] = acc
        acc += per[b]
        if per[b]:
            n_present += 1
    starts = np.empty(n_present, np.int64)
    counts = np.empty(n_present, np.int64)
    k = 0
    for b in range(hi + 1):
        if per[b]:
            starts[k], counts[k] = first[b], per[b]
            k += 1
    order = np.empty(N, np.int64)
    for i in range(N):
        order[first[labels[i]]] = i
        first[labels[i]] += 1
    return True, order, starts, counts


@numba.njit(cache=True, nogil=True)
def _strata_candidates(u, count, n, order, starts, counts):  # pragma: no cover - compiled
    """``count`` samples of n data from n distinct strata, from the doubles ``u``.

    ``u[:n*count]`` are the Floyd draws of the strata (step by step, as
    :func:`distinct_indices`), ``u[n*count:]`` the (count, n) within-stratum
    picks: the same arithmetic as :func:`_strata_candidates_numpy`.
    """
    n_cells = starts.shape[0]
    cells = np.empty((count, n), np.int64)
    out = np.empty((count, n), np.int64)
    for step in range(n):
        j = n_cells - n + step
        for r in range(count):
            pick = np.int64(u[step * count + r] * (j + 1))
            for q in range(step):
                if cells[r, q] == pick:
                    pick = j
                    break
            cells[r, step] = pick
    base = n * count
    for r in range(count):
        for c in range(n):
            cell = cells[r, c]
            within = np.int64(u[base + r * n + c] * counts[cell])
            out[r, c] = order[starts[cell] + within]
    return out


def _strata_candidates_numpy(rng, count, n, order, starts, counts):
    """The numpy reference of the stratified candidates (the random stream of record)."""
    cells = distinct_indices(rng, count, n, len(starts))
    within = (rng.random(cells.shape) * counts[cells]).astype(np.int64)
    return order[starts[cells] + within]


@dataclass(frozen=True)
class ProsacSampler:
    """PROSAC: progressive sampling from the data ranked by quality.

    Parameters
    ----------
    quality : (N,) array
        Higher is better (e.g. a correlation peak). Ties keep input order.
    growth_trials : int
        ``T_N`` of Chum & Matas: trials after which sampling is uniform over
        all data.
    """

    quality: np.ndarray = field(compare=False)
    growth_trials: int = 200_000

    def bind(self, sample_size: int, num_data: int) -> _Bound:
        return _ProsacState(self, sample_size, num_data)


class _ProsacState(_Bound):
    def __init__(self, spec, m, num_data):
        q = np.asarray(spec.quality, dtype=float)
        if q.shape != (num_data,):
            raise InputError(f"`quality` must have shape ({num_data},), got {q.shape}")
        if not np.all(np.isfinite(q)):
            raise InputError("`quality` contains NaN or infinite values")
        self.order = np.argsort(-q, kind="stable")
        self.m, self.N = m, num_data
        # T_n: expected number of samples drawn from the top n in T_N trials.
        self.T_n = spec.growth_trials * math.prod((m - i) / (num_data - i) for i in range(m))
        self.n, self.Tp_n, self.t = m, 1, 0

    def _advance(self):
        """Size of the hypothesis-generation set for the next trial; whether u_n is forced."""
        self.t += 1
        if self.t == self.Tp_n and self.n < self.N:
            T_next = self.T_n * (self.n + 1) / (self.n + 1 - self.m)
            self.Tp_n += math.ceil(T_next - self.T_n)
            self.T_n = T_next
            self.n += 1
        return self.n, self.Tp_n >= self.t and self.n < self.N

    def draw(self, count, rng):
        sizes, forced = np.empty(count, np.int64), np.empty(count, bool)
        for i in range(count):
            sizes[i], forced[i] = self._advance()
        out = np.empty((count, self.m), np.int64)
        # forced rows: m-1 from the top n-1 plus the n-th datum; others: m from the top n
        out[forced, : self.m - 1] = distinct_indices(rng, int(forced.sum()), self.m - 1, sizes[forced] - 1)
        out[forced, self.m - 1] = sizes[forced] - 1
        out[~forced] = distinct_indices(rng, int((~forced).sum()), self.m, sizes[~forced])
        return self.order[out]


_NAMED = {"uniform": UniformSampler, "exhaustive": ExhaustiveSampler}


def make_sampler(spec, sample_size: int, num_data: int, exhaustive_limit: int = 1000) -> _Bound:
    """Bind a sampler spec (a name or a sampler instance) for one run."""
    if isinstance(spec, str):
        if spec == "auto":
            spec = ExhaustiveSampler() if math.comb(num_data, sample_size) <= exhaustive_limit else UniformSampler()
        elif spec in _NAMED:
            spec = _NAMED[spec]()
        else:
            raise InputError(f"`sampler` must be 'auto', 'uniform', 'exhaustive' or a sampler, got {spec!r}")
    if not hasattr(spec, "bind"):
        raise InputError(f"`sampler` must be a name or have a bind() method, got {spec!r}")
    return spec.bind(sample_size, num_data)
