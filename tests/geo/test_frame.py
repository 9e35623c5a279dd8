"""LocalFrame: CRS <-> local ENU."""

import numpy as np
import pytest

from aerial_ldp.geo import LocalFrame

ORIGIN = [570000.0, 4145000.0, 30.0]


def test_frame_origin_maps_to_zero():
    frame = LocalFrame("EPSG:32610", ORIGIN)
    np.testing.assert_allclose(frame.enu_from_crs([ORIGIN]), 0.0, atol=1e-6)


def test_frame_round_trip_sub_millimetre():
    rng = np.random.default_rng(0)
    frame = LocalFrame("EPSG:32610", ORIGIN)
    pts = np.array(ORIGIN) + rng.uniform([-3000, -3000, -50], [3000, 3000, 1500], (100, 3))
    np.testing.assert_allclose(frame.crs_from_enu(frame.enu_from_crs(pts)), pts, atol=1e-6)


def test_frame_up_is_up_and_distances_scaled_by_utm_factor():
    frame = LocalFrame("EPSG:32610", ORIGIN)
    up = frame.enu_from_crs([[ORIGIN[0], ORIGIN[1], ORIGIN[2] + 1000.0]])[0]
    np.testing.assert_allclose(up, [0, 0, 1000.0], atol=1e-6)
    # UTM grid distances differ from true distances by the point scale factor
    # (about 0.9996 near the central meridian): the ENU frame undoes it.
    east = frame.enu_from_crs([[ORIGIN[0] + 1000.0, ORIGIN[1], ORIGIN[2]]])[0]
    assert 1000.0 < np.hypot(east[0], east[1]) < 1000.0 / 0.9995


def test_frame_grid_convergence_sign_east_of_central_meridian():
    # Zone 10N central meridian is -123; the origin is at about -122.2, east of it,
    # where grid north lies east of true north.
    frame = LocalFrame("EPSG:32610", ORIGIN)
    assert 0.0 < np.degrees(frame.grid_convergence()) < 1.0


def test_frame_bad_arguments_name_themselves():
    with pytest.raises(ValueError, match="`crs`"):
        LocalFrame("EPSG:999999", ORIGIN)
    with pytest.raises(ValueError, match="`origin`"):
        LocalFrame("EPSG:32610", [1.0, 2.0])
    with pytest.raises(ValueError, match="`points`"):
        LocalFrame("EPSG:32610", ORIGIN).enu_from_crs([[np.nan, 0, 0]])
