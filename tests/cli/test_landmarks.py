"""``aerial-ldp landmarks``."""

from __future__ import annotations

import json

import numpy as np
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
