"""QGIS for real: ``qgis_process.bin`` headless with the plugin on ``QGIS_PLUGINPATH``.

QGIS (Debian's ``qgis`` and ``python3-qgis``, installed by ``make sysdeps``) is a
hard requirement here: a missing QGIS fails these tests, it does not skip them.
Every run uses a throw-away QGIS profile (``QGIS_CUSTOM_CONFIG_PATH``), so the
tests never touch a user's QGIS settings, and the ``aerial-ldp`` of this
virtualenv (``AERIAL_LDP_EXE``).
"""

from __future__ import annotations

import fcntl
import json
import os
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
PLUGIN_PATH = REPO / "qgis"
MODEL = PLUGIN_PATH / "models" / "georeference_flight.model3"
AERIAL_LDP = Path(sys.executable).with_name("aerial-ldp")
QGIS_PYTHON = "/usr/bin/python3"  # python3-qgis is built for Debian's system Python
# small enough for seconds per frame, large enough that every frame is located
WORLD_ARGS = ["--size-m", "1600", "1000", "--gsd-m", "0.5", "--seed", "0"]
LANDMARK_ARGS = ["--count", "80"]
FLIGHT_ARGS = ["--frames", "3", "--size-px", "1000", "--seed", "0"]


@dataclass(frozen=True)
class Flight:
    root: Path
    ortho: Path
    dem: Path
    landmarks: Path
    frames: list[Path]
    camera: Path
    nav: Path


@dataclass(frozen=True)
class Qgis:
    exe: str
    env: dict

    def run(self, *args: str, timeout: float = 120, check: bool = False,
            **kwargs) -> subprocess.CompletedProcess:
        proc = subprocess.run([self.exe, *args], env=self.env, capture_output=True, text=True,
                              timeout=timeout, **kwargs)
        if check and proc.returncode != 0:
            raise AssertionError(f"qgis_process {' '.join(args)} exited {proc.returncode}:\n"
                                 f"{proc.stdout}\n{proc.stderr}")
        return proc

    def run_json(self, *args: str, **kwargs) -> dict:
        """``qgis_process --json ARGS``: its JSON document (stdout)."""
        proc = self.run("--json", *args, check=True, **kwargs)
        return json.loads(proc.stdout)


def _cli(*args: str, cwd: Path | None = None) -> None:
    subprocess.run([str(AERIAL_LDP), *args], check=True, capture_output=True, text=True,
                   cwd=cwd, timeout=300)


@pytest.fixture(scope="session")
def qgis(tmp_path_factory) -> Qgis:
    exe = shutil.which("qgis_process.bin")
    if exe is None or not Path(QGIS_PYTHON).exists():
        pytest.fail("QGIS is not installed: these tests need Debian's qgis and python3-qgis "
                    "(`make sysdeps` installs them)")
    if not AERIAL_LDP.exists():
        pytest.fail(f"{AERIAL_LDP} is missing: run the tests from the project's virtualenv")
    profile = tmp_path_factory.mktemp("qgis_profile")
    runtime = tmp_path_factory.mktemp("xdg_runtime")
    runtime.chmod(0o700)
    env = {**os.environ, "QT_QPA_PLATFORM": "offscreen", "QGIS_PLUGINPATH": str(PLUGIN_PATH),
           "QGIS_CUSTOM_CONFIG_PATH": str(profile), "AERIAL_LDP_EXE": str(AERIAL_LDP),
           "XDG_RUNTIME_DIR": str(runtime)}
    env.pop("QGIS_OPTS", None)
    q = Qgis(exe, env)
    q.run("plugins", "enable", "aerial_ldp_qgis", check=True)
    return q


@pytest.fixture(scope="session")
def flight(tmp_path_factory) -> Flight:
    """A synthetic world, its landmark database and a 3-frame flight, made once per run.

    With pytest-xdist each worker asks for it; the first builds it under a lock in the
    directory the workers share, the others reuse it.
    """
    base = tmp_path_factory.getbasetemp()
    # under xdist each worker's basetemp is popen-gwN inside this session's basetemp
    shared = base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base
    root = shared / "qgis_flight"
    with open(shared / "qgis_flight.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not (root / "done").exists():
            shutil.rmtree(root, ignore_errors=True)
            root.mkdir()
            _cli("synth", "world", "world", *WORLD_ARGS, cwd=root)
            _cli("landmarks", "world/ortho.tif", "--dem", "world/dem.tif", "--out",
                 "db/landmarks.geojson", *LANDMARK_ARGS, cwd=root)
            _cli("synth", "flight", "world", "flight", *FLIGHT_ARGS, cwd=root)
            (root / "done").write_text("")
    frames = sorted((root / "flight").glob("frame_*.tif"))
    return Flight(root, root / "world" / "ortho.tif", root / "world" / "dem.tif",
                  root / "db" / "landmarks.geojson", frames, root / "flight" / "camera.json",
                  root / "flight" / "nav.json")


def georef_args(flight: Flight, frames: list[Path], out: Path) -> list[str]:
    """The same batch as ``qgis_process run aerial_ldp:georeference`` parameters."""
    return [*(f"--FRAMES={f}" for f in frames), f"--LANDMARKS={flight.landmarks}",
            f"--CAMERA={flight.camera}", f"--NAV={flight.nav}", f"--DEM={flight.dem}",
            f"--OUT={out}"]
