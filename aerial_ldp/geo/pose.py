"""A solved pose in geodetic terms: centre in the CRS, lat/lon, HPR and OPK.

Two attitude conventions, two reference frames (docs/georef.md):

* heading/pitch/roll are relative to local NED *at the camera* (true north,
  the ellipsoid normal through the camera), as a navigation system reports;
* omega/phi/kappa are relative to the *CRS grid* axes at the camera (grid
  east, grid north, the CRS's height axis), as Metashape and Pix4D export
  them for a projected CRS: kappa therefore includes the grid convergence
  (about -0.6 deg at the east edge of a UTM zone at 37 N, 0 on the central
  meridian).

The solve's own frame is local ENU at the scene origin; over a few
kilometres its axes differ from those at the camera by ~0.01 deg per km.

References
----------
Fischler & Bolles (1981), Sec. IV.E (the camera's location and attitude with
their standard deviations).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from aerial_ldp.camera import Pose, heading_pitch_roll, omega_phi_kappa
from aerial_ldp.geo.crs import enu_from_grid_at
from aerial_ldp.geo.frame import LocalFrame, ecef_from_geodetic_matrix

__all__ = ["GeodeticPose", "geodetic_pose", "enu_at_from_enu_origin"]


@dataclass(frozen=True)
class GeodeticPose:
    """Attributes: centre_crs (3,), lon_lat_h (3,) deg/deg/m ellipsoidal,
    heading_pitch_roll (3,) rad, omega_phi_kappa (3,) rad, grid_convergence rad,
    R_cam_from_grid (3, 3)."""

    center_crs: np.ndarray
    lon_lat_h: np.ndarray
    heading_pitch_roll: np.ndarray
    omega_phi_kappa: np.ndarray
    grid_convergence: float
    R_cam_from_grid: np.ndarray


def enu_at_from_enu_origin(frame: LocalFrame, lon_lat) -> np.ndarray:
    """(3, 3) rotation from the frame's ENU axes to the ENU axes at ``lon_lat`` (deg)."""
    lon, lat = np.radians(np.asarray(lon_lat, dtype=float)[:2])
    ecef_from_enu_at = ecef_from_geodetic_matrix(lat, lon)
    return ecef_from_enu_at.T @ frame.ecef_from_enu


def geodetic_pose(pose: Pose, frame: LocalFrame) -> GeodeticPose:
    """Express ``pose`` (cam_from_world in ``frame``'s ENU) geodetically."""
    c = pose.center
    center_crs = frame.crs_from_enu(c)[0]
    llh = frame.lonlat_from_enu(c)[0]
    R_cam_from_enu_at = pose.R @ enu_at_from_enu_origin(frame, llh).T
    hpr = heading_pitch_roll(R_cam_from_enu_at)
    R_enu_from_grid = enu_from_grid_at(frame, center_crs)
    R_cam_from_grid = pose.R @ R_enu_from_grid
    opk = omega_phi_kappa(R_cam_from_grid)
    # convergence at the camera: azimuth of grid north in the local ENU there
    gn = enu_at_from_enu_origin(frame, llh) @ R_enu_from_grid[:, 1]
    gamma = float(np.arctan2(gn[0], gn[1]))
    return GeodeticPose(center_crs, llh, hpr, opk, gamma, R_cam_from_grid)
