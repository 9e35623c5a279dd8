"""The camera (aerial_ldp.camera.model): units, the pixel convention and projection of docs/conventions.md."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from aerial_ldp.camera import FEET, INCH, Camera, Pose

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


def test_camera_aerial_default_is_the_sec4e_scenario():
    cam = Camera.aerial_default()
    assert (cam.width, cam.height) == (2000, 2000)
    assert cam.focal_px == pytest.approx(2000.0)
    np.testing.assert_allclose(cam.principal_point, [1000.0, 1000.0])
