"""The attitude conventions (aerial_ldp.camera.attitude) of docs/conventions.md."""

import numpy as np

from aerial_ldp.camera import (
    heading_pitch_roll,
    omega_phi_kappa,
    rotation_from_heading_pitch_roll,
    rotation_from_omega_phi_kappa,
)

NADIR_NORTH_UP = np.diag([1.0, -1.0, -1.0])  # camera x east, y south, z down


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

