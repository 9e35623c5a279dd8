import numpy as np
import pytest
from affine import Affine
from pyproj import CRS

from aerial_ldp.camera import Camera, Pose, rotation_from_heading_pitch_roll
from aerial_ldp.geo.dem import Dem
from aerial_ldp.geo.footprint import border_pixels, footprint, intersect_dem
from aerial_ldp.geo.frame import LocalFrame

ORIGIN = np.array([570000.0, 4145000.0, 30.0])


def _flat_dem(height=30.0):
    return Dem(np.full((300, 300), height), Affine(10, 0, ORIGIN[0] - 1500, 0, -10, ORIGIN[1] + 1500),
               CRS.from_epsg(32610))


def _frame():
    return LocalFrame("EPSG:32610", ORIGIN)


def test_footprint_nadir_frame_is_the_expected_square():
    cam = Camera(400, 400, 400.0)
    pose = Pose.from_center(rotation_from_heading_pitch_roll([0, 0, 0]), [0, 0, 1000.0])
    fp = footprint(cam, pose, _flat_dem(), _frame())
    assert fp
    # half-width = H * (W / 2) / f = 500 m; Earth curvature lowers the plane by < 0.1 m
    corners = fp.points_enu[[0, 8, 16, 24]]
    assert np.allclose(np.abs(corners[:, :2]), 500.0, atol=0.2)
    assert fp.area_m2 == pytest.approx(1.0e6, rel=1e-3)
    # the top-left image corner of a north-up frame lies north-west
    assert corners[0, 0] < 0 < corners[0, 1]


@pytest.mark.parametrize("cam", [
    Camera(400, 300, 350.0),
    Camera.from_colmap("OPENCV", 400, 300, [350.0, 352.0, 201.0, 149.0, -0.15, 0.05, 1e-3, -1e-3]),
    Camera.from_colmap("RADIAL", 400, 300, [350.0, 201.0, 149.0, -0.12, 0.03])],
    ids=["pinhole", "opencv", "radial"])
def test_footprint_vertices_sit_on_the_dem(cam):
    # the footprint traces the real (distorted) border rays: they project back to the border
    pose = Pose.from_center(rotation_from_heading_pitch_roll(np.radians([30, 5, -3])),
                            [50, -20, 900.0])
    dem = Dem(30 + 5 * np.random.default_rng(1).random((300, 300)), _flat_dem().transform,
              CRS.from_epsg(32610))
    fp = footprint(cam, pose, dem, _frame())
    assert fp
    h = dem.height(fp.points_crs[:, 0], fp.points_crs[:, 1])
    assert np.max(np.abs(fp.points_crs[:, 2] - h)) < 0.01
    # and on the image border rays
    uv = cam.project(fp.points_enu, pose)
    assert np.max(np.abs(uv - border_pixels(cam))) < 1e-3


def test_footprint_with_the_horizon_in_view_is_falsy_with_a_reason():
    cam = Camera(400, 400, 400.0)
    pose = Pose.from_center(rotation_from_heading_pitch_roll(np.radians([0, -80, 0])),
                            [0, 0, 1000.0])
    fp = footprint(cam, pose, _flat_dem(), _frame())
    assert not fp and "miss the DEM" in fp.reason


def test_intersect_dem_ray_pointing_up_misses():
    hit = intersect_dem([0, 0, 1000.0], [[0, 0, 1.0], [0, 0, -1.0]], _flat_dem(), _frame())
    assert np.all(np.isnan(hit[0])) and abs(hit[1, 2]) < 0.01
