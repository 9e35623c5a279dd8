"""Every batch and frame format read back by its real reader."""

import json
import warnings

import numpy as np
import pytest
import pycolmap
import rasterio
from affine import Affine

from aerial_ldp.camera import rotation_from_omega_phi_kappa
from aerial_ldp.errors import DataFileError
from aerial_ldp.geo.crs import reproject
from aerial_ldp.geo.gcps import ground_control_points
from aerial_ldp.geo.ortho import Ortho
from aerial_ldp.io.colmap_text import write_colmap_text
from aerial_ldp.io.geojson import (feature_collection, footprint_feature, read_feature_item,
                                   read_geojson, write_feature_collection, write_feature_items,
                                   write_geojson)
from aerial_ldp.io.geotiff import write_frame_gcps, write_ortho
from aerial_ldp.io.odm import read_gcp_list, write_gcp_list
from aerial_ldp.io.opk import read_opk, write_opk


def test_colmap_text_model_reads_back_in_pycolmap_with_the_same_poses(records, tmp_path):
    write_colmap_text(tmp_path / "colmap", records)
    rec = pycolmap.Reconstruction(str(tmp_path / "colmap"))
    ok = [r for r in records if r.ok]
    assert rec.num_images() == len(ok) and rec.num_cameras() == 1
    by_name = {im.name: im for im in rec.images.values()}
    for r in ok:
        im = by_name[r.image.split("/")[-1]]
        pose = im.cam_from_world()
        assert np.allclose(pose.rotation.matrix(), r.pose["R"], atol=1e-12)
        assert np.allclose(pose.translation, r.pose["t"], atol=1e-9)
        assert im.num_points3D == len(r.consensus_ids)
    cam = next(iter(rec.cameras.values()))
    assert (cam.width, cam.height) == (400, 300)
    assert np.allclose(cam.params, [380.0, 201.0, 149.5])
    # landmarks are the 3-D points, each once, at their ENU coordinates
    ids = dict(line.split() for line in (tmp_path / "colmap" / "landmark_ids.txt").read_text()
               .splitlines()[1:])
    enu = {m.id: m.point_enu for r in ok for m in r.matches}
    for pid, p in rec.points3D.items():
        assert np.allclose(p.xyz, enu[ids[str(pid)]], atol=1e-5)
    # reprojection through COLMAP's own camera gives our residuals back
    assert rec.compute_mean_reprojection_error() < 1.0


def test_colmap_text_model_writes_the_real_lens_model(records_opencv, tmp_path):
    write_colmap_text(tmp_path / "colmap", records_opencv)
    rec = pycolmap.Reconstruction(str(tmp_path / "colmap"))
    cam = next(iter(rec.cameras.values()))
    assert cam.model.name == "OPENCV"
    np.testing.assert_allclose(cam.params, [380.0, 382.0, 201.0, 149.5, -0.15, 0.05, 1e-3, -1e-3])
    # the raw pixels reproject through COLMAP's distorted camera to the noise (0.3 px);
    # through the same camera without its distortion they would miss by pixels
    pinhole = pycolmap.Camera(model="PINHOLE", width=400, height=300,
                              params=[380.0, 382.0, 201.0, 149.5])
    x_cam, xy = [], []
    for image in rec.images.values():
        for p2 in image.points2D:
            if p2.has_point3D():
                x_cam.append(image.cam_from_world() * rec.points3D[p2.point3D_id].xyz)
                xy.append(p2.xy)
    x_cam, xy = np.array(x_cam), np.array(xy)
    assert np.max(np.linalg.norm(cam.img_from_cam(x_cam) - xy, axis=1)) < 2.0
    assert np.max(np.linalg.norm(pinhole.img_from_cam(x_cam) - xy, axis=1)) > 5.0


def test_opk_text_has_the_metashape_layout_and_the_grid_angles(records, tmp_path):
    write_opk(tmp_path / "opk.txt", records)
    lines = (tmp_path / "opk.txt").read_text().splitlines()
    assert lines[0].startswith("# CoordinateSystem: WGS 84 / UTM zone 10N (EPSG::32610)")
    assert lines[1] == "# Units: X, Y: metre; Z: metre (ellipsoidal height)"
    assert lines[2] == "# Cameras (3)"
    assert lines[3].startswith("# PhotoID, X, Y, Z, Omega, Phi, Kappa, r11")
    parsed = read_opk(tmp_path / "opk.txt")
    assert list(parsed) == ["f0.tif", "f1.tif", "f2.tif"]
    for r in records[:3]:
        row = parsed[r.image.split("/")[-1]]
        assert np.allclose(row["xyz"], r.center["crs"], atol=1e-6)
        assert np.allclose(row["opk"], r.attitude["omega_phi_kappa"], atol=1e-7)
        # r = the M matrix: R_photo_from_grid, the transpose of Rx Ry Rz
        R_cam_from_grid = rotation_from_omega_phi_kappa(row["opk"], degrees=True)
        M = np.diag([1, -1, -1]) @ R_cam_from_grid
        assert np.allclose(row["M"], M, atol=1e-8)


def test_odm_gcp_list_lists_every_consensus_match_once(records, tmp_path):
    write_gcp_list(tmp_path / "gcp_list.txt", records)
    srs, rows = read_gcp_list(tmp_path / "gcp_list.txt")
    assert srs == "EPSG:32610"
    expected = sum(len(r.consensus_ids) for r in records if r.ok)
    assert len(rows) == expected
    keys = {(row["image"], row["id"]) for row in rows}
    assert len(keys) == expected
    m = records[0].consensus_matches()[0]
    row = next(x for x in rows if x["image"] == "f0.tif" and x["id"] == m.id)
    assert np.allclose(row["xyz"], m.point_crs, atol=1e-4)
    assert np.allclose(row["pixel"], m.pixel, atol=1e-3)


def test_geojson_footprint_is_rfc7946_lonlat_and_keeps_crs_vertices(tmp_path):
    pts = np.array([[569500.0, 4145500, 30], [570500, 4145500, 31], [570500, 4144500, 32],
                    [569500, 4144500, 33]])
    f = footprint_feature("f0", pts, "EPSG:32610", {"status": "ok"})
    write_geojson(tmp_path / "fp.geojson", feature_collection([f]))
    d = read_geojson(tmp_path / "fp.geojson")
    ring = np.array(d["features"][0]["geometry"]["coordinates"][0])
    assert np.allclose(ring[0], ring[-1]) and len(ring) == 5
    assert np.all(np.abs(ring[:, 0] + 122.2) < 0.1) and np.all(np.abs(ring[:, 1] - 37.45) < 0.1)
    back = reproject(ring[:-1], "EPSG:4979", "EPSG:32610")
    assert np.allclose(np.sort(back[:, 0]), np.sort(pts[:, 0]), atol=1e-3)
    # counter-clockwise exterior ring (signed area > 0)
    x, y = ring[:, 0], ring[:, 1]
    assert np.sum(x[:-1] * y[1:] - x[1:] * y[:-1]) > 0
    assert d["features"][0]["properties"]["coordinates_crs"][1] == pts[1].tolist()


def test_frame_geotiff_carries_the_consensus_gcps(records, tmp_path):
    r = records[0]
    cons = r.consensus_matches()
    gcps = ground_control_points([m.pixel for m in cons], [m.point_crs for m in cons],
                                 [m.id for m in cons])
    img = np.random.default_rng(0).integers(0, 255, (300, 400), dtype=np.uint8)
    write_frame_gcps(tmp_path / "f0.tif", img, gcps, "EPSG:32610")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", rasterio.errors.NotGeoreferencedWarning)
        with rasterio.open(tmp_path / "f0.tif") as src:
            back, crs = src.gcps
            data = src.read(1)
    assert crs.to_epsg() == 32610 and np.array_equal(data, img)
    # GeoTIFF tie points have no ids: the order is that of the result JSON's consensus_ids
    assert len(back) == len(cons) == len(r.consensus_ids)
    assert np.allclose([[g.col, g.row] for g in back], [m.pixel for m in cons])
    assert np.allclose([[g.x, g.y, g.z] for g in back], [m.point_crs for m in cons])


def _gcps_of(record):
    cons = record.consensus_matches()
    return cons, ground_control_points([m.pixel for m in cons], [m.point_crs for m in cons],
                                       [m.id for m in cons])


def test_frame_geotiff_of_a_tiff_frame_is_the_frame_file_with_the_gcps_added(records, tmp_path):
    # a TIFF frame is copied byte for byte (its LZW strips kept) and only the GCPs are added;
    # gdalwarp places the copy through them like the encoded GeoTIFF
    import subprocess

    cons, gcps = _gcps_of(records[0])
    img = np.random.default_rng(1).integers(0, 255, (300, 400, 3), dtype=np.uint8)
    frame = tmp_path / "frame.tif"
    with rasterio.open(frame, "w", driver="GTiff", width=400, height=300, count=3, dtype="uint8",
                       compress="lzw", photometric="rgb") as dst:
        dst.write(np.moveaxis(img, -1, 0))
    copied = write_frame_gcps(tmp_path / "copy.tif", img, gcps, "EPSG:32610", source=frame)
    encoded = write_frame_gcps(tmp_path / "enc.tif", img, gcps, "EPSG:32610")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", rasterio.errors.NotGeoreferencedWarning)
        with rasterio.open(copied) as a, rasterio.open(encoded) as b:
            assert a.compression.name == "lzw" and b.compression.name == "zstd"
            assert np.array_equal(a.read(), b.read())
            assert np.array_equal(np.moveaxis(a.read(), 0, -1), img)
            ga, ca = a.gcps
            gb, cb = b.gcps
            assert ca.to_epsg() == cb.to_epsg() == 32610
            for one in (ga, gb):
                assert np.allclose([[g.col, g.row, g.x, g.y, g.z] for g in one],
                                   [[*m.pixel, *m.point_crs] for m in cons])
    # the frame's bytes stay as they were; the new directory (with the GCPs) goes after them
    before, after = frame.read_bytes(), copied.read_bytes()
    assert after[8:len(before)] == before[8:] and len(after) > len(before)
    assert not list(tmp_path.glob("*.aux.xml"))  # the GCPs are in the TIFF, not a side-car
    warped = {}
    for name in ("copy", "enc"):
        out = tmp_path / f"{name}_warped.tif"
        subprocess.run(["gdalwarp", "-q", "-order", "1", "-tr", "5", "5",
                        str(tmp_path / f"{name}.tif"), str(out)], check=True)
        with rasterio.open(out) as w:
            warped[name] = (w.transform, w.read())
    assert warped["copy"][0] == warped["enc"][0]
    assert np.array_equal(warped["copy"][1], warped["enc"][1])


def test_frame_geotiff_is_encoded_when_the_frame_is_not_a_plain_tiff(records, tmp_path):
    # a georeferenced TIFF (a copy would carry a geotransform beside the GCPs) and a PNG
    _, gcps = _gcps_of(records[0])
    img = np.random.default_rng(2).integers(0, 255, (300, 400), dtype=np.uint8)
    geo = tmp_path / "geo.tif"
    with rasterio.open(geo, "w", driver="GTiff", width=400, height=300, count=1, dtype="uint8",
                       crs="EPSG:32610", transform=rasterio.Affine(1, 0, 5e5, 0, -1, 4e6)) as dst:
        dst.write(img, 1)
    png = tmp_path / "frame.png"
    with rasterio.open(png, "w", driver="PNG", width=400, height=300, count=1,
                       dtype="uint8") as dst:
        dst.write(img, 1)
    for source in (geo, png):
        out = write_frame_gcps(tmp_path / f"{source.stem}.gcps.tif", img, gcps, "EPSG:32610",
                               source=source)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", rasterio.errors.NotGeoreferencedWarning)
            with rasterio.open(out) as src:
                assert src.compression.name == "zstd" and src.transform.is_identity
                assert src.crs is None and len(src.gcps[0]) == len(gcps)
                assert np.array_equal(src.read(1), img)


def test_ortho_geotiff_has_transform_crs_and_mask(tmp_path):
    img = np.full((20, 30), 7, np.uint8)
    valid = np.ones((20, 30), bool)
    valid[:5] = False
    img[~valid] = 0
    tr = Affine(2.0, 0, 570000.0, 0, -2.0, 4145000.0)
    write_ortho(tmp_path / "o.tif", Ortho(img, valid, tr, "EPSG:32610"))
    with rasterio.open(tmp_path / "o.tif") as src:
        assert src.crs.to_epsg() == 32610 and src.transform == tr
        assert np.array_equal(src.read(1), img)
        assert np.array_equal(src.read_masks(1) > 0, valid)


@pytest.mark.parametrize("compress", ["zstd", "deflate", "none"])
def test_large_ortho_is_a_cloud_optimized_geotiff_written_block_by_block(tmp_path, compress):
    from aerial_ldp.io.geotiff import write_ortho_blocks

    rng = np.random.default_rng(1)
    rows, cols = 1300, 1100
    full = (rng.random((rows, cols)) * 255).astype(np.uint8)
    valid = np.ones((rows, cols), bool)
    valid[:, :90] = False
    full[~valid] = 0
    seen = []

    def blocks():  # one 512 x 512 block at a time, as geo.ortho.ortho_blocks yields them
        for r in range(0, rows, 512):
            for c in range(0, cols, 512):
                seen.append((r, c))
                yield r, c, full[r:r + 512, c:c + 512], valid[r:r + 512, c:c + 512]

    tr = Affine(0.5, 0, 570000.0, 0, -0.5, 4145000.0)
    path = write_ortho_blocks(tmp_path / "o.tif", blocks(), transform=tr, crs="EPSG:32610",
                              shape=(rows, cols), dtype=np.uint8, compress=compress)
    assert len(seen) == 9
    with rasterio.open(path) as src:
        assert src.tags(ns="IMAGE_STRUCTURE").get("LAYOUT") == "COG"
        assert src.block_shapes[0] == (512, 512) and src.overviews(1) == [2, 4]
        assert (src.compression.value.lower() if src.compression else "none") == compress
        assert np.array_equal(src.read(1), full) and np.array_equal(src.read_masks(1) > 0, valid)
    assert [p.name for p in tmp_path.iterdir()] == ["o.tif"]  # no temporary left behind


def test_unknown_compression_is_an_error_naming_it(tmp_path):
    from aerial_ldp.errors import InputError
    from aerial_ldp.georef import GeorefOptions

    img = np.zeros((20, 30), np.uint8)
    with pytest.raises(InputError, match="`compress`.*'jpeg2000'"):
        write_ortho(tmp_path / "o.tif", Ortho(img, img > 0, Affine(2, 0, 0, 0, -2, 0), "EPSG:32610"),
                    compress="jpeg2000")
    with pytest.raises(InputError, match="`compress`"):
        GeorefOptions(compress="lzma")


def _cog_layout_errors(path) -> list[str]:
    """What keeps ``path`` from being a Cloud-Optimized GeoTIFF (the checks of GDAL's
    ``validate_cloud_optimized_geotiff.py``, on the TIFF structure read by tifffile)."""
    import tifffile

    errors = []
    with tifffile.TiffFile(path) as tif:
        pages = list(tif.pages)
        images = [p for p in pages if not p.subfiletype & 4]  # 4: a mask
        main = pages[0]
        if main.subfiletype != 0:
            errors.append("the first IFD is not the full-resolution image")
        if max(main.shape[:2]) > 512 and len(images) < 2:
            errors.append("no overviews")
        first_data = min(min(o for o, n in zip(p.dataoffsets, p.databytecounts) if n)
                         for p in pages)
        if any(p.offset > first_data for p in pages):
            errors.append("an IFD after the image data (IFDs must come first)")
        if [p.offset for p in pages] != sorted(p.offset for p in pages):
            errors.append("IFDs out of order")
        for p in pages:
            if not p.is_tiled:
                errors.append(f"IFD at {p.offset} is not tiled")
            offsets = [o for o, n in zip(p.dataoffsets, p.databytecounts) if n]
            if offsets != sorted(offsets):
                errors.append(f"IFD at {p.offset}: tiles out of order")
        sizes = [p.shape[:2] for p in images]
        if sizes != sorted(sizes, reverse=True):
            errors.append("overviews not in decreasing size")
        starts = [min(p.dataoffsets) for p in images]
        if starts != sorted(starts, reverse=True):
            errors.append("the smaller overviews' data must come before the larger ones'")
    return errors


def _masked_halves(image, valid):
    """Reference overview: each cell the mean of the valid cells of its 2 x 2 block."""
    h, w = valid.shape
    pad = ((0, h % 2), (0, w % 2))
    img = np.pad(image.astype(float) * valid[..., None], (*pad, (0, 0)))
    ok = np.pad(valid, pad).astype(float)
    total = img[0::2, 0::2] + img[1::2, 0::2] + img[0::2, 1::2] + img[1::2, 1::2]
    n = ok[0::2, 0::2] + ok[1::2, 0::2] + ok[0::2, 1::2] + ok[1::2, 1::2]
    mean = np.where(n[..., None] > 0, np.floor(total / np.maximum(n, 1)[..., None] + 0.5), 0)
    return mean.astype(image.dtype), n > 0


@pytest.mark.parametrize("on_disk", [False, True])
def test_ortho_cog_overviews_are_masked_means_and_the_layout_is_cloud_optimized(
        tmp_path, monkeypatch, on_disk):
    # level 1 is the mean of the valid cells of each 2 x 2 block, level 2 the same of level 1
    # (GDAL's `average` with a mask); the COG layout holds whether the uncompressed source
    # is in memory or (a large ortho) in a temporary file beside the product
    from aerial_ldp.io import geotiff

    if on_disk:
        monkeypatch.setattr(geotiff, "IN_MEMORY_BYTES", 0)
    rng = np.random.default_rng(4)
    rows, cols = 1301, 1107  # odd: the overviews' last row and column cover one cell
    jj, ii = np.meshgrid(np.arange(cols), np.arange(rows))
    full = np.dstack([(120 + 100 * np.sin(jj / 7.0 + k) * np.cos(ii / 5.0)
                       + rng.normal(0, 9, (rows, cols))).clip(0, 255) for k in range(3)])
    full = full.astype(np.uint8)
    valid = (ii - 600) ** 2 / 700 ** 2 + (jj - 500) ** 2 / 620 ** 2 < 1  # an oblique footprint
    full[~valid] = 0
    o = Ortho(full, valid, Affine(0.5, 0, 570000.0, 0, -0.5, 4145000.0), "EPSG:32610")
    path = write_ortho(tmp_path / "o.tif", o)
    assert _cog_layout_errors(path) == []
    assert [p.name for p in tmp_path.iterdir()] == ["o.tif"]
    want1, ok1 = _masked_halves(full, valid)
    want2, ok2 = _masked_halves(want1, ok1)
    with rasterio.open(path) as src:
        assert src.tags(ns="IMAGE_STRUCTURE").get("LAYOUT") == "COG"
        assert src.overviews(1) == [2, 4] and src.colorinterp[0].name == "red"
        assert np.array_equal(src.read(), np.moveaxis(full, -1, 0))
        for k, (want, ok) in enumerate([(want1, ok1), (want2, ok2)], start=1):
            shape = ok.shape
            got = src.read(out_shape=(3, *shape))
            mask = src.read_masks(1, out_shape=shape) > 0
            assert np.array_equal(mask, ok), k
            assert np.array_equal(got, np.moveaxis(want, -1, 0)), k


def test_the_cog_check_finds_a_tiled_geotiff_with_overviews_after_the_data(tmp_path):
    # the layout check can fail: overviews built after the image data are not a COG
    from rasterio.enums import Resampling

    img = (np.random.default_rng(5).random((1100, 1000)) * 255).astype(np.uint8)
    path = tmp_path / "late.tif"
    with rasterio.open(path, "w", driver="GTiff", width=1000, height=1100, count=1,
                       dtype="uint8", tiled=True, blockxsize=256, blockysize=256) as dst:
        dst.write(img, 1)
        dst.build_overviews([2, 4], Resampling.average)
    assert _cog_layout_errors(path)


def test_footprints_collected_from_their_files_are_byte_for_byte_the_encoded_collection(tmp_path):
    feats = [footprint_feature(f"f{k}", [[500000.0 + k, 4e6, 10.0], [500100.0, 4e6, 12.5],
                                         [500100.0, 4e6 + 80, 11.0]], "EPSG:32610",
                               {"status": "ok", "area_m2": 4000.0 + k}) for k in range(3)]
    paths = []
    for f in feats:
        paths.append(write_geojson(tmp_path / f"{f['id']}.geojson", f))
    write_feature_collection(tmp_path / "encoded.geojson", feats)
    write_feature_items(tmp_path / "copied.geojson", map(read_feature_item, paths))
    assert (tmp_path / "copied.geojson").read_bytes() == (tmp_path / "encoded.geojson").read_bytes()
    assert read_geojson(tmp_path / "copied.geojson")["features"] == feats
    (tmp_path / "coll.geojson").write_text(json.dumps(feature_collection(feats)))
    with pytest.raises(DataFileError, match="coll.geojson.*not a GeoJSON Feature"):
        read_feature_item(tmp_path / "coll.geojson")
    (tmp_path / "cut.geojson").write_text(paths[0].read_text()[:50])
    with pytest.raises(DataFileError, match="cut.geojson.*cannot be read"):
        read_feature_item(tmp_path / "cut.geojson")
