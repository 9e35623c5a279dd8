"""Camera models (pinhole and COLMAP's distortion models), pose and the attitude conventions.

Conventions (docs/conventions.md gives worked examples; tests/test_camera.py
checks every one):

* Pixels are continuous with the origin at the top-left *corner* of the image:
  the centre of the top-left pixel is (0.5, 0.5), as in COLMAP and GDAL.
  x points right, y points down.
* Camera frame: x right, y down, z forward (the looking direction), as in
  OpenCV and COLMAP.
* A pose is ``cam_from_world``: ``x_cam = R @ X + t``; the centre of
  perspective is ``-R.T @ t``.
* Camera models: COLMAP's SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL,
  OPENCV and FULL_OPENCV, with COLMAP's parameter order and formulas.
* World frame: local right-handed ENU (east, north, up), metres.
* Heading/pitch/roll: the body frame (forward = image -y, right = image +x,
  down = optical axis) relative to local NED, as intrinsic Z-Y'-X'' angles.
  A nadir frame whose image top points north is (0, 0, 0).
* Omega/phi/kappa: the photogrammetric (PATB / Pix4D / Metashape OPK export)
  convention, ``R_world_from_photo = Rx(omega) @ Ry(phi) @ Rz(kappa)`` with the
  photo frame x right, y up, z backwards. The same nadir north-up frame is
  (0, 0, 0).

References
----------
Fischler & Bolles (1981), Sec. III (Fig. 2) and Sec. IV.E (attitude figures).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from aerial_ldp._validate import as_array
from aerial_ldp.errors import InputError

__all__ = [
    "CAMERA_MODELS",
    "Camera",
    "Pose",
    "FEET",
    "INCH",
    "R_CAM_FROM_BODY",
    "R_NED_FROM_ENU",
    "R_PHOTO_FROM_CAM",
    "heading_pitch_roll",
    "rotation_from_heading_pitch_roll",
    "omega_phi_kappa",
    "rotation_from_omega_phi_kappa",
]

FEET = 0.3048  # metres per international foot
INCH = 0.0254  # metres per inch

# Columns are the body axes (forward, right, down) written in the camera frame:
# forward is image -y, right is image +x, down is the optical axis.
R_CAM_FROM_BODY = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
# (north, east, down) from (east, north, up).
R_NED_FROM_ENU = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
# Photogrammetric camera (x right, y up, z back) from the OpenCV camera.
R_PHOTO_FROM_CAM = np.diag([1.0, -1.0, -1.0])


@dataclass(frozen=True)
class Pose:
    """Rigid transform ``cam_from_world``: ``x_cam = R @ X + t``.

    Parameters
    ----------
    R : (3, 3) array
        Rotation matrix (orthonormal, det +1).
    t : (3,) array
        Translation, metres.
    """

    R: np.ndarray
    t: np.ndarray

    def __post_init__(self) -> None:
        R = as_array(self.R, "R", (3, 3))
        t = as_array(self.t, "t", (3,))
        if not np.allclose(R.T @ R, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
            raise InputError("`R` must be a rotation matrix (orthonormal, det +1)")
        object.__setattr__(self, "R", R)
        object.__setattr__(self, "t", t)

    @classmethod
    def from_center(cls, R, center) -> "Pose":
        """Pose from the rotation ``cam_from_world`` and the centre of perspective."""
        R = as_array(R, "R", (3, 3))
        center = as_array(center, "center", (3,))
        return cls(R, -R @ center)

    @classmethod
    def from_trusted(cls, R: np.ndarray, t: np.ndarray) -> "Pose":
        """Pose from a float64 rotation and translation already known to be valid.

        Skips the checks of the constructor (about 0.1 ms, a tenth of a whole
        RANSAC/LD solve at N = 25); for solver outputs that are orthonormal by
        construction (SVD) and finite. Anything else must use ``Pose(R, t)``.
        """
        pose = object.__new__(cls)
        object.__setattr__(pose, "R", R)
        object.__setattr__(pose, "t", t)
        return pose

    @classmethod
    def identity(cls) -> "Pose":
        return cls(np.eye(3), np.zeros(3))

    @property
    def center(self) -> np.ndarray:
        """(3,) centre of perspective in the world frame: ``-R.T @ t``."""
        return -self.R.T @ self.t

    @property
    def world_from_cam(self) -> "Pose":
        """The inverse transform (a :class:`Pose` whose R, t map camera to world)."""
        return Pose(self.R.T, self.center)

    def transform(self, points_world) -> np.ndarray:
        """(N, 3) points in the camera frame."""
        X = as_array(points_world, "points_world", (None, 3))
        return X @ self.R.T + self.t

    def compose(self, other: "Pose") -> "Pose":
        """``self * other``: if self is c_from_b and other is b_from_a, c_from_a."""
        return Pose(self.R @ other.R, self.R @ other.t + self.t)

    def rotation_angle_to(self, other: "Pose") -> float:
        """Angle (rad) of the relative rotation between two poses."""
        return float(Rotation.from_matrix(self.R @ other.R.T).magnitude())

    def as_dict(self) -> dict:
        return {"R": self.R.tolist(), "t": self.t.tolist()}


#: COLMAP camera models honoured here, with their parameter order (COLMAP's
#: ``src/colmap/sensor/models.h``). docs/conventions.md writes the formulas.
CAMERA_MODELS: dict[str, tuple[str, ...]] = {
    "SIMPLE_PINHOLE": ("f", "cx", "cy"),
    "PINHOLE": ("fx", "fy", "cx", "cy"),
    "SIMPLE_RADIAL": ("f", "cx", "cy", "k"),
    "RADIAL": ("f", "cx", "cy", "k1", "k2"),
    "OPENCV": ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2"),
    "FULL_OPENCV": ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6"),
}
# Position of each model's distortion coefficients in the FULL_OPENCV vector
# (k1, k2, p1, p2, k3, k4, k5, k6), which contains every other model.
_FULL_SLOTS = {"k": 0, "k1": 0, "k2": 1, "p1": 2, "p2": 3, "k3": 4, "k4": 5, "k5": 6, "k6": 7}
_NEWTON_ITERATIONS = 100
_NEWTON_STEP2 = 1e-26  # squared step (normalised units) at which a point has converged


def _n_focal(model: str) -> int:
    return 2 if CAMERA_MODELS[model][1] == "fy" else 1


def _radial(coeffs: np.ndarray, r2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Radial factor ``(1 + k1 r^2 + k2 r^4 + k3 r^6) / (1 + k4 r^2 + k5 r^4 + k6 r^6)``
    and its derivative with respect to ``r^2``."""
    k1, k2, _, _, k3, k4, k5, k6 = coeffs
    num = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
    den = 1.0 + r2 * (k4 + r2 * (k5 + r2 * k6))
    dnum = k1 + r2 * (2.0 * k2 + 3.0 * r2 * k3)
    dden = k4 + r2 * (2.0 * k5 + 3.0 * r2 * k6)
    return num / den, (dnum * den - num * dden) / (den * den)


def _distort(coeffs: np.ndarray, x: np.ndarray, y: np.ndarray, jacobian: bool = False):
    """Distorted normalised coordinates (and the 2 x 2 Jacobian) of the FULL_OPENCV model."""
    _, _, p1, p2 = coeffs[:4]
    x2, y2, xy = x * x, y * y, x * y
    r2 = x2 + y2
    rad, drad = _radial(coeffs, r2)
    xd = x * rad + 2.0 * p1 * xy + p2 * (r2 + 2.0 * x2)
    yd = y * rad + 2.0 * p2 * xy + p1 * (r2 + 2.0 * y2)
    if not jacobian:
        return xd, yd
    j00 = rad + 2.0 * x2 * drad + 2.0 * p1 * y + 6.0 * p2 * x
    j01 = 2.0 * xy * drad + 2.0 * p1 * x + 2.0 * p2 * y
    j10 = 2.0 * xy * drad + 2.0 * p2 * y + 2.0 * p1 * x
    j11 = rad + 2.0 * y2 * drad + 2.0 * p2 * x + 6.0 * p1 * y
    return xd, yd, j00, j01, j10, j11


@dataclass(frozen=True)
class Camera:
    """Central perspective camera: a pinhole, or one of COLMAP's distortion models.

    ``Camera(width, height, focal_px[, principal_point])`` is COLMAP's
    SIMPLE_PINHOLE (square pixels, no distortion). The other models of
    :data:`CAMERA_MODELS` (PINHOLE, SIMPLE_RADIAL, RADIAL, OPENCV,
    FULL_OPENCV) are built with :meth:`from_colmap` from COLMAP's parameter
    vector, or with ``model``, ``focal_y`` and ``distortion``. Projection
    ``x_cam -> pixel`` is COLMAP's ``ImgFromCam``: normalise (x/z, y/z),
    distort, then ``u = fx * xd + cx``, ``v = fy * yd + cy``; pixels are
    continuous with the centre of the top-left pixel at (0.5, 0.5), as in
    COLMAP, so ``pycolmap.Camera(model=cam.model, width=cam.width,
    height=cam.height, params=cam.params)`` is the same camera.

    Parameters
    ----------
    width, height : int
        Image size in pixels.
    focal_px : float
        Focal length in pixels (``f``, or ``fx`` of a two-focal model).
    principal_point : (2,) array or None
        Principal point in continuous pixel coordinates; None -> the image
        centre ``(width / 2, height / 2)``.
    model : str
        A key of :data:`CAMERA_MODELS`.
    focal_y : float or None
        ``fy`` of PINHOLE, OPENCV, FULL_OPENCV; None -> ``focal_px``. Must be
        None (or equal to ``focal_px``) for the one-focal models.
    distortion : (K,) array or None
        The model's distortion coefficients in COLMAP's order (the parameters
        after the principal point); None -> all zero.

    Examples
    --------
    The paper's aerial scenario (Sec. IV.E): a 6 in lens on a 2000 x 2000 grid
    of 76.2 um pixels is f = 2000 px.

    >>> Camera.from_lens(2000, 2000, focal_mm=152.4, pixel_pitch_um=76.2).focal_px
    2000.0
    >>> cam = Camera.from_colmap("RADIAL", 640, 480, [500.0, 320.0, 240.0, -0.1, 0.01])
    >>> cam.params.tolist()
    [500.0, 320.0, 240.0, -0.1, 0.01]
    """

    width: int
    height: int
    focal_px: float
    principal_point: np.ndarray | None = field(default=None)
    model: str = "SIMPLE_PINHOLE"
    focal_y: float | None = None
    distortion: np.ndarray | None = None

    def __post_init__(self) -> None:
        for name in ("width", "height"):
            value = getattr(self, name)
            if int(value) != value or value <= 0:
                raise InputError(f"`{name}` must be a positive integer, got {value!r}")
            object.__setattr__(self, name, int(value))
        if self.model not in CAMERA_MODELS:
            raise InputError(f"`model` {self.model!r} is not one of {', '.join(CAMERA_MODELS)}")
        focal = float(self.focal_px)
        if not np.isfinite(focal) or focal <= 0:
            raise InputError(f"`focal_px` must be positive and finite, got {self.focal_px!r}")
        object.__setattr__(self, "focal_px", focal)
        if self.focal_y is None:
            fy = focal
        else:
            fy = float(self.focal_y)
            if not np.isfinite(fy) or fy <= 0:
                raise InputError(f"`focal_y` must be positive and finite, got {self.focal_y!r}")
            if _n_focal(self.model) == 1 and fy != focal:
                raise InputError(f"`focal_y`: model {self.model} has one focal length "
                                 f"(got fx = {focal:g}, fy = {fy:g}); use PINHOLE/OPENCV/FULL_OPENCV")
        object.__setattr__(self, "focal_y", fy)
        if self.principal_point is None:
            pp = np.array([self.width / 2.0, self.height / 2.0])
        else:
            pp = as_array(self.principal_point, "principal_point", (2,))
        object.__setattr__(self, "principal_point", pp)
        names = CAMERA_MODELS[self.model][_n_focal(self.model) + 2:]
        if self.distortion is None:
            dist = np.zeros(len(names))
        else:
            dist = np.atleast_1d(np.asarray(self.distortion, dtype=float))
            if dist.shape != (len(names),):
                raise InputError(f"`distortion` of model {self.model} must be the "
                                 f"{len(names)} values ({', '.join(names) or 'none'}), "
                                 f"got {dist.size}")
            if not np.all(np.isfinite(dist)):
                raise InputError("`distortion` contains NaN or infinite values")
        object.__setattr__(self, "distortion", dist)
        full = np.zeros(8)
        for name, value in zip(names, dist):
            full[_FULL_SLOTS[name]] = value
        object.__setattr__(self, "_full", full)
        object.__setattr__(self, "_max_r2", self._monotone_radius2())

    @classmethod
    def from_colmap(cls, model: str, width: int, height: int, params) -> "Camera":
        """Camera from a COLMAP model name and parameter vector (COLMAP's order).

        Parameters
        ----------
        model : str
            A key of :data:`CAMERA_MODELS`.
        params : (P,) array
            As in COLMAP's ``cameras.txt`` (e.g. OPENCV: fx, fy, cx, cy, k1, k2, p1, p2).
        """
        if model not in CAMERA_MODELS:
            raise InputError(f"`model` {model!r} is not one of {', '.join(CAMERA_MODELS)}")
        names = CAMERA_MODELS[model]
        p = np.atleast_1d(np.asarray(params, dtype=float))
        if p.shape != (len(names),):
            raise InputError(f"`params` of model {model} must be the {len(names)} values "
                             f"({', '.join(names)}), got {p.size}")
        nf = _n_focal(model)
        return cls(width, height, p[0], p[nf:nf + 2], model=model,
                   focal_y=p[1] if nf == 2 else None, distortion=p[nf + 2:])

    @classmethod
    def from_lens(
        cls,
        width: int,
        height: int,
        focal_mm: float,
        pixel_pitch_um: float,
        principal_point=None,
    ) -> "Camera":
        """Camera from the lens focal length (mm) and the pixel pitch (um)."""
        if not pixel_pitch_um > 0:
            raise InputError(f"`pixel_pitch_um` must be positive, got {pixel_pitch_um!r}")
        if not focal_mm > 0:
            raise InputError(f"`focal_mm` must be positive, got {focal_mm!r}")
        return cls(width, height, focal_mm * 1000.0 / pixel_pitch_um, principal_point)

    @classmethod
    def aerial_default(cls) -> "Camera":
        """The Sec. IV.E camera: 2000 x 2000 px, 6 in lens, 76.2 um pixels."""
        return cls.from_lens(2000, 2000, focal_mm=152.4, pixel_pitch_um=76.2)

    @property
    def params(self) -> np.ndarray:
        """(P,) COLMAP parameter vector of :attr:`model`, in COLMAP's order."""
        focal = [self.focal_px, self.focal_y] if _n_focal(self.model) == 2 else [self.focal_px]
        return np.array([*focal, *self.principal_point, *self.distortion])

    @property
    def has_distortion(self) -> bool:
        """True if any distortion coefficient is non-zero."""
        return bool(np.any(self.distortion != 0.0))

    @property
    def pinhole(self) -> "Camera":
        """The ideal (undistorted) square-pixel camera that RANSAC/LD solves in.

        SIMPLE_PINHOLE with this camera's size and principal point and the
        mean of ``fx`` and ``fy`` (COLMAP's mean focal length); the camera
        itself if it already is a SIMPLE_PINHOLE. :meth:`undistort_pixels`
        maps raw pixels into it.
        """
        if self.model == "SIMPLE_PINHOLE":
            return self
        return Camera(self.width, self.height, 0.5 * (self.focal_px + self.focal_y),
                      self.principal_point)

    def require_pinhole(self, what: str) -> "Camera":
        """This camera if it is a SIMPLE_PINHOLE; else an error naming ``what``.

        For the solvers, which work in an ideal square-pixel pinhole: a lens
        model handed to them would otherwise be silently ignored.
        """
        if self.model != "SIMPLE_PINHOLE":
            raise InputError(
                f"`camera`: {what} works in an ideal pinhole, and this camera is {self.model}; "
                "undistort the pixels first (camera.undistort_pixels) and pass camera.pinhole")
        return self

    @property
    def K(self) -> np.ndarray:
        """(3, 3) calibration matrix in this package's pixel convention."""
        cx, cy = self.principal_point
        return np.array([[self.focal_px, 0.0, cx], [0.0, self.focal_y, cy], [0.0, 0.0, 1.0]])

    @property
    def size(self) -> tuple[int, int]:
        return (self.width, self.height)

    def _monotone_radius2(self) -> float:
        """Squared normalised radius up to which the radial distortion is one-to-one.

        Beyond the first turning point of ``r * radial(r)`` (a strong negative
        k1 folds the image back) a world point would land on a pixel that
        belongs to another ray; projection returns NaN there. Searched up to
        four times the normalised half-diagonal of the image.
        """
        if not np.any(self._full[[0, 1, 4, 5, 6, 7]]):
            return np.inf
        half_diag = 0.5 * np.hypot(self.width / self.focal_px, self.height / self.focal_y)
        r = np.linspace(0.0, 4.0 * half_diag + 1.0, 4001)
        rad, drad = _radial(self._full, r * r)
        slope = rad + 2.0 * r * r * drad  # d(r * radial(r)) / dr
        bad = np.flatnonzero((slope <= 0) | (rad <= 0))
        return float(r[bad[0] - 1] ** 2) if bad.size else np.inf

    def distort(self, xy) -> np.ndarray:
        """(N, 2) distorted normalised coordinates of (N, 2) ideal ones ``(x/z, y/z)``."""
        xy = as_array(xy, "xy", (None, 2))
        if not self.has_distortion:
            return xy.copy()
        return np.column_stack(_distort(self._full, xy[:, 0], xy[:, 1]))

    def undistort(self, xy_distorted) -> np.ndarray:
        """(N, 2) ideal normalised coordinates of (N, 2) distorted ones (inverse of :meth:`distort`).

        Newton iterations with COLMAP's trust region (``IterativeUndistortion``),
        vectorised over the points; a point that does not converge, or lands
        beyond the one-to-one radius of the distortion, is NaN.
        """
        x0 = as_array(xy_distorted, "xy_distorted", (None, 2))
        if not self.has_distortion:
            return x0.copy()
        x = x0.copy()
        active = np.arange(len(x))
        for _ in range(_NEWTON_ITERATIONS):
            if active.size == 0:
                break
            xa, ya = x[active, 0], x[active, 1]
            xd, yd, j00, j01, j10, j11 = _distort(self._full, xa, ya, jacobian=True)
            ex, ey = xd - x0[active, 0], yd - x0[active, 1]
            det = j00 * j11 - j01 * j10
            with np.errstate(divide="ignore", invalid="ignore"):
                sx = (j11 * ex - j01 * ey) / det
                sy = (j00 * ey - j10 * ex) / det
            step2 = sx * sx + sy * sy
            radius2 = np.maximum((xa * xa + ya * ya) * 0.01, 0.01)
            shrink = np.sqrt(np.minimum(1.0, radius2 / np.where(step2 > 0, step2, 1.0)))
            x[active, 0] = xa - sx * shrink
            x[active, 1] = ya - sy * shrink
            active = active[~(step2 < _NEWTON_STEP2)]
        x[active] = np.nan  # did not converge (or a singular Jacobian)
        x[np.sum(x * x, axis=1) > self._max_r2] = np.nan
        return x

    def project(self, points_world, pose: Pose) -> np.ndarray:
        """(N, 2) pixel positions of world points; NaN for points behind the camera."""
        x_cam = pose.transform(points_world)
        return self.project_camera(x_cam)

    def project_camera(self, x_cam) -> np.ndarray:
        """(N, 2) pixels of points in the camera frame (COLMAP's ``ImgFromCam``).

        NaN if z <= 0, or (distorted models) beyond the radius where the
        distortion stops being one-to-one.
        """
        x_cam = np.asarray(x_cam, dtype=float)
        z = x_cam[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            if self.model == "SIMPLE_PINHOLE":
                # this exact order of operations: the solvers' residuals repeat it bit for bit
                uv = self.focal_px * x_cam[..., :2] / z[..., None] + self.principal_point
                uv[z <= 0] = np.nan
                return uv
            xy = x_cam[..., :2] / z[..., None]
            if self.has_distortion:
                shape = xy.shape
                flat = xy.reshape(-1, 2)
                far = np.sum(flat * flat, axis=1) > self._max_r2
                flat = np.column_stack(_distort(self._full, flat[:, 0], flat[:, 1]))
                flat[far] = np.nan
                xy = flat.reshape(shape)
            uv = xy * np.array([self.focal_px, self.focal_y]) + self.principal_point
        uv[z <= 0] = np.nan
        return uv

    def cam_from_img(self, pixels) -> np.ndarray:
        """(N, 2) ideal normalised coordinates ``(x/z, y/z)`` of raw pixels (COLMAP's ``CamFromImg``)."""
        uv = as_array(pixels, "pixels", (None, 2))
        xy = (uv - self.principal_point) / np.array([self.focal_px, self.focal_y])
        return self.undistort(xy)

    def undistort_pixels(self, pixels) -> np.ndarray:
        """(N, 2) positions in :attr:`pinhole` of (N, 2) raw pixels of this camera.

        What the matches go through once before RANSAC/LD: afterwards the
        solver sees an ideal square-pixel pinhole.
        """
        ideal = self.pinhole
        return self.cam_from_img(pixels) * ideal.focal_px + ideal.principal_point

    def raw_from_pinhole_affine(self, pinhole_pixels) -> np.ndarray:
        """(N, 3, 3) local affine maps from :attr:`pinhole` pixels to raw pixels.

        The first-order (Jacobian) expansion of the distortion around each
        given point of the ideal image: what turns an ideal-camera homography
        (a landmark chip's warp) into the raw frame's geometry nearby.
        """
        p = as_array(pinhole_pixels, "pinhole_pixels", (None, 2))
        ideal = self.pinhole
        xy = (p - ideal.principal_point) / ideal.focal_px
        xd, yd, j00, j01, j10, j11 = _distort(self._full, xy[:, 0], xy[:, 1], jacobian=True)
        fx, fy, s = self.focal_px, self.focal_y, 1.0 / ideal.focal_px
        out = np.zeros((len(p), 3, 3))
        out[:, 0, 0], out[:, 0, 1] = fx * j00 * s, fx * j01 * s
        out[:, 1, 0], out[:, 1, 1] = fy * j10 * s, fy * j11 * s
        raw = np.column_stack([fx * xd, fy * yd]) + self.principal_point
        out[:, :2, 2] = raw - np.einsum("nij,nj->ni", out[:, :2, :2], p)
        out[:, 2, 2] = 1.0
        return out

    def pinhole_scale(self, pixels) -> np.ndarray:
        """(N,) how much :meth:`undistort_pixels` stretches lengths near each raw pixel.

        ``sqrt(|det d(pinhole) / d(raw)|)``: a raw-pixel standard deviation
        times this is the pinhole-pixel one RANSAC/LD should use.
        """
        if self.model == "SIMPLE_PINHOLE":
            return np.ones(len(as_array(pixels, "pixels", (None, 2))))
        ideal = self.pinhole.project_camera(np.column_stack([self.cam_from_img(pixels),
                                                             np.ones(len(pixels))]))
        J = self.raw_from_pinhole_affine(ideal)[:, :2, :2]
        return 1.0 / np.sqrt(np.abs(np.linalg.det(J)))

    def bearings(self, pixels) -> np.ndarray:
        """(N, 3) unit rays in the camera frame through the given (raw) pixels."""
        xy = self.cam_from_img(pixels)
        rays = np.column_stack([xy, np.ones(len(xy))])
        return rays / np.linalg.norm(rays, axis=1, keepdims=True)

    def contains(self, pixels, margin: float = 0.0) -> np.ndarray:
        """(N,) bool: pixel inside the image, at least ``margin`` px from the border."""
        uv = np.asarray(pixels, dtype=float)
        with np.errstate(invalid="ignore"):
            return (
                (uv[:, 0] >= margin)
                & (uv[:, 0] <= self.width - margin)
                & (uv[:, 1] >= margin)
                & (uv[:, 1] <= self.height - margin)
            )

    def as_dict(self) -> dict:
        """``width, height, focal_px, principal_point`` (SIMPLE_PINHOLE) or
        ``width, height, model, params`` (any other model)."""
        if self.model == "SIMPLE_PINHOLE":
            return {
                "width": self.width,
                "height": self.height,
                "focal_px": self.focal_px,
                "principal_point": self.principal_point.tolist(),
            }
        return {"width": self.width, "height": self.height, "model": self.model,
                "params": self.params.tolist()}

    _DICT_KEYS = frozenset({"width", "height", "focal_px", "principal_point", "focal_mm",
                            "pixel_pitch_um", "model", "params"})

    @classmethod
    def from_dict(cls, d: dict) -> "Camera":
        """Camera from :meth:`as_dict` keys (or ``focal_mm`` + ``pixel_pitch_um``).

        An unknown key (``k1``, ``distortion``...) is an error: it would
        otherwise be silently dropped.
        """
        unknown = sorted(set(d) - cls._DICT_KEYS)
        if unknown:
            raise InputError(f"camera: unknown key(s) {', '.join(map(repr, unknown))} "
                             f"(accepted: {', '.join(sorted(cls._DICT_KEYS))})")
        if "model" in d or "params" in d:
            if "model" not in d or "params" not in d:
                raise InputError("camera: `model` and `params` go together")
            clash = sorted({"focal_px", "principal_point", "focal_mm", "pixel_pitch_um"} & set(d))
            if clash:
                raise InputError(f"camera: `params` already holds {', '.join(clash)}")
            return cls.from_colmap(d["model"], d["width"], d["height"], d["params"])
        if "focal_px" in d:
            return cls(d["width"], d["height"], d["focal_px"], d.get("principal_point"))
        if "focal_mm" in d and "pixel_pitch_um" in d:
            return cls.from_lens(
                d["width"], d["height"], d["focal_mm"], d["pixel_pitch_um"],
                d.get("principal_point"),
            )
        raise InputError("camera needs `focal_px`, or `focal_mm` and `pixel_pitch_um`, "
                         "or `model` and `params`")


def _rotation_of(pose_or_R) -> np.ndarray:
    if isinstance(pose_or_R, Pose):
        return pose_or_R.R
    return as_array(pose_or_R, "R", (3, 3))


def heading_pitch_roll(pose_or_R, *, degrees: bool = False) -> np.ndarray:
    """(3,) heading, pitch, roll of a ``cam_from_world`` rotation (ENU world).

    Heading is clockwise from north, pitch is nose-up positive, roll is
    right-wing-down positive: intrinsic Z-Y'-X'' angles of the body frame
    (forward = image -y, right = image +x, down = optical axis) in local NED.

    References
    ----------
    Fischler & Bolles (1981), Sec. IV.E.
    """
    R_cam_from_world = _rotation_of(pose_or_R)
    R_ned_from_body = R_NED_FROM_ENU @ R_cam_from_world.T @ R_CAM_FROM_BODY
    return Rotation.from_matrix(R_ned_from_body).as_euler("ZYX", degrees=degrees)


def rotation_from_heading_pitch_roll(hpr, *, degrees: bool = False) -> np.ndarray:
    """(3, 3) ``cam_from_world`` rotation (ENU world) from heading, pitch, roll."""
    hpr = as_array(hpr, "hpr", (3,))
    R_ned_from_body = Rotation.from_euler("ZYX", hpr, degrees=degrees).as_matrix()
    R_world_from_cam = R_NED_FROM_ENU.T @ R_ned_from_body @ R_CAM_FROM_BODY.T
    return R_world_from_cam.T


def omega_phi_kappa(pose_or_R, *, degrees: bool = False) -> np.ndarray:
    """(3,) omega, phi, kappa (PATB / Pix4D / Metashape OPK) of a ``cam_from_world`` rotation.

    ``R_world_from_photo = Rx(omega) @ Ry(phi) @ Rz(kappa)`` where the photo
    frame is x right, y up, z backwards, and the world is the (E, N, U) grid of
    the projected CRS (taken equal to local ENU at the scene).
    """
    R_cam_from_world = _rotation_of(pose_or_R)
    R_world_from_photo = R_cam_from_world.T @ R_PHOTO_FROM_CAM.T
    return Rotation.from_matrix(R_world_from_photo).as_euler("XYZ", degrees=degrees)


def rotation_from_omega_phi_kappa(opk, *, degrees: bool = False) -> np.ndarray:
    """(3, 3) ``cam_from_world`` rotation from omega, phi, kappa."""
    opk = as_array(opk, "opk", (3,))
    R_world_from_photo = Rotation.from_euler("XYZ", opk, degrees=degrees).as_matrix()
    return (R_world_from_photo @ R_PHOTO_FROM_CAM).T
