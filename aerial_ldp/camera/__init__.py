"""Camera models (pinhole and COLMAP's distortion models), pose and the attitude conventions.

Conventions (docs/conventions.md gives worked examples; tests/camera/ checks
every one):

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

One concept per module: ``model`` (:class:`Camera`), ``lens`` (the COLMAP
lens models: parameter order, distortion and its inverse), ``pose``
(:class:`Pose`), ``attitude`` (heading/pitch/roll, omega/phi/kappa and the
frame rotations), ``units`` (feet, inches), ``uncertainty``
(:class:`IntrinsicsPrior`: how well the interior orientation is known).

References
----------
Fischler & Bolles (1981), Sec. III (Fig. 2) and Sec. IV.E (attitude figures).
"""

from __future__ import annotations

from aerial_ldp.camera import attitude
from aerial_ldp.camera.attitude import (R_CAM_FROM_BODY, R_NED_FROM_ENU, R_PHOTO_FROM_CAM,
                                        heading_pitch_roll, omega_phi_kappa,
                                        rotation_from_heading_pitch_roll,
                                        rotation_from_omega_phi_kappa)
from aerial_ldp.camera.lens import CAMERA_MODELS
from aerial_ldp.camera.model import Camera
from aerial_ldp.camera.pose import Pose
from aerial_ldp.camera.uncertainty import IntrinsicsPrior
from aerial_ldp.camera.units import FEET, INCH

__all__ = ["CAMERA_MODELS", "Camera", "IntrinsicsPrior", "Pose", "FEET", "INCH"]
__all__ += attitude.__all__
