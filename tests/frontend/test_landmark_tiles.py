"""Tiled landmark selection: the same landmarks as the whole-ortho one, resumable, GeoPackage."""

from __future__ import annotations

import numpy as np
import pytest
import rasterio
from rasterio.transform import from_origin

from aerial_ldp.errors import DataFileError, InputError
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
    np.testing.assert_allclose(a.height_sigma_m, b.height_sigma_m, atol=1e-6)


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


def test_the_deeper_round_for_cells_left_empty_is_the_same_tiled_as_whole(files):
    # 2 candidates per cell, then 12 where both have look-alikes (a strict 0.4): a
    # second round in many cells, scored by the tiles that hold its candidates once
    # every tile's are known
    root, ortho, dem = files
    shallow = LandmarkOptions(**{**OPTIONS.__dict__, "count": 300, "candidates_per_cell": 2,
                                 "deeper_per_cell": 12, "max_ambiguity": 0.4})
    only = LandmarkOptions(**{**shallow.__dict__, "deeper_per_cell": 2})
    a = select_landmarks(read_raster(ortho), read_raster(dem), options=shallow)
    b = select_landmarks(read_raster(ortho), read_raster(dem), options=only)
    assert len(a) > len(b)                                  # cells the first round left empty
    assert a.meta["candidates"]["tested"] > b.meta["candidates"]["tested"]
    path, _ = build_landmarks(ortho, root / "deeper.gpkg", dem=dem,
                              options=LandmarkOptions(**{**shallow.__dict__, "tile_px": 128}),
                              progress=False)
    tiled = LandmarkDatabase.load(path)
    _same(tiled, a)
    assert tiled.meta["candidates"] == a.meta["candidates"]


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


def test_the_rules_in_metres_hold_in_feet_and_degrees(files, tmp_path):
    # The same ortho in US survey feet (the same pixels) and in lon/lat (resampled): the
    # search radius and the relief limit are metres on the ground, not CRS units -- in
    # degrees a CRS-unit "3 ortho pixels" relief limit was 1e-5 m and a 20 m radius the
    # whole tile (60 x slower on a real ortho)
    from pyproj import CRS as ProjCRS
    from rasterio.warp import Resampling, calculate_default_transform, reproject

    _, ortho, dem = files
    with rasterio.open(ortho) as src:
        grey, profile, tf = src.read(1), src.profile, src.transform
    metric, _ = build_landmarks(ortho, tmp_path / "m.gpkg", dem=dem, options=OPTIONS,
                                progress=False)
    metric = LandmarkDatabase.load(metric)
    ft = 1200.0 / 3937.0  # the US survey foot
    us_ft = ProjCRS.from_proj4("+proj=utm +zone=10 +datum=WGS84 +units=us-ft +no_defs")
    feet = tmp_path / "ortho_ft.tif"
    profile.update(crs=us_ft, transform=rasterio.Affine(tf.a / ft, 0, tf.c / ft, 0, tf.e / ft,
                                                        tf.f / ft))
    with rasterio.open(feet, "w", **profile) as dst:
        dst.write(grey, 1)
    in_feet, _ = build_landmarks(feet, tmp_path / "ft.gpkg", dem=dem, options=OPTIONS,
                                 progress=False)
    in_feet = LandmarkDatabase.load(in_feet, crs=CRS)
    np.testing.assert_allclose(in_feet.xyz, metric.xyz, atol=1e-3)
    assert in_feet.meta["candidates"] == metric.meta["candidates"]
    lonlat = tmp_path / "ortho_ll.tif"
    with rasterio.open(ortho) as src:
        t, w, h = calculate_default_transform(src.crs, "EPSG:4326", src.width, src.height,
                                              *src.bounds)
        # the reprojected ortho's corners are no data: tagged, as gdalwarp -dstnodata does
        # (untagged, its collar of 0 is refused: test_an_untagged_collar_is_refused_...)
        profile = {**src.profile, "crs": "EPSG:4326", "transform": t, "width": w, "height": h,
                   "nodata": 0}
        with rasterio.open(lonlat, "w", **profile) as dst:
            reproject(rasterio.band(src, 1), rasterio.band(dst, 1), dst_transform=t,
                      dst_crs="EPSG:4326", resampling=Resampling.bilinear, dst_nodata=0)
    in_degrees, _ = build_landmarks(lonlat, tmp_path / "ll.gpkg", dem=dem, options=OPTIONS,
                                    progress=False)
    in_degrees = LandmarkDatabase.load(in_degrees, crs=CRS)
    got, want = in_degrees.meta["candidates"], metric.meta["candidates"]
    assert got["max_relief_m"] == pytest.approx(want["max_relief_m"], rel=0.02)
    assert len(in_degrees) == len(metric)
    # resampled, so not the same pixels; about half the same places on the ground
    d = np.linalg.norm(in_degrees.xyz[:, None, :2] - metric.xyz[None, :, :2], axis=2).min(axis=1)
    assert np.mean(d < 2.0) > 0.35, np.sort(d)  # 0.48 measured


@pytest.mark.parametrize("kind", ["alpha", "mask band"])
def test_an_alpha_or_mask_band_is_honoured_like_nodata(files, tmp_path, kind):
    # OpenDroneMap writes its orthophoto as RGBA: the alpha band, not a nodata value, says
    # where there is no data; here the left third is masked out but keeps its texture, so
    # only the mask can keep landmarks (and their chips) off it
    _, ortho, dem = files
    with rasterio.open(ortho) as src:
        grey, profile = src.read(1), src.profile
    keep = np.ones(grey.shape, bool)
    keep[:, :300] = False
    path = tmp_path / f"ortho_{kind.replace(' ', '_')}.tif"
    if kind == "alpha":
        profile.update(count=4, photometric="RGB", alpha="YES")
        with rasterio.open(path, "w", **profile) as dst:
            dst.write(np.stack([grey, grey, grey, np.where(keep, 255, 0).astype(np.uint8)]))
    else:
        profile.update(count=3, photometric="RGB")
        with rasterio.Env(GDAL_TIFF_INTERNAL_MASK=True), rasterio.open(path, "w", **profile) as dst:
            dst.write(np.stack([grey, grey, grey]))
            dst.write_mask(keep)
    tiled, _ = build_landmarks(path, tmp_path / "t.gpkg", dem=dem, options=OPTIONS,
                               progress=False)
    tiled = LandmarkDatabase.load(tiled)
    whole = select_landmarks(read_raster(path), read_raster(dem), options=OPTIONS)
    with rasterio.open(path) as src:
        inv = ~src.transform
    for db in (tiled, whole):
        cols, _ = inv * (db.xyz[:, 0], db.xyz[:, 1])
        # every chip wholly on data: its left edge right of the masked third
        assert len(db) > 20 and np.all(cols - OPTIONS.chip_px / 2 >= 300), np.sort(cols)[:5]


def test_an_untagged_collar_is_refused_and_given_its_nodata_it_holds_no_landmark(files, tmp_path):
    # a mosaic warped without -dstnodata: its data inside a black collar, no nodata tagged;
    # taken as image, the collar's edge is the strongest "corner" of the chips on it
    _, ortho, dem = files
    with rasterio.open(ortho) as src:
        grey, profile = src.read(1), src.profile
    rows, cols = np.mgrid[:900, :900]
    inside = (rows + cols > 300) & (cols - rows < 600)  # two corners cut off at 45 deg
    path = tmp_path / "collar.tif"
    with rasterio.open(path, "w", **{**profile, "nodata": None}) as dst:
        dst.write(np.where(inside, np.maximum(grey, 1), 0).astype(np.uint8), 1)
    with pytest.raises(DataFileError, match=r"collar\.tif.*tags no nodata.*is 0 in regions "
                                            r"that touch its edge.*--ortho-nodata 0"):
        build_landmarks(path, tmp_path / "refused.gpkg", dem=dem, options=OPTIONS,
                        progress=False)
    as_image = LandmarkDatabase.load(build_landmarks(
        path, tmp_path / "image.gpkg", dem=dem, ortho_nodata="none", options=OPTIONS,
        progress=False)[0])
    given = LandmarkDatabase.load(build_landmarks(
        path, tmp_path / "given.gpkg", dem=dem, ortho_nodata=0, options=OPTIONS,
        progress=False)[0])
    on_collar = [int(np.sum(np.any(np.asarray(db.chips) == 0, axis=(1, 2)))) for db in
                 (as_image, given)]
    assert on_collar[0] > 0 and on_collar[1] == 0, on_collar
    assert len(given) > 20
    # the whole-ortho selection refuses it too, and with the Raster's nodata is the tiled one
    from dataclasses import replace

    with pytest.raises(DataFileError, match="set the Raster's nodata to 0"):
        select_landmarks(read_raster(path), read_raster(dem), options=OPTIONS)
    _same(given, select_landmarks(replace(read_raster(path), nodata=0.0), read_raster(dem),
                                  options=OPTIONS))
    with pytest.raises(InputError, match="a number or 'none'"):
        build_landmarks(path, tmp_path / "bad.gpkg", dem=dem, ortho_nodata="zero",
                        options=OPTIONS, progress=False)


@pytest.mark.parametrize("dtype, nodata", [("float32", -9999.0), ("uint16", 65535.0),
                                           ("float32", float("nan"))])
def test_a_non_uint8_ortho_is_stretched_over_its_data_and_its_nodata_is_no_data(
        files, tmp_path, dtype, nodata):
    # a float or 16-bit ortho with its no-data third at -9999, 65535 or NaN: the grey
    # stretch (0.5 / 99.5 %) must come from the data alone (with the nodata cells in it the
    # chips were all 254-255, or 14 grey levels), and NaN, which equals nothing, is no data
    _, ortho, dem = files
    with rasterio.open(ortho) as src:
        grey, profile = src.read(1), src.profile
    data = grey.astype(dtype) * (16 if dtype == "uint16" else 1.0 / 255)
    data[:, :300] = nodata
    path = tmp_path / "ortho.tif"
    profile.update(dtype=dtype, nodata=nodata)
    with rasterio.open(path, "w", **profile) as dst:
        dst.write(data, 1)
    tiled, _ = build_landmarks(path, tmp_path / "t.gpkg", dem=dem, options=OPTIONS,
                               progress=False)
    tiled = LandmarkDatabase.load(tiled)
    whole = select_landmarks(read_raster(path), read_raster(dem), options=OPTIONS)
    inv = ~profile["transform"]
    for db in (tiled, whole):
        cols, _ = inv * (db.xyz[:, 0], db.xyz[:, 1])
        assert len(db) > 20 and np.all(cols - OPTIONS.chip_px / 2 >= 300), np.sort(cols)[:5]
        chips = np.asarray(db.chips)
        # the data's full range of grey levels, as the uint8 ortho's chips have
        assert np.ptp(chips) > 200 and len(np.unique(chips)) > 150


def test_a_paletted_ortho_is_read_through_its_colour_table(files, tmp_path):
    # a paletted ortho's values are indices, not grey levels: here the table reverses and
    # scrambles the grey levels, so read as indices its texture would be another image
    _, ortho, dem = files
    with rasterio.open(ortho) as src:
        grey, profile = src.read(1), src.profile
    perm = np.random.default_rng(0).permutation(256).astype(np.uint8)
    inverse = np.argsort(perm).astype(np.uint8)  # index i shows grey perm[i]
    path = tmp_path / "paletted.tif"
    profile.update(photometric="palette")
    with rasterio.open(path, "w", **profile) as dst:
        dst.write(inverse[grey], 1)
        dst.write_colormap(1, {i: (int(perm[i]),) * 3 + (255,) for i in range(256)})
    # the same as the RGB ortho of those colours
    rgb = tmp_path / "rgb.tif"
    with rasterio.open(rgb, "w", **{**profile, "count": 3, "photometric": "RGB"}) as dst:
        dst.write(np.stack([grey] * 3))
    np.testing.assert_array_equal(read_raster(path).data, read_raster(rgb).data)
    got = select_landmarks(read_raster(path), read_raster(dem), options=OPTIONS)
    want = select_landmarks(read_raster(rgb), read_raster(dem), options=OPTIONS)
    assert len(want) == OPTIONS.count
    _same(got, want)
    tiled, _ = build_landmarks(path, tmp_path / "t.gpkg", dem=dem, options=OPTIONS,
                               progress=False)
    _same(LandmarkDatabase.load(tiled), want)
    # a paletted DEM: colour indices are no heights
    dem_path = tmp_path / "dem_paletted.tif"
    with rasterio.open(dem_path, "w", **profile) as dst:
        dst.write(inverse[grey], 1)
        dst.write_colormap(1, {i: (i, i, i, 255) for i in range(256)})
    with pytest.raises(DataFileError, match="paletted.*colour indices, not heights"):
        read_raster(dem_path, what="DEM")


def test_a_dem_coarser_than_the_feature_patch_is_said(files, tmp_path):
    # a 30 m national DEM under a sub-metre ortho: the relief rule cannot see a roof
    from aerial_ldp.errors import AerialLDPWarning

    _, ortho, dem = files
    with rasterio.open(dem) as src:
        z, profile = src.read(1), src.profile
    coarse = tmp_path / "coarse.tif"
    t = profile["transform"]
    profile.update(width=z.shape[1] // 20, height=z.shape[0] // 20,
                   transform=rasterio.Affine(t.a * 20, 0, t.c, 0, t.e * 20, t.f))
    with rasterio.open(coarse, "w", **profile) as dst:
        dst.write(z[10::20, 10::20], 1)
    with rasterio.open(ortho) as src:
        patch = OPTIONS.feature_px * src.res[0]
    said = rf"DEM `.*coarse.tif` has 100 m cells, wider than the {patch:.3g} m feature patch"
    with pytest.warns(AerialLDPWarning, match=said):
        build_landmarks(ortho, tmp_path / "t.gpkg", dem=coarse, options=OPTIONS, progress=False)
    with pytest.warns(AerialLDPWarning, match=said):
        select_landmarks(read_raster(ortho), read_raster(coarse), options=OPTIONS)


def test_the_tiled_builder_scales_the_sizes_for_the_frames_as_the_whole_ortho_does(tmp_path):
    scene = make_scene(tmp_path, seed=3)
    options = LandmarkOptions(count=120, frame_gsd_m=0.3, tile_px=256)
    path, n = build_landmarks(scene.ortho_path, tmp_path / "db.gpkg", dem=scene.dem_path,
                              options=options, progress=False)
    tiled = LandmarkDatabase.load(path)
    whole = select_landmarks(read_raster(scene.ortho_path), read_raster(scene.dem_path),
                             options=options)
    assert tiled.chip_px == whole.chip_px == 77
    assert tiled.meta["sizes"] == whole.meta["sizes"]
    np.testing.assert_allclose(tiled.xyz, whole.xyz)
