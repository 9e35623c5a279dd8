import numpy as np
import pytest
from pyproj import Geod

from aerial_ldp.errors import InputError
from aerial_ldp.geo.geodesy import direct, inverse


def test_geodesy_inverse_matches_pyproj_geod():
    a = np.array([[-122.18, 37.45], [0.0, 0.0]])
    b = np.array([[-122.10, 37.50], [1.0, 1.0]])
    line = inverse(a, b)
    az, _, dist = Geod(ellps="WGS84").inv(a[:, 0], a[:, 1], b[:, 0], b[:, 1])
    assert np.allclose(line.distance_m, dist, atol=1e-6)
    assert np.allclose(line.azimuth1_deg, az, atol=1e-9)


def test_geodesy_one_degree_of_latitude_at_the_equator():
    line = inverse([[0.0, 0.0]], [[0.0, 1.0]])
    assert line.distance_m[0] == pytest.approx(110574.3886, abs=1e-3)
    assert line.azimuth1_deg[0] == pytest.approx(0.0, abs=1e-12)


def test_geodesy_direct_inverts_inverse():
    p = [[-122.18, 37.45]]
    q = direct(p, 57.0, 12345.0)
    line = inverse(p, q)
    assert line.distance_m[0] == pytest.approx(12345.0, abs=1e-6)
    assert line.azimuth1_deg[0] == pytest.approx(57.0, abs=1e-9)


def test_geodesy_rejects_latitudes_beyond_the_pole():
    with pytest.raises(InputError, match="`lonlat1`"):
        inverse([[0.0, 91.0]], [[0.0, 0.0]])
