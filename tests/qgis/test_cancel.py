"""Cancelling stops the ``aerial-ldp`` child (and its process group) cleanly."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import time
from pathlib import Path

from tests.qgis.conftest import AERIAL_LDP, PLUGIN_PATH, QGIS_PYTHON, georef_args

SCRIPT = Path(__file__).with_name("qgis_cancel.py")


def _alive(pid: int) -> bool:
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except FileNotFoundError:
        return False
    return "\nState:\tZ" not in status


def _children_writing_to(out: Path) -> list[int]:
    """Pids of aerial-ldp processes whose command line names ``out`` (this test's dir)."""
    pids = []
    for proc in Path("/proc").iterdir():
        if proc.name.isdigit():
            try:
                cmdline = (proc / "cmdline").read_bytes().split(b"\0")
            except OSError:
                continue
            if str(out).encode() in cmdline and _alive(int(proc.name)):
                pids.append(int(proc.name))
    return pids


def _where(pid: int) -> str:
    """What a process is doing, from /proc: state, CPU seconds, and each thread's wait channel."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        tids = sorted(p.name for p in Path(f"/proc/{pid}/task").iterdir())
        waits = [Path(f"/proc/{pid}/task/{t}/wchan").read_text() or "-" for t in tids]
    except OSError as error:
        return f"pid {pid}: {error}"
    cpu_s = (int(stat[11]) + int(stat[12])) / os.sysconf("SC_CLK_TCK")
    return (f"pid {pid} state {stat[0]}, {cpu_s:.1f} CPU s, {len(tids)} threads waiting in "
            f"{sorted(set(waits))}; children {_children(pid)}")


def _children(pid: int) -> list[str]:
    """Command lines of ``pid``'s child processes."""
    out = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            kids = (task / "children").read_text().split()
        except OSError:
            continue
        for kid in kids:
            try:
                out.append(Path(f"/proc/{kid}/cmdline").read_bytes().replace(b"\0", b" ")
                           .decode(errors="replace")[:200])
            except OSError:
                pass
    return out


def test_cancel_stops_the_child_and_the_batch_resumes(qgis, flight, tmp_path):
    out = tmp_path / "out"
    params = {"FRAMES": [str(f) for f in flight.frames], "LANDMARKS": str(flight.landmarks),
              "CAMERA": str(flight.camera), "NAV": str(flight.nav), "DEM": str(flight.dem),
              "OUT": str(out)}
    proc = subprocess.run([QGIS_PYTHON, str(SCRIPT), str(PLUGIN_PATH), json.dumps(params)],
                          env=qgis.env, capture_output=True, text=True, timeout=180)
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    assert result["cancelled"]
    assert result["error"] == "Georeference frames (RANSAC/LD) was cancelled"
    (pid,) = map(int, re.findall(r"cancelled: aerial-ldp \(pid (\d+)\) was stopped", result["log"]))
    assert not _alive(pid) and _children_writing_to(out) == []
    assert result["stop_s"] < 10
    manifest = json.loads((out / "manifest.json").read_text())
    assert 1 <= manifest["counts"]["done"] < len(flight.frames)
    # nothing half-written: the CLI resumes the batch, skipping the finished frames
    rerun = subprocess.run([str(AERIAL_LDP), "georef", *map(str, flight.frames), "--landmarks",
                            str(flight.landmarks), "--camera", str(flight.camera), "--nav",
                            str(flight.nav), "--dem", str(flight.dem), "--out", str(out),
                            "--json", "--no-progress"], capture_output=True, text=True,
                           timeout=300)
    summary = json.loads(rerun.stdout)
    assert rerun.returncode == 0 and summary["done"] == len(flight.frames)
    assert summary["skipped"] == manifest["counts"]["done"]


def test_killing_qgis_process_stops_a_silent_child(qgis, flight, tmp_path):
    """A child in a phase without output (no broken pipe to notice) still dies with QGIS.

    The stand-in ``aerial-ldp`` only sleeps: it never writes, so only the plugin's
    parent-death signal can stop it when ``qgis_process`` is killed.
    """
    silent = tmp_path / "aerial-ldp"
    silent.write_text("#!/usr/bin/env python3\nimport time\ntime.sleep(300)\n")
    silent.chmod(0o755)
    out = tmp_path / "out"
    log = tmp_path / "qgis_process.log"
    with open(log, "w") as sink:
        runner = subprocess.Popen([qgis.exe, "run", "aerial_ldp:georeference",
                                   *georef_args(flight, flight.frames, out)],
                                  env={**qgis.env, "AERIAL_LDP_EXE": str(silent)},
                                  stdout=sink, stderr=subprocess.STDOUT)
    try:
        # qgis_process starts, loads the plugin and runs the algorithm first: slow when the
        # other test worker is busy (a wait for start-up, not a timing assertion)
        deadline = time.monotonic() + 180
        while (not _children_writing_to(out) and runner.poll() is None
               and time.monotonic() < deadline):
            time.sleep(0.1)
        assert _children_writing_to(out), ("the stand-in aerial-ldp never started; "
                                           f"qgis_process exit status {runner.poll()}; "
                                           f"{_where(runner.pid)}; its output ends:\n"
                                           f"{log.read_text()[-3000:]}")
    finally:
        os.kill(runner.pid, signal.SIGKILL)
        runner.wait()
    deadline = time.monotonic() + 10
    while _children_writing_to(out) and time.monotonic() < deadline:
        time.sleep(0.1)
    orphans = _children_writing_to(out)
    for pid in orphans:  # only this test's stand-in (its command line names this test's dir)
        os.kill(pid, signal.SIGKILL)
    assert orphans == []
