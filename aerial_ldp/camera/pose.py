"""The pose of a camera: the rigid transform ``cam_from_world`` (``x_cam = R @ X + t``).

The world frame is local ENU (east, north, up), metres; the camera frame is
x right, y down, z forward (OpenCV, COLMAP). The centre of perspective is
``-R.T @ t``.

References
----------
Fischler & Bolles (1981), Sec. III (the location determination problem).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from aerial_ldp._validate import as_array
from aerial_ldp.errors import InputError

__all__ = ["Pose"]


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

