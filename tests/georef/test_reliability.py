"""Issue 13 through the CLI: a batch you can trust.

Kill at random moments then resume, two runs on one directory, disjoint subsets
into one directory, changed inputs redone and said so, ``--force``, DEM gaps
then a good DEM, names with spaces, one-line errors, Ctrl-C and a full disk.
Every run uses the tiny synthetic scene and the fake correlator.
"""

from __future__ import annotations

import errno
import json
import os
import re
import shutil
import signal
import socket
import time
from pathlib import Path

import cv2
import numpy as np
import pycolmap
import pytest
import rasterio

from aerial_ldp.io.odm import read_gcp_list
from aerial_ldp.io.opk import read_opk
from tests.georef.cli_harness import (FAST, GATE_ENV, GATED, PACED, error_lines,
                                        georef_args, invoke,
                                        ok_results, popen, run, wait_for)
from tests.faults import disk_full_for_atomic_writes
from tests.georef.scene import make_scene

NAMES3 = ["frame_000", "frame_001", "frame_002"]


# helpers ----------------------------------------------------------------------

def _stamps(out: Path) -> dict[str, int]:
    return {p.stem: p.stat().st_mtime_ns for p in (out / "frames").glob("*.json")}


def _manifest(out: Path) -> dict:
    return json.loads((out / "manifest.json").read_text())


def _lines_with(text: str, *words: str) -> list[str]:
    return [ln for ln in text.splitlines() if all(w.lower() in ln.lower() for w in words)]


def _without_timings(data: bytes) -> dict:
    d = json.loads(data)
    d.pop("timings", None)
    return d


def _one_line_error(result, *needles: str) -> str:
    """Exit status 1 and exactly one non-empty stderr line, holding every needle."""
    stderr = result.stderr
    lines = error_lines(stderr)
    code = result.exit_code if hasattr(result, "exit_code") else result.returncode
    assert code == 1, (code, stderr)
    assert "Traceback" not in stderr, stderr
    assert len(lines) == 1, f"expected one line, got {len(lines)}:\n{stderr}"
    for n in needles:
        assert n.lower() in lines[0].lower(), f"{n!r} not in {lines[0]!r}"
    return lines[0]


# kill at random moments, then resume -------------------------------------------

@pytest.mark.slow
def test_kill_at_random_moments_then_resume_is_byte_identical_and_loses_nothing(tmp_path):
    scene = make_scene(tmp_path / "scene", n_frames=5)
    ref = tmp_path / "ref"
    whole = run(georef_args(scene, ref), matcher=PACED)
    assert whole.returncode == 0, whole.stderr
    out = tmp_path / "out"
    rng = np.random.default_rng(13)
    # (frames more to wait for, then a random extra delay): startup, mid-frame,
    # right after a result JSON (the manifest write), two frames on, the exports
    moments = [(0, rng.uniform(0.3, 2.0)), (1, rng.uniform(0.0, 0.35)), (1, rng.uniform(0, 0.03)),
               (2, rng.uniform(0.0, 0.35)), (5, rng.uniform(0.0, 0.2))]
    kept: dict[str, bytes] = {}
    for more, delay in moments:
        target = min(len(kept) + more, 5)
        proc = popen(georef_args(scene, out), matcher=PACED)
        try:
            wait_for(lambda: len(ok_results(out)) >= target, proc, what=f"{target} frames")
            time.sleep(delay)
        finally:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate(timeout=60)
        now = ok_results(out)
        # no finished frame lost, none redone (same bytes)
        assert {k: now.get(k) for k in kept} == kept
        kept = now
    final = run(georef_args(scene, out), matcher=PACED)
    assert final.returncode == 0, final.stderr
    assert _manifest(out)["counts"]["done"] == 5
    assert [e["frame"] for e in _manifest(out)["frames"]] == [f"frame_{k:03d}" for k in range(5)]
    assert {k: ok_results(out)[k] for k in kept} == kept
    assert not [p for p in out.rglob("*.part")]
    # byte-identical outputs to the uninterrupted run (result JSONs but for timings)
    ref_files = sorted(p.relative_to(ref) for p in ref.rglob("*") if p.is_file())
    out_files = sorted(p.relative_to(out) for p in out.rglob("*") if p.is_file())
    assert out_files == ref_files
    for rel in ref_files:
        if rel.name == "manifest.json" or rel.name == ".aerial_ldp.lock":
            continue
        a, b = (ref / rel).read_bytes(), (out / rel).read_bytes()
        if rel.parent.name == "frames" and rel.suffix == ".json":
            assert _without_timings(a) == _without_timings(b), rel
        else:
            assert a == b, rel


# two runs at once ----------------------------------------------------------------

@pytest.mark.slow
def test_a_second_run_on_the_same_directory_is_refused_naming_the_holder(tmp_path):
    scene = make_scene(tmp_path / "scene", n_frames=4)
    out = tmp_path / "out"
    (out / "notes").mkdir(parents=True)
    (out / "frames").mkdir()
    unrelated = {out / "keep.part": b"mine", out / "notes" / ".draft.txt.part": b"draft",
                 out / "frames" / "user.part": b"user"}
    for p, data in unrelated.items():
        p.write_bytes(data)
    gate = tmp_path / "gate"  # the first run holds its second frame until the gate opens
    first = popen(georef_args(scene, out), matcher=GATED, env={GATE_ENV: str(gate)})
    try:
        wait_for(lambda: len(ok_results(out)) >= 1, first, what="the first run's first frame")
        assert first.poll() is None, "the first run ended before the second started"
        holder = json.loads((out / ".aerial_ldp.lock").read_text())
        assert holder["pid"] == first.pid and holder["host"] == socket.gethostname()
        second = run(georef_args(scene, out), matcher=FAST, timeout=120)
        assert first.poll() is None, "the first run ended while the second ran"
        gate.touch()
        line = _one_line_error(second, str(out), str(first.pid), socket.gethostname())
        assert "in use" in line or "locked" in line
        out1, err1 = first.communicate(timeout=180)
    finally:
        if first.poll() is None:
            os.killpg(first.pid, signal.SIGKILL)
    assert first.returncode == 0, err1
    m = _manifest(out)
    assert m["counts"]["done"] == 4 and m["counts"]["failed"] == 0
    for p, data in unrelated.items():
        assert p.read_bytes() == data, p
    # the same correlator (it is part of the frames' fingerprint), its gate open
    again = popen(georef_args(scene, out), matcher=GATED, env={GATE_ENV: str(gate)})
    out2, err2 = again.communicate(timeout=180)
    assert again.returncode == 0 and "4 already done" in out2, err2


# disjoint subsets into one directory -------------------------------------------

def test_disjoint_subsets_into_one_directory_export_every_finished_frame(tmp_path, monkeypatch):
    scene = make_scene(tmp_path / "scene", n_frames=4)
    out = tmp_path / "out"
    for part in (scene.frames[:2], scene.frames[2:]):
        r = invoke(georef_args(scene, out, frames=part), monkeypatch)
        assert r.exit_code == 0, r.output
    names = [f"frame_{k:03d}" for k in range(4)]
    m = _manifest(out)
    assert sorted(e["frame"] for e in m["frames"]) == names
    assert m["counts"]["done"] == 4
    assert sorted(read_opk(out / "cameras_opk.txt")) == [f"{n}.png" for n in names]
    _, rows = read_gcp_list(out / "gcp_list.txt")
    assert sorted({r["image"] for r in rows}) == [f"{n}.png" for n in names]
    rec = pycolmap.Reconstruction(str(out / "colmap"))
    assert rec.num_images() == 4 and rec.num_cameras() == 1
    fc = json.loads((out / "footprints.geojson").read_text())
    assert sorted(f["id"] for f in fc["features"]) == names


def test_subsets_with_two_cameras_give_one_colmap_camera_each(tmp_path, monkeypatch):
    scene = make_scene(tmp_path / "scene", n_frames=4)
    out = tmp_path / "out"
    cam2 = tmp_path / "camera2.json"
    cam2.write_text(json.dumps(dict(json.loads(scene.camera.read_text()), focal_px=410.0)))
    r = invoke(georef_args(scene, out, frames=scene.frames[:2]), monkeypatch)
    assert r.exit_code == 0, r.output
    args = georef_args(scene, out, frames=scene.frames[2:])
    args[args.index("--camera") + 1] = str(cam2)
    r = invoke(args, monkeypatch)
    assert r.exit_code == 0, r.output
    rec = pycolmap.Reconstruction(str(out / "colmap"))
    assert rec.num_images() == 4 and rec.num_cameras() == 2
    focal = {im.name: rec.cameras[im.camera_id].params[0] for im in rec.images.values()}
    assert focal == {"frame_000.png": 400.0, "frame_001.png": 400.0,
                     "frame_002.png": 410.0, "frame_003.png": 410.0}


def test_a_subset_in_another_local_frame_is_refused_up_front(tmp_path, monkeypatch):
    scene = make_scene(tmp_path / "scene", n_frames=3)
    out = tmp_path / "out"
    r = invoke(georef_args(scene, out, frames=scene.frames[:2]), monkeypatch)
    assert r.exit_code == 0, r.output
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    nav = json.loads(scene.nav.read_text())
    nav["local_frame"]["origin"][0] += 100.0
    for e in nav["frames"]:
        e["center_enu"][0] -= 100.0
    nav2 = tmp_path / "nav_shifted.json"
    nav2.write_text(json.dumps(nav))
    args = georef_args(scene, out, frames=scene.frames[2:])
    args[args.index("--nav") + 1] = str(nav2)
    r = invoke(args, monkeypatch)
    _one_line_error(r, "local frame", str(out))
    assert not (out / "frames" / "frame_002.json").exists()
    after = {p: p.read_bytes() for p in out.rglob("*") if p.is_file() and p.name != ".aerial_ldp.lock"}
    assert after == {p: b for p, b in before.items() if p.name != ".aerial_ldp.lock"}


# changed inputs, --force ------------------------------------------------------

def _redone(before: dict[str, int], out: Path) -> set[str]:
    after = _stamps(out)
    return {n for n in after if after[n] != before.get(n)}


def test_changed_inputs_redo_exactly_those_frames_and_say_so(tmp_path, monkeypatch):
    scene = make_scene(tmp_path / "scene", n_frames=3)
    out = tmp_path / "out"
    args = georef_args(scene, out)

    def rerun(*extra):
        before = _stamps(out)
        time.sleep(0.01)  # distinct mtimes
        r = invoke([*args, *extra], monkeypatch)
        assert r.exit_code == 0, r.output
        return r.output, _redone(before, out)

    r = invoke(args, monkeypatch)
    assert r.exit_code == 0, r.output
    text, redone = rerun()
    assert redone == set() and "3 already done" in text
    # the nav entry of one frame
    nav = json.loads(scene.nav.read_text())
    nav["frames"][1]["center_enu"][0] += 2.0
    scene.nav.write_text(json.dumps(nav))
    text, redone = rerun()
    assert redone == {"frame_001"} and _lines_with(text, "frame_001", "nav")
    assert not _lines_with(text, "frame_000", "changed")
    # the frame file itself (same size, other pixels)
    img = cv2.imread(str(scene.frames[2]), cv2.IMREAD_UNCHANGED)
    cv2.imwrite(str(scene.frames[2]), 255 - img)
    text, redone = rerun()
    assert redone == {"frame_002"} and _lines_with(text, "frame_002", "frame file")
    # the camera: every frame, and COLMAP keeps one camera (the new one)
    cam = json.loads(scene.camera.read_text())
    scene.camera.write_text(json.dumps(dict(cam, focal_px=cam["focal_px"] + 2.0)))
    text, redone = rerun()
    assert redone == set(NAMES3) and all(_lines_with(text, n, "camera") for n in NAMES3)
    rec = pycolmap.Reconstruction(str(out / "colmap"))
    assert rec.num_cameras() == 1
    assert next(iter(rec.cameras.values())).params[0] == cam["focal_px"] + 2.0
    # the DEM
    with rasterio.open(scene.dem) as src:
        profile, h = src.profile, src.read(1)
    with rasterio.open(scene.dem, "w", **profile) as dst:
        dst.write(h + 0.5, 1)
    text, redone = rerun()
    assert redone == set(NAMES3) and all(_lines_with(text, n, "DEM") for n in NAMES3)
    # the landmark database
    with open(scene.landmarks, "a") as f:
        f.write("\n")
    text, redone = rerun()
    assert redone == set(NAMES3) and all(_lines_with(text, n, "landmark") for n in NAMES3)
    # the seed
    text, redone = rerun("--seed", "1")
    assert redone == set(NAMES3) and all(_lines_with(text, n, "seed") for n in NAMES3)
    text, redone = rerun("--seed", "1")
    assert redone == set()
    # --force redoes all, unchanged or not
    text, redone = rerun("--seed", "1", "--force")
    assert redone == set(NAMES3) and all(_lines_with(text, n, "force") for n in NAMES3)
    m = _manifest(out)
    assert m["counts"]["done"] == 3 and len(m["frames"]) == 3
    rec = pycolmap.Reconstruction(str(out / "colmap"))
    assert rec.num_images() == 3 and rec.num_cameras() == 1


# DEM gaps ---------------------------------------------------------------------

def _write_dem_like(src_path: Path, dst_path: Path, heights: np.ndarray, nodata=None,
                    shift=(0.0, 0.0)) -> Path:
    with rasterio.open(src_path) as src:
        profile = dict(src.profile)
    t = profile["transform"]
    profile["transform"] = rasterio.Affine(t.a, t.b, t.c + shift[0], t.d, t.e, t.f + shift[1])
    profile["nodata"] = nodata
    with rasterio.open(dst_path, "w", **profile) as dst:
        dst.write(heights.astype(np.float32), 1)
    return dst_path


def _hole(scene, radius: float = 120.0):
    """A hole in the DEM around the middle of frame_001's top border, and its mask."""
    from aerial_ldp.camera import Camera
    from aerial_ldp.geo.dem import Dem
    from aerial_ldp.geo.footprint import footprint

    dem = Dem.from_file(scene.dem)
    cam = Camera.from_dict(json.loads(scene.camera.read_text()))
    fp = footprint(cam, scene.poses["frame_001"], dem, scene.local)
    centre = fp.points_crs[4, :2]  # border_pixels: index 4 = (w/2, 0)
    with rasterio.open(scene.dem) as src:
        h = src.read(1)
        x, y = _cell_centres(src.transform, h.shape)
    return h, np.hypot(x - centre[0], y - centre[1]) < radius, centre


def _cell_centres(t, shape):
    """CRS x, y of every cell centre of a north-up grid (rows, cols)."""
    rows, cols = np.mgrid[0:shape[0], 0:shape[1]]
    return t.c + (cols + 0.5) * t.a, t.f + (rows + 0.5) * t.e


def _ortho_mask(path: Path):
    with rasterio.open(path) as src:
        mask = src.read_masks(1) > 0
        x, y = _cell_centres(src.transform, mask.shape)
    return mask, x, y


def test_dem_gap_is_a_warning_masks_only_the_gap_and_a_good_dem_repairs_it(tmp_path, monkeypatch):
    scene = make_scene(tmp_path / "scene", n_frames=3)
    h, hole, centre = _hole(scene)
    gap = _write_dem_like(scene.dem, tmp_path / "gap.tif", np.where(hole, -9999.0, h), nodata=-9999)
    good_out = tmp_path / "good"
    r = invoke(georef_args(scene, good_out, frames=scene.frames[1:2]), monkeypatch)
    assert r.exit_code == 0, r.output
    out = tmp_path / "out"
    args = georef_args(scene, out, frames=scene.frames[1:2])
    args[args.index("--dem") + 1] = str(gap)
    r = invoke(args, monkeypatch)
    assert r.exit_code == 0, r.output  # the pose is solved: done, with a warning
    assert _lines_with(r.output, "frame_001", "warning")
    m = _manifest(out)
    assert m["frames"][0]["status"] == "done_with_warnings"
    assert m["counts"]["done_with_warnings"] == 1
    record = json.loads((out / "frames" / "frame_001.json").read_text())
    assert record["warnings"] and any("DEM" in w for w in record["warnings"])
    # the ortho exists and masks exactly the cells without heights
    assert {"footprint", "ortho"} <= set(record["outputs"])
    mask, x, y = _ortho_mask(out / record["outputs"]["ortho"])
    gmask, gx, gy = _ortho_mask(good_out / "frames" / "frame_001.ortho.tif")
    d = np.hypot(x - centre[0], y - centre[1])
    assert not mask[d < 120.0 - 20.0].any()  # 2 DEM cells for the bilinear support
    # away from the hole, valid wherever the good DEM's ortho is (well inside it)
    inside_good = ((x > gx.min() + 20) & (x < gx.max() - 20) & (y > gy.min() + 20)
                   & (y < gy.max() - 20))
    from scipy.ndimage import binary_erosion
    gvalid = binary_erosion(gmask, iterations=3)
    col = np.clip(((x - gx[0, 0]) / (gx[0, 1] - gx[0, 0])).round().astype(int), 0, gmask.shape[1] - 1)
    row = np.clip(((y - gy[0, 0]) / (gy[1, 0] - gy[0, 0])).round().astype(int), 0, gmask.shape[0] - 1)
    far = (d > 120.0 + 20.0) & inside_good & gvalid[row, col]
    assert far.sum() > 1000 and mask[far].mean() > 0.999
    # the report shows the warning in the frame's section
    rep = invoke(["report", str(out)], monkeypatch)
    assert rep.exit_code == 0, rep.output
    page = (out / "report.html").read_text()
    section = next(part for part in re.split(r"id=['\"]frame-", page)
                   if part.startswith("frame_001'") or part.startswith('frame_001"'))
    assert "done_with_warnings" in page and "DEM" in section
    # a rerun with the good DEM repairs it (the DEM changed: the frame is redone)
    r = invoke(georef_args(scene, out, frames=scene.frames[1:2]), monkeypatch)
    assert r.exit_code == 0 and _lines_with(r.output, "frame_001", "DEM"), r.output
    m = _manifest(out)
    assert m["frames"][0]["status"] == "done" and m["counts"].get("done_with_warnings", 0) == 0
    assert not json.loads((out / "frames" / "frame_001.json").read_text()).get("warnings")
    mask, _, _ = _ortho_mask(out / "frames" / "frame_001.ortho.tif")
    assert np.array_equal(mask, gmask)  # as made on the good DEM from the start


def test_a_dem_that_misses_the_frame_is_a_warning_not_silence(tmp_path, monkeypatch):
    scene = make_scene(tmp_path / "scene", n_frames=1)
    with rasterio.open(scene.dem) as src:
        h = src.read(1)
    far = _write_dem_like(scene.dem, tmp_path / "far.tif", h, shift=(10_000.0, 0.0))
    args = georef_args(scene, tmp_path / "out")
    args[args.index("--dem") + 1] = str(far)
    r = invoke(args, monkeypatch)
    assert r.exit_code == 0, r.output
    line = _lines_with(r.output, "frame_000", "warning")
    assert line and "DEM" in line[0]
    m = _manifest(tmp_path / "out")
    assert m["frames"][0]["status"] == "done_with_warnings"
    assert m["counts"]["done_with_warnings"] == 1
    assert "ortho" not in m["frames"][0]["outputs"]


def test_untagged_minus_9999_is_refused_and_dem_nodata_honours_it(tmp_path, monkeypatch):
    scene = make_scene(tmp_path / "scene", n_frames=3)
    h, hole, _ = _hole(scene)
    untagged = _write_dem_like(scene.dem, tmp_path / "untagged.tif", np.where(hole, -9999.0, h))
    args = georef_args(scene, tmp_path / "out", frames=scene.frames[1:2])
    args[args.index("--dem") + 1] = str(untagged)
    r = invoke(args, monkeypatch)
    _one_line_error(r, str(untagged), "-9999", "--dem-nodata")
    assert not (tmp_path / "out" / "frames").exists()
    r = invoke([*args, "--dem-nodata", "-9999"], monkeypatch)
    assert r.exit_code == 0, r.output
    m = _manifest(tmp_path / "out")
    assert m["frames"][0]["status"] == "done_with_warnings"
    z = json.loads((tmp_path / "out" / "frames" / "frame_001.footprint.geojson").read_text())
    assert min(p[2] for p in z["properties"]["coordinates_crs"]) > 0  # no -9999 height used


# names with spaces, one-line errors ---------------------------------------------

def test_a_frame_name_with_a_space_is_refused_up_front(tmp_path, monkeypatch):
    scene = make_scene(tmp_path / "scene", n_frames=1)
    spaced = scene.root / "frame 000.png"
    shutil.copy(scene.frames[0], spaced)
    r = invoke(georef_args(scene, tmp_path / "out", frames=[spaced]), monkeypatch)
    _one_line_error(r, "frame 000.png", "space")
    assert not (tmp_path / "out" / "frames").exists()


def _chips(scene) -> Path:
    return Path(scene.landmarks).with_name(Path(scene.landmarks).stem + ".chips.npz")


def test_a_truncated_chips_file_is_one_line_naming_it(tmp_path, monkeypatch):
    scene = make_scene(tmp_path / "scene", n_frames=1)
    chips = _chips(scene)
    chips.write_bytes(chips.read_bytes()[: chips.stat().st_size // 2])
    r = invoke(georef_args(scene, tmp_path / "out"), monkeypatch)
    _one_line_error(r, str(chips))


@pytest.mark.parametrize("what, text, needles", [
    ("camera", "[400, 400, 400.0]", ["object"]),
    ("nav", "[1, 2, 3]", ["entry"]),
    ("nav", None, ["frame_000", "heading_deg", "east"]),
])
def test_bad_camera_and_nav_files_are_one_line_naming_the_file(tmp_path, monkeypatch, what,
                                                               text, needles):
    scene = make_scene(tmp_path / "scene", n_frames=2)
    path = scene.camera if what == "camera" else scene.nav
    if text is None:  # heading/pitch/roll given one by one, the heading a word
        nav = json.loads(scene.nav.read_text())
        for e in nav["frames"]:
            hpr = e.pop("hpr_deg")
            e.update(heading_deg=hpr[0], pitch_deg=hpr[1], roll_deg=hpr[2])
        nav["frames"][0]["heading_deg"] = "east"
        text = json.dumps(nav)
    path.write_text(text)
    r = invoke(georef_args(scene, tmp_path / "out"), monkeypatch)
    _one_line_error(r, str(path), *needles)
    assert not (tmp_path / "out" / "frames").exists()


def _group_alive(pgid: int) -> list[int]:
    alive = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[2]) == pgid and fields[0] != "Z":
            alive.append(int(stat.parent.name))
    return alive


@pytest.mark.slow
@pytest.mark.parametrize("workers", [1, 2])
def test_ctrl_c_stops_cleanly_at_any_worker_count(tmp_path, workers):
    scene = make_scene(tmp_path / "scene", n_frames=6)
    out = tmp_path / "out"
    proc = popen(georef_args(scene, out, "--workers", workers), matcher=PACED)
    try:
        wait_for(lambda: len(ok_results(out)) >= 1, proc, what="a first frame")
        assert proc.poll() is None, "the batch ended before Ctrl-C"
        os.killpg(proc.pid, signal.SIGINT)  # what a terminal's Ctrl-C does
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    lines = error_lines(err)
    assert len(lines) == 1 and "interrupted" in lines[0], err
    wait_for(lambda: not _group_alive(proc.pid), timeout=20, what="the workers to exit")
    m = _manifest(out)
    assert m["counts"]["failed"] == 0 and m["counts"]["done"] >= 1
    assert not list(out.rglob("*.part"))
    again = run(georef_args(scene, out), matcher=PACED)  # the same correlator: the same options
    assert again.returncode == 0 and f"{m['counts']['done']} already done" in again.stdout


def test_disk_full_while_writing_names_enospc_and_the_file(tmp_path, monkeypatch):
    scene = make_scene(tmp_path / "scene", n_frames=1)
    disk_full_for_atomic_writes(monkeypatch)
    r = invoke(georef_args(scene, tmp_path / "out"), monkeypatch)
    line = _one_line_error(r, "no space left on device")
    assert re.search(r"manifest\.json|frame_000\.\w+", line), line
    assert ".part" not in line
    assert not list((tmp_path / "out").rglob("*.part"))


@pytest.mark.slow
def test_disk_full_on_a_tiny_tmpfs_names_enospc_and_the_file(tmp_path):
    if shutil.which("unshare") is None:
        pytest.fail("unshare (util-linux) is needed to mount a tiny tmpfs")
    scene = make_scene(tmp_path / "scene", n_frames=1)
    out = tmp_path / "out"
    out.mkdir()
    import subprocess
    import sys

    from tests.georef.cli_harness import _MODULE, REPO, environment

    cmd = ["unshare", "--user", "--map-root-user", "--mount", "sh", "-c",
           'mount -t tmpfs -o size=96k none "$0" && exec "$@"', str(out),
           sys.executable, "-m", _MODULE, FAST, *georef_args(scene, out)]
    p = subprocess.run(cmd, cwd=REPO, env=environment(), capture_output=True, text=True,
                       timeout=180)
    line = _one_line_error(p, "no space left on device")
    assert re.search(r"frame_000\.\w+(\.\w+)?`", line) or "manifest.json" in line, line
    assert ".part" not in line and "TIFF" not in p.stderr


def test_fsync_makes_every_file_of_the_batch_durable_and_is_off_by_default(tmp_path, monkeypatch):
    scene = make_scene(tmp_path / "scene", n_frames=2)
    synced = []
    real = os.fsync
    monkeypatch.setattr(os, "fsync", lambda fd: synced.append(os.readlink(f"/proc/self/fd/{fd}"))
                        or real(fd))
    r = invoke(georef_args(scene, tmp_path / "plain"), monkeypatch)
    assert r.exit_code == 0, r.output
    assert synced == []
    out = tmp_path / "durable"
    r = invoke(georef_args(scene, out, "--fsync"), monkeypatch)
    assert r.exit_code == 0, r.output
    files = {Path(p).name for p in synced}
    # each file's temporary before its rename, then its directory
    for name in ("frame_000.json", "frame_001.ortho.tif", "frame_001.gcps.tif", "manifest.json",
                 "footprints.geojson"):
        assert any(f.startswith(f".{name}.") for f in files), (name, sorted(files))
    assert str(out / "frames") in synced and str(out) in synced
