"""Landmark selection: texture, uniqueness, heights from the DEM, spread."""

from __future__ import annotations

import numpy as np
import pytest
import rasterio
from rasterio.transform import from_origin

from aerial_ldp.errors import DataFileError, InputError
from aerial_ldp.frontend import LandmarkOptions, select_landmarks
from aerial_ldp.geo.dem import sample_dem
from aerial_ldp.io.raster import Raster, read_raster
from tests.frontend._scene import CRS, ORIGIN, make_scene


def _tilted_dem(slope_e=0.05, slope_n=-0.02):
    tf = from_origin(ORIGIN[0] - 400, ORIGIN[1] + 400, 10, 10)
    cols, rows = np.meshgrid(np.arange(80) + 0.5, np.arange(80) + 0.5)
    x = tf.c + tf.a * cols
    y = tf.f + tf.e * rows
    z = 30 + slope_e * (x - ORIGIN[0]) + slope_n * (y - ORIGIN[1])
    return Raster(z.astype(np.float64), tf, rasterio.crs.CRS.from_string(CRS))


def test_sample_dem_bilinear_is_exact_on_a_plane():
    dem = _tilted_dem()
    x = ORIGIN[0] + np.array([-123.4, 0.0, 77.7])
    y = ORIGIN[1] + np.array([55.5, 0.0, -201.0])
    want = 30 + 0.05 * (x - ORIGIN[0]) - 0.02 * (y - ORIGIN[1])
    np.testing.assert_allclose(sample_dem(dem, x, y), want, atol=1e-9)


def test_select_landmarks_heights_and_slope_from_dem(scene):
    db = select_landmarks(read_raster(scene.ortho_path), _tilted_dem(),
                          options=LandmarkOptions(count=20))
    x, y, z = db.xyz.T
    np.testing.assert_allclose(z, 30 + 0.05 * (x - ORIGIN[0]) - 0.02 * (y - ORIGIN[1]), atol=1e-6)
    # the chip plane follows the terrain: chip corner heights lie on the DEM plane
    corner = np.einsum("nij,j->ni", db.chip_affine, [0.0, 0.0, 1.0])
    want = 30 + 0.05 * (corner[:, 0] - ORIGIN[0]) - 0.02 * (corner[:, 1] - ORIGIN[1])
    np.testing.assert_allclose(corner[:, 2], want, atol=1e-6)


def test_select_landmarks_are_textured_unique_and_spread(database, scene):
    assert len(database) == 80
    assert np.all(database.uniqueness >= 1 - LandmarkOptions().max_ambiguity)
    assert database.chips.shape[1:] == (129, 129)
    # every quadrant of the ortho holds landmarks
    east = database.xyz[:, 0] > ORIGIN[0]
    north = database.xyz[:, 1] > ORIGIN[1]
    for e in (False, True):
        for n in (False, True):
            assert np.sum((east == e) & (north == n)) >= 10


def test_select_landmarks_chip_is_the_ortho_around_the_point(database, scene):
    ortho = read_raster(scene.ortho_path)
    col, row = ortho.pixel_from_xy(database.xyz[0, 0], database.xyz[0, 1])
    c, r = int(col), int(row)
    np.testing.assert_array_equal(database.chips[0], ortho.data[r - 64:r + 65, c - 64:c + 65])


def test_select_landmarks_rejects_repeated_pattern(tmp_path):
    periodic = make_scene(tmp_path, size=400, periodic=True)
    db = select_landmarks(read_raster(periodic.ortho_path), read_raster(periodic.dem_path),
                          options=LandmarkOptions(count=20))
    assert len(db) == 0
    loose = select_landmarks(read_raster(periodic.ortho_path), read_raster(periodic.dem_path),
                             options=LandmarkOptions(count=20, max_ambiguity=1.0))
    assert len(loose) == 20


def test_select_landmarks_flat_height_without_dem(scene):
    db = select_landmarks(read_raster(scene.ortho_path), height=12.5,
                          options=LandmarkOptions(count=5))
    np.testing.assert_allclose(db.xyz[:, 2], 12.5)


def test_select_landmarks_dem_not_covering_ortho_is_an_error(scene):
    far = _tilted_dem()
    far = Raster(far.data, from_origin(ORIGIN[0] + 5000, ORIGIN[1], 10, 10), far.crs, "far.tif")
    with pytest.raises(DataFileError, match="far.tif"):
        select_landmarks(read_raster(scene.ortho_path), far, options=LandmarkOptions(count=5))


def test_select_landmarks_needs_dem_or_height(scene):
    with pytest.raises(InputError, match="`dem`"):
        select_landmarks(read_raster(scene.ortho_path))


def test_landmark_options_reject_even_chip():
    with pytest.raises(InputError, match="`chip_px`"):
        LandmarkOptions(chip_px=128)


def _ridge_dem(slope):
    """A ridge running north at ORIGIN's easting: z = 30 + slope |x - x0| (10 m grid)."""
    tf = from_origin(ORIGIN[0] - 400, ORIGIN[1] + 400, 10, 10)
    cols, rows = np.meshgrid(np.arange(80) + 0.5, np.arange(80) + 0.5)
    x = tf.c + tf.a * cols
    return Raster((30 + slope * np.abs(x - ORIGIN[0])).astype(np.float64), tf,
                  rasterio.crs.CRS.from_string(CRS))


def test_chip_plane_is_the_patch_plane_where_the_chip_plane_misses_the_terrain():
    from aerial_ldp.frontend.terrain import candidate_terrain

    opt = LandmarkOptions(chip_px=129, feature_px=41)  # 1 m pixels: 129 m chips, 41 m patches
    tf = from_origin(ORIGIN[0] - 200, ORIGIN[1] + 200, 1.0, 1.0)
    # 50 m east of the ridge: the patch (29.5-70.5 m) is on its east flank, the chip
    # (-14.5-114.5 m) straddles it: its plane (slope 0.82) leaves the flank by 3.7 m under
    # the patch, more than the 3 m (3 ortho pixels) the relief rule allows
    cols, rows = np.array([250, 350]), np.array([200, 200])  # 50 and 150 m east
    ridge = candidate_terrain(cols, rows, tf, CRS, 1.0, _ridge_dem(1.0), None, opt)
    # both warped with the flank's slope: the first by its patch's plane, the second
    # (the chip on the flank too) by the chip's, the same plane
    np.testing.assert_allclose(ridge["zx"], [1.0, 1.0], atol=1e-9)
    np.testing.assert_allclose(ridge["zy"], 0.0, atol=1e-9)
    np.testing.assert_allclose(ridge["relief"], 0.0, atol=1e-9)  # each patch is planar
    # a plane everywhere: the chip's plane, as it always was
    plane = candidate_terrain(cols, rows, tf, CRS, 1.0, _tilted_dem(), None, opt)
    np.testing.assert_allclose(plane["zx"], 0.05, atol=1e-9)
    np.testing.assert_allclose(plane["zy"], -0.02, atol=1e-9)
    # a rough DEM (5 m of noise on the plane): the patch's plane misses it about as much
    # as the chip's, so the chip's, fitted on more of the DEM, stays
    from aerial_ldp.frontend.terrain import _terrain_plane

    tilted = _tilted_dem()
    noise = np.random.default_rng(0).normal(0.0, 5.0, tilted.data.shape)
    rough = Raster(tilted.data + noise, tilted.transform, tilted.crs)
    got = candidate_terrain(cols, rows, tf, CRS, 1.0, rough, None, opt)
    x, y = tf * (cols + 0.5, rows + 0.5)
    chip = _terrain_plane(rough, np.asarray(x), np.asarray(y), CRS, 64.5)
    assert np.all(got["relief"] > 3.0)
    np.testing.assert_allclose(got["zx"], chip[1], atol=1e-12)
    np.testing.assert_allclose(got["zy"], chip[2], atol=1e-12)


def test_a_landmarks_height_sigma_is_the_dems_roughness_under_it_with_its_stated_accuracy():
    from aerial_ldp.frontend.landmarks import height_sigma_of
    from aerial_ldp.frontend.terrain import candidate_terrain

    opt = LandmarkOptions(chip_px=129, feature_px=41, dem_sigma_m=0.4)
    tf = from_origin(ORIGIN[0] - 200, ORIGIN[1] + 200, 1.0, 1.0)
    cols, rows = np.array([150, 200, 250]), np.array([200, 150, 250])
    tilted = _tilted_dem()
    plane = candidate_terrain(cols, rows, tf, CRS, 1.0, tilted, None, opt)
    np.testing.assert_allclose(plane["roughness"], 0.0, atol=1e-9)  # a plane: nothing
    np.testing.assert_allclose(height_sigma_of(plane, opt), 0.4)  # but the DEM's own accuracy
    # 2 m of noise on a 10 m grid, sampled bilinearly on a 5 x 5 grid over the 41 m patch
    noise = np.random.default_rng(1).normal(0.0, 2.0, tilted.data.shape)
    rough = candidate_terrain(cols, rows, tf, CRS, 1.0,
                              Raster(tilted.data + noise, tilted.transform, tilted.crs), None, opt)
    assert np.all((rough["roughness"] > 0.5) & (rough["roughness"] < 2.5)), rough["roughness"]
    assert np.all(rough["roughness"] < rough["relief"])  # an RMS, not the largest departure
    np.testing.assert_allclose(height_sigma_of(rough, opt), np.hypot(0.4, rough["roughness"]))


def test_too_few_planar_patches_are_filled_from_rougher_ones_never_displacing_one(scene):
    # 2 m of noise on the DEM: 52 of the 80 landmarks asked for pass the 1.5 m relief
    # rule (3 ortho pixels); the rest come from patches within twice that, after them
    noise = np.random.default_rng(1).normal(0.0, 2.0, _tilted_dem().data.shape)
    t = _tilted_dem()
    dem = Raster(t.data + noise, t.transform, t.crs)
    ortho = read_raster(scene.ortho_path)
    strict = select_landmarks(ortho, dem, options=LandmarkOptions(count=80))  # no fill
    filled = select_landmarks(ortho, dem, options=LandmarkOptions(count=80, relief_fill=2.0))
    assert 30 < len(strict) < 80 and len(filled) == 80
    fill = filled.meta["candidates"]["relief fill"]
    assert fill == {"added": 80 - len(strict), "max_relief_m": 3.0}
    assert "relief fill" not in strict.meta["candidates"]
    # every planar landmark is kept, first; the added ones are rougher on average
    np.testing.assert_allclose(filled.xyz[: len(strict)], strict.xyz)
    assert filled.height_sigma_m[len(strict):].mean() > strict.height_sigma_m.mean()
    with pytest.raises(InputError, match="relief_fill"):
        LandmarkOptions(relief_fill=0.5)


def test_the_search_radius_is_60_m_at_most_256_ortho_pixels(database):
    from aerial_ldp.frontend.landmark_options import search_radius_of

    assert search_radius_of(LandmarkOptions(), 0.5) == 60.0  # 120 px
    assert search_radius_of(LandmarkOptions(), 0.0625) == 16.0  # a 6 cm UAV ortho: 256 px
    assert search_radius_of(LandmarkOptions(search_radius_m=90.0), 0.0625) == 90.0  # as given
    # the database says which it used (the 0.5 m scene: 60 m)
    assert database.meta["search_radius_m"] == 60.0
    assert database.meta["candidates"]["search_radius_m"] == 60.0
    with pytest.raises(InputError, match="search_radius_m"):
        LandmarkOptions(search_radius_m=0.0)


def test_candidate_over_a_dem_hole_has_no_terrain_and_warns_nothing():
    import warnings

    from aerial_ldp.frontend.terrain import candidate_terrain

    opt = LandmarkOptions(chip_px=129, feature_px=41)
    tf = from_origin(ORIGIN[0] - 200, ORIGIN[1] + 200, 1.0, 1.0)
    dem = _tilted_dem()
    holed = dem.data.copy()
    holed[:40, :40] = np.nan  # nodata under the north-west quarter (a DSM's hole)
    dem = Raster(holed, dem.transform, dem.crs)
    cols, rows = np.array([0, 350]), np.array([0, 350])  # in the hole, clear of it
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the user's console: no "Mean of empty slice"
        got = candidate_terrain(cols, rows, tf, CRS, 1.0, dem, None, opt)
    assert np.isnan(got["z"][0]) and np.isnan(got["relief"][0])
    np.testing.assert_allclose([got["zx"][1], got["zy"][1]], [0.05, -0.02], atol=1e-9)


def test_frame_gsd_scales_chip_patch_and_spacing_by_the_frames_pixel_over_the_orthos():
    # a UAV frame at 0.12 m over a 0.25 m ortho: r = 0.48
    o = LandmarkOptions(frame_gsd_m=0.12).for_frames(0.25)
    assert (o.chip_px, o.feature_px, o.min_distance_px, o.frame_gsd_m) == (63, 25, 19, None)
    # the feature patch no smaller than 25 px (or the user's own smaller one), the chip odd
    # and at least the patch; frames coarser than the ortho: larger, within 4x
    assert LandmarkOptions(frame_gsd_m=0.05).for_frames(0.25).feature_px == 25
    assert LandmarkOptions(frame_gsd_m=0.05, feature_px=15, chip_px=31).for_frames(0.25) \
        .feature_px == 15
    assert LandmarkOptions(frame_gsd_m=0.05, chip_px=65).for_frames(0.25).chip_px == 25
    big = LandmarkOptions(frame_gsd_m=10.0).for_frames(0.5)
    assert (big.chip_px, big.feature_px, big.min_distance_px) == (517, 165, 160)
    # the stated sizes are for frames of the ortho's pixel; without frame_gsd_m, as given
    same = LandmarkOptions(chip_px=99)
    assert same.for_frames(0.25) is same
    assert LandmarkOptions(frame_gsd_m=0.25, chip_px=99).for_frames(0.25).chip_px == 99
    # an even patch of the user's below the floor still gives an odd chip
    assert LandmarkOptions(frame_gsd_m=0.05, feature_px=24, chip_px=25).for_frames(0.25) \
        .chip_px == 25
    # what the database records: the frames' pixel the sizes are for, the ratio clipped
    assert LandmarkOptions(frame_gsd_m=10.0).sized_for(0.5) == 2.0
    assert LandmarkOptions(frame_gsd_m=0.12).sized_for(0.25) == pytest.approx(0.12)
    assert LandmarkOptions().sized_for(0.25) is None
    for bad in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(InputError, match="frame_gsd_m"):
            LandmarkOptions(frame_gsd_m=bad)


def test_landmarks_for_finer_frames_have_smaller_chips_and_say_what_they_were_built_for(scene):
    ortho, dem = read_raster(scene.ortho_path), read_raster(scene.dem_path)
    plain = select_landmarks(ortho, dem, options=LandmarkOptions(count=200))
    fine = select_landmarks(ortho, dem, options=LandmarkOptions(count=200, frame_gsd_m=0.25))
    # the 0.5 m scene for 0.25 m frames: half the sizes, so denser landmarks
    assert plain.chip_px == 129 and fine.chip_px == 65
    assert fine.meta["sizes"] == {"chip_px": 65, "feature_px": 25, "min_distance_px": 20,
                                  "frame_gsd_m": 0.25, "ortho_gsd_m": 0.5}
    assert plain.meta["sizes"]["frame_gsd_m"] is None
    # spaced by 20 ortho pixels, not 40 (how many: smaller patches find more look-alikes)
    xy = fine.xyz[:, :2] / 0.5
    d = np.linalg.norm(xy[:, None] - xy[None], axis=-1) + 1e9 * np.eye(len(xy))
    assert 20 - 1e-6 <= d.min() < 40


def test_the_selection_steps_refuse_options_not_yet_sized_for_their_frames(scene):
    from aerial_ldp.frontend.landmarks import choose_landmarks, detect_window

    unsized = LandmarkOptions(frame_gsd_m=0.25)
    gray = np.zeros((64, 64), np.uint8)
    with pytest.raises(InputError, match="for_frames"):
        detect_window(gray, (0, 0), (0, 64, 0, 64), gray.shape, unsized, None)
    with pytest.raises(InputError, match="for_frames"):
        choose_landmarks({"col": np.zeros(0, int)}, (64, 64), unsized, 0.5)


def test_the_deeper_round_reaches_at_least_the_first_rounds_depth():
    assert LandmarkOptions().depth == 96
    # raising the first round alone is honoured, with no second round
    assert LandmarkOptions(candidates_per_cell=128).depth == 128
    assert LandmarkOptions(candidates_per_cell=24, deeper_per_cell=24).depth == 24
