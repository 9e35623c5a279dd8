"""The local ENU conversion against GeographicLib's CartConvert (<= 1 mm)."""

import shutil
import subprocess

import numpy as np
import pytest

from aerial_ldp.geo.crs import reproject
from aerial_ldp.geo.frame import LocalFrame

LAT0, LON0, H0 = 37.45, -122.18, 30.0


def _cartconvert(lat_lon_h: np.ndarray) -> np.ndarray:
    exe = shutil.which("CartConvert")
    assert exe, "CartConvert missing: install the Debian package geographiclib-tools (make test does)"
    text = "\n".join(f"{lat:.12f} {lon:.12f} {h:.6f}" for lat, lon, h in lat_lon_h) + "\n"
    out = subprocess.run([exe, "-l", str(LAT0), str(LON0), str(H0), "-p", "9"], input=text,
                         capture_output=True, text=True, check=True).stdout
    return np.array([[float(v) for v in line.split()] for line in out.strip().splitlines()])


@pytest.fixture(scope="module")
def points():
    rng = np.random.default_rng(6)
    lat = LAT0 + rng.uniform(-0.05, 0.05, 40)
    lon = LON0 + rng.uniform(-0.06, 0.06, 40)
    h = rng.uniform(-50, 3000, 40)
    return np.column_stack([lat, lon, h])


def test_enu_geodetic_frame_matches_cartconvert_to_1mm(points):
    frame = LocalFrame("EPSG:4979", [LON0, LAT0, H0])
    ours = frame.enu_from_crs(points[:, [1, 0, 2]])
    ref = _cartconvert(points)
    assert np.max(np.abs(ours - ref)) <= 1e-3


def test_enu_utm_frame_matches_cartconvert_to_1mm(points):
    origin = reproject([[LON0, LAT0, H0]], "EPSG:4979", "EPSG:32610")[0]
    frame = LocalFrame("EPSG:32610", origin)
    utm = reproject(points[:, [1, 0, 2]], "EPSG:4979", "EPSG:32610")
    ours = frame.enu_from_crs(utm)
    ref = _cartconvert(points)
    assert np.max(np.abs(ours - ref)) <= 1e-3


def test_enu_round_trip_through_crs_is_exact(points):
    origin = reproject([[LON0, LAT0, H0]], "EPSG:4979", "EPSG:32610")[0]
    frame = LocalFrame("EPSG:32610", origin)
    enu = _cartconvert(points)
    back = frame.enu_from_crs(frame.crs_from_enu(enu))
    assert np.max(np.abs(back - enu)) <= 1e-6
