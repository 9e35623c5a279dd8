import numpy as np
import pytest

from aerial_ldp.errors import CRSMismatchError, InputError
from aerial_ldp.geo.crs import as_crs, crs_label, enu_from_grid_at, reproject, require_crs
from aerial_ldp.geo.frame import LocalFrame


def test_reproject_lonlat_first_whatever_the_crs_axis_order():
    # EPSG:4326 is officially lat, lon; always_xy keeps lon first
    utm = reproject([[-122.18, 37.45]], "EPSG:4326", "EPSG:32610")[0]
    assert 560000 < utm[0] < 600000 and 4100000 < utm[1] < 4200000
    back = reproject([utm], "EPSG:32610", "EPSG:4326")[0]
    assert np.allclose(back, [-122.18, 37.45], atol=1e-9)


def test_reproject_keeps_heights_for_3d_points():
    p = reproject([[-122.18, 37.45, 123.0]], "EPSG:4979", "EPSG:32610")
    assert p.shape == (1, 3) and abs(p[0, 2] - 123.0) < 1e-6


def test_require_crs_missing_is_a_crs_error_naming_the_input():
    with pytest.raises(CRSMismatchError, match="`landmarks` has no CRS"):
        require_crs(None, "landmarks")


def test_as_crs_invalid_names_the_argument():
    with pytest.raises(InputError, match="`dem_crs` is not a valid CRS"):
        as_crs("EPSG:999999", "dem_crs")


def test_crs_label_prefers_epsg_codes():
    assert crs_label("EPSG:32610") == "EPSG:32610"


def test_enu_from_grid_at_origin_has_the_frame_grid_convergence():
    frame = LocalFrame("EPSG:32610", [600000.0, 4145000.0, 30.0])  # east of the central meridian
    R = enu_from_grid_at(frame, frame.origin)
    gamma = np.arctan2(R[0, 1], R[1, 1])  # azimuth of grid north in ENU
    assert gamma == pytest.approx(frame.grid_convergence(), abs=1e-6)
    assert gamma > 0  # grid north lies east of true north east of the central meridian
    assert np.allclose(R.T @ R, np.eye(3), atol=1e-12)


def test_geo_package_exports_resolve():
    import aerial_ldp.geo as geo

    assert all(getattr(geo, name) is not None for name in geo.__all__)
