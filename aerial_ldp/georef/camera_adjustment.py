"""A pass's pose adjusted with the camera's interior orientation.

A camera that is not a calibration of the flight (an EXIF focal length, a
manufacturer's factory calibration) is adjusted with each pass's pose: the
consensus RANSAC/LD found is refitted by the self-calibrating resection, its
members tested again under the adjusted camera with the correlator's own
errors (:func:`own_sigma`), and what the adjustment leaves of the camera's
uncertainty (:func:`remaining_sigma`) is what the next pass solves with.

References
----------
Fischler & Bolles (1981), Sec. IV.A step (5) (the final least-squares fit),
here with the camera's interior orientation as weighted observations.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from aerial_ldp.camera import Camera, IntrinsicsPrior
from aerial_ldp.errors import InputError
from aerial_ldp.frontend.control import largest_sigma
from aerial_ldp.frontend.match import Matches
from aerial_ldp.ld import LDResult, PosePrior
from aerial_ldp.solvers.resection import pose_std
from aerial_ldp.solvers.self_calibration import resection_with_intrinsics

__all__ = ["adjust_with_camera", "own_sigma", "remaining_sigma"]

# chi-square, 2 dof, 99.99 %: a match further from the adjusted camera and pose, in its own
# expected error (widened by the set's robust scale), leaves the consensus
_CHI2_2 = 18.420680743952367


def adjust_with_camera(ld: LDResult, matches: Matches, camera: Camera, sigma: IntrinsicsPrior,
                       pose_prior: PosePrior | None, rounds: int = 4):
    """RANSAC/LD's pose adjusted with the camera's interior orientation.

    The consensus RANSAC/LD found with the camera's uncertainty in every match's
    expected error (``georef.passes._solve``) is tested again under the adjusted camera with the
    matches' own errors, and the adjustment redone on what passes, until it holds: a
    gross match that the wide tolerance of a frame's corner let in leaves it. Returns
    ``(ld, camera, fit)``; ``ld`` unchanged and ``fit`` None when fewer than six members
    would remain or the adjustment is degenerate. An adjusted lens may fold back in a
    corner none of the matches reached (a k1 and k2 of a few matches): pixels past the
    fold have no ray, and the next passes leave the matches there out.
    """
    from aerial_ldp.ld.final import WEAK_BELOW, robust_scale
    from aerial_ldp.ld.profile import prior_rows

    rows = (None if not ld.prior_used or pose_prior is None
            else (lambda R, C: prior_rows(R, C, pose_prior)[0]))
    X, uv, own = matches.points_world, matches.pixels, matches.sigma_px
    test = own_sigma(matches)  # the correlator's own error, as RANSAC/LD's final test (georef.passes._solve)
    c, pose = ld.consensus.copy(), ld.pose
    for last in range(rounds + 1):
        try:
            sc = resection_with_intrinsics(X[c], uv[c], own[c], camera, pose, sigma,
                                           pose_rows=rows)
        except (InputError, np.linalg.LinAlgError):  # too few members left, or degenerate
            return ld, camera, None
        if last == rounds:  # the rounds ran out: the fit on the last set
            break
        res = uv - sc.camera.project(X, sc.pose)
        # the robust scale says whether the claims the weights use hold (as in RANSAC/LD's
        # final test, ld/final.py); the test widens the correlator's own error by it
        k = robust_scale(res[c, 0], res[c, 1], own[c])
        q = np.nan_to_num(np.sum(res * res, axis=1) / (test * k) ** 2, nan=np.inf)
        keep = q <= _CHI2_2
        if np.array_equal(keep, c):
            break
        if keep.sum() < WEAK_BELOW:
            return ld, camera, None
        c, pose = keep, sc.pose
    # LDResult's residuals are in the ideal pinhole RANSAC/LD solves in (georef.passes._solve)
    residuals = (sc.camera.undistort_pixels(uv) - sc.camera.pinhole.project(X, sc.pose))
    # the adjustment's own figures: its sigma0 and covariance (resection_with_intrinsics
    # refits with the matches' sigmas widened by sigma0 above 1), and the set it settled on
    ld = replace(ld, pose=sc.pose, center=sc.pose.center, covariance=sc.covariance,
                 std=pose_std(sc.pose, sc.covariance), residuals=residuals, consensus=c,
                 sigma0=sc.sigma0, variance_factor=sc.sigma0 ** 2,
                 covariance_source="self_calibration",
                 consensus_history=[*ld.consensus_history, int(c.sum())])
    return ld, sc.camera, {**sc.as_dict(), "given_sigma": sigma.as_dict()}


def own_sigma(matches: Matches) -> np.ndarray:
    """(M,) the correlator's own expected error of each match: ``sigma_px`` without the
    landmark's ground uncertainty (``control_cov_px``, whose largest variance it holds)."""
    if matches.control_cov_px is None:
        return matches.sigma_px
    ctrl = largest_sigma(matches.control_cov_px)
    return np.sqrt(np.maximum(matches.sigma_px ** 2 - ctrl ** 2, 0.0))


def remaining_sigma(fit: dict) -> IntrinsicsPrior:
    """What an adjustment left of the camera's uncertainty: its corrections' sigmas."""
    s = fit["std"]
    return IntrinsicsPrior(focal_rel=float(s["focal_rel"]),
                           principal_point_px=float(max(s["principal_point_px"])),
                           k1=float(s["k1"]), k2=float(s["k2"]),
                           tangential=float(max(s["tangential"])))
