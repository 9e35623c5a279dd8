"""The least-squares pruning heuristic of Sec. IV.C, for the LDP.

As listed in the paper:

* use all of the correspondences to instantiate a model (least-squares
  space resection);
* on the basis of that model, delete the correspondence with the largest
  deviation from its predicted image location;
* instantiate a new model without that correspondence;
* if the new model implies a normalised error for the deleted correspondence
  larger than three standard deviations, it was a gross error: leave it out
  and continue deleting; otherwise it was good: return the model that
  included it.

The "normalised error" of a deleted point is its Mahalanobis distance under
the new model, ``sqrt(r^T S^-1 r)`` with ``S = sigma^2 I + J Cov J^T`` (its
own expected error plus the model's uncertainty propagated to it), so "three
standard deviations" means ``> 3``.

Initialisation: the first least-squares fit starts from the DLT (P6P,
``solvers.dlt``) of all correspondences, or from ``pose0`` when given (a
navigation prior, or the truth in a controlled experiment); every later fit
starts from the previous model.

References
----------
Fischler & Bolles (1981), Sec. IV.C; Sec. I (the heuristic for Fig. 1).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from aerial_ldp._validate import as_correspondences, as_sigma
from aerial_ldp.camera import Camera, Pose
from aerial_ldp.errors import InputError
from aerial_ldp.solvers.resection import ResectionResult, projection_jacobian, resection

__all__ = ["PruneResult", "lsq_prune_pose", "dlt_pose"]


@dataclass
class PruneResult:
    """Outcome of :func:`lsq_prune_pose`.

    Attributes
    ----------
    ok : bool
    pose : Pose or None
        The returned model.
    kept : (N,) bool array
        The correspondences that model was fitted on.
    deleted : list of int
        Correspondences judged gross and left out, in deletion order.
    steps : list of (int, float)
        Every deletion tried: index, normalised error under the model fitted
        without it (the last one is the point put back, unless the heuristic
        ran out of correspondences).
    fit : ResectionResult or None
        The least-squares fit of the returned model.
    reason : str
    """

    ok: bool
    pose: Pose | None
    kept: np.ndarray
    deleted: list = field(default_factory=list)
    steps: list = field(default_factory=list)
    fit: ResectionResult | None = None
    reason: str = ""

    def __bool__(self) -> bool:
        return self.ok


def dlt_pose(pixels, points_world, camera: Camera) -> Pose | None:
    """Pose from the 3x4 DLT (P6P) of N >= 6 correspondences, with known intrinsics.

    Uses ``solvers.dlt`` when the solvers package provides it; otherwise the
    normalised DLT here (Hartley normalisation, SVD null vector, ``K^-1 P``
    projected onto a rotation). None for a degenerate configuration.
    """
    try:
        from aerial_ldp import solvers

        if hasattr(solvers, "dlt"):
            out = solvers.dlt(pixels, points_world, camera)
            if isinstance(out, Pose):
                return out
            pose = getattr(out, "pose", None)
            if isinstance(pose, Pose):
                return pose
            return None
    except (ValueError, np.linalg.LinAlgError):
        return None
    uv = np.asarray(pixels, float)
    X = np.asarray(points_world, float)
    xn = (uv - camera.principal_point) / camera.focal_px
    mx, sx = xn.mean(0), np.sqrt(2) / max(np.linalg.norm(xn - xn.mean(0), axis=1).mean(), 1e-12)
    mX, sX = X.mean(0), np.sqrt(3) / max(np.linalg.norm(X - X.mean(0), axis=1).mean(), 1e-12)
    x = (xn - mx) * sx
    Xs = np.column_stack([(X - mX) * sX, np.ones(len(X))])
    A = np.zeros((2 * len(X), 12))
    A[0::2, 0:4] = Xs
    A[0::2, 8:12] = -x[:, :1] * Xs
    A[1::2, 4:8] = Xs
    A[1::2, 8:12] = -x[:, 1:] * Xs
    P = np.linalg.svd(A)[2][-1].reshape(3, 4)
    T = np.array([[sx, 0, -sx * mx[0]], [0, sx, -sx * mx[1]], [0, 0, 1]])
    U = np.eye(4)
    U[:3, :3] *= sX
    U[:3, 3] = -sX * mX
    P = np.linalg.inv(T) @ P @ U
    M = P[:, :3]
    if abs(np.linalg.det(M)) < 1e-300:
        return None
    if np.linalg.det(M) < 0:
        P, M = -P, -M
    Uu, s, Vt = np.linalg.svd(M)
    R = Uu @ Vt
    t = P[:, 3] / s.mean()
    return Pose(R, t)


def _normalised_error(fit: ResectionResult, camera, X1, uv1, sigma1) -> float:
    pose = fit.pose
    uv, z, J = projection_jacobian(pose.R, pose.t, X1[None], camera.focal_px, camera.principal_point)
    if z[0] <= 0:
        return float("inf")
    r = uv1 - uv[0]
    S = sigma1**2 * np.eye(2) + J[0] @ fit.covariance @ J[0].T
    return float(np.sqrt(r @ np.linalg.solve(S, r)))


def lsq_prune_pose(
    points_world,
    pixels,
    camera: Camera,
    *,
    sigma: float = 1.0,
    threshold: float = 3.0,
    pose0: Pose | None = None,
    min_points: int = 6,
) -> PruneResult:
    """The Sec. IV.C least-squares pruning heuristic for the camera pose.

    Parameters
    ----------
    points_world : (N, 3) array
    pixels : (N, 2) array
    camera : Camera
    sigma : float or (N,) array
        Expected image error, pixels (the paper's one pixel).
    threshold : float
        "larger than three standard deviations".
    pose0 : Pose, optional
        Start of the first least-squares fit; default the DLT of all points.
    min_points : int
        Stop deleting when this few correspondences are left (6: P6P).

    Returns
    -------
    PruneResult

    References
    ----------
    Fischler & Bolles (1981), Sec. IV.C.
    """
    if not isinstance(camera, Camera):
        raise InputError(f"`camera` must be an aerial_ldp.Camera, got {type(camera).__name__}")
    X, uv = as_correspondences(points_world, pixels)
    s = as_sigma(sigma, len(X))
    N = len(X)
    kept = np.ones(N, bool)
    if N < min_points:
        return PruneResult(False, None, kept, reason=f"{N} correspondences, fewer than {min_points}")
    start = pose0 if pose0 is not None else dlt_pose(uv, X, camera)
    if start is None:
        return PruneResult(False, None, kept, reason="DLT failed (degenerate configuration)")
    fit = resection(uv, X, camera, start, sigma=s, covariance_scale="apriori")
    deleted: list[int] = []
    steps: list[tuple[int, float]] = []
    while kept.sum() > min_points:
        idx = np.flatnonzero(kept)
        dev = np.linalg.norm(fit.residuals, axis=1) / s[idx]
        worst = int(idx[np.argmax(dev)])
        trial = kept.copy()
        trial[worst] = False
        new_fit = resection(uv[trial], X[trial], camera, fit.pose, sigma=s[trial],
                            covariance_scale="apriori")
        err = _normalised_error(new_fit, camera, X[worst], uv[worst], s[worst])
        steps.append((worst, err))
        if err > threshold:
            deleted.append(worst)
            kept, fit = trial, new_fit
            continue
        # A good correspondence: return the model that included it.
        return PruneResult(True, fit.pose, kept, deleted, steps, fit)
    return PruneResult(True, fit.pose, kept, deleted, steps, fit,
                       reason=f"stopped at {min_points} correspondences")
