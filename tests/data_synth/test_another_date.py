"""Two dates of one world: what changes, what stays, and the matcher on them."""

from __future__ import annotations

import numpy as np
import pytest
from pyproj import CRS

from aerial_ldp.frontend import LandmarkOptions, select_landmarks
from aerial_ldp.io.raster import Raster, to_gray
from data_synth.another_date import DateChange, make_two_dates, permanent_landmarks
from data_synth.world import make_world


@pytest.fixture(scope="module")
def two():
    return make_two_dates(size_m=(200.0, 200.0), seed=2)


def test_reference_is_make_worlds_ortho_plus_vehicles_softened():
    control = make_two_dates(size_m=(200.0, 200.0), seed=2,
                             change=DateChange.none())
    world = make_world(size_m=(200.0, 200.0), relief_m=20.0, seed=2)
    # no change: date A = date B = make_world's ortho
    np.testing.assert_array_equal(control.reference.ortho, world.ortho)
    np.testing.assert_array_equal(control.other.ortho, world.ortho)
    assert not control.impermanent.any()


def test_other_date_differs_where_marked_and_keeps_the_geometry(two):
    a = to_gray(two.reference.ortho).astype(float)
    b = to_gray(two.other.ortho).astype(float)
    np.testing.assert_array_equal(two.reference.dem, two.other.dem)
    assert two.reference.ortho_transform == two.other.ortho_transform
    assert 0.02 < two.impermanent.mean() < 0.9
    # the reference is softer than date B (effective resolution, same pixels)
    from aerial_ldp.frontend.resolution import blur_sigma_px
    assert blur_sigma_px(a) > blur_sigma_px(b) + 0.5
    # the sensor response changed the grey levels everywhere
    assert abs(np.median(b) - np.median(a)) > 5


def test_permanent_landmarks_exclude_the_changed_places(two):
    ref = two.reference
    crs = CRS.from_user_input(ref.crs)
    db = select_landmarks(Raster(to_gray(ref.ortho), ref.ortho_transform, crs),
                          Raster(ref.dem, ref.dem_transform, crs),
                          options=LandmarkOptions(count=60))
    perm = permanent_landmarks(two, db)
    assert perm.shape == (len(db),)
    assert 0 < perm.sum() < len(db)
    everything = permanent_landmarks(two, db, max_changed=1.0)
    assert everything.all()
