"""The pose ``cam_from_world`` (aerial_ldp.camera.pose)."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from aerial_ldp.camera import Pose


def test_pose_compose_and_inverse():
    a = Pose(Rotation.random(random_state=5).as_matrix(), [1.0, 2.0, 3.0])
    ident = a.compose(a.world_from_cam)
    np.testing.assert_allclose(ident.R, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(ident.t, 0.0, atol=1e-12)


def test_pose_rejects_non_rotation_and_nan():
    with pytest.raises(ValueError, match="`R`"):
        Pose(np.eye(3) * 2, np.zeros(3))
    with pytest.raises(ValueError, match="`t`"):
        Pose(np.eye(3), [np.nan, 0, 0])


def test_pose_from_trusted_equals_checked_constructor():
    R = Rotation.random(random_state=7).as_matrix()
    t = np.array([1.0, -2.0, 3.0])
    trusted, checked = Pose.from_trusted(R, t), Pose(R, t)
    np.testing.assert_array_equal(trusted.R, checked.R)
    np.testing.assert_array_equal(trusted.center, checked.center)

