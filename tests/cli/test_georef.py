"""``aerial-ldp georef`` through click's CliRunner."""

import json

import numpy as np
import pytest
from click.testing import CliRunner

from aerial_ldp.cli.main import cli
from aerial_ldp.errors import AerialLDPWarning
from aerial_ldp.frontend import LandmarkDatabase
from tests.georef.scene import make_scene


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    return make_scene(tmp_path_factory.mktemp("scene"), n_frames=2)


def _args(scene, out, *extra):
    return ["georef", *map(str, scene.frames), "--landmarks", str(scene.landmarks),
            "--camera", str(scene.camera), "--nav", str(scene.nav), "--out", str(out),
            "--dem", str(scene.dem), "--no-progress", *extra]


def _invoke(args, monkeypatch):
    # the fake correlator: the CLI has no option for it, so patch the options' default
    from aerial_ldp.georef import GeorefOptions

    monkeypatch.setattr(GeorefOptions, "__init__", _with_fake(GeorefOptions.__init__))
    return CliRunner().invoke(cli, args, catch_exceptions=False)


def _with_fake(init):
    def wrapped(self, *a, **k):
        k["matcher"] = "tests.georef.scene:fake_match_frame"
        init(self, *a, **k)
    return wrapped


def test_cli_georef_success_exits_zero_and_prints_the_manifest(scene, tmp_path, monkeypatch):
    result = _invoke(_args(scene, tmp_path / "out", "--json"), monkeypatch)
    assert result.exit_code == 0, result.output
    summary = json.loads(result.output)
    assert summary["done"] == 2 and summary["failed"] == 0
    assert (tmp_path / "out" / "manifest.json").exists()


def test_cli_georef_exit_status_is_one_when_a_frame_failed(scene, tmp_path, monkeypatch):
    args = _args(scene, tmp_path / "out")
    args.insert(1, str(tmp_path / "nope.png"))
    result = _invoke(args, monkeypatch)
    assert result.exit_code == 1
    assert "2 of 3 frames georeferenced" in result.output
    assert "failed nope" in result.output and "does not exist" in result.output


def test_cli_georef_workers_and_scheduler_are_exclusive(scene, tmp_path):
    result = CliRunner().invoke(cli, _args(scene, tmp_path / "o", "--workers", "2",
                                           "--scheduler", "tcp://127.0.0.1:1"))
    assert result.exit_code == 2 and "either --workers N or --scheduler" in result.output


def test_cli_georef_unwritable_out_is_a_clear_message(scene, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("keep me")
    result = CliRunner().invoke(cli, _args(scene, blocker / "out"))
    assert result.exit_code == 1
    assert "not writable" in result.output and "Traceback" not in result.output
    assert blocker.read_text() == "keep me"


def test_cli_georef_missing_camera_file_is_a_clear_message(scene, tmp_path):
    args = _args(scene, tmp_path / "out")
    args[args.index("--camera") + 1] = str(tmp_path / "camera.json")
    result = CliRunner().invoke(cli, args)
    assert result.exit_code == 1 and "camera file" in result.output and "does not exist" in result.output


def test_cli_georef_without_dem_uses_the_database_source_dem(tmp_path):
    # select_landmarks records the DEM it read as `source_dem`; georef without
    # --dem must find it (absolute, or relative to the database file).
    from aerial_ldp.cli.georef import _database_dem

    dem = tmp_path / "dem.tif"
    dem.write_bytes(b"")
    for recorded in (str(dem), "dem.tif"):
        db = tmp_path / "db.geojson"
        db.write_text(json.dumps({"type": "FeatureCollection", "features": [],
                                  "aerial_ldp": {"source_dem": recorded}}))
        assert _database_dem(db) == str(dem)
    db.write_text(json.dumps({"type": "FeatureCollection", "features": [],
                              "aerial_ldp": {"source_dem": str(tmp_path / "missing.tif")}}))
    # a DEM that moved: said, not silently no footprints and orthos
    with pytest.warns(AerialLDPWarning, match=r"missing.tif`, does not exist \(moved\?\): give "
                                              r"it as --dem"):
        assert _database_dem(db) is None


def test_a_database_built_with_relative_paths_finds_its_dem_from_anywhere(tmp_path,
                                                                          monkeypatch):
    # `landmarks ortho.tif --dem dem.tif --out db/db.gpkg` in the data's folder, then
    # georef from another one: the DEM recorded as typed was looked for beside the database
    from aerial_ldp.cli.georef import _database_dem
    from tests.frontend._scene import make_scene

    (tmp_path / "data").mkdir()
    scene = make_scene(tmp_path / "data", size=300)
    monkeypatch.chdir(tmp_path / "data")
    (tmp_path / "data" / "db").mkdir()
    built = CliRunner().invoke(cli, ["landmarks", scene.ortho_path.name, "--dem",
                                     scene.dem_path.name, "--out", "db/db.gpkg", "--count", "5"])
    assert built.exit_code == 0, built.output
    monkeypatch.chdir(tmp_path)
    assert _database_dem(tmp_path / "data" / "db" / "db.gpkg") == str(scene.dem_path)
    meta = LandmarkDatabase.load(tmp_path / "data" / "db" / "db.gpkg").meta
    assert meta["source_ortho"] == str(scene.ortho_path)


def test_cli_georef_without_any_dem_says_there_will_be_no_footprints_nor_orthos(
        scene, tmp_path, monkeypatch):
    args = [a for a in _args(scene, tmp_path / "out")]
    i = args.index("--dem")
    del args[i:i + 2]
    result = _invoke(args, monkeypatch)
    assert result.exit_code == 0, result.output
    assert "warning: no DEM (--dem, or the one the database was built from): the frames get " \
        "no footprint and no ortho" in result.output


def test_cli_georef_without_nav_reads_exif_and_names_what_is_missing(scene, tmp_path,
                                                                   monkeypatch):
    # no --nav: the priors come from the frames' EXIF; these PNGs have none
    args = [a for a in _args(scene, tmp_path / "out") if a != "--nav" and a != str(scene.nav)]
    result = _invoke(args, monkeypatch)
    assert result.exit_code != 0
    assert "`GPSLatitude`" in result.output and str(scene.frames[0]) in result.output


def test_cli_georef_geo_txt_and_nav_sigmas(scene, tmp_path, monkeypatch):
    # the same priors as an ODM geo.txt without accuracies: --nav-sigma-* fill them in
    nav = json.loads(scene.nav.read_text())
    from aerial_ldp.geo.frame import LocalFrame

    local = LocalFrame.from_dict(nav["local_frame"])
    lines = [local.crs]
    for e in nav["frames"]:
        x, y, z = local.crs_from_enu([e["center_enu"]])[0]
        lines.append(f"{e['name']} {x:.4f} {y:.4f} {z:.4f} " + " ".join(map(str, e["hpr_deg"])))
    geo = tmp_path / "geo.txt"
    geo.write_text("\n".join(lines) + "\n")
    args = [str(geo) if a == str(scene.nav) else a for a in _args(scene, tmp_path / "o1")]
    result = _invoke(args, monkeypatch)
    assert result.exit_code != 0 and "no horizontal accuracy" in result.output
    result = _invoke(args + ["--nav-sigma-m", "10", "--nav-sigma-deg", "1"], monkeypatch)
    assert result.exit_code == 0, result.output


SEEN_OPTIONS = []


def recording_match_frame(frame_image, camera, prior, database, frame, *, options=None):
    """The fake correlator, noting the ``MatchOptions`` the batch gave it."""
    from tests.georef.scene import fake_match_frame

    SEEN_OPTIONS.append(options)
    return fake_match_frame(frame_image, camera, prior, database, frame, options=options)


def _invoke_recording(args, monkeypatch):
    from tests.georef.cli_harness import invoke

    SEEN_OPTIONS.clear()
    return invoke(args, monkeypatch, matcher=f"{__name__}:recording_match_frame")


def test_cli_georef_match_config_reaches_the_matcher_and_flags_override_it(scene, tmp_path,
                                                                           monkeypatch):
    from aerial_ldp.frontend import MatchOptions

    config = tmp_path / "matcher.json"
    config.write_text(json.dumps({"similarity": "ncc", "max_peaks": 2, "min_score": 0.4,
                                  "match_resolution": True}))
    result = _invoke_recording(_args(scene, tmp_path / "out", "--match-config", config),
                               monkeypatch)
    assert result.exit_code == 0, result.output
    assert SEEN_OPTIONS == [MatchOptions(similarity="ncc", max_peaks=2, min_score=0.4,
                                         match_resolution=True)] * 2
    result = _invoke_recording(_args(scene, tmp_path / "out2", "--match-config", config,
                                     "--similarity", "cfog", "--no-match-resolution"),
                               monkeypatch)
    assert result.exit_code == 0, result.output
    assert SEEN_OPTIONS == [MatchOptions(similarity="cfog", max_peaks=2, min_score=0.4,
                                         match_resolution=False)] * 2
    # no file, no flag: the matcher's defaults
    result = _invoke_recording(_args(scene, tmp_path / "out3"), monkeypatch)
    assert result.exit_code == 0 and SEEN_OPTIONS == [None, None]


@pytest.mark.parametrize("content, words", [
    ({"simlarity": "cfog"}, ["unknown matcher setting `simlarity`"]),
    ({"max_peaks": "3"}, ["`max_peaks` must be an integer", '"3"']),
    ({"match_resolution": 1}, ['`match_resolution` must be true, false or "auto"']),
    ({"match_resolution": "yes"}, ['`match_resolution` must be true, false or "auto"', '"yes"']),
    ({"min_score": 1.5}, ["`min_score` must be in [0, 1)"]),
    ({"similarity": "mi"}, ["`similarity` must be one of"]),
    (["similarity", "cfog"], ["must be a JSON object"]),
    ("similarity: cfog", ["unreadable JSON"]),
])
def test_cli_georef_bad_match_config_is_one_line_naming_file_and_key(scene, tmp_path,
                                                                      monkeypatch, content,
                                                                      words):
    config = tmp_path / "matcher.json"
    config.write_text(content if isinstance(content, str) else json.dumps(content))
    out = tmp_path / "out"
    result = _invoke_recording(_args(scene, out, "--match-config", config), monkeypatch)
    assert result.exit_code == 1
    line, = result.output.strip().splitlines()
    assert line.startswith("Error: matcher config ") and str(config) in line
    assert all(w in line for w in words), line
    assert SEEN_OPTIONS == [] and not (out / "manifest.json").exists()


def test_cli_georef_changed_match_config_redoes_the_frames(scene, tmp_path, monkeypatch):
    config = tmp_path / "matcher.json"
    out = tmp_path / "out"
    config.write_text(json.dumps({"similarity": "cfog"}))
    assert _invoke_recording(_args(scene, out, "--match-config", config),
                             monkeypatch).exit_code == 0
    result = _invoke_recording(_args(scene, out, "--match-config", config), monkeypatch)
    assert result.exit_code == 0 and "(2 already done)" in result.output and not SEEN_OPTIONS
    config.write_text(json.dumps({"similarity": "cfog", "max_peaks": 3}))
    result = _invoke_recording(_args(scene, out, "--match-config", config), monkeypatch)
    assert result.exit_code == 0 and "2 redone" in result.output, result.output
    assert len(SEEN_OPTIONS) == 2
    # the same settings given by a flag, with a default restated: nothing to redo
    config.write_text(json.dumps({"max_peaks": 3, "guide_anchors": 12}))
    result = _invoke_recording(_args(scene, out, "--match-config", config, "--similarity",
                                     "cfog"), monkeypatch)
    assert result.exit_code == 0 and "(2 already done)" in result.output, result.output


@pytest.mark.slow
def test_a_real_dji_frame_as_stored_is_georeferenced_from_its_exif(tmp_path):
    # ../shared/real/orthority_ngi_qb2/odm, read in place: the frame as the drone wrote it
    # (distorted; a GDAL TIFF with its EXIF and DJI XMP), OpenSfM's reconstruction.json as
    # the camera file, the EXIF prior; the reference: the mosaic of the flight's other frames
    from pipelines.real_odm import write_odm_reference
    from tests.real_data import real_dir

    real = write_odm_reference("0136", tmp_path / "mosaic.tif", real_dir())
    runner = CliRunner()
    db = tmp_path / "db.gpkg"
    # the landmarks sized for the frames' pixel (0.12 m at their centre, the mosaic 0.25 m)
    built = runner.invoke(cli, ["landmarks", str(real["ortho"]), "--dem", str(real["dsm"]),
                                "--out", str(db), "--count", "200", "--frame-gsd-m", "0.12"])
    assert built.exit_code == 0, built.output
    args = ["georef", str(real["frame"]), "--landmarks", str(db), "--camera",
            str(real["camera"]), "--out", str(tmp_path / "out"), "--no-ortho", "--json"]
    # DJI's altitude is "above sea level" in EXIF and its gimbal states no accuracy:
    # each is asked for, in one line naming the frames' folder
    refused = runner.invoke(cli, args)
    assert refused.exit_code != 0 and "height_reference" in refused.output, refused.output
    refused = runner.invoke(cli, args + ["--height-reference", "ellipsoidal"])
    assert refused.exit_code != 0 and "attitude accuracy" in refused.output, refused.output
    done = runner.invoke(cli, args + ["--height-reference", "ellipsoidal", "--nav-sigma-deg", "2"])
    assert done.exit_code == 0, done.output
    result = json.loads((tmp_path / "out" / "frames" / "100_0005_0136.json").read_text())
    assert result["status"] == "ok" and result["camera"]["model"] == "FULL_OPENCV"
    off = np.asarray(result["center"]["crs"]) - real["centre_crs"]
    std = np.array([result["std"][k] for k in "XYZ"])
    assert np.linalg.norm(off) < 0.3 and np.all(np.abs(off) < 3 * std + 0.02), (off, std)
    # the RTK sigma (1 cm) was raised, so the narrow passes ran from the first pose
    assert any("nav_sigma_min_m" in w for w in result["warnings"])
    assert not any(w.startswith("landmarks:") for w in result["warnings"]), result["warnings"]
    # landmarks sized for the ortho's own pixel: the frame is told the option and its value
    plain = tmp_path / "plain.gpkg"
    assert runner.invoke(cli, ["landmarks", str(real["ortho"]), "--dem", str(real["dsm"]),
                               "--out", str(plain)]).exit_code == 0
    told = runner.invoke(cli, [str(plain) if a == str(db) else a for a in args[:-3]]
                         + [str(tmp_path / "plain"), "--no-ortho", "--height-reference",
                            "ellipsoidal", "--nav-sigma-deg", "2"])
    said = [w for w in json.loads((tmp_path / "plain" / "frames" / "100_0005_0136.json")
                                  .read_text())["warnings"] if w.startswith("landmarks:")]
    assert said and "2.0x finer" in said[0] and "--frame-gsd-m 0.13" in said[0], said
    assert "--frame-gsd-m 0.13" in told.output
    assert [p["kind"] for p in result["stats"]["passes"]][:2] == ["prior", "pose"]
    # the frame as its own camera: DJI's factory calibration in its XMP (DewarpData), not
    # the flight's: held exact (--camera-sigma exact) the pose is 0.45 m off at a few cm of
    # standard deviation; by default the focal length and principal point are adjusted
    # with it as uncertain, and the standard deviations cover the offset
    own = [a if a != str(real["camera"]) else str(real["frame"]) for a in args]
    own += ["--height-reference", "ellipsoidal", "--nav-sigma-deg", "2"]
    got = {}
    for label, extra in (("exact", ["--camera-sigma", "exact"]), ("default", [])):
        own[own.index("--out") + 1] = str(tmp_path / label)
        done = runner.invoke(cli, own + extra)
        assert done.exit_code == 0, done.output
        result = json.loads((tmp_path / label / "frames" / "100_0005_0136.json").read_text())
        assert result["status"] == "ok"
        off = np.asarray(result["center"]["crs"]) - real["centre_crs"]
        got[label] = off, np.array([result["std"][k] for k in "XYZ"]), result, done.output
    off, std, result, output = got["exact"]
    assert np.linalg.norm(off) < 0.8 and np.any(np.abs(off) > 3 * std), (off, std)
    assert "camera_fit" not in result["stats"]
    assert any(w.startswith("camera: DJI factory calibration") and "held exact" in w
               for w in result["warnings"]), result["warnings"]
    off, std, result, output = got["default"]
    assert np.linalg.norm(off) < 0.8 and np.all(np.abs(off) < 3 * std), (off, std)
    fit = result["stats"]["camera_fit"]
    assert fit["given_sigma"] == {"focal_rel": 0.005, "principal_point_px": 6.84, "k1": 0.0,
                                  "k2": 0.0, "tangential": 0.0}
    assert abs(fit["correction"]["focal_rel"]) < 3 * 0.005
    assert result["camera"] == fit["camera"] and result["camera"]["model"] == "FULL_OPENCV"
    # one line on the console, not Python's warning with its file and source line
    said = [line for line in output.splitlines() if "factory calibration" in line]
    assert said and said[0].startswith(f"warning: camera `{real['frame']}`: DJI factory"), said
    assert "AerialLDPWarning" not in output
    # and the frame's result says so too, for a pipeline that reads results, not consoles
    assert any(w.startswith("camera: DJI factory calibration") and "as uncertain" in w
               for w in result["warnings"]), result["warnings"]


def test_a_real_ngi_frame_with_orthority_files_is_georeferenced(tmp_path):
    # ../shared/real/orthority_ngi_qb2, read in place: the NGI frame of 2015 with Orthority's
    # interior parameters (YAML) and exterior parameters (CSV + .prj), moved 32 m and
    # 0.3 deg as a navigation would be; the reference: the QuickBird-2 ortho of 2003
    import csv
    import warnings

    from pipelines.real_pairs import write_ngi_reference
    from tests.real_data import real_dir

    real = write_ngi_reference("0182", tmp_path / "qb2.tif", real_dir())
    rows = list(csv.reader(real["nav"].read_text().splitlines()))
    for r in rows[1:]:
        r[1], r[2], r[6] = (repr(float(r[1]) + 25.0), repr(float(r[2]) - 20.0),
                            repr(float(r[6]) + 0.3))
    nav = tmp_path / "nav.csv"
    nav.write_text("\n".join(",".join(r) for r in rows) + "\n")
    runner = CliRunner()
    db = tmp_path / "db.geojson"
    built = runner.invoke(cli, ["landmarks", str(real["ortho"]), "--dem", str(real["dem"]),
                                "--out", str(db)])
    assert built.exit_code == 0, built.output
    args = ["georef", str(real["frame"]), "--landmarks", str(db), "--camera",
            str(real["camera"]), "--nav", str(nav), "--nav-sigma-m", "30", "--nav-sigma-deg",
            "0.5", "--dem", str(real["dem"]), "--out", str(tmp_path / "out"), "--no-progress"]
    # no .prj beside the CSV: the CRS of its x, y, z is asked for, in one line
    refused = runner.invoke(cli, args)
    assert refused.exit_code != 0 and "--nav-crs" in refused.output, refused.output
    (tmp_path / "nav.prj").write_text(real["nav"].with_suffix(".prj").read_text())
    # the DEM's heights are EGM2008 (its compound CRS) and so are the landmarks'; the CSV's
    # (SOURCE.md) too, but its .prj says nothing of heights: taken as ellipsoidal, they
    # could reach EGM2008 only through a geoid grid PROJ lacks here, and are refused
    # (where PROJ has the grid, they are converted instead)
    from pyproj.transformer import TransformerGroup

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        has_grid = TransformerGroup("EPSG:4979", "EPSG:4326+3855").best_available
    refused = runner.invoke(cli, args + ["--out", str(tmp_path / "as_ellipsoidal")])
    if has_grid:
        assert refused.exit_code == 0, refused.output
    else:
        assert refused.exit_code != 0, refused.output
        assert "navigation heights are ellipsoidal, and reaching EPSG:3855 heights needs the " \
            "grid(s)" in refused.output, refused.output
    args += ["--height-reference", "EPSG:3855"]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        done = runner.invoke(cli, args)
    assert done.exit_code == 0, done.output
    # no warning for the user's console: pyproj's about the PROJ string of the gcp_list.txt
    # header (ODM's header takes nothing else) is not the user's business
    assert not [str(w.message) for w in caught if issubclass(w.category, UserWarning)]
    result = json.loads((tmp_path / "out" / "frames" / f"{real['frame'].stem}.json").read_text())
    assert result["status"] == "ok" and result["camera"]["model"] == "PINHOLE"
    assert result["center"]["height_reference"] == "EPSG:3855"
    off = np.asarray(result["center"]["crs"]) - real["centre_crs"]
    std = np.array([result["std"][k] for k in "XYZ"])
    # 3.9 m from the truth, against standard deviations of 8.5, 6.3 and 1.7 m
    assert np.linalg.norm(off) < 10.0 and np.all(np.abs(off) < 3 * std), (off, std)
