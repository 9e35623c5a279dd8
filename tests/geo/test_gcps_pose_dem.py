import numpy as np
import pytest
import rasterio
from affine import Affine

from aerial_ldp.camera import Pose, rotation_from_heading_pitch_roll
from aerial_ldp.errors import DataFileError, InputError
from aerial_ldp.geo.dem import Dem
from aerial_ldp.geo.frame import LocalFrame
from aerial_ldp.geo.gcps import ground_control_points
from aerial_ldp.geo.pose import geodetic_pose


def test_gcps_carry_pixel_and_ground_coordinates():
    g = ground_control_points([[10.5, 20.25]], [[570000.0, 4145000.0, 31.0]], ["lm7"])
    assert (g[0].col, g[0].row, g[0].x, g[0].y, g[0].z, g[0].id) == (10.5, 20.25, 570000.0,
                                                                      4145000.0, 31.0, "lm7")


def test_gcps_reject_mismatched_lengths():
    with pytest.raises(InputError, match="`points_crs`"):
        ground_control_points([[1, 2], [3, 4]], [[1, 2, 3]])


def test_geodetic_pose_nadir_north_up_at_the_origin():
    frame = LocalFrame("EPSG:32610", [600000.0, 4145000.0, 30.0])
    pose = Pose.from_center(rotation_from_heading_pitch_roll([0, 0, 0]), [0, 0, 1000.0])
    g = geodetic_pose(pose, frame)
    assert np.allclose(g.heading_pitch_roll, 0, atol=1e-9)
    # image top points to true north, which lies west of grid north by the convergence:
    # in the grid the camera is turned anticlockwise, i.e. kappa = +convergence
    assert g.grid_convergence == pytest.approx(frame.grid_convergence(), abs=1e-6)
    assert np.degrees(g.omega_phi_kappa[2]) == pytest.approx(np.degrees(g.grid_convergence), abs=1e-6)
    assert np.allclose(g.omega_phi_kappa[:2], 0, atol=1e-6)
    assert g.center_crs[2] == pytest.approx(1030.0, abs=0.2)
    assert g.lon_lat_h[1] == pytest.approx(37.45, abs=0.05)


def test_geodetic_pose_heading_refers_to_north_at_the_camera():
    frame = LocalFrame("EPSG:32610", [570000.0, 4145000.0, 30.0])
    # 5 km east the meridian leans towards the pole, i.e. west of the origin's
    # north by dlon * sin(lat) ~ 0.03 deg; a camera aligned with the origin's
    # north thus heads that much east of its own north
    R = rotation_from_heading_pitch_roll([0, 0, 0])
    g = geodetic_pose(Pose.from_center(R, [5000.0, 0, 1000.0]), frame)
    dlon = np.radians(g.lon_lat_h[0] - frame.origin_lonlat[0])
    expected = np.degrees(dlon * np.sin(np.radians(g.lon_lat_h[1])))
    assert np.degrees(g.heading_pitch_roll[0]) == pytest.approx(expected, abs=2e-3)


def test_dem_from_file_reads_heights_and_refuses_a_file_without_crs(tmp_path):
    tr = Affine(2, 0, 1000, 0, -2, 2000)
    data = np.arange(12, dtype=np.float32).reshape(3, 4)
    with rasterio.open(tmp_path / "d.tif", "w", driver="GTiff", width=4, height=3, count=1,
                       dtype="float32", crs="EPSG:32610", transform=tr) as dst:
        dst.write(data, 1)
    dem = Dem.from_file(tmp_path / "d.tif")
    # the centre of cell (row 1, col 2) holds 6
    assert dem.height(1000 + 2.5 * 2, 2000 - 1.5 * 2) == pytest.approx(6.0)
    assert np.isnan(dem.height(0.0, 0.0))
    with rasterio.open(tmp_path / "n.tif", "w", driver="GTiff", width=4, height=3, count=1,
                       dtype="float32", transform=tr) as dst:
        dst.write(data, 1)
    with pytest.raises(DataFileError, match="no CRS"):
        Dem.from_file(tmp_path / "n.tif")
