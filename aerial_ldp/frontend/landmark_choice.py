"""The global rules that choose the landmarks among every tile's candidates.

Which candidates to score (the strongest of each spread cell, deeper where
they all fail), the per-candidate rules (look-alike, relief, DEM height,
permanence), the spread order and spacing (:func:`choose_landmarks`), and
the account of what became of the candidates (:func:`candidate_counts`).

References
----------
Fischler & Bolles (1981), Sec. IV.A step 1 (a spread sample), Sec. IV.E
(landmarks located by cross correlation).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from scipy.spatial import cKDTree

from aerial_ldp.errors import InputError
from aerial_ldp.frontend.landmark_options import LandmarkOptions, search_radius_of
from aerial_ldp.frontend.terrain import max_relief_of

__all__ = ["accept_candidates", "candidate_counts", "choose_landmarks", "require_sized",
           "rule_failures", "spread_cells", "to_score", "top_per_group", "unscored"]


def spread_cells(cols: np.ndarray, rows: np.ndarray, shape: tuple[int, int], count: int) -> np.ndarray:
    """(N,) the spread cell of each pixel: the ortho cut into about ``count`` cells."""
    g = max(1, int(np.ceil(np.sqrt(count))))
    h, w = shape
    return (np.minimum(rows * g // h, g - 1) * g + np.minimum(cols * g // w, g - 1)).astype(np.int64)


def _spread(xy: np.ndarray, texture: np.ndarray, shape: tuple[int, int], count: int) -> np.ndarray:
    """Order candidates so that the first ``count`` cover the ortho evenly.

    The image is cut into about ``count`` cells; the best candidate of every
    cell comes first, then every cell's second best, and so on (the quasi-random
    spatial spread RANSAC/LD's sampler likes, Sec. IV.A step 1).
    """
    cell = spread_cells(xy[:, 0], xy[:, 1], shape, count)
    order = np.lexsort((-texture, cell))
    sorted_cell = cell[order]
    first = np.r_[0, np.flatnonzero(np.diff(sorted_cell)) + 1]
    rank = np.arange(len(order)) - np.repeat(first, np.diff(np.r_[first, len(order)]))
    return order[np.lexsort((-texture[order], rank))]


def _rank_per_group(group: np.ndarray, strength: np.ndarray, tie: np.ndarray) -> np.ndarray:
    """(N,) each element's rank in its group, strongest 0 (ties: smaller ``tie`` first)."""
    order = np.lexsort((tie, -strength, group))
    g = group[order]
    first = np.r_[0, np.flatnonzero(np.diff(g)) + 1] if len(g) else np.zeros(0, int)
    rank = np.empty(len(order), np.int64)
    rank[order] = np.arange(len(order)) - np.repeat(first, np.diff(np.r_[first, len(order)]))
    return rank


def top_per_group(group: np.ndarray, strength: np.ndarray, tie: np.ndarray, m: int) -> np.ndarray:
    """Indices of the ``m`` strongest of every group (ties: smaller ``tie`` first)."""
    return np.flatnonzero(_rank_per_group(group, strength, tie) < m)


def rule_failures(c: dict[str, np.ndarray], options: LandmarkOptions, gsd: float
                  ) -> dict[str, np.ndarray]:
    """Per per-candidate rule, the boolean mask of the candidates that fail it.

    Keys: ``ambiguous`` (a look-alike within ``search_radius_m``), ``relief``
    (terrain off a plane by more than ``max_relief_m`` over the feature
    patch), ``no DEM height`` (the chip's or the patch's terrain leaves the
    DEM or meets a hole in it) and,
    with ``options.permanent``, ``impermanent``. A candidate may fail several.
    """
    max_relief = max_relief_of(options, gsd)
    out = {"ambiguous": ~(c["uniqueness"] >= 1.0 - options.max_ambiguity),
           # NaN relief (off the DEM) is counted below, not as relief
           "relief": c["relief"] > max_relief,
           "no DEM height": ~(np.isfinite(c["z"]) & np.isfinite(c["zx"]) & np.isfinite(c["zy"])
                              & np.isfinite(c["relief"]))}
    if options.permanent:
        out["impermanent"] = ~c["permanent"].astype(bool)
    return out


def accept_candidates(c: dict[str, np.ndarray], options: LandmarkOptions, gsd: float) -> np.ndarray:
    """Boolean mask of the candidates that pass every per-candidate rule."""
    return _passing(rule_failures(c, options, gsd), len(c["col"]))


def _passing(failures: dict[str, np.ndarray], n: int) -> np.ndarray:
    """(n,) bool: failing none of :func:`rule_failures`' masks."""
    ok = np.ones(n, bool)
    for failed in failures.values():
        ok &= ~failed
    return ok


def require_sized(options: LandmarkOptions) -> None:
    # the steps take sizes in ortho pixels: frame_gsd_m left unapplied would be ignored
    if options.frame_gsd_m is not None:
        raise InputError("options with `frame_gsd_m` must be sized first: "
                         "`options.for_frames(ortho_gsd_m)`")


def _cell_pool(c: dict[str, np.ndarray], shape: tuple[int, int], options: LandmarkOptions,
               gsd: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The candidates above the quality floor and among the ``deeper_per_cell`` strongest
    of their spread cell: ``(index, cell, first, served)``, ``first`` those among the
    ``candidates_per_cell`` strongest, ``served[cell]`` whether one of those passes
    :func:`rule_failures` (only they need their scores here)."""
    index = c["row"] * shape[1] + c["col"]
    live = np.flatnonzero(c["texture"] > options.quality * c["texture"].max())
    cells = spread_cells(c["col"][live], c["row"][live], shape, options.count)
    rank = _rank_per_group(cells, c["texture"][live], index[live])
    pool = rank < options.depth
    live, cells, first = live[pool], cells[pool], rank[pool] < options.candidates_per_cell
    ok = _passing(rule_failures({k: v[live[first]] for k, v in c.items()}, options, gsd),
                  int(first.sum()))
    served = np.zeros(int(cells.max()) + 1 if len(cells) else 1, bool)
    served[cells[first][ok]] = True
    return live, cells, first, served


def to_score(c: dict[str, np.ndarray], scored: np.ndarray, shape: tuple[int, int],
             options: LandmarkOptions, gsd: float) -> np.ndarray:
    """(N,) bool: the candidates whose uniqueness (and permanence) to compute next.

    First (``scored`` all False) the ``candidates_per_cell`` strongest of each
    spread cell among ``c`` (a tile's: a superset of the ortho's); then, over
    the whole ortho's candidates (terrain known), those among the
    ``deeper_per_cell`` strongest of the cells whose first ones all fail
    the rules. :func:`choose_landmarks` needs no others.
    """
    if not scored.any():
        index = c["row"] * shape[1] + c["col"]
        cells = spread_cells(c["col"], c["row"], shape, options.count)
        return _rank_per_group(cells, c["texture"], index) < options.candidates_per_cell
    out = np.zeros(len(scored), bool)
    if len(scored) == 0:
        return out
    live, cells, first, served = _cell_pool(c, shape, options, gsd)
    out[live[~first & ~served[cells]]] = True
    return out & ~scored


def unscored(n: int, options: LandmarkOptions) -> dict[str, np.ndarray]:
    """The score arrays of ``n`` candidates not yet scored (:func:`candidate_scores`' keys)."""
    out = {"uniqueness": np.full(n, np.nan)}
    if options.permanent:
        out["permanent"] = np.zeros(n, bool)
    return out


def choose_landmarks(c: dict[str, np.ndarray], shape: tuple[int, int],
                     options: LandmarkOptions, gsd: float,
                     counts: dict | None = None) -> np.ndarray:
    """The global rules over every tile's candidates: indices of the landmarks, in order.

    1. Quality: texture above ``quality`` x the strongest candidate's.
    2. The ``candidates_per_cell`` strongest of each spread cell (each tile
       kept its own strongest, so their union holds these exactly), or its
       ``deeper_per_cell`` strongest where none of those passes the rules
       (:func:`to_score` says which need their scores).
    3. The per-candidate rules (:func:`accept_candidates`).
    4. Spread order (:func:`_spread`), then ``min_distance_px`` between the
       landmarks taken in that order (greedy), then the first ``count``.
    5. Fewer than ``count``, with ``relief_fill`` > 1: the candidates within
       ``relief_fill`` times the relief limit (passing the other rules), in
       spread order after the planar ones, through the same spacing rule.

    ``counts``: filled with what became of the candidates (:func:`candidate_counts`).
    """
    require_sized(options)
    n = len(c["col"])
    if n == 0:
        if counts is not None:
            counts.update(candidate_counts({}, 0, 0, 0, max_relief_of(options, gsd),
                                           search_radius_of(options, gsd)))
        return np.zeros(0, np.int64)
    live, cells, first, served = _cell_pool(c, shape, options, gsd)
    live = live[first | ~served[cells]]
    tested = {k: v[live] for k, v in c.items()}
    failures = rule_failures(tested, options, gsd)
    strict = _passing(failures, len(live))
    accepted = live[strict]
    ij = np.column_stack([c["col"][accepted], c["row"][accepted]])
    order = accepted[_spread(ij, c["texture"][accepted], shape, options.count)]
    pts = np.column_stack([c["col"][order], c["row"][order]]).astype(float)
    spaced = order[_min_distance_greedy(pts, options.min_distance_px)]
    planar = len(spaced)
    relief_limit = max_relief_of(options, gsd)
    if planar < options.count and options.relief_fill > 1:
        # too few planar patches (a DSM of roofs and trees): the rest from the candidates
        # within relief_fill times the limit, never displacing a planar one (they come
        # first to the spacing rule); each carries its roughness in height_sigma_m
        loose = options.relief_fill * relief_limit
        extra = live[_passing(rule_failures(tested, replace(options, max_relief_m=loose), gsd),
                              len(live)) & ~strict]
        ij2 = np.column_stack([c["col"][extra], c["row"][extra]])
        both = np.r_[spaced, extra[_spread(ij2, c["texture"][extra], shape, options.count)]]
        pts = np.column_stack([c["col"][both], c["row"][both]]).astype(float)
        spaced = both[_min_distance_greedy(pts, options.min_distance_px)]
    if counts is not None:
        counts.update(candidate_counts({k: int(v.sum()) for k, v in failures.items()},
                                       len(live), len(accepted), planar, relief_limit,
                                       search_radius_of(options, gsd)))
        if len(spaced) > planar:
            counts["relief fill"] = {"added": min(len(spaced), options.count) - planar,
                                     "max_relief_m": round(loose, 3)}
    return spaced[: options.count]


def candidate_counts(failed: dict[str, int], tested: int, accepted: int, spaced: int,
                     max_relief_m: float, search_radius_m: float | None = None) -> dict:
    """What became of the candidates, for the database's metadata and the CLI's note.

    ``tested``: candidates the per-candidate rules saw; ``failed``: per rule,
    how many failed it (a candidate may fail several); ``accepted``: passed
    them all; ``too close``: accepted but within ``min_distance_px`` of a
    better-spread one; ``max_relief_m``: the relief rule's limit; ``search_radius_m``: the
    look-alike test's radius.
    """
    out = {"tested": int(tested), "failed": dict(failed), "accepted": int(accepted),
           "too close": int(accepted - spaced), "max_relief_m": round(float(max_relief_m), 3)}
    if search_radius_m is not None:
        out["search_radius_m"] = round(float(search_radius_m), 3)
    return out


def _min_distance_greedy(pts: np.ndarray, d: float) -> np.ndarray:
    """Indices of the points kept by taking them in order, skipping any closer than ``d`` to a kept one.

    Vectorised by rounds: a point whose every earlier conflicting neighbour
    is rejected is kept; the neighbours after it are rejected (the same set
    as the sequential loop).
    """
    n = len(pts)
    if n == 0:
        return np.zeros(0, np.int64)
    pairs = cKDTree(pts).query_pairs(d - 1e-6, output_type="ndarray")
    i, j = np.sort(pairs, axis=1).T if len(pairs) else (np.zeros(0, int), np.zeros(0, int))
    status = np.zeros(n, np.int8)  # 0 undecided, 1 kept, -1 rejected
    while True:
        und = status == 0
        if not und.any():
            break
        blocked = np.zeros(n, bool)
        blocked[j[(status[i] == 0) & und[j]]] = True
        new = und & ~blocked
        status[new] = 1
        status[j[new[i] & (status[j] == 0)]] = -1
    return np.flatnonzero(status == 1)
