"""The real pairs' truth: a match's tolerance includes the truth's own accuracy."""

from __future__ import annotations

import numpy as np

from aerial_ldp.camera import Camera, Pose
from aerial_ldp.geo.frame import LocalFrame
from pipelines.real_pairs import RealCase


def _case(pose: Pose, truth_m: float) -> RealCase:
    camera = Camera(1000, 800, 1000.0)
    local = LocalFrame("EPSG:32633", np.array([500000.0, 5800000.0, 0.0]))
    return RealCase("test", np.zeros((800, 1000), np.uint8), camera, pose, local, None, None,
                    0.0, 2.0, 0.0, truth_m=truth_m)


def test_tolerance_adds_the_truth_accuracy_in_frame_pixels():
    # nadir, 100 m up, f = 1000 px: 10 px per ground metre
    nadir = Pose.from_center(np.diag([1.0, -1.0, -1.0]), np.array([0.0, 0.0, 100.0]))
    X = np.array([[0.0, 0.0, 0.0], [20.0, -10.0, 0.0]])
    np.testing.assert_allclose(_case(nadir, 0.16).tolerance_at(X), np.hypot(2.0, 1.6),
                               rtol=1e-3)
    np.testing.assert_allclose(_case(nadir, 0.0).tolerance_at(X), 2.0)
    # 1 km up: the same ground accuracy is a tenth of the pixels
    high = Pose.from_center(nadir.R, np.array([0.0, 0.0, 1000.0]))
    np.testing.assert_allclose(_case(high, 0.16).tolerance_at(X), np.hypot(2.0, 0.16),
                               rtol=1e-3)


def _projector(camera: Camera, pose: Pose, local: LocalFrame):
    return lambda X: camera.project(local.enu_from_crs(np.asarray(X, float)), pose)


def test_line_of_sight_keeps_the_source_pixel_and_climbs_one_metre():
    from pipelines.real_geometry import line_of_sight

    camera = Camera(1000, 800, 1000.0)
    local = LocalFrame("EPSG:32633", np.array([500000.0, 5800000.0, 0.0]))
    # the source 100 m up, 50 m west of the points: its rays climb half a metre east per metre
    source = Pose.from_center(np.diag([1.0, -1.0, -1.0]), np.array([-50.0, 0.0, 100.0]))
    project = _projector(camera, source, local)
    X_enu = np.array([[0.0, 0.0, 0.0], [10.0, 20.0, 5.0]])
    X = local.crs_from_enu(X_enu)
    d = line_of_sight(project, X)
    np.testing.assert_allclose(d[:, 2], 1.0)
    np.testing.assert_allclose(project(X + d), project(X), atol=1e-6)
    # the ray from the camera (-50, 0, 100) to (0, 0, 0): -0.5 m east per metre up (in
    # ENU metres; the CRS's are UTM's, 0.9996 of them)
    up = (source.center - X_enu) / (source.center - X_enu)[:, 2:]
    np.testing.assert_allclose(up[0], [-0.5, 0.0, 1.0])
    np.testing.assert_allclose(d, local.crs_from_enu(X_enu + up) - X, atol=1e-5)


def test_a_dem_error_moves_the_truth_along_the_epipolar_line_only():
    from pipelines.real_geometry import line_of_sight

    camera = Camera(1000, 800, 1000.0)
    local = LocalFrame("EPSG:32633", np.array([500000.0, 5800000.0, 0.0]))
    source = Pose.from_center(np.diag([1.0, -1.0, -1.0]), np.array([-50.0, 0.0, 100.0]))
    target = Pose.from_center(np.diag([1.0, -1.0, -1.0]), np.array([50.0, 30.0, 120.0]))
    case = RealCase("test", np.zeros((800, 1000), np.uint8), camera, target, local, None, None,
                    0.0, 2.0, 0.0, reference_los=lambda X: line_of_sight(
                        _projector(camera, source, local), X))
    X = np.array([[0.0, 0.0, 0.0], [10.0, 20.0, 5.0]])
    per_m = case.epipolar_at(local.crs_from_enu(X), X)
    # the feature the reference shows at X, if the DEM there is 1 m too low, is on the
    # source ray 1 m up: where its image in the frame moves
    up = (source.center - X) / (source.center - X)[:, 2:]
    np.testing.assert_allclose(camera.project(X + up, target) - camera.project(X, target),
                               per_m, rtol=1e-4)
    # and without a line of sight there is no epipolar vector, not a guessed one
    flat = RealCase("flat", np.zeros((800, 1000), np.uint8), camera, target, local, None, None,
                    0.0, 2.0, 0.0)
    assert np.isnan(flat.epipolar_at(local.crs_from_enu(X), X)).all()
