"""P3P by the biquadratic of Appendix A (Fischler & Bolles 1981).

Solves the system A* of the perspective tetrahedron (A1-A3)::

    Rab^2 = a^2 + b^2 - 2 a b cos(theta_ab)
    Rac^2 = a^2 + c^2 - 2 a c cos(theta_ac)
    Rbc^2 = b^2 + c^2 - 2 b c cos(theta_bc)

for the legs a = |LA|, b = |LB|, c = |LC|, through the quartic A18 in
x = b / a with the coefficients A19-A23; a from A24, b from A25, y = c / a
from A26 (or, when m' q = m q', the two values of A27, each checked against
A3), c from A28. Every candidate is then polished by Newton's method on
A1-A3 in float64, which removes the quartic's rounding (the printed quartic
alone is less stable; Haralick et al., IJCV 13(3), 1994).

The solver is the compiled kernel :mod:`aerial_ldp.solvers.p3p_kernels`
(one loop over the triples; numba is imported on the first solve).

Then ``x_cam = lambda * f = R X + t`` (``f`` the unit bearings in the camera
frame: x right, y down, z forward) gives the pose ``cam_from_world`` (A.4,
see :mod:`aerial_ldp.solvers.orientation`).

Preconditions: non-collinear control points; bearings of any length (they
are normalised). Degenerate triples give no solution (``Solutions.reason``).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from aerial_ldp.camera import Pose
from aerial_ldp.errors import InputError
from aerial_ldp._validate import as_array, as_bearings
from aerial_ldp.solvers._checks import Solutions
from aerial_ldp.solvers.p3p_core import quartic_from_K
from aerial_ldp.solvers.degeneracy import danger_cylinder_warning, triple_reason
from aerial_ldp.solvers.orientation import pose_from_legs

__all__ = ["p3p_quartic", "p3p_legs", "p3p", "p3p_batch", "P3PBatch"]

_METHODS = ("triad", "kabsch", "paper")
# Off by default: on exact data a near-real pair is no solution, and the
# solution sets stay those of A1-A3 (docs/solvers.md). RANSAC/LD on noisy
# data asks for them (docs/benchmarks.md, "Noisy near-nadir triples").
NEAR_REAL_DEFAULT = False


class P3PBatch(NamedTuple):
    """All solutions of K triples: ``R (M,3,3)``, ``t (M,3)``, ``triple_index (M,)``."""

    R: np.ndarray
    t: np.ndarray
    triple_index: np.ndarray


def p3p_quartic(Rab, Rac, Rbc, cos_ab, cos_ac, cos_bc) -> np.ndarray:
    """Coefficients G4, G3, G2, G1, G0 of the biquadratic A18, exactly as A19-A23.

    Arguments broadcast; the result has shape ``(..., 5)``.

    Examples
    --------
    The paper's example (App. A.2, Fig. 5):

    >>> s = 2 * np.sqrt(3)
    >>> p3p_quartic(s, s, s, 20 / 32, 20 / 32, 20 / 32).round(6).tolist()
    [-0.5625, 3.515625, -5.90625, 3.515625, -0.5625]
    """
    Rab, Rac, Rbc = (np.asarray(v, dtype=float) for v in (Rab, Rac, Rbc))
    K1 = Rbc**2 / Rac**2                                           # A10
    K2 = Rbc**2 / Rab**2
    cos = (np.asarray(v, dtype=float) for v in (cos_ab, cos_ac, cos_bc))
    return np.stack(np.broadcast_arrays(*quartic_from_K(K1, K2, *cos)), axis=-1)


def p3p_legs(Rab, Rac, Rbc, cos_ab, cos_ac, cos_bc) -> np.ndarray:
    """Every positive real solution (a, b, c) of A1-A3, as a ``(k, 3)`` array (k <= 4).

    Examples
    --------
    >>> s = 2 * np.sqrt(3)
    >>> sorted(p3p_legs(s, s, s, 0.625, 0.625, 0.625).round(12).tolist())
    [[1.0, 4.0, 4.0], [4.0, 1.0, 4.0], [4.0, 4.0, 1.0], [4.0, 4.0, 4.0]]
    """
    sides = as_array([Rab, Rac, Rbc], "Rab, Rac, Rbc", (3,))
    cos = as_array([cos_ab, cos_ac, cos_bc], "cos_ab, cos_ac, cos_bc", (3,))
    if np.any(sides <= 0):
        raise _named_error("Rab, Rac, Rbc", "must be positive")
    if np.any(np.abs(cos) > 1):
        raise _named_error("cos_ab, cos_ac, cos_bc", "must lie in [-1, 1]")
    return _numba_kernel().legs(sides**2, cos)


def _named_error(name, text):
    return InputError(f"`{name}` {text}")


def p3p_batch(bearings, points_world, *, near_real: bool = NEAR_REAL_DEFAULT) -> P3PBatch:
    """All real positive-depth P3P solutions of K triples at once.

    Parameters
    ----------
    bearings : (K, 3, 3) array
        ``bearings[k, i]``: direction to point i of triple k in the camera frame
        (x right, y down, z forward); normalised here.
    points_world : (K, 3, 3) array
        ``points_world[k, i]``: point i of triple k, world frame.
    near_real : bool
        Also return the least-squares solutions of A1-A3 started from the
        near-real complex pairs of A18 (docs/solvers.md, "Noisy triples near
        the danger cylinder"): with noisy bearings, the true solution of a
        triple near the danger cylinder is often one of these.

    Returns
    -------
    P3PBatch
        ``R (M, 3, 3)``, ``t (M, 3)`` (``cam_from_world``: x_cam = R X + t) and
        ``triple_index (M,)``, the triple each solution came from; M <= 4 K.
        A degenerate triple (collinear points, the centre in their plane)
        contributes no rows; :func:`aerial_ldp.solvers.degeneracy.triple_reason`
        says why.
    """
    # the kernel validates the arguments itself, cheaply for arrays already
    # in its layout: RANSAC/LD calls with small batches
    kk, R, t = _numba_kernel().solve(bearings, points_world, bool(near_real))
    return P3PBatch(R, t, kk)


_NUMBA = []


def _numba_kernel():
    """The compiled kernel's module, imported on first use (numba takes ~0.4 s to import)."""
    if not _NUMBA:
        from aerial_ldp.solvers import p3p_kernels

        _NUMBA.append(p3p_kernels)
    return _NUMBA[0]


def p3p(bearings, points_world, *, method: str = "triad",
        near_real: bool = NEAR_REAL_DEFAULT) -> Solutions:
    """All real positive-depth poses (at most four) from three correspondences.

    Parameters
    ----------
    bearings : (3, 3) array
        Rows: directions to A, B, C in the camera frame (normalised here).
    points_world : (3, 3) array
        Rows: A, B, C in the world frame.
    method : {"triad", "kabsch", "paper"}
        Legs -> pose: the control-triangle frame (fast, used by ``p3p_batch``),
        absolute orientation, or the paper's A.4 plane construction and image
        plane orientation.
    near_real : bool
        As in :func:`p3p_batch`.

    Returns
    -------
    Solutions
        A list of :class:`~aerial_ldp.camera.Pose`; ``reason`` says why it is
        empty, ``warnings`` flags a centre near the danger cylinder.
    """
    f = as_bearings(bearings, "bearings", (3, 3))
    X = as_array(points_world, "points_world", (3, 3))
    if method not in _METHODS:
        raise _named_error("method", f"must be one of {_METHODS}, got {method!r}")
    reason = triple_reason(f, X)
    if reason:
        return Solutions([], reason=reason)
    if method == "triad":
        _, Rs, ts = _numba_kernel().solve(f[None], X[None], bool(near_real))
        poses = [Pose(R, t) for R, t in zip(Rs, ts)]
    else:
        # the kernel's legs of the same triple (centred, as it solves them)
        Xc = X - (X[0] + X[1] + X[2]) * (1.0 / 3.0)
        R2 = [np.sum((Xc[i] - Xc[j]) ** 2) for i, j in ((0, 1), (0, 2), (1, 2))]
        cos = [f[i] @ f[j] for i, j in ((0, 1), (0, 2), (1, 2))]
        legs = _numba_kernel().legs(R2, cos, bool(near_real))
        poses = [pose_from_legs(X, f, L, method=method) for L in legs]
    warnings = [w for w in (danger_cylinder_warning(X, p.center) for p in poses) if w]
    return Solutions(poses, warnings=sorted(set(warnings)))
