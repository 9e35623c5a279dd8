"""Peer adapters: pycolmap, PoseLib and OpenCV behind one signature.

>>> from aerial_ldp.compare import estimate_pose
>>> res = estimate_pose("pycolmap", points_world, pixels, camera,
...                     threshold_px=4.0, seed=0)              # doctest: +SKIP
>>> res.ok, res.pose.center, res.inliers.sum(), res.time_s     # doctest: +SKIP

Every adapter takes the correspondences in this package's conventions
(world metres; pixels with the top-left pixel centre at (0.5, 0.5)), converts
them to the peer's own (OpenCV: -0.5 px; COLMAP and PoseLib: unchanged), runs
the peer with the same pixel threshold, confidence, iteration cap and seed,
and returns a :class:`PeerResult` whose covariance, when the peer reports one,
is converted to (X, Y, Z, theta_x, theta_y, theta_z) (centre in metres, then
the left rotation vector of ``cam_from_world``, as aerial_ldp.solvers.resection).
See docs/compare.md.

``oracle`` (maximum likelihood on the true inliers, from the truth) is the
benchmark's yardstick; it needs the planted truth, so it has its own signature.
"""

from __future__ import annotations

from typing import Callable

from aerial_ldp.camera import Camera
from aerial_ldp.compare._result import (
    PeerResult,
    check_correspondences,
    covariance_from_rotation_translation,
    rotation_error_vector,
)
from aerial_ldp.compare.oracle import oracle
from aerial_ldp.errors import InputError

__all__ = [
    "PEERS",
    "PeerResult",
    "estimate_pose",
    "oracle",
    "rotation_error_vector",
    "covariance_from_rotation_translation",
    "DEFAULT_THRESHOLD_PX",
]

# 4 px: the 99.97 % radius of 2-D Gaussian noise of 1 px, and pycolmap's default.
DEFAULT_THRESHOLD_PX = 4.0


def _pycolmap(*a, **k):
    from aerial_ldp.compare import pycolmap_adapter
    return pycolmap_adapter.estimate(*a, **k)


def _poselib(*a, **k):
    from aerial_ldp.compare import poselib_adapter
    return poselib_adapter.estimate(*a, **k)


def _opencv_ap3p(*a, **k):
    from aerial_ldp.compare import opencv_adapter
    return opencv_adapter.estimate_ap3p(*a, **k)


def _opencv_magsac(*a, **k):
    from aerial_ldp.compare import opencv_adapter
    return opencv_adapter.estimate_magsac(*a, **k)


def _aerial_ldp(*a, **k):
    from aerial_ldp.compare import aerial_ldp_adapter
    return aerial_ldp_adapter.estimate(*a, **k)


PEERS: dict[str, Callable[..., PeerResult]] = {
    "aerial_ldp": _aerial_ldp,
    "pycolmap": _pycolmap,
    "poselib": _poselib,
    "opencv_ap3p": _opencv_ap3p,
    "opencv_magsac": _opencv_magsac,
}


def estimate_pose(name: str, points_world, pixels, camera: Camera, *,
                  threshold_px: float = DEFAULT_THRESHOLD_PX, confidence: float = 0.99,
                  max_iterations: int = 10000, seed: int = 0, **kwargs) -> PeerResult:
    """Robust pose of one frame by the named solver.

    Parameters
    ----------
    name : str
        A key of :data:`PEERS`: 'aerial_ldp', 'pycolmap', 'poselib',
        'opencv_ap3p', 'opencv_magsac'.
    points_world : (N, 3) array
        Landmarks, world metres.
    pixels : (N, 2) array
        Their image positions, this package's pixel convention.
    camera : Camera
    threshold_px : float
        Inlier threshold on the reprojection error, pixels (the same for every
        peer; RANSAC/LD uses its error ellipses instead).
    confidence : float
        Probability of drawing at least one all-inlier sample (RANSAC/LD's G,
        which also sizes its ellipses; 0.99 is its default).
    max_iterations : int
        Cap on RANSAC iterations.
    seed : int
        Seed for the peers that take one.
    **kwargs
        Passed to the 'aerial_ldp' adapter (``locate`` keywords) only.

    Returns
    -------
    PeerResult
        Falsy when the solver found no pose.

    References
    ----------
    Fischler & Bolles (1981), Sec. IV.A (the LDP all of them solve).
    """
    if name not in PEERS:
        raise InputError(f"`name` must be one of {sorted(PEERS)}, got {name!r}")
    if not threshold_px > 0:
        raise InputError(f"`threshold_px` must be positive, got {threshold_px!r}")
    if not 0.0 < confidence < 1.0:
        raise InputError(f"`confidence` must be in (0, 1), got {confidence!r}")
    if int(max_iterations) != max_iterations or max_iterations < 1:
        raise InputError(f"`max_iterations` must be a positive integer, got {max_iterations!r}")
    X, uv = check_correspondences(points_world, pixels, camera)
    if len(X) < 4 and name != "aerial_ldp":
        return PeerResult.failure(name, len(X), "fewer than 4 correspondences")
    if kwargs and name != "aerial_ldp":
        raise InputError(f"extra keywords {sorted(kwargs)} are only for 'aerial_ldp'")
    return PEERS[name](X, uv, camera, threshold_px=float(threshold_px),
                       confidence=float(confidence), max_iterations=int(max_iterations),
                       seed=int(seed), **kwargs)
