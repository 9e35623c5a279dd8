"""Space resection with the camera's interior orientation as weighted observations.

A camera that is not a calibration of the flight (a frame's EXIF focal
length, a manufacturer's factory calibration) is off by a fraction of a
percent in focal length and a few pixels in principal point; held exact, its
error goes into the pose, whose covariance then claims an accuracy it does
not have (on the real DJI frames of the benchmarks the factory calibration
left the centres 0.4-0.5 m off at 0.04-0.18 m standard deviations). Here the
focal length, principal point and lens coefficients k1, k2, p1, p2 are parameters of
the adjustment next to the pose, each tied to the given camera by a
pseudo-observation with its standard deviation (:class:`aerial_ldp.camera.IntrinsicsPrior`):
what the points determine they correct, and the pose's covariance, the
marginal of the joint one, carries what they leave open. A zero sigma holds
that parameter fixed.

References
----------
Fischler & Bolles (1981), Sec. IV.A step (5) (least squares on the consensus
set); the self-calibrating resection is the photogrammetric practice of
interior orientation as observed unknowns.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from aerial_ldp.camera import Camera, IntrinsicsPrior, Pose
from aerial_ldp.camera.uncertainty import perturbed
from aerial_ldp.errors import InputError

__all__ = ["SelfCalibration", "resection_with_intrinsics"]

@dataclass(frozen=True)
class SelfCalibration:
    """The joint adjustment of pose and interior orientation.

    Attributes
    ----------
    pose : Pose
        ``cam_from_world``.
    camera : Camera
        The adjusted camera (its model gains the lens terms that were estimated
        on one without them: :meth:`aerial_ldp.camera.IntrinsicsPrior.lens_model`).
    covariance : (6, 6) array
        Of the pose, centre X, Y, Z then the rotation vector of a left
        perturbation (the order of :mod:`aerial_ldp.solvers.resection`),
        marginal over the interior orientation; when the image observations'
        own variance factor ``sigma0^2`` is above 1, from the adjustment with
        their sigmas widened by ``sigma0`` (the priors' as given).
    correction : dict
        ``focal_rel``, ``principal_point_px`` (2,), ``k1``, ``k2``, ``tangential``
        (2,: p1, p2): the adjusted
        camera minus the given one ...
    correction_std : dict
        ... and their standard deviations.
    sigma0 : float
        Root of the variance factor of the image observations: their
        weighted residuals' sum of squares over their share of the
        redundancy (the prior's rows excluded), at the adjustment with the
        sigmas as given.
    """

    pose: Pose
    camera: Camera
    covariance: np.ndarray
    correction: dict
    correction_std: dict
    sigma0: float

    def as_dict(self) -> dict:
        r = lambda v, n: np.round(np.asarray(v, dtype=float), n).tolist()  # noqa: E731
        return {"correction": {k: r(v, 6) for k, v in self.correction.items()},
                "std": {k: r(v, 6) for k, v in self.correction_std.items()},
                "sigma0": round(float(self.sigma0), 4), "camera": self.camera.as_dict()}


def _image_variance_factor(image_rows: np.ndarray, J: np.ndarray, n_img: int) -> float:
    """The image observations' own variance factor: their weighted residuals' sum of
    squares over their share of the redundancy, ``sum(1 - h_ii)`` over the image rows of
    the hat matrix ``J (J^T J)^+ J^T`` (the prior's rows carry the rest, and say nothing
    of how precise the matches are). NaN with less than one redundant image
    observation: their residuals then say nothing of their precision."""
    U, sv, _ = np.linalg.svd(J, full_matrices=False)
    U = U[:, sv > sv[0] * 1e-8]  # the hat matrix is U U^T over J's range (pinv's cut)
    redundancy = float(n_img - np.sum(U[:n_img] ** 2))
    if not redundancy >= 1.0:
        return float("nan")
    return float(np.sum(image_rows ** 2) / redundancy)


def _named(q: np.ndarray) -> dict:
    return {"focal_rel": q[0], "principal_point_px": q[1:3], "k1": q[3], "k2": q[4],
            "tangential": q[5:7]}


def resection_with_intrinsics(points_world, pixels, sigma, camera: Camera, pose: Pose,
                              prior: IntrinsicsPrior, *, pose_rows=None) -> SelfCalibration:
    """Refine a pose and the camera's interior orientation on a consensus set.

    Parameters
    ----------
    points_world : (n, 3) array
        Ground points of the consensus (world metres).
    pixels : (n, 2) array
        Their measured pixels in the raw (distorted) frame.
    sigma : (n,) array
        Their expected errors, pixels.
    camera : Camera
        The given camera.
    pose : Pose
        A pose to start from (the consensus's own fit).
    prior : IntrinsicsPrior
        Standard deviations of the camera's focal length, principal point, k1,
        k2 and p1, p2; a zero one holds that parameter at the given camera's value.
    pose_rows : callable or None
        ``pose_rows(R, C) -> (k,)`` weighted residuals of further observations
        of the pose (a navigation prior that the pose's fit used).

    Returns
    -------
    SelfCalibration

    Raises
    ------
    InputError
        Fewer than four points, or mismatched shapes.
    """
    X = np.asarray(points_world, dtype=float)
    uv = np.asarray(pixels, dtype=float)
    s = np.asarray(sigma, dtype=float)
    if X.ndim != 2 or X.shape[1] != 3 or uv.shape != (len(X), 2) or s.shape != (len(X),):
        raise InputError("`points_world` (n, 3), `pixels` (n, 2) and `sigma` (n,) must match")
    camera = prior.lens_model(camera)
    sig_q = prior.sigmas
    free = sig_q > 0
    # the interior parameters have their own observations (the prior): the points need
    # only determine the pose, with one observation to spare
    if 2 * len(X) <= 6:
        raise InputError(f"{len(X)} points cannot determine the pose (4 at least)")
    R0, C0 = pose.R, pose.center

    def unpack(p):
        q = np.zeros(7)
        q[free] = p[6:]
        R = Rotation.from_rotvec(p[3:6]).as_matrix() @ R0
        return p[:3] + C0, R, q

    def residuals(p, scale=1.0):
        C, R, q = unpack(p)
        cam = perturbed(camera, q)
        proj = cam.project(X, Pose.from_trusted(R, -R @ C))
        r = ((proj - uv) / (s[:, None] * scale)).ravel()
        rows = [np.nan_to_num(r, nan=1e6), q[free] / sig_q[free]]
        if pose_rows is not None:
            rows.append(np.asarray(pose_rows(R, C), dtype=float))
        return np.concatenate(rows)

    fit = least_squares(residuals, np.zeros(6 + int(free.sum())), x_scale="jac", method="lm")
    # again from the solution: the Jacobian is then taken at a zero rotation offset, so
    # p[3:6] is the left perturbation of the solution's own R (the covariance's convention),
    # not the offset from the start's
    C0, R0, _ = unpack(fit.x)
    fit = least_squares(residuals, np.r_[np.zeros(6), fit.x[6:]], x_scale="jac", method="lm")
    n_img = 2 * len(X)
    s0sq = _image_variance_factor(fit.fun[:n_img], fit.jac, n_img)
    if s0sq > 1.0:
        # matches less precise than they claim: their sigmas widen and the camera's and
        # the pose's priors, as stated, weigh more (the priors' sigmas are never scaled)
        C0, R0, _ = unpack(fit.x)
        fit = least_squares(residuals, np.r_[np.zeros(6), fit.x[6:]], x_scale="jac",
                            method="lm", kwargs={"scale": np.sqrt(s0sq)})
    C, R, q = unpack(fit.x)
    cov_all = np.linalg.pinv(fit.jac.T @ fit.jac)
    # centre first, then the left-perturbation rotation vector, as in resection
    cov = cov_all[:6, :6]
    q_std = np.zeros(7)
    q_std[free] = np.sqrt(np.maximum(np.diag(cov_all)[6:], 0.0))
    cam = perturbed(camera, q)
    return SelfCalibration(
        pose=Pose.from_center(R, C), camera=cam, covariance=0.5 * (cov + cov.T),
        correction=_named(q), correction_std=_named(q_std),
        sigma0=float(np.sqrt(s0sq)))

