"""Pinhole camera, pose and the attitude conventions of the whole package.

Conventions (docs/conventions.md gives worked examples; tests/test_camera.py
checks every one):

* Pixels are continuous with the origin at the top-left *corner* of the image:
  the centre of the top-left pixel is (0.5, 0.5), as in COLMAP and GDAL.
  x points right, y points down.
* Camera frame: x right, y down, z forward (the looking direction), as in
  OpenCV and COLMAP.
* A pose is ``cam_from_world``: ``x_cam = R @ X + t``; the centre of
  perspective is ``-R.T @ t``.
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


@dataclass(frozen=True)
class Camera:
    """Pinhole camera with square pixels and no distortion.

    Parameters
    ----------
    width, height : int
        Image size in pixels.
    focal_px : float
        Focal length in pixels.
    principal_point : (2,) array or None
        Principal point in continuous pixel coordinates; None -> the image
        centre ``(width / 2, height / 2)``.

    Examples
    --------
    The paper's aerial scenario (Sec. IV.E): a 6 in lens on a 2000 x 2000 grid
    of 76.2 um pixels is f = 2000 px.

    >>> Camera.from_lens(2000, 2000, focal_mm=152.4, pixel_pitch_um=76.2).focal_px
    2000.0
    """

    width: int
    height: int
    focal_px: float
    principal_point: np.ndarray | None = field(default=None)

    def __post_init__(self) -> None:
        for name in ("width", "height"):
            value = getattr(self, name)
            if int(value) != value or value <= 0:
                raise InputError(f"`{name}` must be a positive integer, got {value!r}")
            object.__setattr__(self, name, int(value))
        focal = float(self.focal_px)
        if not np.isfinite(focal) or focal <= 0:
            raise InputError(f"`focal_px` must be positive and finite, got {self.focal_px!r}")
        object.__setattr__(self, "focal_px", focal)
        if self.principal_point is None:
            pp = np.array([self.width / 2.0, self.height / 2.0])
        else:
            pp = as_array(self.principal_point, "principal_point", (2,))
        object.__setattr__(self, "principal_point", pp)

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
    def K(self) -> np.ndarray:
        """(3, 3) calibration matrix in this package's pixel convention."""
        cx, cy = self.principal_point
        f = self.focal_px
        return np.array([[f, 0.0, cx], [0.0, f, cy], [0.0, 0.0, 1.0]])

    @property
    def size(self) -> tuple[int, int]:
        return (self.width, self.height)

    def project(self, points_world, pose: Pose) -> np.ndarray:
        """(N, 2) pixel positions of world points; NaN for points behind the camera."""
        x_cam = pose.transform(points_world)
        return self.project_camera(x_cam)

    def project_camera(self, x_cam) -> np.ndarray:
        """(N, 2) pixels of points already in the camera frame (NaN if z <= 0)."""
        x_cam = np.asarray(x_cam, dtype=float)
        z = x_cam[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            uv = self.focal_px * x_cam[..., :2] / z[..., None] + self.principal_point
        uv[z <= 0] = np.nan
        return uv

    def bearings(self, pixels) -> np.ndarray:
        """(N, 3) unit rays in the camera frame through the given pixels."""
        uv = as_array(pixels, "pixels", (None, 2))
        rays = np.column_stack(
            [(uv - self.principal_point) / self.focal_px, np.ones(len(uv))]
        )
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
        return {
            "width": self.width,
            "height": self.height,
            "focal_px": self.focal_px,
            "principal_point": self.principal_point.tolist(),
        }

    @classmethod
    def from_dict(cls, d: dict) -> "Camera":
        if "focal_px" in d:
            return cls(d["width"], d["height"], d["focal_px"], d.get("principal_point"))
        if "focal_mm" in d and "pixel_pitch_um" in d:
            return cls.from_lens(
                d["width"], d["height"], d["focal_mm"], d["pixel_pitch_um"],
                d.get("principal_point"),
            )
        raise InputError("camera needs `focal_px`, or `focal_mm` and `pixel_pitch_um`")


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
