import numpy as np
import pytest

from aerial_ldp.errors import CRSMismatchError, InputError
from aerial_ldp.geo.crs import (as_crs, crs_label, enu_from_grid_at, reproject, require_crs,
                                 units_label)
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


def test_heights_of_a_compound_crs_are_its_vertical_ones_and_a_2d_crs_is_ellipsoidal():
    from aerial_ldp.geo.crs import height_label, vertical_of, with_vertical

    assert vertical_of("EPSG:32610") is None and height_label(None) == "ellipsoidal"
    v = vertical_of("EPSG:32610+5773")
    assert v is not None and height_label(v) == "EPSG:5773"
    c = with_vertical("EPSG:32610+3855", v)  # the horizontal part kept, the heights swapped
    assert c.is_compound and height_label(vertical_of(c)) == "EPSG:5773"
    assert c.sub_crs_list[0].to_epsg() == 32610
    assert len(with_vertical("EPSG:32610", None).axis_info) == 3


def test_heights_are_converted_or_refused_never_passed_through():
    # EGM96 -> ellipsoidal needs PROJ's geoid grid: where it is missing the best operation
    # is PROJ's "ballpark" one, which passes the heights unchanged (tens of metres off)
    import warnings

    from pyproj.transformer import TransformerGroup

    from aerial_ldp.geo.crs import heights_transformer

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        has_grid = TransformerGroup("EPSG:4326+5773", "EPSG:4979").best_available
    if has_grid:
        t = heights_transformer("EPSG:4326+5773", "EPSG:4979", "here")
        # the geoid lies 17-18 m above the ellipsoid at 45 N, 7 E (EGM96)
        assert abs(t.transform(7.0, 45.0, 0.0)[2] - 0.0) > 10
    else:
        with pytest.raises(InputError, match=r"here: heights are EPSG:5773, and reaching "
                                             r"ellipsoidal heights needs the grid\(s\) "
                                             r"us_nga_egm96_15.tif"):
            heights_transformer("EPSG:4326+5773", "EPSG:4979", "here")
    # the same heights on both sides need no grid: a horizontal change only
    t = heights_transformer("EPSG:4326+5773", "EPSG:32632+5773", "here")
    x, y, z = t.transform(9.0, 45.0, 123.0)
    assert z == pytest.approx(123.0) and abs(x - 500000.0) < 1e-6
    # 2-D CRSs: ellipsoidal on both sides
    assert heights_transformer("EPSG:4326", "EPSG:32632", "here").transform(9.0, 45.0, 5.0)[2] \
        == pytest.approx(5.0)


@pytest.mark.parametrize("crs, units", [
    # a 2-D CRS in feet keeps ellipsoidal metres for Z: the file must say so
    ("EPSG:2227", "X, Y: US survey foot; Z: metre (ellipsoidal height)"),
    ("EPSG:2227+6360", "X, Y: US survey foot; Z: US survey foot (EPSG:6360 height)"),
    ("EPSG:32610+5773", "X, Y: metre; Z: metre (EPSG:5773 height)"),
    ("EPSG:4326", "X, Y (longitude, latitude): degree; Z: metre (ellipsoidal height)"),
])
def test_units_label_names_the_units_of_x_y_and_z(crs, units):
    assert units_label(crs) == units


def test_a_pixel_in_metres_on_the_ground_whatever_the_projection_or_its_units():
    from pyproj import Transformer
    from rasterio.transform import from_origin

    from aerial_ldp.geo.crs import ground_pixel_m

    # UTM: as stated (its scale, within 0.1 % of 1, is not worth a landmark rule)
    assert ground_pixel_m(from_origin(300000.0, 5.5e6, 0.25, 0.25), "EPSG:32632",
                          (1000, 1000)) == 0.25
    # Web Mercator at 50 deg N: its metres are 1 / cos(50 deg) of the ground's
    x, y = Transformer.from_crs(4326, 3857, always_xy=True).transform(8.0, 50.0)
    got = ground_pixel_m(from_origin(x, y, 0.25, 0.25), "EPSG:3857", (1000, 1000))
    assert abs(got - 0.25 * np.cos(np.radians(50.0))) < 1e-4
    # US survey feet: the unit's metres
    feet = ground_pixel_m(from_origin(6e6, 2e6, 1.0, 1.0), "EPSG:2227", (100, 100))
    assert abs(feet - 1200.0 / 3937.0) < 1e-6
