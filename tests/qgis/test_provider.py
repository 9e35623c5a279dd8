"""The plugin as ``qgis_process`` sees it: provider, algorithms, parameters, outputs."""

from __future__ import annotations

import json
import subprocess
import zipfile
from pathlib import Path

from tests.qgis.conftest import AERIAL_LDP, PLUGIN_PATH, QGIS_PYTHON, REPO, Qgis


def test_provider_lists_its_three_algorithms(qgis):
    listing = qgis.run_json("list")
    provider = listing["providers"]["aerial_ldp"]
    assert provider["is_active"]
    assert sorted(provider["algorithms"]) == [
        "aerial_ldp:georeference", "aerial_ldp:landmarks", "aerial_ldp:report"]
    plugins = qgis.run("plugins", check=True).stdout
    assert "* aerial_ldp_qgis" in plugins.splitlines()


def test_parameters_are_the_cli_options_in_upper_case_with_help(qgis):
    georef = qgis.run_json("help", "aerial_ldp:georeference")
    params = georef["parameters"]
    assert set(params) == {"FRAMES", "LANDMARKS", "CAMERA", "NAV", "DEM", "OUT", "WORKERS",
                           "SCHEDULER", "COMPARE_COLMAP", "TRUTH", "CRS", "ORTHO_GSD",
                           "NO_ORTHO", "SEED", "MATCH_CONFIG", "SIMILARITY", "HEIGHT_REFERENCE",
                           "ATTITUDE", "NAV_SIGMA_M", "NAV_SIGMA_DEG", "NAV_SIGMA_MIN_M",
                           "NAV_CRS", "CAMERA_SIGMA"}
    # a frame's own EXIF when NAV is not set; the CLI's default accuracy floor
    assert params["NAV"]["optional"] and params["HEIGHT_REFERENCE"]["optional"]
    assert params["NAV_SIGMA_MIN_M"]["default_value"] == 1.0
    assert all(p["help"] for p in params.values())
    assert params["FRAMES"]["type"]["id"] == "multilayer"
    assert params["OUT"]["is_destination"] and params["WORKERS"]["default_value"] == 1
    # the CLI's --similarity choices, as strings; not set: the CLI's default (or the file's)
    similarity = params["SIMILARITY"]["raw_definition"]
    assert similarity["options"] == ["auto", "ncc", "cfog"] and similarity["uses_static_strings"]
    assert params["SIMILARITY"]["optional"] and params["SIMILARITY"]["default_value"] is None
    assert params["MATCH_CONFIG"]["type"]["id"] == "file" and params["MATCH_CONFIG"]["optional"]
    assert {"FOOTPRINTS", "ORTHO_LAYERS", "ORTHOS", "MANIFEST", "OPK", "GCP_LIST", "COLMAP",
            "DONE", "FAILED", "SKIPPED"} <= set(georef["outputs"])
    landmarks = qgis.run_json("help", "aerial_ldp:landmarks")["parameters"]
    assert {"ORTHO", "DEM", "OUT", "COUNT", "CHIP_PX", "FEATURE_PX", "MIN_DISTANCE_PX",
            "MAX_RELIEF_M", "SEARCH_RADIUS_M", "MAX_AMBIGUITY", "HEIGHT",
            "DEM_NODATA", "ORTHO_NODATA", "ORTHO_SIGMA_M", "DEM_SIGMA_M", "RELIEF_FILL",
            "FRAME_GSD_M"} == set(landmarks)
    assert landmarks["ORTHO_NODATA"]["optional"] and not landmarks["ORTHO_NODATA"]["default_value"]
    # empty: the sizes as stated, for frames of the ortho's pixel
    assert landmarks["FRAME_GSD_M"]["optional"] and landmarks["FRAME_GSD_M"]["default_value"] is None
    # empty: the library's default (3 ortho pixels), not a number the plugin made up
    assert landmarks["MAX_RELIEF_M"]["optional"] and landmarks["MAX_RELIEF_M"]["default_value"] is None
    # so is the search radius's (60 m, at most 256 ortho pixels)
    assert landmarks["SEARCH_RADIUS_M"]["optional"]
    assert landmarks["SEARCH_RADIUS_M"]["default_value"] is None
    report = qgis.run_json("help", "aerial_ldp:report")
    assert set(report["parameters"]) == {"DIRECTORY", "OUTPUT"}
    assert "REPORT" in report["outputs"]


def test_plugin_zip_installs_in_a_clean_profile(qgis, tmp_path):
    """``make qgis-plugin``'s zip, unpacked where "Install from ZIP" puts it, loads alone.

    One top folder aerial_ldp_qgis with metadata, icon and code; in a fresh profile, with
    no QGIS_PLUGINPATH, ``plugins enable`` finds it and the provider lists its algorithms.
    """
    zip_path = tmp_path / "aerial_ldp_qgis.zip"
    subprocess.run(["make", "-s", "qgis-plugin", f"QGIS_ZIP={zip_path}"], cwd=REPO, check=True,
                   capture_output=True, text=True, timeout=60)
    with zipfile.ZipFile(zip_path) as z:
        names = set(z.namelist())
        assert {n.split("/")[0] for n in names} == {"aerial_ldp_qgis"}
        expected = {f"aerial_ldp_qgis/{p.name}" for p in
                    (PLUGIN_PATH / "aerial_ldp_qgis").iterdir()
                    if p.is_file() and p.suffix != ".pyc"}
        assert expected <= names
        assert not any("__pycache__" in n for n in names)
        metadata = z.read("aerial_ldp_qgis/metadata.txt").decode()
        assert "hasProcessingProvider=yes" in metadata.splitlines()
        profile = tmp_path / "config"
        z.extractall(profile / "profiles" / "default" / "python" / "plugins")
    env = {k: v for k, v in qgis.env.items() if k != "QGIS_PLUGINPATH"}
    clean = Qgis(qgis.exe, {**env, "QGIS_CUSTOM_CONFIG_PATH": str(profile)})
    assert "aerial_ldp" not in clean.run_json("list")["providers"]
    clean.run("plugins", "enable", "aerial_ldp_qgis", check=True)
    provider = clean.run_json("list")["providers"]["aerial_ldp"]
    assert len(provider["algorithms"]) == 3


def test_the_executable_setting_wins_over_the_environment(qgis, tmp_path):
    not_executable = tmp_path / "aerial-ldp.txt"
    not_executable.write_text("")
    env = {**qgis.env, "AERIAL_LDP_EXE": str(tmp_path / "missing")}   # must not be consulted
    proc = subprocess.run([QGIS_PYTHON, str(Path(__file__).with_name("qgis_setting.py")),
                           str(PLUGIN_PATH), str(AERIAL_LDP), str(not_executable),
                           json.dumps({"DIRECTORY": str(tmp_path)})],
                          env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    outcome = json.loads(proc.stdout.strip().splitlines()[-1])
    assert outcome["group"] == "aerial_ldp"    # Options > Processing > Providers > aerial_ldp
    assert outcome["bad"]["error"] == (f"the Processing setting 'aerial-ldp executable' = "
                                       f"'{not_executable}' is not an executable file")
    # the good setting runs that executable (the report of an empty folder then fails)
    assert f"{AERIAL_LDP} report {tmp_path}" in outcome["good"]["log"]
    assert "error" in outcome["good"] and "missing" not in outcome["good"]["log"]
