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
