"""The QGIS desktop itself (under Xvfb): the zip installs through the Plugin Manager."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
from pathlib import Path

import pytest

from tests.qgis.conftest import REPO

SCRIPT = Path(__file__).with_name("qgis_install_zip.py")


def test_zip_installs_through_the_plugin_manager_in_a_clean_profile(qgis, tmp_path):
    if shutil.which("xvfb-run") is None:
        pytest.fail("xvfb-run is not installed (Debian package xvfb; `make sysdeps`)")
    zip_path = tmp_path / "aerial_ldp_qgis.zip"
    subprocess.run(["make", "-s", "qgis-plugin", f"QGIS_ZIP={zip_path}"], cwd=REPO, check=True,
                   capture_output=True, timeout=60)
    profiles, result = tmp_path / "profiles", tmp_path / "result.json"
    env = {k: v for k, v in qgis.env.items()
           if k not in ("QGIS_PLUGINPATH", "QT_QPA_PLATFORM", "QGIS_CUSTOM_CONFIG_PATH")}
    env.update(AERIAL_LDP_TEST_ZIP=str(zip_path), AERIAL_LDP_TEST_RESULT=str(result))
    desktop = subprocess.Popen(["xvfb-run", "-a", "qgis.bin", "--nologo", "--noversioncheck",
                                "--profiles-path", str(profiles), "--code", str(SCRIPT)],
                               env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                               start_new_session=True)
    try:
        desktop.wait(120)
    finally:
        if desktop.poll() is None:  # stop xvfb-run, Xvfb and QGIS together
            os.killpg(desktop.pid, signal.SIGKILL)
            desktop.wait()
    outcome = json.loads(result.read_text())
    assert "error" not in outcome, outcome.get("error")
    assert outcome["active"]
    assert outcome["algorithms"] == ["aerial_ldp:georeference", "aerial_ldp:landmarks",
                                     "aerial_ldp:report"]
    assert Path(outcome["plugin_dir"]) == (profiles / "profiles" / "default" / "python" /
                                           "plugins" / "aerial_ldp_qgis")
