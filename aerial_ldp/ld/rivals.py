"""Rival consensus sets of a weak pose: one member swapped for another point.

With 4-5 members a consensus has 2-4 redundant observations, and one gross
error among the other landmarks can be absorbed in place of a good member:
the set of four good matches and one wrong one fits as well as the five good
ones, at a pose tens to hundreds of metres away, and which of the two the
search ends on depends on the seed. :func:`swap_rivals` looks for such sets
(each member left out in turn, the rest fitted, every landmark inside that
fit's extension ellipse tried in its place, the global chi-square test of
the fit at 99.9 %), and :func:`weigh_rivals` keeps the best-fitting set and
widens its covariance by the others' offsets, weighted by their likelihood
against it (a mixture's second moment about the kept pose).

References
----------
Fischler & Bolles (1981), Sec. IV.A steps (4)-(6) (the consensus, its
extension, and the rule that too small a consensus is no answer); Baarda
(1968), the global test of an adjustment.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation
from scipy.stats import chi2 as chi2_dist

from aerial_ldp.ld.refine import LsqFit, fit_and_extend, fit_collinearity

__all__ = ["Rival", "swap_rivals", "weigh_rivals", "GLOBAL_TEST_LEVEL"]

# A rival set must pass the global test of its own fit: chi-square, 2n - 6 dof, 99.9 %.
GLOBAL_TEST_LEVEL = 0.999


@dataclass
class Rival:
    """A consensus set of the same size as the weak one, and its least-squares fit."""

    mask: np.ndarray  # (N,) bool
    fit: LsqFit
    cov: np.ndarray   # (6, 6) H^-1


def swap_rivals(points_world, pixels, sigma, camera, fit, mask, chi2: float) -> list[Rival]:
    """Sets that differ from ``mask`` by one member and fit as a consensus.

    Parameters
    ----------
    points_world, pixels, sigma : (N, 3), (N, 2), (N,) arrays
    camera : Camera
    fit : LsqFit
        The fit on ``mask``.
    mask : (N,) bool array
        The weak consensus (4-5 members).
    chi2 : float
        Ellipse size of the extension test.

    Returns
    -------
    list of Rival
        Distinct sets, each passing the global test of its fit.
    """
    f, pp = camera.focal_px, camera.principal_point
    members = np.flatnonzero(mask)
    n = len(members)
    limit = float(chi2_dist.ppf(GLOBAL_TEST_LEVEL, 2 * n - 6))
    seen = {mask.tobytes()}
    out: list[Rival] = []
    for i in members:
        rest = mask.copy()
        rest[i] = False
        sub, inside, _ = fit_and_extend(points_world, pixels, sigma, rest, f, pp, fit.R, fit.C,
                                        chi2)
        if not sub.converged:
            continue
        for j in np.flatnonzero(inside & ~mask):
            cand = rest.copy()
            cand[j] = True
            if cand.tobytes() in seen:
                continue
            seen.add(cand.tobytes())
            alt = fit_collinearity(pixels[cand], points_world[cand], sigma[cand], f, pp, sub.R,
                                   sub.C)
            if not alt.converged or alt.cost > limit:
                continue
            try:
                cov = np.linalg.inv(alt.H)
            except np.linalg.LinAlgError:
                continue
            if np.all(np.isfinite(cov)):
                out.append(Rival(cand, alt, cov))
    return out


def weigh_rivals(current: Rival, rivals: list[Rival],
                 extra_cost=None) -> tuple[Rival, np.ndarray, float]:
    """The best-fitting set and the second moment of the others' poses about it.

    Every set has the same size, so the fits' costs compare directly: weight
    ``w_k = exp(-(S_k - S_best) / 2)`` (likelihood ratio), probability
    ``p_k = w_k / sum(w)``; returned ``M = sum_k p_k d_k d_k^T`` over the
    sets other than the best, ``d_k`` their offset ``(C_k - C, theta_k)``
    with ``R_k = Exp(theta_k) R`` (the covariance's parameter order).

    Parameters
    ----------
    current : Rival
        The set the search ended on.
    rivals : list of Rival
    extra_cost : callable ``(R, C) -> float``, optional
        Added to each set's cost (the navigation prior's misfit).

    Returns
    -------
    best : Rival
    M : (6, 6) array
        To be added to ``best``'s (scaled) covariance.
    p_other : float
        Probability that a set other than ``best`` is the right one.
    """
    sets = [current, *rivals]
    costs = np.array([s.fit.cost + (extra_cost(s.fit.R, s.fit.C) if extra_cost else 0.0)
                      for s in sets])
    b = int(np.argmin(costs))
    best = sets[b]
    p = np.exp(-0.5 * (costs - costs[b]))
    p /= p.sum()
    M = np.zeros((6, 6))
    for k, s in enumerate(sets):
        if k != b:
            d = np.concatenate([s.fit.C - best.fit.C,
                                Rotation.from_matrix(s.fit.R @ best.fit.R.T).as_rotvec()])
            M += p[k] * np.outer(d, d)
    return best, M, float(1.0 - p[b])
