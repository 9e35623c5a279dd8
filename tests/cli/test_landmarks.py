"""``aerial-ldp landmarks``."""

from __future__ import annotations

import json

import numpy as np
import rasterio
from click.testing import CliRunner

from aerial_ldp.cli.main import cli
from aerial_ldp.frontend import LandmarkDatabase
from tests.frontend._scene import make_scene


def test_landmarks_builds_a_database(tmp_path):
    scene = make_scene(tmp_path, size=400)
    out = tmp_path / "db"
    result = CliRunner().invoke(cli, ["landmarks", str(scene.ortho_path), "--dem",
                                      str(scene.dem_path), "--out", str(out), "--count", "12",
                                      "--json"])
    assert result.exit_code == 0, result.output
    summary = json.loads(result.output)
    assert summary["landmarks"] == 12
    db = LandmarkDatabase.load(summary["database"])
    assert len(db) == 12 and db.crs.to_epsg() == 32610
    np.testing.assert_allclose(db.xyz[:, 2], 30.0, atol=1e-4)


def test_landmarks_flat_height_without_dem(tmp_path):
    scene = make_scene(tmp_path, size=400)
    result = CliRunner().invoke(cli, ["landmarks", str(scene.ortho_path), "--height", "5",
                                      "--out", str(tmp_path / "db"), "--count", "3"])
    assert result.exit_code == 0, result.output
    assert "wrote 3 landmarks" in result.output


def test_landmarks_corrupt_ortho_names_the_file(tmp_path):
    bad = tmp_path / "broken_ortho.tif"
    bad.write_bytes(b"II*\x00garbage")
    result = CliRunner().invoke(cli, ["landmarks", str(bad), "--height", "0", "--out",
                                      str(tmp_path / "db")])
    assert result.exit_code != 0
    assert "broken_ortho.tif" in result.output and "Traceback" not in result.output


def test_landmarks_needs_dem_or_height(tmp_path):
    scene = make_scene(tmp_path, size=400)
    result = CliRunner().invoke(cli, ["landmarks", str(scene.ortho_path), "--out",
                                      str(tmp_path / "db")])
    assert result.exit_code == 2 and "--dem" in result.output


def test_landmarks_convert_geojson_to_geopackage_and_back(tmp_path):
    scene = make_scene(tmp_path, size=400)
    runner = CliRunner()
    out = tmp_path / "db.geojson"
    result = runner.invoke(cli, ["landmarks", str(scene.ortho_path), "--dem", str(scene.dem_path),
                                 "--out", str(out), "--count", "8", "--no-progress"])
    assert result.exit_code == 0, result.output
    result = runner.invoke(cli, ["landmarks", "convert", str(out), str(tmp_path / "db.gpkg")])
    assert result.exit_code == 0, result.output
    a, b = LandmarkDatabase.load(out), LandmarkDatabase.load(tmp_path / "db.gpkg")
    np.testing.assert_array_equal(a.ids, b.ids)
    np.testing.assert_allclose(a.xyz, b.xyz)
    np.testing.assert_array_equal(a.chips, b.chips)
    np.testing.assert_allclose(a.height_sigma_m, b.height_sigma_m)
    assert a.meta == b.meta and a.crs == b.crs


def test_landmarks_convert_missing_source_names_it(tmp_path):
    result = CliRunner().invoke(cli, ["landmarks", "convert", str(tmp_path / "nope.geojson"),
                                      str(tmp_path / "x.gpkg")])
    assert result.exit_code == 1 and "nope.geojson" in result.output


def test_landmarks_on_two_dask_workers_equal_one_process(tmp_path):
    scene = make_scene(tmp_path, size=400)
    runner = CliRunner()
    args = ["landmarks", str(scene.ortho_path), "--dem", str(scene.dem_path), "--count", "10",
            "--tile-px", "128", "--json"]
    one = runner.invoke(cli, [*args, "--out", str(tmp_path / "one")])
    two = runner.invoke(cli, [*args, "--out", str(tmp_path / "two"), "--workers", "2"])
    assert one.exit_code == 0 and two.exit_code == 0, two.output
    a = LandmarkDatabase.load(json.loads(one.output)["database"])
    b = LandmarkDatabase.load(json.loads(two.output)["database"])
    assert len(a) == 10 and str(json.loads(two.output)["database"]).endswith(".gpkg")
    np.testing.assert_array_equal(a.xyz, b.xyz)
    np.testing.assert_array_equal(a.chips, b.chips)


def test_landmarks_stable_against_keeps_what_the_other_date_still_shows(tmp_path):
    import rasterio

    from tests.frontend._scene import texture

    scene = make_scene(tmp_path, size=400, seed=4)
    # the other date: another sensor (inverted, non-linear grey levels) and the
    # west half rebuilt (another texture): only the east half's landmarks last
    other = 255.0 - 255.0 * (scene.ortho / 255.0) ** 0.7
    other[:, :200] = texture(400, 9)[:, :200]
    path = tmp_path / "other.tif"
    with rasterio.open(path, "w", driver="GTiff", width=400, height=400, count=1, dtype="uint8",
                       crs="EPSG:32610", transform=scene.transform) as ds:
        ds.write(other.astype(np.uint8), 1)
    out = tmp_path / "db"
    result = CliRunner().invoke(cli, ["landmarks", str(scene.ortho_path), "--dem",
                                      str(scene.dem_path), "--out", str(out), "--count", "30",
                                      "--stable-against", str(path), "--json"])
    assert result.exit_code == 0, result.output
    summary = json.loads(result.output)
    stable = summary["stable_against"]
    assert 0 < stable["kept"] < stable["tested"]
    assert stable["median_offset_px"] == [0.0, 0.0]
    db = LandmarkDatabase.load(summary["database"])
    col = (db.xyz[:, 0] - scene.transform.c) / scene.transform.a
    # a chip (and the 33 px template) reaching into the rebuilt half cannot match there
    assert np.all(col > 200 - 16)
    assert len(db) >= 5


def test_landmarks_stable_against_an_untagged_collar_is_refused_and_takes_its_nodata(tmp_path):
    # the other date's ortho covers the east half only, inside a black collar it does not tag
    scene = make_scene(tmp_path, size=400, seed=4)
    other = np.maximum(scene.ortho, 1).astype(np.uint8)
    other[:, :200] = 0
    path = tmp_path / "other_collar.tif"
    with rasterio.open(path, "w", driver="GTiff", width=400, height=400, count=1, dtype="uint8",
                       crs="EPSG:32610", transform=scene.transform) as ds:
        ds.write(other, 1)
    args = ["landmarks", str(scene.ortho_path), "--dem", str(scene.dem_path), "--count", "30",
            "--stable-against", str(path), "--json"]
    refused = CliRunner().invoke(cli, args + ["--out", str(tmp_path / "a")])
    assert refused.exit_code == 1 and "Traceback" not in refused.output
    assert "other_collar.tif` tags no nodata" in refused.output
    assert "--stable-against-nodata 0" in refused.output
    assert not (tmp_path / "a.gpkg").exists()  # refused before the build, nothing left
    done = CliRunner().invoke(cli, args + ["--out", str(tmp_path / "b"),
                                           "--stable-against-nodata", "0"])
    assert done.exit_code == 0, done.output
    stable = json.loads(done.output)["stable_against"]
    # the west half's landmarks are said to lie on the other ortho's no data
    assert stable["reasons"].get("nodata in other ortho", 0) > 0 and stable["kept"] > 0
    alone = CliRunner().invoke(cli, args[:-3] + ["--out", str(tmp_path / "c"),
                                                 "--stable-against-nodata", "0"])
    assert alone.exit_code == 2 and "needs --stable-against" in alone.output


def test_landmarks_permanent_records_what_it_dropped(tmp_path):
    scene = make_scene(tmp_path, size=400, seed=4)
    args = ["landmarks", str(scene.ortho_path), "--dem", str(scene.dem_path), "--count", "40"]
    plain = CliRunner().invoke(cli, args + ["--out", str(tmp_path / "a"), "--json"])
    perm = CliRunner().invoke(cli, args + ["--out", str(tmp_path / "b"), "--permanent", "--json"])
    assert plain.exit_code == 0 and perm.exit_code == 0, perm.output
    db = LandmarkDatabase.load(json.loads(perm.output)["database"])
    dropped = db.meta["impermanent_rejected"]
    # the grey test scene: its smallest rectangles are blobs; no colour, no vegetation test
    assert dropped["small blob"] > 0 and dropped["vegetation"] == 0
    assert 0 < len(db) <= json.loads(plain.output)["landmarks"]


def _rough_dem(scene, path, step_m: float):
    """The scene's DEM with a step of ``step_m`` every 8 m (walls everywhere)."""
    import rasterio

    with rasterio.open(scene.dem_path) as ds:
        profile, z = ds.profile, ds.read(1)
        rows, cols = np.indices(z.shape)
        x, _ = ds.transform * (cols, rows)
    z = z + step_m * ((np.floor(x / 8.0) % 2) == 0)
    with rasterio.open(path, "w", **profile) as ds:
        ds.write(z.astype(profile["dtype"]), 1)
    return path


def test_landmarks_says_which_rule_left_it_short_and_the_option_to_change(tmp_path):
    scene = make_scene(tmp_path, size=400, seed=2)
    dem = _rough_dem(scene, tmp_path / "rough.tif", 4.0)
    args = ["landmarks", str(scene.ortho_path), "--dem", str(dem), "--count", "40",
            "--no-progress"]
    short = CliRunner().invoke(cli, args + ["--out", str(tmp_path / "a")])
    assert short.exit_code == 0, short.output
    # 4 m walls against the default 3 ortho pixels (1.5 m): the relief rule, by name and option
    note = short.output.splitlines()[-1]
    assert note.startswith("note: only ") and "--max-relief-m" in note, short.output
    assert "1.5 m (3 ortho pixels)" in note
    summary = CliRunner().invoke(cli, args + ["--out", str(tmp_path / "b"), "--json"])
    counts = json.loads(summary.output)["candidates"]
    assert counts["failed"]["relief"] > 0 and counts["max_relief_m"] == 1.5
    assert counts["accepted"] <= counts["tested"] - counts["failed"]["relief"]
    # the option it names reaches the selection: walls allowed, more landmarks, none failing
    loose = CliRunner().invoke(cli, args + ["--out", str(tmp_path / "c"), "--json",
                                            "--max-relief-m", "5"])
    assert loose.exit_code == 0, loose.output
    got = json.loads(loose.output)
    assert got["landmarks"] > json.loads(summary.output)["landmarks"]
    assert got["candidates"]["failed"]["relief"] == 0
    db = LandmarkDatabase.load(got["database"])
    assert db.meta["candidates"] == got["candidates"]


def test_landmarks_relief_fill_takes_rougher_patches_when_planar_ones_are_too_few(tmp_path):
    # a DEM with 2 m of noise: 52 of the 80 landmarks pass the 1.5 m relief rule, and the
    # note names the fill; with it, the rest come from patches within twice that
    from rasterio.crs import CRS as RioCRS

    from tests.frontend.test_landmarks import _tilted_dem

    scene = make_scene(tmp_path, seed=3)
    t = _tilted_dem()
    noisy = t.data + np.random.default_rng(1).normal(0.0, 2.0, t.data.shape)
    dem = tmp_path / "noisy.tif"
    with rasterio.open(dem, "w", driver="GTiff", width=noisy.shape[1], height=noisy.shape[0],
                       count=1, dtype="float64", crs=RioCRS.from_user_input(t.crs),
                       transform=t.transform) as ds:
        ds.write(noisy, 1)
    args = ["landmarks", str(scene.ortho_path), "--dem", str(dem), "--count", "80",
            "--no-progress", "--json"]
    off = json.loads(CliRunner().invoke(cli, args + ["--out", str(tmp_path / "a")]).output)
    assert off["landmarks"] == 52 and "relief fill" not in off["candidates"]
    assert off["note"].startswith("only 52 of 80") and "--relief-fill 2" in off["note"]
    on = CliRunner().invoke(cli, args + ["--out", str(tmp_path / "b"), "--relief-fill", "2"])
    assert on.exit_code == 0, on.output
    got = json.loads(on.output)
    assert got["landmarks"] == 80 and "note" not in got
    assert got["candidates"]["relief fill"] == {"added": 28, "max_relief_m": 3.0}
    bad = CliRunner().invoke(cli, args + ["--out", str(tmp_path / "c"), "--relief-fill", "0.5"])
    assert bad.exit_code != 0 and "--relief-fill" in bad.output


def test_landmarks_feature_and_spacing_options_reach_the_selection(tmp_path):
    scene = make_scene(tmp_path, size=400, seed=2)
    args = ["landmarks", str(scene.ortho_path), "--dem", str(scene.dem_path), "--count", "400",
            "--json", "--no-progress"]
    wide = json.loads(CliRunner().invoke(cli, args + ["--out", str(tmp_path / "a")]).output)
    dense = CliRunner().invoke(cli, args + ["--out", str(tmp_path / "b"), "--min-distance-px",
                                            "10"])
    assert dense.exit_code == 0, dense.output
    dense = json.loads(dense.output)
    assert dense["landmarks"] > wide["landmarks"]
    xy = LandmarkDatabase.load(dense["database"]).xyz[:, :2] / 0.5  # ortho pixels
    d = np.linalg.norm(xy[:, None] - xy[None], axis=-1) + 1e9 * np.eye(len(xy))
    assert d.min() >= 10 - 1e-6
    # a smaller feature patch is a smaller uniqueness test: other candidates pass it
    small = json.loads(CliRunner().invoke(cli, args + ["--out", str(tmp_path / "c"),
                                                       "--feature-px", "21"]).output)
    assert small["candidates"] != wide["candidates"]
    bad = CliRunner().invoke(cli, args + ["--out", str(tmp_path / "d"), "--feature-px", "201"])
    assert bad.exit_code != 0 and "feature_px" in bad.output


def test_landmarks_refuses_untagged_nodata_heights_and_takes_dem_nodata(tmp_path):
    # a DEM whose holes hold -9999 without a nodata tag: the heights would be -9999 m
    import rasterio

    scene = make_scene(tmp_path, size=400)
    with rasterio.open(scene.dem_path) as src:
        z, profile = src.read(1), src.profile
    z[: z.shape[0] // 3] = -9999.0
    profile.pop("nodata", None)
    dem = tmp_path / "holes.tif"
    with rasterio.open(dem, "w", **profile) as dst:
        dst.write(z, 1)
    args = ["landmarks", str(scene.ortho_path), "--dem", str(dem), "--count", "12", "--json"]
    refused = CliRunner().invoke(cli, args + ["--out", str(tmp_path / "a")])
    assert refused.exit_code != 0
    assert f"DEM `{dem}` has no nodata value but" in refused.output
    assert "(--dem-nodata -9999)" in refused.output
    done = CliRunner().invoke(cli, args + ["--out", str(tmp_path / "b"), "--dem-nodata", "-9999"])
    assert done.exit_code == 0, done.output
    db = LandmarkDatabase.load(json.loads(done.output)["database"])
    assert len(db) > 0 and db.xyz[:, 2].min() > -100


def test_landmarks_refuses_an_untagged_white_collar_in_one_line_and_takes_ortho_nodata(tmp_path):
    # an RGB mosaic inside a white (255) collar that no nodata tag marks
    scene = make_scene(tmp_path, size=400)
    with rasterio.open(scene.ortho_path) as src:
        grey, profile = src.read(1), src.profile
    rows, cols = np.mgrid[:400, :400]
    rgb = np.where(rows + cols > 150, np.minimum(grey, 254), 255).astype(np.uint8)
    ortho = tmp_path / "white_collar.tif"
    with rasterio.open(ortho, "w", **{**profile, "count": 3, "photometric": "RGB",
                                      "nodata": None}) as dst:
        dst.write(np.stack([rgb] * 3))
    args = ["landmarks", str(ortho), "--dem", str(scene.dem_path), "--count", "12"]
    refused = CliRunner().invoke(cli, args + ["--out", str(tmp_path / "a")])
    assert refused.exit_code == 1 and "Traceback" not in refused.output
    line, = [ln for ln in refused.output.splitlines() if ln.startswith("Error")]
    assert f"`{ortho}` tags no nodata" in line and "--ortho-nodata 255" in line
    done = CliRunner().invoke(cli, args + ["--out", str(tmp_path / "b"), "--ortho-nodata",
                                           "255", "--json"])
    assert done.exit_code == 0, done.output
    db = LandmarkDatabase.load(json.loads(done.output)["database"])
    assert len(db) == 12 and not np.any(np.asarray(db.chips) == 255)
    bad = CliRunner().invoke(cli, args + ["--out", str(tmp_path / "c"), "--ortho-nodata", "x"])
    assert bad.exit_code == 2 and "--ortho-nodata" in bad.output


def test_landmarks_for_frames_finer_than_the_ortho_says_the_sizes_it_used(tmp_path):
    scene = make_scene(tmp_path, size=400, seed=2)
    args = ["landmarks", str(scene.ortho_path), "--dem", str(scene.dem_path), "--count", "400",
            "--no-progress"]
    plain = json.loads(CliRunner().invoke(cli, args + ["--out", str(tmp_path / "a"),
                                                       "--json"]).output)
    # short of 400 on this small scene, mostly by look-alikes: smaller patches would find
    # more, so the note does not offer them
    failed = plain["candidates"]["failed"]
    assert failed["ambiguous"] > max(failed["relief"], plain["candidates"]["too close"])
    assert "--frame-gsd-m" not in plain["note"] and "sizes" not in plain
    # short by the relief rule (walls every 8 m; look-alikes let through): it does
    walls = json.loads(CliRunner().invoke(
        cli, [a if a != str(scene.dem_path) else str(_rough_dem(scene, tmp_path / "w.tif", 4.0))
              for a in args] + ["--out", str(tmp_path / "w"), "--json", "--max-ambiguity",
                                "0.99"]).output)
    failed = walls["candidates"]["failed"]
    assert failed["relief"] > failed["ambiguous"], walls["candidates"]
    assert "--frame-gsd-m" in walls["note"], walls
    run = CliRunner().invoke(cli, args + ["--out", str(tmp_path / "b"), "--frame-gsd-m", "0.25",
                                          "--json"])
    assert run.exit_code == 0, run.output
    got = json.loads(run.output)
    # the 0.5 m ortho for 0.25 m frames: the chip, patch and spacing halved (the patch at 25)
    assert got["chip_px"] == 65 and got["sizes"]["feature_px"] == 25
    assert got["sizes"]["min_distance_px"] == 20 and "--frame-gsd-m" not in got.get("note", "")
    db = LandmarkDatabase.load(got["database"])
    assert db.chip_px == 65 and db.meta["sizes"]["frame_gsd_m"] == 0.25
    text = CliRunner().invoke(cli, args + ["--out", str(tmp_path / "c"), "--frame-gsd-m", "0.25"])
    assert "65 px chips, 25 px patches 20 px apart for frames of 0.25 m" in text.output
    bad = CliRunner().invoke(cli, args + ["--out", str(tmp_path / "d"), "--frame-gsd-m", "0"])
    assert bad.exit_code != 0 and "--frame-gsd-m" in bad.output


def test_landmarks_frame_gsd_that_is_not_a_finite_number_is_one_line_naming_the_option(tmp_path):
    scene = make_scene(tmp_path, size=400, seed=2)
    for bad in ("nan", "inf"):
        run = CliRunner().invoke(cli, ["landmarks", str(scene.ortho_path), "--dem",
                                       str(scene.dem_path), "--out", str(tmp_path / "a"),
                                       "--frame-gsd-m", bad])
        assert run.exit_code == 2 and "--frame-gsd-m" in run.output, run.output
        assert "Traceback" not in run.output
