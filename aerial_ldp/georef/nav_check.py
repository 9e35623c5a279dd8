"""How far a frame's pose lies from its navigation prior, and whether they agree.

A pose of six or more consensus members is kept whatever the prior says
(docs/ld.md, "Honest poses"): a navigation record can be wrong (a height
above sea level read as ellipsoidal, a camera clock offset, a mislabelled
frame) and the image then knows better. But a pose that lies outside the
prior's region is one of two faults, in the navigation or in the pose, and a
user must hear of it: the frame result carries the offset always
(``stats["nav_offset"]``) and a warning when the two disagree.

References
----------
Fischler & Bolles (1981), Sec. IV.A: RANSAC/LD's answer is a pose with its
uncertainty; comparing it with an independent one is the check this module
makes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from aerial_ldp.camera import Pose, heading_pitch_roll
from aerial_ldp.frontend.predict import NavPrior

__all__ = ["NavOffset", "nav_offset"]


@dataclass(frozen=True)
class NavOffset:
    """The pose minus the navigation prior, in the frame's local ENU.

    Attributes
    ----------
    center_m : (3,) array
        Centre offset east, north, up (m).
    hpr_deg : (3,) array
        Heading, pitch, roll offsets (deg, wrapped to +-180).
    d2 : float
        Squared Mahalanobis distance of ``center_m`` under the covariance of
        the difference (3 dof; :func:`nav_offset`).
    limit : float
        The chi-square quantile it is held to (99.9 %, 3 dof: the gate under
        which RANSAC/LD takes the prior as an observation).
    """

    center_m: np.ndarray
    hpr_deg: np.ndarray
    d2: float
    limit: float

    @property
    def agrees(self) -> bool:
        """The pose lies inside the prior's region (NaN: no sigma to judge by)."""
        return not self.d2 > self.limit

    def as_dict(self) -> dict:
        return {"center_m": [round(float(v), 3) for v in self.center_m],
                "distance_m": round(float(np.linalg.norm(self.center_m)), 3),
                "hpr_deg": [round(float(v), 4) for v in self.hpr_deg],
                "d2": round(self.d2, 2) if np.isfinite(self.d2) else None,
                "limit": round(self.limit, 2), "agrees": self.agrees}

    def warning(self) -> str:
        """One line for the frame's warnings ("" when the two agree)."""
        if self.agrees:
            return ""
        e, n, u = (round(float(v), 1) + 0.0 for v in self.center_m)  # no "-0.0"
        return (f"the pose lies {np.linalg.norm(self.center_m):.1f} m (east {e:+.1f}, north "
                f"{n:+.1f}, up {u:+.1f}) from the navigation prior, outside its 99.9 % region "
                f"(d^2 = {self.d2:.1f} > {self.limit:.1f}): either the navigation (its sigmas, "
                "the reference of its heights, a time offset) or this pose is wrong")


def nav_offset(prior: NavPrior, pose: Pose, covariance: np.ndarray | None, *,
               prior_used: bool = False) -> NavOffset:
    """Compare a pose with the frame's navigation prior.

    An independent pose differs from the prior by the sum of their
    covariances. A pose the prior took part in (``prior_used``: RANSAC/LD
    took it as an observation) is correlated with it, and their difference
    has the prior's covariance less the pose's; the prior's alone is used
    there, a bound that cannot go singular (a variance factor on the pose's
    covariance breaks the exact identity). Adding the pose's covariance too
    would let a pose pulled metres from its prior pass unseen.

    Parameters
    ----------
    prior : NavPrior
        The frame's prior (local ENU).
    pose : Pose
        ``cam_from_world`` in the same frame.
    covariance : (6, 6) array or None
        The pose's covariance, centre first (:attr:`aerial_ldp.ld.LDResult.covariance`);
        None: the prior's alone.
    prior_used : bool
        The prior was an observation of the pose's adjustment
        (:attr:`aerial_ldp.ld.LDResult.prior_used`): the prior's covariance alone.

    Returns
    -------
    NavOffset
    """
    # RANSAC/LD's own gate (imported here: aerial_ldp.ld compiles its kernels on import)
    from aerial_ldp.ld.final import PRIOR_GATE_CHI2

    d = pose.center - prior.center_enu
    cov = np.diag(np.asarray(prior.sigma_center_m, dtype=float) ** 2)
    if prior.covariance is not None:
        cov = np.asarray(prior.covariance, dtype=float)[:3, :3]
    if covariance is not None and not prior_used:
        cov = cov + np.asarray(covariance, dtype=float)[:3, :3]
    try:
        d2 = float(d @ np.linalg.solve(cov, d))
    except np.linalg.LinAlgError:  # a prior with zero sigmas: nothing to judge by
        d2 = float("nan")
    dh = np.degrees(heading_pitch_roll(pose) - prior.hpr)
    dh = (dh + 180.0) % 360.0 - 180.0
    return NavOffset(d, dh, d2, PRIOR_GATE_CHI2)
