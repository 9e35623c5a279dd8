"""Tiled landmark selection: the same landmarks as the whole-ortho one, resumable, GeoPackage."""

from __future__ import annotations

import numpy as np
import pytest
import rasterio
from rasterio.transform import from_origin

from aerial_ldp.errors import DataFileError
from aerial_ldp.frontend import LandmarkDatabase, LandmarkOptions, select_landmarks
from aerial_ldp.frontend.landmark_tiles import build_landmarks, plan_tiles
from aerial_ldp.io.raster import read_raster
from tests.frontend._scene import CRS, ORIGIN, make_scene

OPTIONS = LandmarkOptions(count=60, search_radius_m=20.0)


class _Killed(Exception):
    pass


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """A 900 x 900 px ortho as a tiled GeoTIFF (64 px blocks) and a sloping DEM file."""
    root = tmp_path_factory.mktemp("tiles")
    scene = make_scene(root, size=900, seed=5)
    ortho = root / "ortho_tiled.tif"
    with rasterio.open(ortho, "w", driver="GTiff", width=900, height=900, count=1, dtype="uint8",
                       crs=CRS, transform=scene.transform, tiled=True, blockxsize=64,
                       blockysize=64, compress="deflate") as ds:
        ds.write(scene.ortho, 1)
    tf = from_origin(ORIGIN[0] - 300, ORIGIN[1] + 300, 5, 5)
    cols, rows = np.meshgrid(np.arange(120) + 0.5, np.arange(120) + 0.5)
    x, y = tf.c + tf.a * cols, tf.f + tf.e * rows
    z = 30 + 0.05 * (x - ORIGIN[0]) + 3 * np.sin((y - ORIGIN[1]) / 40.0)
    dem = root / "dem.tif"
    with rasterio.open(dem, "w", driver="GTiff", width=120, height=120, count=1, dtype="float32",
                       crs=CRS, transform=tf) as ds:
        ds.write(z.astype(np.float32), 1)
    return root, ortho, dem


@pytest.fixture(scope="module")
def whole(files):
    _, ortho, dem = files
    return select_landmarks(read_raster(ortho), read_raster(dem), options=OPTIONS)


def _same(a: LandmarkDatabase, b: LandmarkDatabase) -> None:
    np.testing.assert_array_equal(a.xyz[:, :2], b.xyz[:, :2])  # the same pixels, same order
    np.testing.assert_allclose(a.xyz[:, 2], b.xyz[:, 2], atol=1e-6)  # DEM windows vs whole DEM
    np.testing.assert_array_equal(np.asarray(a.chips), np.asarray(b.chips))
    np.testing.assert_array_equal(a.texture, b.texture)
    np.testing.assert_array_equal(a.uniqueness, b.uniqueness)
    np.testing.assert_allclose(a.chip_affine, b.chip_affine, atol=1e-6)


def test_plan_tiles_follow_the_blocks():
    tiles = plan_tiles((900, 1000), (64, 64), 200)
    assert {t.r1 - t.r0 for t in tiles} == {256, 900 - 3 * 256}
    assert all(t.c0 % 64 == 0 and t.r0 % 64 == 0 for t in tiles)
    covered = np.zeros((900, 1000), int)
    for t in tiles:
        covered[t.r0:t.r1, t.c0:t.c1] += 1
    assert np.all(covered == 1)


@pytest.mark.parametrize("tile_px", [128, 300])
def test_tiled_selection_equals_the_whole_ortho(files, whole, tile_px):
    root, ortho, dem = files
    assert len(whole) == OPTIONS.count
    opt = LandmarkOptions(**{**OPTIONS.__dict__, "tile_px": tile_px})
    path, n = build_landmarks(ortho, root / f"tiled_{tile_px}.gpkg", dem=dem, options=opt,
                              progress=False)
    tiled = LandmarkDatabase.load(path)
    assert n == len(tiled) == len(whole)
    # 128 px tiles: 64 tiles, every min-distance cell and search radius crosses borders
    _same(tiled, whole)
    # and the same account of the candidates (the CLI's note when a database is short)
    assert tiled.meta["candidates"] == whole.meta["candidates"]
    assert whole.meta["candidates"]["tested"] >= whole.meta["candidates"]["accepted"] >= n
    assert not (root / f"tiled_{tile_px}.gpkg.tiles").exists()  # work files removed


def test_tiled_run_resumes_from_tile_files(files, whole, monkeypatch):
    root, ortho, dem = files
    opt = LandmarkOptions(**{**OPTIONS.__dict__, "tile_px": 256})
    out = root / "resume.gpkg"
    import aerial_ldp.frontend.landmark_tiles as lt

    calls, killed = [], []
    real = lt.detect_tile

    def flaky(job):
        calls.append(job.tile.name)
        if len(calls) == 5 and not killed:
            killed.append(True)
            raise _Killed  # a kill after four tiles
        return real(job)

    monkeypatch.setattr(lt, "detect_tile", flaky)
    with pytest.raises(_Killed):
        build_landmarks(ortho, out, dem=dem, options=opt, progress=False)
    assert len(list((root / "resume.gpkg.tiles").glob("detect_*.npz"))) == 4
    calls.clear()
    path, _ = build_landmarks(ortho, out, dem=dem, options=opt, progress=False)
    assert len(calls) == 16 - 4  # the four finished tiles were skipped
    _same(LandmarkDatabase.load(path), whole)


def test_changed_options_do_not_reuse_tile_files(files):
    root, ortho, dem = files
    out = root / "changed.gpkg"
    opt = LandmarkOptions(**{**OPTIONS.__dict__, "tile_px": 256})
    work = root / "changed.gpkg.tiles"
    work.mkdir()
    (work / "plan.json").write_text('{"options": "other"}')
    (work / "detect_r0000_c0000.npz").write_bytes(b"stale")
    _, n = build_landmarks(ortho, out, dem=dem, options=opt, progress=False)
    assert n == OPTIONS.count


def test_gpkg_bbox_reads_only_the_landmarks_inside(files, whole):
    root, _, _ = files
    path = whole.save(root / "bbox.gpkg")
    x, y = whole.xyz[:, 0], whole.xyz[:, 1]
    box = (np.median(x), np.median(y), x.max() + 1, y.max() + 1)
    part = LandmarkDatabase.load(path, bbox=box)
    inside = (x >= box[0]) & (y >= box[1])
    assert 0 < len(part) < len(whole)
    np.testing.assert_array_equal(np.sort(part.ids), np.sort(whole.ids[inside]))
    order = np.searchsorted(whole.ids, part.ids)
    np.testing.assert_array_equal(part.chips, np.asarray(whole.chips)[order])
    full = LandmarkDatabase.load(path)
    assert isinstance(full.chips, np.memmap) or isinstance(full.chips.base, np.memmap)


def test_dem_outside_the_ortho_is_an_error_naming_it(files, tmp_path):
    _, ortho, _ = files
    far = tmp_path / "far.tif"
    with rasterio.open(far, "w", driver="GTiff", width=10, height=10, count=1, dtype="float32",
                       crs=CRS, transform=from_origin(ORIGIN[0] + 9000, ORIGIN[1], 10, 10)) as ds:
        ds.write(np.zeros((10, 10), np.float32), 1)
    with pytest.raises(DataFileError, match="far.tif"):
        build_landmarks(ortho, tmp_path / "x.gpkg", dem=far, options=OPTIONS, progress=False)


def test_non_uint8_ortho_is_stretched_once_for_all_tiles(files, tmp_path):
    root, ortho, dem = files
    with rasterio.open(ortho) as src:
        grey, profile = src.read(1), src.profile
    profile.update(dtype="float32")
    wide = tmp_path / "ortho_float.tif"
    with rasterio.open(wide, "w", **profile) as dst:
        dst.write(grey.astype(np.float32) * 3.7 + 10.0, 1)
    dbs = []
    for tile_px in (128, 4096):
        opt = LandmarkOptions(**{**OPTIONS.__dict__, "tile_px": tile_px})
        path, n = build_landmarks(wide, tmp_path / f"f{tile_px}.gpkg", dem=dem, options=opt,
                                  progress=False)
        dbs.append(LandmarkDatabase.load(path))
    assert len(dbs[0]) == OPTIONS.count
    _same(dbs[0], dbs[1])
    assert dbs[0].chips.dtype == np.uint8 and int(np.asarray(dbs[0].chips).max()) > 200
