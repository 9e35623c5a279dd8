"""Attitude conventions: heading/pitch/roll and omega/phi/kappa of a ``cam_from_world`` rotation.

* Heading/pitch/roll: the body frame (forward = image -y, right = image +x,
  down = optical axis) relative to local NED, as intrinsic Z-Y'-X'' angles.
  A nadir frame whose image top points north is (0, 0, 0).
* Omega/phi/kappa: the photogrammetric (PATB / Pix4D / Metashape OPK export)
  convention, ``R_world_from_photo = Rx(omega) @ Ry(phi) @ Rz(kappa)`` with the
  photo frame x right, y up, z backwards. The same nadir north-up frame is
  (0, 0, 0).

docs/conventions.md gives worked examples.

References
----------
Fischler & Bolles (1981), Sec. IV.E (attitude figures).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from aerial_ldp._validate import as_array
from aerial_ldp.camera.pose import Pose

__all__ = [
    "R_CAM_FROM_BODY",
    "R_NED_FROM_ENU",
    "R_PHOTO_FROM_CAM",
    "heading_pitch_roll",
    "rotation_from_heading_pitch_roll",
    "omega_phi_kappa",
    "rotation_from_omega_phi_kappa",
]

# Columns are the body axes (forward, right, down) written in the camera frame:
# forward is image -y, right is image +x, down is the optical axis.
R_CAM_FROM_BODY = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
# (north, east, down) from (east, north, up).
R_NED_FROM_ENU = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
# Photogrammetric camera (x right, y up, z back) from the OpenCV camera.
R_PHOTO_FROM_CAM = np.diag([1.0, -1.0, -1.0])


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
