"""``aerial-ldp synth world`` and ``synth flight`` through click's CliRunner."""

import json

import numpy as np
import pytest
import rasterio
from click.testing import CliRunner

from aerial_ldp.cli.main import cli


def test_synth_world_then_flight_small(tmp_path):
    runner = CliRunner()
    r = runner.invoke(cli, ["synth", "world", str(tmp_path / "w"), "--size-m", "700", "400",
                            "--gsd-m", "1", "--relief-m", "30", "--seed", "3"])
    assert r.exit_code == 0, r.output
    assert "EPSG:32610" in r.output and "700 x 400 m" in r.output
    assert {p.name for p in (tmp_path / "w").iterdir()} == {"world.json", "ortho.tif", "dem.tif"}
    r = runner.invoke(cli, ["synth", "flight", str(tmp_path / "w"), str(tmp_path / "f"),
                            "--frames", "2", "--size-px", "200", "--pixel-um", "508",
                            "--altitude-ft", "1000", "--clouds", "1", "--decoys", "1",
                            "--seed", "1"])
    assert r.exit_code == 0, r.output
    assert "2 frames 200 x 200 px" in r.output
    truth = json.loads((tmp_path / "f" / "truth.json").read_text())
    assert truth["altitude_m"] == pytest.approx(304.8) and truth["camera"]["focal_px"] == pytest.approx(300.0)
    assert sorted(e["kind"] for e in truth["events"]) == ["cloud", "cloud", "decoy"]
    assert (tmp_path / "f" / "frame_0001.tif").is_file()
    # through a distorted lens from a COLMAP cameras.txt: camera.json carries the model
    (tmp_path / "cameras.txt").write_text("1 RADIAL 200 160 300 100 80 -0.12 0.03\n")
    r = runner.invoke(cli, ["synth", "flight", str(tmp_path / "w"), str(tmp_path / "g"),
                            "--frames", "1", "--camera", str(tmp_path / "cameras.txt"),
                            "--altitude-ft", "1000", "--seed", "1"])
    assert r.exit_code == 0, r.output
    assert "1 frames 200 x 160 px RADIAL" in r.output
    cam = json.loads((tmp_path / "g" / "camera.json").read_text())
    assert cam == {"width": 200, "height": 160, "model": "RADIAL",
                   "params": [300.0, 100.0, 80.0, -0.12, 0.03]}


def test_synth_world_from_a_users_ortho(tmp_path):
    path = tmp_path / "mine.tif"
    with rasterio.open(path, "w", driver="GTiff", width=300, height=200, count=1, dtype="uint8",
                       crs="EPSG:32633", transform=rasterio.transform.from_origin(400000, 5000000, 0.5, 0.5)) as dst:
        dst.write(np.random.default_rng(0).integers(0, 255, (1, 200, 300), dtype=np.uint8))
    r = CliRunner().invoke(cli, ["synth", "world", str(tmp_path / "w"), "--ortho", str(path),
                                 "--height-m", "200"])
    assert r.exit_code == 0, r.output
    assert "EPSG:32633" in r.output and "200.0..200.0 m" in r.output


def test_synth_bad_inputs_name_the_file(tmp_path):
    runner = CliRunner()
    path = tmp_path / "nocrs.tif"
    with rasterio.open(path, "w", driver="GTiff", width=10, height=10, count=1, dtype="uint8") as dst:
        dst.write(np.zeros((1, 10, 10), np.uint8))
    r = runner.invoke(cli, ["synth", "world", str(tmp_path / "w"), "--ortho", str(path)])
    assert r.exit_code != 0 and "nocrs.tif" in r.output and "no CRS" in r.output
    (tmp_path / "empty").mkdir()
    r = runner.invoke(cli, ["synth", "flight", str(tmp_path / "empty"), str(tmp_path / "f")])
    assert r.exit_code != 0 and "world.json" in r.output


def test_synth_flight_plants_gross_errors_at_the_given_landmarks(tmp_path):
    from aerial_ldp.frontend.database import LandmarkDatabase
    from data_synth.world import make_world

    w = make_world(tmp_path / "w", size_m=(700.0, 400.0), gsd_m=1.0, relief_m=20.0, seed=2)
    xy = w.origin[:2] + np.array([[-50.0, 30.0], [0.0, -40.0], [55.0, 20.0]])
    xyz = np.column_stack([xy, w.height_at(xy)])
    db = LandmarkDatabase(ids=["a", "b", "c"], xyz=xyz, crs=w.crs,
                          chips=np.zeros((3, 8, 8), np.uint8),
                          chip_affine=np.tile(np.eye(3), (3, 1, 1)), chip_gsd=1.0,
                          texture=1.0, uniqueness=1.0)
    path = db.save(tmp_path / "db.geojson")
    r = CliRunner().invoke(cli, ["synth", "flight", str(tmp_path / "w"), str(tmp_path / "f"),
                                 "--frames", "1", "--size-px", "200", "--pixel-um", "508",
                                 "--altitude-ft", "1000", "--built-over", "2",
                                 "--landmarks", str(path)])
    assert r.exit_code == 0, r.output
    truth = json.loads((tmp_path / "f" / "truth.json").read_text())
    sites = np.array([e["site_crs"] for e in truth["events"]])
    assert len(sites) == 2
    assert np.min(np.hypot(*(sites[:, None, :] - xy[None]).transpose(2, 0, 1)), axis=1).max() < 1e-6
