"""The landmark database format: round trip, CRS handling, bad files."""

from __future__ import annotations

import json

import numpy as np
import pytest

from aerial_ldp.errors import DataFileError, InputError
from aerial_ldp.frontend import LandmarkDatabase


def test_database_round_trip(tmp_path, database):
    path = database.save(tmp_path / "db")
    assert path.name == "db.geojson" and (tmp_path / "db.chips.npz").exists()
    back = LandmarkDatabase.load(path)
    assert back.crs == database.crs
    np.testing.assert_array_equal(back.ids, database.ids)
    np.testing.assert_allclose(back.xyz, database.xyz)
    np.testing.assert_array_equal(back.chips, database.chips)
    np.testing.assert_allclose(back.chip_affine, database.chip_affine)
    np.testing.assert_allclose(back.uniqueness, database.uniqueness)


def test_database_geojson_is_a_feature_collection_with_crs(tmp_path, database):
    doc = json.loads(database.save(tmp_path / "db.geojson").read_text())
    assert doc["type"] == "FeatureCollection"
    assert "32610" in doc["crs"]["properties"]["name"]
    feat = doc["features"][0]
    assert feat["geometry"]["type"] == "Point" and len(feat["geometry"]["coordinates"]) == 3
    assert {"id", "chip_gsd", "texture", "uniqueness", "chip_affine"} <= feat["properties"].keys()


def test_database_reprojected_on_read_keeps_enu_positions(tmp_path, database, scene):
    path = database.save(tmp_path / "db")
    geo = LandmarkDatabase.load(path, crs="EPSG:4979")
    assert geo.crs.to_epsg() == 4979
    assert np.all(np.abs(geo.xyz[:, 0] + 122) < 2)  # longitudes near Menlo Park
    np.testing.assert_allclose(geo.points_enu(scene.frame), database.points_enu(scene.frame),
                               atol=1e-3)
    np.testing.assert_allclose(geo.chip_affine_enu(scene.frame),
                               database.chip_affine_enu(scene.frame), atol=1e-4)


def test_database_without_crs_is_an_error_naming_the_file(tmp_path, database):
    path = database.save(tmp_path / "db")
    doc = json.loads(path.read_text())
    del doc["crs"]
    del doc["aerial_ldp"]["crs_wkt"]
    path.write_text(json.dumps(doc))
    with pytest.raises(DataFileError, match="db.geojson.*no CRS"):
        LandmarkDatabase.load(path)


def test_database_missing_chip_archive_is_an_error(tmp_path, database):
    path = database.save(tmp_path / "db")
    (tmp_path / "db.chips.npz").unlink()
    with pytest.raises(DataFileError, match="db.chips.npz"):
        LandmarkDatabase.load(path)


def test_database_corrupt_json_is_an_error(tmp_path):
    path = tmp_path / "bad.geojson"
    path.write_text("{ not json")
    with pytest.raises(DataFileError, match="bad.geojson"):
        LandmarkDatabase.load(path)


def test_database_constructor_requires_crs(database):
    with pytest.raises(InputError, match="`crs`"):
        LandmarkDatabase(database.ids, database.xyz, None, database.chips,
                         database.chip_affine, 0.5, 0.0, 0.0)


@pytest.mark.parametrize("name", ["db.gpkg", "db.geojson"])
def test_the_landmarks_height_sigma_survives_both_layouts_and_an_old_database_reads_zero(
        tmp_path, database, name):
    sigma = np.linspace(0.0, 1.0, len(database))
    db = LandmarkDatabase(database.ids, database.xyz, database.crs, database.chips,
                          database.chip_affine, database.chip_gsd, database.texture,
                          database.uniqueness, dict(database.meta), sigma)
    back = LandmarkDatabase.load(db.save(tmp_path / name))
    np.testing.assert_allclose(back.height_sigma_m, sigma)
    np.testing.assert_allclose(back.subset([2, 0]).height_sigma_m, sigma[[2, 0]])
    # a database of before: no such column or property
    old = tmp_path / "old.geojson"
    doc = json.loads(db.save(old).read_text())
    for f in doc["features"]:
        del f["properties"]["height_sigma_m"]
    old.write_text(json.dumps(doc))
    assert not LandmarkDatabase.load(old).height_sigma_m.any()
