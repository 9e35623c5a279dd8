"""The reference of the heights: the landmarks' (their DEM's), the navigation's and the DEM's.

A DEM in a compound CRS (EGM96, EGM2008 heights) gives the landmarks orthometric
heights; a navigation or a DEM in another reference is converted into them through
PROJ, or refused when that needs a geoid grid PROJ does not have: never passed through
as if the references were the same (tens of metres of height, silently).
"""

import json
import warnings

import numpy as np
import pytest
import rasterio
from pyproj.transformer import TransformerGroup

from aerial_ldp.errors import InputError
from aerial_ldp.frontend.database import LandmarkDatabase
from aerial_ldp.georef import GeorefOptions, georef_batch
from tests.georef.scene import MATCHER, make_scene


def _has_grid(src, dst) -> bool:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return TransformerGroup(src, dst).best_available


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    return make_scene(tmp_path_factory.mktemp("scene"), n_frames=1)


def _run(scene, out, *, landmarks=None, dem=None, nav=None):
    return georef_batch(scene.frames, landmarks=landmarks or scene.landmarks, camera=scene.camera,
                        nav=nav or scene.nav, out_dir=out, dem=dem or scene.dem, progress=False,
                        options=GeorefOptions(matcher=MATCHER, write_ortho=False))


def _retagged(dem, path, crs, scale=1.0):
    """``dem`` written again at ``path`` under ``crs`` (its heights times ``scale``)."""
    with rasterio.open(dem) as src:
        profile, z = src.profile, src.read(1)
    profile.update(crs=rasterio.crs.CRS.from_user_input(crs))
    with rasterio.open(path, "w", **profile) as dst:
        dst.write(z * scale, 1)
    return path


def _egm96_dem(scene, path):
    return _retagged(scene.dem, path, "EPSG:32610+5773")


def test_the_results_say_which_heights_their_centres_are_in(scene, tmp_path):
    summary = _run(scene, tmp_path / "out")
    assert summary.ok and summary.records[0].center["height_reference"] == "ellipsoidal"


def test_a_dem_of_other_heights_than_the_landmarks_is_converted_or_refused(scene, tmp_path):
    dem = _egm96_dem(scene, tmp_path / "egm96.tif")
    if _has_grid("EPSG:4326+5773", "EPSG:4979"):
        assert _run(scene, tmp_path / "out", dem=dem).ok
    else:
        with pytest.raises(InputError, match=r"DEM `.*egm96.tif`: heights are EPSG:5773, and "
                                             r"reaching ellipsoidal heights needs the grid"):
            _run(scene, tmp_path / "out", dem=dem)


def test_a_navigation_of_other_heights_than_the_landmarks_is_converted_or_refused(scene,
                                                                                  tmp_path):
    # landmarks on EGM96 heights (a DEM in EPSG:32610+5773), the navigation ellipsoidal
    db = LandmarkDatabase.load(scene.landmarks)
    db = LandmarkDatabase(db.ids, db.xyz, db.crs, db.chips, db.chip_affine, db.chip_gsd,
                          db.texture, db.uniqueness, {**db.meta, "height_reference": "EPSG:5773"})
    landmarks = db.save(tmp_path / "egm96.geojson")
    dem = _egm96_dem(scene, tmp_path / "egm96.tif")
    if _has_grid("EPSG:4979", "EPSG:4326+5773"):
        assert _run(scene, tmp_path / "out", landmarks=landmarks, dem=dem).ok
    else:
        with pytest.raises(InputError, match=r"navigation heights are ellipsoidal, and reaching "
                                             r"EPSG:5773 heights needs the grid"):
            _run(scene, tmp_path / "out", landmarks=landmarks, dem=dem)
    # a navigation on the same EGM96 heights (its frame's CRS says so): no grid needed
    nav = json.loads(scene.nav.read_text())
    nav["local_frame"]["crs"] = "EPSG:32610+5773"
    nav_path = tmp_path / "nav.json"
    nav_path.write_text(json.dumps(nav))
    summary = _run(scene, tmp_path / "same", landmarks=landmarks, dem=dem, nav=nav_path)
    assert summary.ok, [r.reason for r in summary.records]
    r = summary.records[0]
    assert r.center["height_reference"] == "EPSG:5773"
    np.testing.assert_allclose(r.pose_enu().center, scene.poses[r.frame].center, atol=1.0)


def test_a_database_records_the_heights_of_its_dem(tmp_path):
    from aerial_ldp.frontend import LandmarkOptions, select_landmarks
    from aerial_ldp.io.raster import read_raster
    from tests.frontend._scene import make_scene as make_ortho_scene

    s = make_ortho_scene(tmp_path, size=300)
    dem = _retagged(s.dem_path, tmp_path / "egm2008.tif", "EPSG:32610+3855")
    opt = LandmarkOptions(count=5, search_radius_m=20.0)
    plain = select_landmarks(read_raster(s.ortho_path), read_raster(s.dem_path), options=opt)
    db = select_landmarks(read_raster(s.ortho_path), read_raster(dem), options=opt)
    assert plain.meta["height_reference"] == "ellipsoidal"
    assert db.meta["height_reference"] == "EPSG:3855"
    np.testing.assert_allclose(db.xyz, plain.xyz)  # the DEM's own heights, not converted


def test_heights_in_feet_are_refused_not_taken_for_metres(scene, tmp_path):
    # NAVD88 in US survey feet (EPSG:6360), common for US DEMs: the landmarks' heights and
    # their ENU frame are metres
    from aerial_ldp.frontend import LandmarkOptions, select_landmarks
    from aerial_ldp.io.raster import read_raster
    from tests.frontend._scene import make_scene as make_ortho_scene

    s = make_ortho_scene(tmp_path, size=300)
    feet = _retagged(s.dem_path, tmp_path / "feet.tif", "EPSG:32610+6360", 1 / 0.3048006096)
    with pytest.raises(InputError, match=r"feet.tif`: its heights are in US survey foot "
                                         r"\(EPSG:6360\); give them in metres"):
        select_landmarks(read_raster(s.ortho_path), read_raster(feet),
                         options=LandmarkOptions(count=5, search_radius_m=20.0))
    with pytest.raises(InputError, match="US survey foot"):
        _run(scene, tmp_path / "out", dem=feet)
