"""aerial_ldp's own RANSAC/LD (``aerial_ldp.locate``) behind the peers' signature.

``threshold_px`` is not passed: RANSAC/LD's consensus test is the paper's
per-point error ellipse (Sec. IV.A step 4) sized from ``sigma`` (the expected
pixel error, 1 px by default) and the confidence G. ``confidence`` is passed
as G (it sets both the trial count and the ellipse size) and
``max_iterations`` as the cap on triples (``max_trials``). ``ok=False`` comes back as
a PeerResult without a pose: the benchmark counts it as "no pose", never as
a wrong one; a weak pose (4-5 consensus members, ``LDResult.weak``) is a pose,
with ``extra["weak"]`` set.

References
----------
Fischler & Bolles (1981), Sec. IV.A.
"""

from __future__ import annotations

import time

import numpy as np

from aerial_ldp.camera import Camera
from aerial_ldp.compare._result import PeerResult

__all__ = ["estimate"]

NAME = "aerial_ldp"


def estimate(points_world, pixels, camera: Camera, *, threshold_px: float,
             confidence: float, max_iterations: int, seed: int,
             **locate_kwargs) -> PeerResult:
    from aerial_ldp.ld import locate

    n = len(points_world)
    t0 = time.perf_counter()
    locate_kwargs.setdefault("max_trials", int(max_iterations))
    res = locate(points_world, pixels, camera, confidence=float(confidence), rng=int(seed),
                 **locate_kwargs)
    dt = time.perf_counter() - t0
    consensus = getattr(res, "consensus", None)
    mask = np.zeros(n, dtype=bool) if consensus is None else np.asarray(consensus, dtype=bool)
    if not res.ok or res.pose is None:
        return PeerResult(NAME, None, mask, None, dt, False,
                          getattr(res, "reason", "") or "locate returned ok=False")
    cov = getattr(res, "covariance", None)
    cov = None if cov is None else np.asarray(cov, dtype=float)
    extra = {k: getattr(res, k) for k in ("triples_considered", "positions_considered", "weak",
                                          "variance_factor", "covariance_source")
             if hasattr(res, k)}
    return PeerResult(NAME, res.pose, mask, cov, dt, True, "", extra)
