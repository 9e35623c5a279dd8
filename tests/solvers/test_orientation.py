"""A.4: legs -> centre (plane construction) and image-plane orientation; Kabsch agrees."""

import numpy as np
import pytest

from aerial_ldp.camera import Pose
from aerial_ldp.solvers.orientation import (
    absolute_orientation,
    center_from_legs,
    pose_from_legs,
    rotation_from_image_plane,
)
from tests.solvers._instances import random_instances


def _legs(X, pose):
    return np.linalg.norm(X - pose.center, axis=1)


def test_orientation_plane_construction_recovers_centre():
    f, X, R, t = random_instances(100, rng=21)
    for k in range(len(f)):
        pose = Pose(R[k], t[k])
        L = center_from_legs(X[k], _legs(X[k], pose), side="bearings", bearings=f[k])
        np.testing.assert_allclose(L, pose.center, atol=1e-9)


def test_orientation_image_plane_rotation_recovers_R():
    f, X, R, t = random_instances(100, rng=22)
    for k in range(len(f)):
        pose = Pose(R[k], t[k])
        np.testing.assert_allclose(rotation_from_image_plane(X[k], pose.center, f[k]), R[k],
                                   atol=1e-9)


def test_orientation_three_paths_agree():
    f, X, R, t = random_instances(100, rng=23)
    for k in range(len(f)):
        legs = _legs(X[k], Pose(R[k], t[k]))
        poses = [pose_from_legs(X[k], f[k], legs, method=m) for m in ("triad", "kabsch", "paper")]
        for p in poses[1:]:
            np.testing.assert_allclose(p.R, poses[0].R, atol=1e-9)
            np.testing.assert_allclose(p.t, poses[0].t, atol=1e-9)
        k_pose = absolute_orientation(X[k], legs[:, None] * f[k])
        np.testing.assert_allclose(k_pose.R, R[k], atol=1e-9)


def test_orientation_side_above_is_the_papers_assumption():
    # a camera above the landmarks (Sec. III): "above" and "bearings" agree
    X = np.array([[0.0, 0.0, 0.0], [100.0, 0.0, 5.0], [0.0, 80.0, -3.0]])
    pose = Pose.from_center(np.diag([1.0, -1.0, -1.0]), [30.0, 20.0, 500.0])
    x = pose.transform(X)
    f = x / np.linalg.norm(x, axis=1, keepdims=True)
    legs = _legs(X, pose)
    above = center_from_legs(X, legs, side="above")
    np.testing.assert_allclose(above, pose.center, atol=1e-8)
    np.testing.assert_allclose(center_from_legs(X, legs, side="bearings", bearings=f), above, atol=1e-8)
    # a camera below them (looking up): "above" gives the mirror image in the
    # plane of A, B, C, "bearings" the true centre
    below = Pose.from_center(np.eye(3), [30.0, 20.0, -500.0])
    x = below.transform(X)
    f = x / np.linalg.norm(x, axis=1, keepdims=True)
    legs = _legs(X, below)
    np.testing.assert_allclose(center_from_legs(X, legs, side="bearings", bearings=f),
                               below.center, atol=1e-8)
    assert center_from_legs(X, legs, side="above")[2] > 0


def test_orientation_bad_side():
    X = np.eye(3)
    with pytest.raises(ValueError, match="side"):
        center_from_legs(X, [1.0, 1.0, 1.0], side="left")
    with pytest.raises(ValueError, match="bearings"):
        center_from_legs(X, [1.0, 1.0, 1.0], side="bearings")
