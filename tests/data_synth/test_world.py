"""Worlds: procedural content, GeoTIFF round trip, a user's ortho, bad input."""

import json

import numpy as np
import pytest
import rasterio
from rasterio.transform import from_origin

from aerial_ldp.errors import DataFileError, InputError
from data_synth.world import World, make_world, world_from_ortho


def test_make_world_round_trip_through_rasterio(tmp_path):
    w = make_world(tmp_path / "w", size_m=(300.0, 200.0), gsd_m=0.5, dem_cell_m=2.0,
                   relief_m=20.0, seed=4)
    back = World.load(tmp_path / "w")
    np.testing.assert_array_equal(back.ortho, w.ortho)
    np.testing.assert_array_equal(back.dem, w.dem)
    assert back.crs == w.crs == "EPSG:32610"
    assert back.ortho_transform == w.ortho_transform
    assert back.bounds == pytest.approx(w.bounds)
    np.testing.assert_allclose(back.frame.origin, w.frame.origin)
    with rasterio.open(tmp_path / "w" / "ortho.tif") as src:
        assert (src.count, src.dtypes[0], src.res) == (3, "uint8", (0.5, 0.5))
    with rasterio.open(tmp_path / "w" / "dem.tif") as src:
        assert (src.count, src.dtypes[0], src.res) == (1, "float32", (2.0, 2.0))
    doc = json.loads((tmp_path / "w" / "world.json").read_text())
    assert doc["seed"] == 4 and doc["crs"] == "EPSG:32610" and len(doc["bounds"]) == 4
    assert doc["sun"]["azimuth_deg"] == 160.0


def test_make_world_near_menlo_park_with_buildings_and_relief(small_world):
    l, b, r, t = small_world.bounds
    assert (r - l, t - b) == (400.0, 400.0)
    assert abs((l + r) / 2 - 570000) < 5 and abs((b + t) / 2 - 4145000) < 5
    lon, lat, _ = small_world.frame.origin_lonlat
    assert -122.3 < lon < -122.1 and 37.3 < lat < 37.6
    assert small_world.meta["generator"]["n_buildings"] > 5
    # the surface model holds the buildings: steps of several metres between cells
    assert np.abs(np.diff(small_world.dem, axis=1)).max() > 3.0
    assert small_world.dem.max() - small_world.dem.min() > 20.0
    # the scene origin sits on the surface at the world centre
    assert small_world.height_at([small_world.origin[:2]])[0] == pytest.approx(small_world.origin[2])


def test_make_world_is_reproducible_from_its_seed():
    a = make_world(None, size_m=(200.0, 200.0), gsd_m=1.0, seed=7)
    b = make_world(None, size_m=(200.0, 200.0), gsd_m=1.0, seed=7)
    c = make_world(None, size_m=(200.0, 200.0), gsd_m=1.0, seed=8)
    np.testing.assert_array_equal(a.ortho, b.ortho)
    assert not np.array_equal(a.ortho, c.ortho)


def test_make_world_rejects_bad_grids():
    with pytest.raises(InputError, match="`dem_cell_m`"):
        make_world(None, size_m=(100.0, 100.0), gsd_m=0.5, dem_cell_m=0.75)
    with pytest.raises(InputError, match="`size_m`"):
        make_world(None, size_m=(0.0, 100.0))


def _write_tif(path, data, crs="EPSG:32610", transform=None):
    data = np.asarray(data)
    bands = data[None] if data.ndim == 2 else data
    with rasterio.open(path, "w", driver="GTiff", width=bands.shape[2], height=bands.shape[1],
                       count=bands.shape[0], dtype=bands.dtype, crs=crs,
                       transform=transform or from_origin(570000, 4145000, 0.5, 0.5)) as dst:
        dst.write(bands)
    return path


def test_world_from_ortho_flat_and_with_a_dem_in_another_crs(tmp_path):
    rng = np.random.default_rng(0)
    ortho = _write_tif(tmp_path / "o.tif", rng.integers(0, 255, (3, 200, 300), dtype=np.uint8))
    flat = world_from_ortho(tmp_path / "flat", ortho, height_m=12.5)
    assert np.all(flat.dem == 12.5) and flat.origin[2] == pytest.approx(12.5)
    assert World.load(tmp_path / "flat").ortho.shape == (200, 300, 3)
    # a sloping DEM in NAD83 / UTM 10N covering more than the ortho
    yy, xx = np.mgrid[0:60, 0:80]
    dem = _write_tif(tmp_path / "d.tif", (100 + 0.5 * xx).astype(np.float32), crs="EPSG:26910",
                     transform=from_origin(569950, 4145050, 4.0, 4.0))
    w = world_from_ortho(None, ortho, dem)
    assert w.crs == "EPSG:32610"
    z = w.dem
    assert 100 < z.min() < z.max() < 140 and np.all(np.diff(z, axis=1) > 0)


def test_world_from_ortho_without_crs_names_the_file(tmp_path):
    path = tmp_path / "nocrs.tif"
    with rasterio.open(path, "w", driver="GTiff", width=10, height=10, count=1, dtype="uint8") as dst:
        dst.write(np.zeros((1, 10, 10), np.uint8))
    with pytest.raises(DataFileError, match="nocrs.tif.*no CRS"):
        world_from_ortho(None, path)


def test_world_from_ortho_dem_not_covering_names_the_dem(tmp_path):
    ortho = _write_tif(tmp_path / "o.tif", np.zeros((100, 100), np.uint8))
    dem = _write_tif(tmp_path / "small_dem.tif", np.zeros((5, 5), np.float32),
                     transform=from_origin(570000, 4145000, 2.0, 2.0))
    with pytest.raises(DataFileError, match="small_dem.tif.*does not cover"):
        world_from_ortho(None, ortho, dem)


def test_world_load_truncated_ortho_names_the_file(tmp_path):
    make_world(tmp_path / "w", size_m=(200.0, 200.0), gsd_m=0.5, seed=1)
    path = tmp_path / "w" / "ortho.tif"
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 3])
    with pytest.raises(DataFileError, match="ortho.tif"):
        World.load(tmp_path / "w")


def test_world_load_garbage_dem_and_missing_world(tmp_path):
    make_world(tmp_path / "w", size_m=(200.0, 200.0), gsd_m=1.0, seed=1)
    (tmp_path / "w" / "dem.tif").write_bytes(b"II*\x00 not really a tiff")
    with pytest.raises(DataFileError, match="dem.tif"):
        World.load(tmp_path / "w")
    with pytest.raises(DataFileError, match="world.json"):
        World.load(tmp_path / "nothing")


def test_world_from_ortho_in_lon_lat_goes_to_its_utm_zone(tmp_path):
    rng = np.random.default_rng(1)
    # ~ 180 x 110 m near Menlo Park at ~0.5 m, in EPSG:4326
    ortho = _write_tif(tmp_path / "geo.tif", rng.integers(0, 255, (3, 220, 400), dtype=np.uint8),
                       crs="EPSG:4326", transform=from_origin(-122.21, 37.45, 5e-6, 5e-6))
    w = world_from_ortho(tmp_path / "w", ortho, height_m=10.0)
    assert w.crs == "EPSG:32610"
    assert 0.3 < w.gsd_m < 0.6
    l, b, r, t = w.bounds
    assert 150 < r - l < 220 and 90 < t - b < 140
    assert World.load(tmp_path / "w").meta["generator"]["ortho_crs"] == "EPSG:4326"
