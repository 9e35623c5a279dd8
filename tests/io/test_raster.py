"""Bad rasters: every error names the file."""

from __future__ import annotations

import numpy as np
import pytest
import rasterio

from aerial_ldp.camera import Camera
from aerial_ldp.errors import DataFileError, InputError
from aerial_ldp.io.raster import read_frame, read_raster


def _write(path, shape=(64, 48), crs=None):
    data = (np.arange(shape[0] * shape[1]) % 251).astype(np.uint8).reshape(shape)
    with rasterio.open(path, "w", driver="GTiff", width=shape[1], height=shape[0], count=1,
                       dtype="uint8", crs=crs) as ds:
        ds.write(data, 1)
    return data


def test_read_frame_returns_the_pixels(tmp_path):
    data = _write(tmp_path / "f.tif")
    np.testing.assert_array_equal(read_frame(tmp_path / "f.tif", Camera(48, 64, 50.0)), data)


def test_read_frame_size_mismatch_names_the_file(tmp_path):
    _write(tmp_path / "frame7.tif")
    with pytest.raises(InputError, match="frame7.tif.*48 x 64.*camera is 400 x 400"):
        read_frame(tmp_path / "frame7.tif", Camera(400, 400, 400.0))


def test_read_raster_truncated_tiff_names_the_file(tmp_path):
    _write(tmp_path / "whole.tif", shape=(512, 512))
    raw = (tmp_path / "whole.tif").read_bytes()
    (tmp_path / "cut.tif").write_bytes(raw[: len(raw) // 3])
    with pytest.raises(DataFileError, match="cut.tif") as got:
        read_raster(tmp_path / "cut.tif", require_crs=False)
    # GDAL's own reason, not rasterio's "See previous exception for details."
    assert "previous exception" not in str(got.value)


def test_read_frame_truncated_jpeg_says_why(tmp_path):
    import cv2

    rng = np.random.default_rng(0)
    cv2.imwrite(str(tmp_path / "whole.jpg"), rng.integers(0, 255, (480, 640), np.uint8))
    raw = (tmp_path / "whole.jpg").read_bytes()
    (tmp_path / "cut.jpg").write_bytes(raw[: len(raw) // 2])
    with pytest.raises(DataFileError, match=r"cut\.jpg.* corrupt or unreadable") as got:
        read_frame(tmp_path / "cut.jpg")
    assert "previous exception" not in str(got.value)


def test_read_raster_garbage_names_the_file(tmp_path):
    (tmp_path / "junk.tif").write_bytes(b"II*\x00" + b"\x07" * 100)
    with pytest.raises(DataFileError, match="junk.tif"):
        read_raster(tmp_path / "junk.tif")


def test_read_raster_missing_file(tmp_path):
    with pytest.raises(DataFileError, match="nope.tif.*does not exist"):
        read_raster(tmp_path / "nope.tif", what="ortho")


def test_read_raster_ortho_without_crs_names_the_file(tmp_path):
    _write(tmp_path / "plain.tif")
    with pytest.raises(InputError, match="plain.tif.*no CRS"):
        read_raster(tmp_path / "plain.tif", what="ortho")


def test_read_frame_bands_keeps_16_bit_rgb(tmp_path):
    import tifffile

    from aerial_ldp.io.raster import read_frame_bands

    rgb = (np.random.default_rng(0).random((12, 16, 3)) * 65535).astype(np.uint16)
    tifffile.imwrite(tmp_path / "f.tif", rgb, photometric="rgb")
    got = read_frame_bands(tmp_path / "f.tif")
    assert got.dtype == np.uint16 and got.shape == (12, 16, 3)
    np.testing.assert_array_equal(got, rgb)
    assert read_frame(tmp_path / "f.tif").shape == (12, 16)


@pytest.mark.parametrize("suffix", ["jpg", "tif"])
def test_read_frame_refuses_a_rotated_exif_orientation(tmp_path, suffix):
    from PIL import ExifTags, Image

    ex = Image.Exif()
    ex[ExifTags.Base.Orientation] = 6
    path = tmp_path / f"rot.{suffix}"
    Image.fromarray(np.zeros((12, 16, 3), np.uint8)).save(path, exif=ex)
    with pytest.raises(InputError, match="Orientation 6"):
        read_frame(path)
    ex[ExifTags.Base.Orientation] = 1
    Image.fromarray(np.zeros((12, 16, 3), np.uint8)).save(path, exif=ex)
    assert read_frame(path).shape == (12, 16)


def test_a_dem_mask_band_is_no_height(tmp_path):
    # a DEM whose mask band (not a nodata value) says where there is no height
    import rasterio
    from rasterio.transform import from_origin

    from aerial_ldp.geo.dem import sample_dem
    from aerial_ldp.io.raster import read_info, read_raster, read_window_mask

    path = tmp_path / "dem.tif"
    keep = np.ones((20, 20), bool)
    keep[:, :10] = False
    with rasterio.Env(GDAL_TIFF_INTERNAL_MASK=True), rasterio.open(
            path, "w", driver="GTiff", width=20, height=20, count=1, dtype="float32",
            crs="EPSG:32610", transform=from_origin(500000, 4100000, 10, 10)) as ds:
        ds.write(np.full((1, 20, 20), 50.0, np.float32))
        ds.write_mask(keep)
    assert read_info(path).masked
    dem = read_raster(path, what="DEM")
    np.testing.assert_array_equal(dem.valid(), keep)
    np.testing.assert_array_equal(read_window_mask(path, (0, 20), (5, 15)), keep[:, 5:15])
    z = sample_dem(dem, [500025.0, 500175.0], [4099900.0, 4099900.0])
    assert np.isnan(z[0]) and z[1] == 50.0


def test_data_pixels_marks_nodata_nan_and_nothing_in_integer_rasters():
    from aerial_ldp.io.raster import data_pixels

    f = np.array([[1.0, np.nan], [-9999.0, 2.0]], np.float32)
    np.testing.assert_array_equal(data_pixels(f, -9999.0), [[True, False], [False, True]])
    np.testing.assert_array_equal(data_pixels(f, float("nan")), [[True, False], [True, True]])
    np.testing.assert_array_equal(data_pixels(f, None), [[True, False], [True, True]])
    rgb = np.zeros((3, 2, 2), np.uint16)
    rgb[0, 0, 0] = 65535
    rgb[:, 1, 1] = 65535
    # a pixel is no data when every band holds the nodata value (GDAL's dataset mask)
    np.testing.assert_array_equal(data_pixels(rgb, 65535), [[True, True], [True, False]])
    assert data_pixels(rgb, None) is None



def test_a_paletted_rasters_nodata_is_its_index_not_a_colour(tmp_path):
    # index 0 is nodata and white; index 1 pure red: after the expansion to RGB, the
    # nodata must still be where the index was 0, and red (a channel at 0) data
    import rasterio

    from aerial_ldp.io.raster import read_info, read_raster, read_window, read_window_mask

    idx = np.ones((40, 30), np.uint8)
    idx[:10] = 0
    path = tmp_path / "pal.tif"
    with rasterio.open(path, "w", driver="GTiff", width=30, height=40, count=1, dtype="uint8",
                       crs="EPSG:32610", transform=rasterio.Affine(1, 0, 0, 0, -1, 40),
                       nodata=0, photometric="palette") as dst:
        dst.write(idx, 1)
        dst.write_colormap(1, {0: (255, 255, 255, 255), 1: (255, 0, 0, 255)})
    r = read_raster(path)
    valid = r.valid()
    assert not valid[:10].any() and valid[10:].all()
    info = read_info(path)
    assert info.count == 3 and info.nodata is None and info.masked
    np.testing.assert_array_equal(read_window_mask(path, (0, 40), (0, 30)), idx > 0)
    # a decimated read of the colours (as the ortho's stretch sample takes it)
    small = read_window(path, (0, 40), (0, 30), bands=3, out_shape=(20, 15))
    assert small.shape == (3, 20, 15) and tuple(small[:, -1, -1]) == (255, 0, 0)
