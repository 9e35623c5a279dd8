"""Camera, pose and the attitude conventions of docs/conventions.md."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from aerial_ldp.camera import (
    FEET,
    INCH,
    Camera,
    Pose,
    heading_pitch_roll,
    omega_phi_kappa,
    rotation_from_heading_pitch_roll,
    rotation_from_omega_phi_kappa,
)

NADIR_NORTH_UP = np.diag([1.0, -1.0, -1.0])  # camera x east, y south, z down


def test_camera_from_lens_gives_paper_focal_length():
    cam = Camera.from_lens(2000, 2000, focal_mm=6 * INCH * 1000, pixel_pitch_um=76.2)
    assert cam.focal_px == pytest.approx(2000.0)
    np.testing.assert_allclose(cam.principal_point, [1000.0, 1000.0])
    assert 4000 * FEET == pytest.approx(1219.2)


def test_camera_pixel_centre_convention():
    # A ray through the centre of the top-left pixel lands at (0.5, 0.5).
    cam = Camera(4, 4, focal_px=2.0)
    ray = np.array([[(0.5 - 2.0) / 2.0, (0.5 - 2.0) / 2.0, 1.0]])
    np.testing.assert_allclose(cam.project_camera(ray), [[0.5, 0.5]])
    np.testing.assert_allclose(cam.bearings([[0.5, 0.5]])[0], ray[0] / np.linalg.norm(ray))


def test_camera_project_matches_definition():
    rng = np.random.default_rng(0)
    R = Rotation.random(random_state=1).as_matrix()
    pose = Pose.from_center(R, [10.0, -5.0, 3.0])
    cam = Camera(640, 480, 500.0, principal_point=[300.0, 250.0])
    X = pose.center + (R.T @ np.column_stack([rng.normal(size=(20, 2)), 5 + rng.random(20)]).T).T
    x_cam = (R @ X.T).T + pose.t
    expected = 500.0 * x_cam[:, :2] / x_cam[:, 2:] + [300.0, 250.0]
    np.testing.assert_allclose(cam.project(X, pose), expected)
    np.testing.assert_allclose(pose.center, -R.T @ pose.t)


def test_camera_project_behind_is_nan():
    cam = Camera.aerial_default()
    pose = Pose.from_center(NADIR_NORTH_UP, [0, 0, 1219.2])
    uv = cam.project([[0, 0, 0], [0, 0, 2000.0]], pose)
    np.testing.assert_allclose(uv[0], [1000, 1000])
    assert np.all(np.isnan(uv[1]))


def test_camera_nadir_north_up_image_axes():
    # Image top is north, image right is east.
    cam = Camera.aerial_default()
    pose = Pose.from_center(NADIR_NORTH_UP, [0, 0, 1219.2])
    uv = cam.project([[0, 100.0, 0], [100.0, 0, 0]], pose)
    assert uv[0, 1] < 1000 and uv[0, 0] == pytest.approx(1000)
    assert uv[1, 0] > 1000 and uv[1, 1] == pytest.approx(1000)


def test_camera_heading_pitch_roll_nadir_north_up_is_zero():
    np.testing.assert_allclose(heading_pitch_roll(NADIR_NORTH_UP), 0.0, atol=1e-12)


def test_camera_heading_pitch_roll_east_is_plus_90():
    R = rotation_from_heading_pitch_roll([90.0, 0.0, 0.0], degrees=True)
    np.testing.assert_allclose(R[0], [0, -1, 0], atol=1e-12)  # camera x points south
    np.testing.assert_allclose(heading_pitch_roll(R, degrees=True), [90, 0, 0], atol=1e-9)


def test_camera_heading_pitch_roll_signs():
    # Nose up tilts the optical axis forward (north); right wing down tilts it west.
    axis_pitch = rotation_from_heading_pitch_roll([0, 10, 0], degrees=True)[2]
    axis_roll = rotation_from_heading_pitch_roll([0, 0, 10], degrees=True)[2]
    assert axis_pitch[1] > 0.17 and abs(axis_pitch[0]) < 1e-12
    assert axis_roll[0] < -0.17 and abs(axis_roll[1]) < 1e-12


def test_camera_heading_pitch_roll_round_trip():
    rng = np.random.default_rng(3)
    for hpr in rng.uniform([-3, -1.2, -1.2], [3, 1.2, 1.2], size=(50, 3)):
        R = rotation_from_heading_pitch_roll(hpr)
        np.testing.assert_allclose(heading_pitch_roll(R), hpr, atol=1e-10)


def test_camera_omega_phi_kappa_nadir_and_east():
    np.testing.assert_allclose(omega_phi_kappa(NADIR_NORTH_UP), 0.0, atol=1e-12)
    R_east = rotation_from_heading_pitch_roll([90, 0, 0], degrees=True)
    np.testing.assert_allclose(omega_phi_kappa(R_east, degrees=True), [0, 0, -90], atol=1e-9)


def test_camera_omega_phi_kappa_matches_pix4d_formulas():
    # Pix4D: omega = atan2(-C23, C33), phi = asin(C13), kappa = atan2(-C12, C11)
    # for C = R_world_from_photo.
    rng = np.random.default_rng(4)
    for opk in rng.uniform(-0.5, 0.5, size=(20, 3)):
        R = rotation_from_omega_phi_kappa(opk)
        C = R.T @ np.diag([1.0, -1.0, -1.0])
        got = [np.arctan2(-C[1, 2], C[2, 2]), np.arcsin(C[0, 2]), np.arctan2(-C[0, 1], C[0, 0])]
        np.testing.assert_allclose(got, opk, atol=1e-12)
        np.testing.assert_allclose(omega_phi_kappa(R), opk, atol=1e-12)


def test_pose_compose_and_inverse():
    a = Pose(Rotation.random(random_state=5).as_matrix(), [1.0, 2.0, 3.0])
    ident = a.compose(a.world_from_cam)
    np.testing.assert_allclose(ident.R, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(ident.t, 0.0, atol=1e-12)


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"width": 0, "height": 10, "focal_px": 1.0}, "width"),
        ({"width": 10, "height": 10, "focal_px": -1.0}, "focal_px"),
        ({"width": 10, "height": 10, "focal_px": 1.0, "principal_point": [1.0]}, "principal_point"),
    ],
)
def test_camera_bad_arguments_name_themselves(kwargs, name):
    with pytest.raises(ValueError, match=name):
        Camera(**kwargs)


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


def test_camera_aerial_default_is_the_sec4e_scenario():
    cam = Camera.aerial_default()
    assert (cam.width, cam.height) == (2000, 2000)
    assert cam.focal_px == pytest.approx(2000.0)
    np.testing.assert_allclose(cam.principal_point, [1000.0, 1000.0])
