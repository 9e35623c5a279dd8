"""Issue 13 on a real Dask cluster: ``dask scheduler`` + ``dask worker`` processes on 127.0.0.1.

All workers killed mid-batch (retried on the restarted ones; a finished frame is
never overwritten), no worker left (one clear line after ``--worker-timeout``),
and relative paths with ``--scheduler`` (resolved in the caller's directory,
not the workers').
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.georef.cli_harness import (FAST, SLOW, environment, error_lines, georef_args,
                                        ok_results, popen, run, wait_for)
from tests.georef.scene import make_scene

DASK = str(Path(sys.executable).with_name("dask"))


def _finish(proc: subprocess.Popen, timeout: float) -> str:
    """Wait for ``proc``; its stderr. A hang fails with what it printed so far."""
    try:
        return proc.communicate(timeout=timeout)[1]
    except subprocess.TimeoutExpired:
        proc.send_signal(signal.SIGABRT)  # the harness's PYTHONFAULTHANDLER: where it hung
        try:
            err = proc.communicate(timeout=15)[1]
        except subprocess.TimeoutExpired:
            _kill_group(proc)
            err = proc.communicate()[1]
        _kill_group(proc)
        raise AssertionError(f"the batch hung; stderr:\n{err}") from None


def _kill_group(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)


@pytest.fixture(scope="module")
def scheduler(tmp_path_factory):
    """A ``dask scheduler`` on 127.0.0.1 (random port); yields (address, client)."""
    from dask.distributed import Client

    tmp = tmp_path_factory.mktemp("scheduler")
    sched_file = tmp / "scheduler.json"
    proc = subprocess.Popen([DASK, "scheduler", "--host", "127.0.0.1", "--port", "0",
                             "--no-dashboard", "--scheduler-file", str(sched_file)],
                            cwd=tmp, env=environment(), start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        wait_for(lambda: sched_file.exists() and sched_file.stat().st_size > 0, timeout=60,
                 what="the scheduler")
        address = json.loads(sched_file.read_text())["address"]
        with Client(address, timeout="30s") as client:
            yield address, client
    finally:
        _kill_group(proc)


def _workers(address: str, client, n: int, cwd: Path) -> subprocess.Popen:
    """``dask worker`` with ``n`` single-threaded processes (a nanny each), own group."""
    before = len(client.scheduler_info(n_workers=-1)["workers"])
    cwd.mkdir(parents=True, exist_ok=True)
    proc = subprocess.Popen([DASK, "worker", address, "--nworkers", str(n), "--nthreads", "1",
                             "--no-dashboard", "--death-timeout", "60"],
                            cwd=cwd, env=environment(), start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wait_for(lambda: len(client.scheduler_info(n_workers=-1)["workers"]) >= before + n,
             timeout=120, what=f"{n} workers")
    return proc


def _no_workers(client) -> None:
    wait_for(lambda: not client.scheduler_info(n_workers=-1)["workers"], timeout=60,
             what="the scheduler to forget the workers")


@pytest.mark.slow
def test_all_workers_killed_mid_batch_are_retried_on_restarted_workers(tmp_path, scheduler):
    address, client = scheduler
    scene = make_scene(tmp_path / "scene", n_frames=6)
    out = tmp_path / "out"
    group = _workers(address, client, 2, tmp_path / "w1")
    batch = popen(georef_args(scene, out, "--scheduler", address, "--worker-timeout", 90),
                  matcher=SLOW)
    try:
        wait_for(lambda: len(ok_results(out)) >= 1, batch, what="a first frame")
        assert batch.poll() is None, batch.communicate()[1]
        _kill_group(group)  # every worker and its nanny, at once
        finished = ok_results(out)
        time.sleep(1.5)
        group = _workers(address, client, 2, tmp_path / "w2")
        err = _finish(batch, 240)
    finally:
        _kill_group(batch)
        _kill_group(group)
    assert batch.returncode == 0, err
    m = json.loads((out / "manifest.json").read_text())
    assert m["counts"] == {**m["counts"], "done": 6, "failed": 0, "pending": 0}
    now = ok_results(out)
    assert sorted(now) == [f"frame_{k:03d}" for k in range(6)]
    # a finished frame is never redone nor overwritten by a failure
    assert {k: now[k] for k in finished} == finished
    images = (out / "colmap" / "images.txt").read_text().splitlines()
    assert len([ln for ln in images if ln and not ln.startswith("#")]) == 2 * 6
    assert not list(out.rglob("*.part"))
    _no_workers(client)


@pytest.mark.slow
def test_no_worker_left_is_one_clear_line_and_finished_frames_stay(tmp_path, scheduler):
    address, client = scheduler
    scene = make_scene(tmp_path / "scene", n_frames=5)
    out = tmp_path / "out"
    group = _workers(address, client, 1, tmp_path / "w")
    batch = popen(georef_args(scene, out, "--scheduler", address, "--worker-timeout", 4),
                  matcher=SLOW)
    try:
        wait_for(lambda: len(ok_results(out)) >= 1, batch, what="a first frame")
        assert batch.poll() is None, batch.communicate()[1]
        _kill_group(group)
        finished = ok_results(out)
        t0 = time.time()
        err = _finish(batch, 120)
        waited = time.time() - t0
    finally:
        _kill_group(batch)
        _kill_group(group)
    assert batch.returncode == 1, err
    lines = error_lines(err)
    assert len(lines) == 1 and "Traceback" not in err, err
    assert "no dask worker" in lines[0].lower() and address in lines[0], lines[0]
    assert waited >= 3.0  # it waited for workers to come back before giving up
    m = json.loads((out / "manifest.json").read_text())
    assert m["counts"]["failed"] == 0 and m["counts"]["pending"] >= 1
    now = ok_results(out)
    assert {k: now.get(k) for k in finished} == finished
    _no_workers(client)


@pytest.mark.slow
def test_relative_paths_with_scheduler_resolve_in_the_callers_directory(tmp_path, scheduler):
    address, client = scheduler
    scene = make_scene(tmp_path / "scene", n_frames=2)
    elsewhere = tmp_path / "worker_home"
    group = _workers(address, client, 1, elsewhere)
    try:
        rel = ["georef", "frame_000.png", "frame_001.png", "--landmarks", "landmarks.geojson",
               "--camera", "camera.json", "--nav", "nav.json", "--dem", "dem.tif",
               "--out", "out", "--scheduler", address, "--no-progress"]
        p = run(rel, matcher=FAST, cwd=scene.root)
    finally:
        _kill_group(group)
    assert p.returncode == 0, p.stderr
    out = scene.root / "out"
    assert sorted(ok_results(out)) == ["frame_000", "frame_001"]
    assert not (elsewhere / "out").exists()
    m = json.loads((out / "manifest.json").read_text())
    assert all(Path(e["image"]).is_absolute() for e in m["frames"])
    assert m["counts"]["done"] == 2
    _no_workers(client)
