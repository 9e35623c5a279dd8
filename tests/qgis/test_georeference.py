"""``aerial_ldp:georeference`` and the model, run by ``qgis_process`` against the CLI."""

from __future__ import annotations

import json
import shutil
import subprocess
import xml.etree.ElementTree as ET

import numpy as np
import rasterio

from tests.qgis.conftest import AERIAL_LDP, MODEL, PLUGIN_PATH, QGIS_PYTHON, georef_args


def _cli_georef(flight, frames, out, progress="none", extra=()):
    return subprocess.run([str(AERIAL_LDP), "georef", *map(str, frames),
                           "--landmarks", str(flight.landmarks), "--camera", str(flight.camera),
                           "--nav", str(flight.nav), "--dem", str(flight.dem), "--out", str(out),
                           "--progress", progress, *extra], capture_output=True, text=True,
                          timeout=300)


def _poses(out):
    poses = {}
    for path in sorted((out / "frames").glob("*.json")):
        record = json.loads(path.read_text())
        if record["status"] == "ok":
            poses[record["frame"]] = (np.array(record["pose"]["R"]), np.array(record["pose"]["t"]))
    return poses


def test_georeference_gives_the_cli_poses_and_warns_about_a_failed_frame(qgis, flight, tmp_path):
    # a frame the nav file does not know fails alone; the others must still be solved
    stray = tmp_path / "stray.tif"
    shutil.copy(flight.frames[0], stray)
    frames = [*flight.frames, stray]
    cli = _cli_georef(flight, frames, tmp_path / "cli", progress="json")
    assert cli.returncode == 1, cli.stderr          # the CLI: one frame failed
    events = [json.loads(line) for line in cli.stderr.splitlines() if line.startswith("{")]
    assert [e["event"] for e in events] == ["start", *["progress", "item"] * len(frames), "end"]
    assert sorted((e["item"], e["status"]) for e in events if e["event"] == "item") == sorted(
        [(f.stem, "ok") for f in flight.frames] + [("stray", "failed")])
    run = qgis.run_json("run", "aerial_ldp:georeference",
                        *georef_args(flight, frames, tmp_path / "qgis"))
    results, log = run["results"], run["log"]
    assert (results["DONE"], results["FAILED"], results["SKIPPED"]) == (len(flight.frames), 1, 0)
    assert log["warning"] == ["frame stray failed: no navigation prior for frame `stray` in the "
                              "nav file"]
    assert any(line.startswith(f"{f.stem}: ok (") for f in flight.frames for line in log["info"])

    cli_poses, qgis_poses = _poses(tmp_path / "cli"), _poses(tmp_path / "qgis")
    assert sorted(qgis_poses) == sorted(f.stem for f in flight.frames) == sorted(cli_poses)
    for name, (R, t) in cli_poses.items():
        # the same command on the same inputs and seed: the same pose, to the last bit
        np.testing.assert_array_equal(qgis_poses[name][0], R)
        np.testing.assert_array_equal(qgis_poses[name][1], t)

    footprints = json.loads(open(results["FOOTPRINTS"]).read())
    assert sorted(f["properties"]["frame"] for f in footprints["features"]) == sorted(qgis_poses)
    assert sorted(results["ORTHO_LAYERS"]) == sorted(
        str(tmp_path / "qgis" / "frames" / f"{n}.ortho.tif") for n in qgis_poses)
    manifest = json.loads(open(results["MANIFEST"]).read())
    assert manifest["counts"] == {"done": len(flight.frames), "done_with_warnings": 0,
                                  "failed": 1, "pending": 0}


def test_bad_input_fails_with_the_cli_one_line_error(qgis, flight, tmp_path):
    camera = tmp_path / "camera.json"
    camera.write_text(json.dumps({"width": 1000, "height": 1000}))   # no focal length
    bad = flight.__class__(**{**flight.__dict__, "camera": camera})
    cli = _cli_georef(bad, flight.frames[:1], tmp_path / "cli")
    assert cli.returncode == 1
    (error_line,) = [line for line in cli.stderr.splitlines() if line.startswith("Error: ")]
    message = error_line[len("Error: "):]
    run = qgis.run("run", "aerial_ldp:georeference",
                   *georef_args(bad, flight.frames[:1], tmp_path / "qgis"))
    assert run.returncode != 0
    assert f"ERROR:\t{message}" in run.stderr.splitlines(), run.stderr
    assert "Traceback" not in run.stdout + run.stderr


def test_match_config_and_similarity_reach_the_cli(qgis, flight, tmp_path):
    config = tmp_path / "matcher.json"
    config.write_text(json.dumps({"similarity": "ncc", "max_peaks": 2}))
    frames = flight.frames[:1]
    default = _cli_georef(flight, frames, tmp_path / "default", extra=["--no-ortho"])
    cli = _cli_georef(flight, frames, tmp_path / "cli",
                      extra=["--no-ortho", "--match-config", str(config), "--similarity", "cfog"])
    assert default.returncode == 0 and cli.returncode == 0, cli.stderr
    qgis.run_json("run", "aerial_ldp:georeference", *georef_args(flight, frames, tmp_path / "q"),
                  "--NO_ORTHO=true", f"--MATCH_CONFIG={config}", "--SIMILARITY=cfog")
    (name, (R, t)), = _poses(tmp_path / "q").items()
    np.testing.assert_array_equal(_poses(tmp_path / "cli")[name][1], t)
    # CFOG's peaks are not NCC's: had SIMILARITY not reached the command, the poses would agree
    assert not np.array_equal(_poses(tmp_path / "default")[name][1], t)
    # an unknown key: the command's one-line error, naming the file and the key
    config.write_text(json.dumps({"simlarity": "cfog"}))
    run = qgis.run("run", "aerial_ldp:georeference", *georef_args(flight, frames, tmp_path / "b"),
                   f"--MATCH_CONFIG={config}")
    assert run.returncode != 0 and "Traceback" not in run.stdout + run.stderr
    assert f"ERROR:\tmatcher config {config}: unknown matcher setting `simlarity`" in run.stderr


def test_model_chains_landmarks_georeference_a_vrt_mosaic_and_the_report(qgis, flight,
                                                                          tmp_path):
    vrt = tmp_path / "mosaic.vrt"
    run = qgis.run_json(
        "run", str(MODEL), f"--ORTHO={flight.ortho}", f"--DEM={flight.dem}",
        *(f"--FRAMES={f}" for f in flight.frames), f"--CAMERA={flight.camera}",
        f"--NAV={flight.nav}", "--COUNT=80", f"--landmarks:landmarks={tmp_path / 'lm.geojson'}",
        f"--georeference:georef={tmp_path / 'georef'}", f"--mosaic:mosaic={vrt}")
    assert run["results"]["mosaic:mosaic"] == str(vrt)
    database = json.loads((tmp_path / "lm.geojson").read_text())
    assert len(database["features"]) == 80
    orthos = sorted((tmp_path / "georef" / "frames").glob("*.ortho.tif"))
    assert [o.name[:-len(".ortho.tif")] for o in orthos] == [f.stem for f in flight.frames]
    with rasterio.open(vrt) as mosaic, rasterio.open(orthos[0]) as first:
        assert sorted(mosaic.files[1:]) == sorted(map(str, orthos))
        assert mosaic.count == first.count                     # a mosaic, not a band stack
        assert mosaic.crs == first.crs
        # the union of the orthos, to a VRT cell (orthos of other cell sizes are resampled)
        left, bottom, right, top = mosaic.bounds
        cell = max(mosaic.res)
        for o in orthos:
            with rasterio.open(o) as src:
                b = src.bounds
                assert left <= b.left + cell and right >= b.right - cell
                assert bottom <= b.bottom + cell and top >= b.top - cell
        assert (mosaic.read(1) > 0).mean() > 0.3                # the orthos' pixels are there
    # the georeference output folder chains into the report
    report = qgis.run_json("run", "aerial_ldp:report",
                           f"--DIRECTORY={run['results']['georeference:georef']}")
    html = open(report["results"]["REPORT"]).read()
    assert all(f"id='frame-{f.stem}'" in html for f in flight.frames)


def _tree(element):
    # Qt writes a map's attributes in hash order: compare them as dicts
    return (element.tag, element.attrib, [_tree(child) for child in element])


def test_committed_model_is_what_build_model_writes(qgis, tmp_path):
    fresh = tmp_path / "fresh.model3"
    subprocess.run([QGIS_PYTHON, str(PLUGIN_PATH / "models" / "build_model.py"), str(fresh)],
                   env=qgis.env, check=True, capture_output=True, timeout=120)
    assert _tree(ET.parse(fresh).getroot()) == _tree(ET.parse(MODEL).getroot())


def test_navigation_parameters_reach_the_cli(qgis, flight, tmp_path):
    frames = flight.frames[:1]
    # NAV_SIGMA_MIN_M above the flight's stated accuracy: the result says it was raised
    args = [a for a in georef_args(flight, frames, tmp_path / "q")]
    qgis.run_json("run", "aerial_ldp:georeference", *args, "--NO_ORTHO=true",
                  "--NAV_SIGMA_MIN_M=50")
    (result,) = (tmp_path / "q" / "frames").glob("*.json")
    raised = json.loads(result.read_text())["stats"]["nav_sigma_raised"]
    assert raised["used_m"] == [50.0, 50.0, 50.0] and max(raised["stated_m"]) < 50
    # NAV not set: the frames' own EXIF, which these synthetic frames lack -- the
    # command's one-line error names the frame and the tag
    no_nav = [a for a in georef_args(flight, frames, tmp_path / "e") if not a.startswith("--NAV=")]
    run = qgis.run("run", "aerial_ldp:georeference", *no_nav, "--HEIGHT_REFERENCE=ellipsoidal",
                   "--NAV_SIGMA_DEG=2")
    assert run.returncode != 0 and "Traceback" not in run.stdout + run.stderr
    assert "EXIF has no `GPSLatitude`" in run.stderr and frames[0].name in run.stderr
    # NAV_CRS reaches --nav-crs: for a nav.json, which states its CRS, the CLI refuses it
    run = qgis.run("run", "aerial_ldp:georeference", *georef_args(flight, frames, tmp_path / "c"),
                   "--NAV_CRS=EPSG:32610")
    assert run.returncode != 0 and "Traceback" not in run.stdout + run.stderr
    assert "(`--nav-crs`) applies to a CSV with a header" in run.stderr
    # CAMERA_SIGMA reaches --camera-sigma: the pose is adjusted with the camera as uncertain
    qgis.run_json("run", "aerial_ldp:georeference", *georef_args(flight, frames, tmp_path / "s"),
                  "--NO_ORTHO=true", "--CAMERA_SIGMA=focal=1%,pp=5")
    (result,) = (tmp_path / "s" / "frames").glob("*.json")
    fit = json.loads(result.read_text())["stats"]["camera_fit"]
    assert fit["given_sigma"] == {"focal_rel": 0.01, "principal_point_px": 5.0, "k1": 0.0,
                                  "k2": 0.0, "tangential": 0.0}
    run = qgis.run("run", "aerial_ldp:georeference", *georef_args(flight, frames, tmp_path / "t"),
                   "--CAMERA_SIGMA=focal=1")
    assert run.returncode != 0 and "the focal length's in percent" in run.stdout + run.stderr


def test_the_frames_gsd_reaches_the_landmarks_command(qgis, flight, tmp_path):
    out = tmp_path / "lm.geojson"
    qgis.run_json("run", "aerial_ldp:landmarks", f"--ORTHO={flight.ortho}",
                  f"--DEM={flight.dem}", "--COUNT=40", "--FRAME_GSD_M=0.25", f"--OUT={out}")
    sizes = json.loads(out.read_text())["aerial_ldp"]["sizes"]
    # the world's 0.5 m ortho for 0.25 m frames: the stated sizes halved (the patch at 25)
    assert sizes["frame_gsd_m"] == 0.25 and sizes["chip_px"] == 65
    assert sizes["feature_px"] == 25 and sizes["min_distance_px"] == 20
