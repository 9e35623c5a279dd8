"""Landmarks that last: the permanence tests and stable_against."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from aerial_ldp.errors import InputError
from aerial_ldp.frontend.stability import PermanenceOptions, permanence


def _scene():
    """Grey ground with a building (60 px), a car-sized blob (9 x 4 px), a cast
    shadow and a green crown, each with a candidate at its corner."""
    rgb = np.full((200, 200, 3), (150, 140, 125), np.float32)
    rng = np.random.default_rng(0)
    rgb += rng.normal(0, 2, rgb.shape).astype(np.float32)
    cv2.rectangle(rgb, (20, 20), (80, 80), (200, 190, 180), -1)      # building
    cv2.rectangle(rgb, (140, 30), (148, 33), (30, 30, 200), -1)      # car
    cv2.rectangle(rgb, (100, 120), (190, 190), (40, 40, 42), -1)     # shadow (dark, grey)
    cv2.circle(rgb, (50, 150), 22, (40, 110, 35), -1)                # tree crown
    gray = cv2.cvtColor(np.clip(rgb, 0, 255).astype(np.uint8), cv2.COLOR_RGB2GRAY)
    ij = np.array([[20, 20], [140, 30], [100, 120], [50, 150]])
    return gray, rgb, ij


def test_permanence_keeps_the_building_and_drops_car_shadow_and_crown():
    gray, rgb, ij = _scene()
    # a corner of a cast shadow: a quarter of its patch is shadow
    opt = PermanenceOptions(min_persistence=0.2, shadow_max_fraction=0.2)
    keep, why = permanence(gray, ij, 21, colour=rgb, options=opt)
    assert keep.tolist() == [True, False, False, False]
    assert why == {"small blob": 1, "shadow": 1, "vegetation": 1}


def test_permanence_without_colour_cannot_see_vegetation():
    gray, _, ij = _scene()
    opt = PermanenceOptions(min_persistence=0.2, shadow_max_fraction=0.2)
    keep, why = permanence(gray, ij, 21, options=opt)
    assert keep[0] and not keep[1] and not keep[2]
    assert why["vegetation"] == 0


def test_permanence_refuses_a_colour_image_of_another_size():
    gray, rgb, ij = _scene()
    with pytest.raises(InputError, match="colour"):
        permanence(gray, ij, 21, colour=rgb[:100])


def test_stable_against_reads_only_windows_of_the_other_ortho_with_the_same_result(tmp_path):
    import rasterio

    from aerial_ldp.frontend import LandmarkDatabase, LandmarkOptions
    from aerial_ldp.frontend.landmark_tiles import build_landmarks
    from aerial_ldp.frontend.stability import stable_against
    from aerial_ldp.io.raster import open_windows, read_raster
    from tests.frontend._scene import make_scene, texture

    scene = make_scene(tmp_path, size=800, seed=4)
    written, n = build_landmarks(scene.ortho_path, tmp_path / "db.gpkg", dem=scene.dem_path,
                                 options=LandmarkOptions(count=12), progress=False)
    db = LandmarkDatabase.load(written)
    # the other date: another sensor's grey levels, the west half rebuilt, some nodata
    other = 255.0 - 255.0 * (scene.ortho / 255.0) ** 0.7
    other[:, :400] = texture(800, 9)[:, :400]
    other[500:, 500:] = 0
    path = tmp_path / "other.tif"
    with rasterio.open(path, "w", driver="GTiff", width=800, height=800, count=1, dtype="uint8",
                       crs="EPSG:32610", transform=scene.transform, nodata=0, tiled=True,
                       blockxsize=64, blockysize=64) as ds:
        ds.write(other.astype(np.uint8), 1)
    whole, whole_summary = stable_against(db, read_raster(path, what="other ortho"))
    with open_windows(path, what="other ortho") as windows:
        kept, summary = stable_against(db, windows)
        read = windows.pixels_read
    assert summary == whole_summary
    assert 0 < summary["kept"] < summary["tested"] == n
    assert summary["reasons"]["nodata in other ortho"] > 0
    np.testing.assert_array_equal(kept.xyz, whole.xyz)
    np.testing.assert_array_equal(kept.chips, whole.chips)
    # one window (template + search + descriptor margins) per landmark tested, not the ortho
    assert 0 < read <= n * 70 * 70 < 0.15 * 800 * 800
    # the same other ortho as OpenDroneMap writes one, RGBA: its alpha band, not a nodata
    # value, marks where it has no data (and the pixels under it, here the first date's,
    # are not data); the same landmarks are kept
    grey = other.astype(np.uint8)
    alpha = np.where(grey > 0, 255, 0).astype(np.uint8)
    under = np.where(alpha > 0, grey, scene.ortho.astype(np.uint8))
    rgba = tmp_path / "other_rgba.tif"
    with rasterio.open(rgba, "w", driver="GTiff", width=800, height=800, count=4, dtype="uint8",
                       crs="EPSG:32610", transform=scene.transform, photometric="RGB",
                       alpha="YES") as ds:
        ds.write(np.stack([under, under, under, alpha]))
    for source in (read_raster(rgba, what="other ortho"), None):
        if source is None:
            with open_windows(rgba, what="other ortho") as windows:
                kept_a, summary_a = stable_against(db, windows)
        else:
            kept_a, summary_a = stable_against(db, source)
        assert summary_a == summary, (summary_a, summary)
        np.testing.assert_array_equal(kept_a.xyz, kept.xyz)
