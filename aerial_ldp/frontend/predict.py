"""Where each landmark should appear, and how far to search for it.

The navigation prior (GPS/INS: a position good to tens of metres, an
attitude good to a few degrees) gives a predicted pose; projecting the
landmarks through it predicts their pixels, and propagating the prior's
standard deviations through the projection (a numerical Jacobian over the
six pose parameters, all landmarks at once) gives each prediction's 2 x 2
covariance, hence a search window.

References
----------
Fischler & Bolles (1981), Sec. IV.E (the correlator's search) and Sec. IV.A
step (4) (error ellipses propagated from a pose uncertainty to the image).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from aerial_ldp.camera import (Camera, IntrinsicsPrior, Pose, heading_pitch_roll,
                               rotation_from_heading_pitch_roll)
from aerial_ldp.errors import InputError

__all__ = ["NavPrior", "Prediction", "predict", "landmarks_in_view"]


def _vec3(value, name: str) -> np.ndarray:
    arr = np.broadcast_to(np.asarray(value, dtype=float), (3,)).copy()
    if not np.all(np.isfinite(arr)):
        raise InputError(f"`{name}` contains NaN or infinite values")
    return arr


@dataclass(frozen=True)
class NavPrior:
    """Navigation prior of one frame, in the local ENU solving frame.

    Parameters
    ----------
    center_enu : (3,) array
        Prior centre of perspective (m, local ENU).
    hpr : (3,) array
        Prior heading, pitch, roll (rad), conventions of :mod:`aerial_ldp.camera`.
    sigma_center_m : float or (3,) array
        Standard deviation of each centre coordinate (m).
    sigma_hpr_rad : float or (3,) array
        Standard deviation of heading, pitch, roll (rad).
    covariance : (6, 6) array or None
        Full covariance of (E, N, U, heading, pitch, roll) (m, rad), e.g. of a
        pose RANSAC/LD determined (:meth:`from_pose`); its diagonal must be
        the squared sigmas. None: the six are independent (a navigation
        record). A pose fitted to image points has strongly correlated centre
        and attitude errors whose effects on the image cancel: propagating
        the sigmas alone would predict windows many times too wide.
    camera_sigma : IntrinsicsPrior or None
        How well the camera's lens is known: its pixel uncertainty
        (:meth:`IntrinsicsPrior.pixel_sigma`, nothing at the centre, tens of
        pixels in the corners of a lens known only by its EXIF focal length)
        widens each prediction's window, added to what the pose's sigmas
        give. None: the lens is exact.
    """

    center_enu: np.ndarray
    hpr: np.ndarray
    sigma_center_m: np.ndarray
    sigma_hpr_rad: np.ndarray
    covariance: np.ndarray | None = None
    camera_sigma: IntrinsicsPrior | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "center_enu", _vec3(self.center_enu, "center_enu"))
        object.__setattr__(self, "hpr", _vec3(self.hpr, "hpr"))
        for name in ("sigma_center_m", "sigma_hpr_rad"):
            arr = _vec3(getattr(self, name), name)
            if np.any(arr < 0):
                raise InputError(f"`{name}` must be non-negative")
            object.__setattr__(self, name, arr)
        if self.covariance is not None:
            cov = np.array(self.covariance, dtype=float)
            if cov.shape != (6, 6) or not np.all(np.isfinite(cov)):
                raise InputError(f"`covariance` must be a finite (6, 6) array, got shape {cov.shape}")
            if not np.allclose(cov, cov.T, rtol=1e-6, atol=1e-12):
                raise InputError("`covariance` must be symmetric")
            if not np.allclose(np.sqrt(np.maximum(np.diag(cov), 0)), self.sigmas, rtol=1e-6,
                               atol=1e-9):
                raise InputError("`covariance`'s diagonal must be the squares of "
                                 "`sigma_center_m` and `sigma_hpr_rad`")
            object.__setattr__(self, "covariance", cov)

    @property
    def pose(self) -> Pose:
        """The prior as a ``cam_from_world`` pose."""
        return Pose.from_center(rotation_from_heading_pitch_roll(self.hpr), self.center_enu)

    @property
    def params(self) -> np.ndarray:
        """(6,) centre E, N, U and heading, pitch, roll."""
        return np.r_[self.center_enu, self.hpr]

    @property
    def sigmas(self) -> np.ndarray:
        """(6,) standard deviations matching :attr:`params`."""
        return np.r_[self.sigma_center_m, self.sigma_hpr_rad]

    @classmethod
    def from_pose(cls, pose: Pose, covariance) -> "NavPrior":
        """Prior from a determined pose and its covariance (e.g. a first RANSAC/LD pass).

        Parameters
        ----------
        pose : Pose
            ``cam_from_world``, local ENU.
        covariance : (6, 6) array
            Of (X, Y, Z, heading, pitch, roll), m and rad
            (:func:`aerial_ldp.solvers.resection.hpr_covariance` of an
            :class:`aerial_ldp.ld.LDResult`'s ``covariance``).
        """
        cov = np.asarray(covariance, dtype=float)
        if cov.shape != (6, 6):
            raise InputError(f"`covariance` must be a (6, 6) array, got shape {cov.shape}")
        cov = 0.5 * (cov + cov.T)
        sig = np.sqrt(np.maximum(np.diag(cov), 0.0))
        return cls(pose.center, heading_pitch_roll(pose), sig[:3], sig[3:], covariance=cov)

    @classmethod
    def from_nav(cls, entry: dict, frame=None) -> "NavPrior":
        """Prior from one navigation record (a ``nav.json`` entry).

        Accepted keys (angles in degrees unless the key ends in ``_rad``):
        a centre as ``center_enu`` (m, local ENU), or ``center_crs`` /
        ``easting, northing, height`` (CRS of ``frame``, which then must be
        given); attitude as ``hpr_deg`` or ``heading_deg, pitch_deg, roll_deg``
        (or ``hpr_rad``); sigmas as ``sigma_center_m`` (or ``sigma_xy_m`` and
        ``sigma_z_m``) and ``sigma_hpr_deg`` (or ``sigma_hpr_rad``, or
        ``sigma_attitude_deg``).
        """
        e = dict(entry)
        if "center_enu" in e:
            center = np.asarray(e["center_enu"], float)
        else:
            if "center_crs" in e:
                crs_pt = np.asarray(e["center_crs"], float)
            elif {"easting", "northing", "height"} <= e.keys():
                crs_pt = np.array([e["easting"], e["northing"], e["height"]], float)
            else:
                raise InputError("nav entry needs `center_enu`, `center_crs` or easting/northing/height")
            if frame is None:
                raise InputError("`frame` is required for a nav entry given in CRS coordinates")
            center = frame.enu_from_crs(crs_pt[None])[0]
        if "hpr_rad" in e:
            hpr = np.asarray(e["hpr_rad"], float)
        elif "hpr_deg" in e:
            hpr = np.radians(e["hpr_deg"])
        elif {"heading_deg", "pitch_deg", "roll_deg"} <= e.keys():
            hpr = np.radians([e["heading_deg"], e["pitch_deg"], e["roll_deg"]])
        else:
            raise InputError("nav entry needs `hpr_deg`, `hpr_rad` or heading/pitch/roll_deg")
        if "sigma_center_m" in e:
            s_c = e["sigma_center_m"]
        elif "sigma_xy_m" in e:
            s_c = [e["sigma_xy_m"], e["sigma_xy_m"], e.get("sigma_z_m", e["sigma_xy_m"])]
        else:
            raise InputError("nav entry needs `sigma_center_m` or `sigma_xy_m`")
        if "sigma_hpr_rad" in e:
            s_a = e["sigma_hpr_rad"]
        elif "sigma_hpr_deg" in e:
            s_a = np.radians(e["sigma_hpr_deg"])
        elif "sigma_attitude_deg" in e:
            s_a = np.radians(e["sigma_attitude_deg"])
        else:
            raise InputError("nav entry needs `sigma_hpr_deg` or `sigma_hpr_rad`")
        return cls(center, hpr, s_c, s_a)


@dataclass(frozen=True)
class Prediction:
    """Predicted pixels of landmarks and their uncertainty.

    Attributes
    ----------
    pixels : (N, 2) array
        Predicted positions (NaN behind the camera).
    covariance : (N, 2, 2) array
        Covariance of the predictions (px^2) implied by the prior's sigmas
        (and its camera's, :attr:`NavPrior.camera_sigma`).
    half_window : (N, 2) array
        Search half-widths in x and y (px): ``n_sigma`` standard deviations.
    """

    pixels: np.ndarray
    covariance: np.ndarray
    half_window: np.ndarray


def _project_params(points: np.ndarray, camera: Camera, params: np.ndarray) -> np.ndarray:
    """(K, N, 2) pixels of N points for K parameter vectors (centre, hpr)."""
    out = np.empty((len(params), len(points), 2))
    for k, p in enumerate(params):  # K = 13 pose perturbations, not a per-point loop
        R = rotation_from_heading_pitch_roll(p[3:])
        # beyond a lens's fold a landmark is far off the frame; extended, a wide prior's
        # search still sees where (Camera.project_camera)
        out[k] = camera.project_camera((points - p[:3]) @ R.T, beyond_fold="extend")
    return out


def predict(points_world, camera: Camera, prior: NavPrior, *, n_sigma: float = 3.0,
            margin_px: float = 2.0) -> Prediction:
    """Predict pixels and search windows from the navigation prior.

    Parameters
    ----------
    points_world : (N, 3) array
        Landmarks in local ENU (m).
    camera : Camera
    prior : NavPrior
    n_sigma : float
        Half-width of the search window in standard deviations.
    margin_px : float
        Added to the half-width (pixel quantisation, template blur).

    Returns
    -------
    Prediction

    References
    ----------
    Fischler & Bolles (1981), Sec. IV.A step (4), Sec. IV.E.
    """
    X = np.asarray(points_world, dtype=float)
    if X.ndim != 2 or X.shape[1] != 3:
        raise InputError(f"`points_world` must have shape (N, 3), got {X.shape}")
    if not n_sigma > 0:
        raise InputError("`n_sigma` must be positive")
    p0 = prior.params
    sig = prior.sigmas
    # step: a fraction of each sigma (linear regime), never zero
    step = np.where(sig > 0, 0.1 * sig, np.r_[np.full(3, 1e-3), np.full(3, 1e-6)])
    params = np.vstack([p0, p0 + np.diag(step), p0 - np.diag(step)])
    uv = _project_params(X, camera, params)
    J = (uv[1:7] - uv[7:13]) / (2 * step[:, None, None])  # (6, N, 2)
    if prior.covariance is None:
        cov = np.einsum("kni,k,knj->nij", J, sig**2, J)
    else:
        cov = np.einsum("kni,kl,lnj->nij", J, prior.covariance, J)
    if prior.camera_sigma:
        # the lens's own uncertainty, independent of the pose's, isotropic at each pixel
        ok = np.all(np.isfinite(uv[0]), axis=1)
        lens = np.zeros(len(X))
        lens[ok] = prior.camera_sigma.pixel_sigma(camera, uv[0][ok])
        cov = cov + lens[:, None, None] ** 2 * np.eye(2)
    half = n_sigma * np.sqrt(np.stack([cov[:, 0, 0], cov[:, 1, 1]], axis=1)) + margin_px
    return Prediction(uv[0], cov, half)


def landmarks_in_view(database, camera: Camera, prior: NavPrior, frame, *,
                      n_sigma: float = 3.0, margin: float = 0.25):
    """The landmarks of ``database`` that the prior can put in the frame (a bounding box).

    The image corners, widened by ``margin`` of the image and by ``n_sigma``
    times the prior's attitude sigma, are cast through the prior pose onto the
    lowest and highest landmark heights; the box of those ground points,
    grown by ``n_sigma`` centre sigmas, is tested against the landmarks' CRS
    coordinates (a vectorised test, no reprojection). A memory-mapped chip
    store is then read for these landmarks only. Falls back to the whole
    database when a widened corner ray misses the ground (oblique views).

    Parameters
    ----------
    database : LandmarkDatabase
        In ``frame``'s CRS.
    camera : Camera
    prior : NavPrior
    frame : LocalFrame
    n_sigma, margin : float

    Returns
    -------
    LandmarkDatabase
        A subset (the same object when every landmark may be visible).
    """
    n = len(database)
    if n == 0:
        return database
    w, h = camera.width, camera.height
    grow = 1.0 + 2.0 * margin
    corners = np.array([[0.5 - grow / 2, 0.5 - grow / 2], [0.5 + grow / 2, 0.5 - grow / 2],
                        [0.5 + grow / 2, 0.5 + grow / 2], [0.5 - grow / 2, 0.5 + grow / 2]])
    corners *= [w, h]
    pose = prior.pose
    rays = camera.bearings(corners) @ pose.R  # world directions of the corner rays
    # the attitude may be off by n_sigma sigmas: tilt the rays outwards by that angle
    tilt = n_sigma * float(np.max(prior.sigma_hpr_rad))
    c = pose.center
    z = database.xyz[:, 2]
    # heights in ENU: the CRS height less the origin's, within the earth's curvature over the box
    origin_h = float(frame.crs_from_enu(np.zeros((1, 3)))[0, 2])
    ground = []
    for zz in (float(z.min()) - origin_h - 50.0, float(z.max()) - origin_h + 50.0):
        down = rays[:, 2] < -np.sin(tilt) - 1e-3
        if not down.all() or zz >= c[2]:
            return database
        s = (zz - c[2]) / rays[:, 2]
        pts = c + s[:, None] * rays
        # a ray tilted by `tilt` moves its ground point by about s * tilt / cos^2(off-nadir)
        reach = s * np.tan(tilt) / np.maximum(-rays[:, 2], 1e-3) ** 2
        ground.append(np.column_stack([pts[:, :2] - reach[:, None], np.full(4, zz)]))
        ground.append(np.column_stack([pts[:, :2] + reach[:, None], np.full(4, zz)]))
    crs_pts = frame.crs_from_enu(np.vstack(ground))
    pad = n_sigma * float(np.hypot(prior.sigma_center_m[0], prior.sigma_center_m[1]))
    lo = crs_pts[:, :2].min(axis=0) - pad
    hi = crs_pts[:, :2].max(axis=0) + pad
    x, y = database.xyz[:, 0], database.xyz[:, 1]
    inside = (x >= lo[0]) & (x <= hi[0]) & (y >= lo[1]) & (y <= hi[1])
    return database if inside.all() else database.subset(inside)
