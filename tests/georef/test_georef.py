"""The batch: outputs, resume (also after a kill), bad inputs, Dask with 2 workers."""

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import pytest

from aerial_ldp.errors import DataFileError
from aerial_ldp.frontend.database import LandmarkDatabase
from aerial_ldp.io.odm import read_gcp_list
from aerial_ldp.io.opk import read_opk
from aerial_ldp.georef import GeorefOptions, georef_batch
from aerial_ldp.georef.inputs import MANIFEST
from tests.georef.scene import MATCHER, NAV_LAG_M, make_scene

REPO = Path(__file__).resolve().parents[2]


def _run(scene, out, frames=None, workers=1, scheduler=None, **options):
    options.setdefault("matcher", MATCHER)
    return georef_batch(frames or scene.frames, landmarks=scene.landmarks, camera=scene.camera,
                        nav=scene.nav, out_dir=out, dem=scene.dem, progress=False,
                        workers=workers, scheduler=scheduler, options=GeorefOptions(**options))


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    return make_scene(tmp_path_factory.mktemp("scene"), n_frames=3)


@pytest.fixture(scope="module")
def batch(scene, tmp_path_factory):
    out = tmp_path_factory.mktemp("out")
    return out, _run(scene, out, compare_colmap=True)


def test_georef_batch_writes_every_output_and_the_manifest(scene, batch):
    out, summary = batch
    assert summary.ok and summary.done == 3 and summary.skipped == 0
    manifest = json.loads((out / MANIFEST).read_text())
    assert [e["status"] for e in manifest["frames"]] == ["done"] * 3
    assert manifest["counts"] == {"done": 3, "done_with_warnings": 0, "failed": 0, "pending": 0}
    for e in manifest["frames"]:
        assert set(e["outputs"]) == {"result", "footprint", "gcps_tiff", "ortho"}
        assert all((out / p).exists() for p in e["outputs"].values())
    for name in ("cameras_opk.txt", "gcp_list.txt", "footprints.geojson", "colmap/images.txt",
                 "compare_colmap.json", "compare_colmap.txt"):
        assert (out / name).exists(), name


def test_the_opk_export_reads_back_as_navigation(scene, batch):
    # cameras_opk.txt (Metashape's OPK text) is a navigation CSV too: its CRS from its
    # `# CoordinateSystem` comment, its r11..r33 checked against omega/phi/kappa, and its
    # poses the results' own, to the export's decimals
    import warnings

    from aerial_ldp.io.navigation import read_nav

    out, summary = batch
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # every column read: no "not read" warning
        table = read_nav(out / "cameras_opk.txt")
    assert table.crs.to_epsg() == 32610 and table.attitude == "csv"
    for r in summary.records:
        i = table.names.index(r.frame)
        np.testing.assert_allclose(table.xyz[i], r.center["crs"], atol=1e-5)
        np.testing.assert_allclose(table.hpr_deg[i], r.attitude["heading_pitch_roll"], atol=1e-6)


def test_georef_poses_match_the_truth(scene, batch):
    _, summary = batch
    for r in summary.records:
        true = scene.poses[r.frame]
        assert np.linalg.norm(r.pose_enu().center - true.center) < 5.0
        assert np.degrees(r.pose_enu().rotation_angle_to(true)) < 0.3
        assert len(r.consensus_ids) >= 0.6 * len(r.matches)


def test_georef_result_json_says_how_its_covariance_was_made(scene, batch):
    out, _ = batch
    for e in json.loads((out / MANIFEST).read_text())["frames"]:
        stats = json.loads((out / e["outputs"]["result"]).read_text())["stats"]
        assert stats["covariance_source"] in ("apriori", "variance_factor", "aposteriori")
        assert stats["weak"] is False and stats["rival_sets"] == 0
        # a pose that is not weak is not widened and has no rivals
        assert stats["profile_gain"] == 1.0 and stats["rival_probability"] == 0.0
        assert stats["prior_gated"] is False  # the first search's pose was not refused


def test_georef_rerun_skips_finished_frames(scene, batch):
    out, first = batch
    stamp = {p: p.stat().st_mtime_ns for p in (out / "frames").glob("*.json")}
    again = _run(scene, out, compare_colmap=True)
    assert again.skipped == 3 and again.done == 3
    assert {p: p.stat().st_mtime_ns for p in (out / "frames").glob("*.json")} == stamp
    assert [r.pose for r in again.records] == [r.pose for r in first.records]


def test_a_rerun_after_a_machine_crash_redoes_the_frames_whose_files_lost_bytes(scene, tmp_path):
    # unsynced files a crash of the machine cut short: still there, not the size written
    out = tmp_path / "out"
    _run(scene, out)
    entries = {e["frame"]: e for e in json.loads((out / MANIFEST).read_text())["frames"]}
    ortho = out / entries["frame_001"]["outputs"]["ortho"]
    written = ortho.stat().st_size
    ortho.write_bytes(b"")
    footprint = out / entries["frame_002"]["outputs"]["footprint"]
    footprint.write_bytes(footprint.read_bytes()[:-10])
    said = []
    again = georef_batch(scene.frames, landmarks=scene.landmarks, camera=scene.camera,
                         nav=scene.nav, out_dir=out, dem=scene.dem, progress=False,
                         options=GeorefOptions(matcher=MATCHER), notify=said.append)
    assert again.skipped == 1 and again.done == 3
    assert any("frame_001" in line and f"ortho has 0 of its {written} bytes" in line
               for line in said), said
    assert any("frame_002" in line and "footprint has" in line for line in said), said
    assert ortho.stat().st_size == written
    result = json.loads((out / entries["frame_001"]["outputs"]["result"]).read_text())
    assert result["output_bytes"]["ortho"] == written


_KILL_SCRIPT = """
import sys
from aerial_ldp.georef import GeorefOptions, georef_batch
from tests.georef.scene import make_scene
if __name__ == "__main__":
    s = make_scene(sys.argv[1], n_frames=4)
    georef_batch(s.frames, landmarks=s.landmarks, camera=s.camera, nav=s.nav, out_dir=sys.argv[2],
                 dem=s.dem, progress=False,
                 options=GeorefOptions(matcher="tests.georef.scene:slow_match_frame"))
"""


def test_georef_resume_after_a_kill_loses_and_duplicates_nothing(tmp_path):
    scene_dir, out = tmp_path / "scene", tmp_path / "out"
    env = dict(os.environ, PYTHONPATH=str(REPO))
    proc = subprocess.Popen([sys.executable, "-c", _KILL_SCRIPT, str(scene_dir), str(out)],
                            env=env, cwd=REPO, start_new_session=True)
    try:
        deadline = time.time() + 60
        while not (out / "frames" / "frame_000.json").exists():
            assert proc.poll() is None, "batch ended before the kill"
            assert time.time() < deadline, "first frame never finished"
            time.sleep(0.05)
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=30)
    killed = json.loads((out / MANIFEST).read_text())
    # the kill comes as soon as the first result JSON exists: the manifest (rewritten after
    # each result) may not count it yet; the result JSONs are what a rerun trusts
    assert killed["counts"]["pending"] >= 1
    assert json.loads((out / "frames" / "frame_000.json").read_text())["status"] == "ok"
    # the same files (not written again: a rewritten frame is a changed frame), and the
    # same correlator (another one would be a changed option)
    scene = make_scene(tmp_path / "same", n_frames=4)
    scene.frames = [scene_dir / p.name for p in scene.frames]
    scene.landmarks, scene.camera, scene.nav, scene.dem = (
        scene_dir / p.name for p in (scene.landmarks, scene.camera, scene.nav, scene.dem))
    summary = _run(scene, out, matcher="tests.georef.scene:slow_match_frame")
    assert summary.ok and summary.done == 4 and summary.skipped >= 1
    assert not list(out.rglob("*.part"))
    opk = read_opk(out / "cameras_opk.txt")
    assert sorted(opk) == [f"frame_{k:03d}.png" for k in range(4)]
    _, rows = read_gcp_list(out / "gcp_list.txt")
    keys = [(r["image"], r["id"]) for r in rows]
    assert len(keys) == len(set(keys)) == sum(len(r.consensus_ids) for r in summary.records)
    images = (out / "colmap" / "images.txt").read_text().splitlines()
    assert len([ln for ln in images if ln and not ln.startswith("#")]) == 2 * 4


def test_georef_bad_frames_are_recorded_and_the_batch_goes_on(scene, tmp_path):
    corrupt = tmp_path / "frame_corrupt.png"
    corrupt.write_bytes(b"\x89PNG\r\n\x1a\n" + b"garbage" * 10)
    small = tmp_path / "frame_small.png"
    cv2.imwrite(str(small), np.zeros((100, 120), np.uint8))
    no_nav = tmp_path / "frame_nonav.png"
    cv2.imwrite(str(no_nav), np.zeros((400, 400), np.uint8))
    missing = tmp_path / "frame_missing.png"
    # give the wrong-size frame a prior so the size check is what fails
    nav = json.loads(scene.nav.read_text())
    nav["frames"].append(dict(nav["frames"][0], name="frame_small.png"))
    nav["frames"].append(dict(nav["frames"][0], name="frame_corrupt.png"))
    nav_path = tmp_path / "nav.json"
    nav_path.write_text(json.dumps(nav))
    frames = [scene.frames[0], missing, corrupt, no_nav, small]
    summary = georef_batch(frames, landmarks=scene.landmarks, camera=scene.camera, nav=nav_path,
                           out_dir=tmp_path / "out", dem=scene.dem, progress=False,
                           options=GeorefOptions(matcher=MATCHER))
    reasons = {r.frame: r.reason for r in summary.records}
    assert summary.done == 1 and summary.failed == 4 and not summary.ok
    assert "does not exist" in reasons["frame_missing"]
    assert "corrupt" in reasons["frame_corrupt"]
    assert "no navigation prior" in reasons["frame_nonav"]
    assert "120 x 100" in reasons["frame_small"] and "400 x 400" in reasons["frame_small"]
    manifest = json.loads((tmp_path / "out" / MANIFEST).read_text())
    assert {e["frame"]: e["status"] for e in manifest["frames"]}["frame_000"] == "done"
    assert (tmp_path / "out" / "frames" / "frame_missing.json").exists()


def test_georef_landmarks_in_another_crs_are_reprojected(scene, batch, tmp_path):
    db = LandmarkDatabase.load(scene.landmarks).reprojected("EPSG:4979")
    path = db.save(tmp_path / "lonlat.geojson")
    assert json.loads(path.read_text())["crs"]["properties"]["name"] != "EPSG:32610"
    summary = georef_batch(scene.frames[:1], landmarks=path, camera=scene.camera, nav=scene.nav,
                           out_dir=tmp_path / "out", dem=scene.dem, progress=False,
                           options=GeorefOptions(matcher=MATCHER))
    ref = batch[1].records[0]
    got = summary.records[0]
    assert got.ok and got.crs == "EPSG:32610"
    assert np.linalg.norm(got.pose_enu().center - ref.pose_enu().center) < 1e-3
    # with no local frame from the nav file nor an output CRS, the solving frame cannot be
    # lon/lat: one line naming the database, with the UTM zone of its landmarks as a hint
    from aerial_ldp.errors import InputError
    from aerial_ldp.georef.batch import _make_local_frame

    with pytest.raises(InputError, match=r"lonlat.geojson` is in a geographic CRS .* "
                                         r"`--crs EPSG:32610` \(the UTM zone"):
        _make_local_frame(str(path), None)
    assert _make_local_frame(str(path), None, "EPSG:32610")["crs"]


def test_georef_landmarks_without_a_crs_are_an_error(scene, tmp_path):
    doc = json.loads(Path(scene.landmarks).read_text())
    doc.pop("crs")
    doc["aerial_ldp"].pop("crs_wkt")
    path = tmp_path / "nocrs.geojson"
    path.write_text(json.dumps(doc))
    (tmp_path / "nocrs.chips.npz").write_bytes(
        Path(scene.landmarks).with_name("landmarks.chips.npz").read_bytes())
    with pytest.raises(DataFileError, match="no CRS"):
        georef_batch(scene.frames, landmarks=path, camera=scene.camera, nav=scene.nav,
                     out_dir=tmp_path / "out", dem=scene.dem, progress=False,
                     options=GeorefOptions(matcher=MATCHER))


def test_georef_unwritable_out_dir_is_a_clear_error_and_touches_nothing(scene, batch, tmp_path):
    out, _ = batch
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    blocker = out / "manifest.json"  # a file where a directory is wanted
    with pytest.raises(DataFileError, match="not writable"):
        _run(scene, blocker / "sub")
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before


def test_georef_on_a_dask_local_cluster_of_two_workers_matches_serial(scene, batch, tmp_path):
    summary = _run(scene, tmp_path / "out", workers=2)
    assert summary.ok and summary.done == 3
    serial = {r.frame: r for r in batch[1].records}
    for r in summary.records:
        assert r.pose == serial[r.frame].pose  # per-frame seeds: the same draws anywhere


def test_georef_dask_tasks_of_several_frames_give_every_frame_its_own_result(scene, batch, tmp_path,
                                                                            monkeypatch):
    import aerial_ldp.georef.execute as execute

    monkeypatch.setattr(execute, "frames_per_task", lambda *args: 2)  # tasks of 2 and 1 frames
    summary = _run(scene, tmp_path / "out", workers=2)
    assert summary.ok and summary.done == 3
    serial = {r.frame: r for r in batch[1].records}
    assert [r.frame for r in summary.records] == sorted(serial)
    for r in summary.records:
        assert r.pose == serial[r.frame].pose


def test_a_task_run_again_after_its_worker_died_skips_the_frames_it_finished(scene, batch,
                                                                            tmp_path, monkeypatch):
    import aerial_ldp.georef.execute as execute

    monkeypatch.setattr(execute, "frames_per_task", lambda *args: 3)  # one task of 3 frames
    rewritten = []

    def twice(client, fn, tasks, **kw):
        # the task finished, its worker died before the client heard: Dask runs it again
        for key, args in tasks.items():
            fn(*args)
            frames = tmp_path / "out" / "frames"
            stamps = {p: p.stat().st_mtime_ns for p in frames.iterdir()}
            again = fn(*args)
            rewritten.extend(p for p in frames.iterdir() if stamps.get(p) != p.stat().st_mtime_ns)
            yield key, again

    monkeypatch.setattr(execute, "run_tasks", twice)
    summary = _run(scene, tmp_path / "out", workers=2)
    assert summary.ok and summary.done == 3 and rewritten == []
    serial = {r.frame: r for r in batch[1].records}
    assert all(r.pose == serial[r.frame].pose for r in summary.records)


def test_frames_per_task_groups_small_frames_but_keeps_every_worker_busy():
    from aerial_ldp.georef.execute import frames_per_task

    assert frames_per_task(1000, 2, 500 * 500) == 4  # ~1 Mpx a task
    assert frames_per_task(1000, 2, 100 * 100) == 8  # at most 8 frames
    assert frames_per_task(1000, 2, 2000 * 2000) == 1  # a large frame is a task of its own
    assert frames_per_task(40, 2, 500 * 500) == 2  # 8 tasks per worker at least
    assert frames_per_task(3, 2, 500 * 500) == 1
    assert frames_per_task(1000, 0, 500 * 500) == 4


def test_georef_on_an_existing_scheduler(scene, batch, tmp_path):
    from dask.distributed import LocalCluster

    with LocalCluster(n_workers=1, processes=False, dashboard_address=":0") as cluster:
        summary = _run(scene, tmp_path / "out", frames=scene.frames[:1],
                       scheduler=cluster.scheduler_address)
    assert summary.ok and summary.records[0].pose == batch[1].records[0].pose


def test_georef_missing_dem_stops_the_batch_before_any_frame(scene, tmp_path):
    with pytest.raises(DataFileError, match="DEM"):
        georef_batch(scene.frames, landmarks=scene.landmarks, camera=scene.camera, nav=scene.nav,
                     out_dir=tmp_path / "out", dem=tmp_path / "nope.tif", progress=False,
                     options=GeorefOptions(matcher=MATCHER))
    assert not (tmp_path / "out" / "frames").exists()


def test_georef_dem_in_another_crs_is_reprojected(scene, batch, tmp_path):
    import rasterio
    from rasterio.warp import Resampling, calculate_default_transform, reproject

    with rasterio.open(scene.dem) as src:
        tr, w, h = calculate_default_transform(src.crs, "EPSG:4326", src.width, src.height,
                                               *src.bounds)
        data = np.zeros((h, w), np.float32)
        reproject(src.read(1), data, src_transform=src.transform, src_crs=src.crs,
                  dst_transform=tr, dst_crs="EPSG:4326", resampling=Resampling.bilinear)
    dem = tmp_path / "dem_lonlat.tif"
    with rasterio.open(dem, "w", driver="GTiff", width=w, height=h, count=1, dtype="float32",
                       crs="EPSG:4326", transform=tr) as dst:
        dst.write(data, 1)
    summary = georef_batch(scene.frames[:1], landmarks=scene.landmarks, camera=scene.camera,
                           nav=scene.nav, out_dir=tmp_path / "out", dem=dem, progress=False,
                           options=GeorefOptions(matcher=MATCHER))
    got, ref = summary.records[0], batch[1].records[0]
    assert got.ok and "ortho" in got.outputs
    assert got.stats["footprint_area_m2"] == pytest.approx(ref.stats["footprint_area_m2"], rel=5e-3)


def test_a_matcher_of_the_users_runs_one_pass(batch):
    # the narrow passes re-predict from the pose for the built-in matcher only: a
    # matcher of the user's (here the tests' fake) may not size its windows by the prior
    _, summary = batch
    assert all([p["kind"] for p in r.stats["passes"]] == ["prior"] for r in summary.records)


def test_every_result_says_how_far_the_pose_lies_from_its_navigation(batch):
    _, summary = batch
    for r in summary.records:
        off = r.stats["nav_offset"]
        # the fake matcher sees the landmarks where the prior puts them
        assert off["agrees"] and off["distance_m"] < 1.0 and off["d2"] < off["limit"]
        assert np.hypot(*off["center_m"][:2]) <= off["distance_m"] + 1e-9
        assert not any(w.startswith("navigation:") for w in r.warnings)


def test_a_pose_outside_its_navigation_prior_is_kept_and_the_result_says_so(scene, tmp_path):
    # a navigation 60 m east of the truth at 10 m sigma (a wrong time offset, say): the
    # image-only pose of many members is kept, and the frame is done with a warning
    nav = json.loads(scene.nav.read_text())
    nav["frames"] = [dict(f, center_enu=(np.array(f["center_enu"]) + NAV_LAG_M).tolist())
                     for f in nav["frames"][:1]]
    nav_path = tmp_path / "nav.json"
    nav_path.write_text(json.dumps(nav))
    summary = georef_batch(scene.frames[:1], landmarks=scene.landmarks, camera=scene.camera,
                           nav=nav_path, out_dir=tmp_path / "out", dem=scene.dem, progress=False,
                           options=GeorefOptions(matcher="tests.georef.scene:lagging_match_frame",
                                                 write_ortho=False))
    r = summary.records[0]
    assert r.ok
    np.testing.assert_allclose(r.pose_enu().center, scene.poses[r.frame].center, atol=1.0)
    off = r.stats["nav_offset"]
    np.testing.assert_allclose(off["center_m"], -NAV_LAG_M, atol=1.0)
    assert not off["agrees"] and off["d2"] == pytest.approx(36.0, rel=0.05)
    warned = [w for w in r.warnings if w.startswith("navigation:")]
    assert len(warned) == 1 and "outside its 99.9 % region" in warned[0]
    assert re.search(r"lies 6\d\.\d m \(east -6\d\.\d, north [+-]\d\.\d", warned[0])
    manifest = json.loads((tmp_path / "out" / MANIFEST).read_text())
    assert manifest["frames"][0]["status"] == "done_with_warnings"


def test_an_rtk_sigma_is_raised_to_nav_sigma_min_m_and_the_result_says_so(scene, tmp_path):
    # an RTK receiver states 1-2 cm; the camera against the map is not known that well
    nav = json.loads(scene.nav.read_text())
    nav["frames"] = [dict(nav["frames"][0], sigma_center_m=[0.01, 0.01, 0.02])]
    nav_path = tmp_path / "nav.json"
    nav_path.write_text(json.dumps(nav))
    got = {}
    for floor in (1.0, None):
        summary = georef_batch(scene.frames[:1], landmarks=scene.landmarks, camera=scene.camera,
                               nav=nav_path, out_dir=tmp_path / f"out{floor}", dem=scene.dem,
                               progress=False, options=GeorefOptions(
                                   matcher=MATCHER, write_ortho=False, nav_sigma_min_m=floor))
        got[floor] = summary.records[0]
    raised = got[1.0].stats["nav_sigma_raised"]
    assert raised == {"stated_m": [0.01, 0.01, 0.02], "used_m": [1.0, 1.0, 1.0]}
    assert any("0.01, 0.01, 0.02 m raised to 1, 1, 1 m (nav_sigma_min_m)" in w
               for w in got[1.0].warnings)
    assert "nav_sigma_raised" not in got[None].stats
    assert not any("nav_sigma_min_m" in w for w in got[None].warnings)
    with pytest.raises(Exception, match="nav_sigma_min_m"):
        GeorefOptions(nav_sigma_min_m=-1.0)


def no_match_frame(frame_image, camera, prior, database, frame, *, options=None):
    """A correlator that finds nothing (a frame that fails)."""
    from aerial_ldp.frontend.match import Matches

    z = np.zeros((0, 3))
    return Matches(np.zeros(0, str), z, z[:, :2], np.zeros(0), np.zeros(0), np.zeros(0),
                   z[:, :2])


def test_a_frame_far_coarser_than_the_landmarks_were_sized_for_is_told_so_solved_or_not(
        scene, tmp_path):
    # the scene's frames see 2.5 m at their centre (1000 m up, 400 px focal length); a
    # database sized for 0.5 m frames: each result says so and names the option's value
    db = LandmarkDatabase.load(scene.landmarks)
    db = LandmarkDatabase(db.ids, db.xyz, db.crs, db.chips, db.chip_affine, db.chip_gsd,
                          db.texture, db.uniqueness,
                          dict(db.meta, sizes={"ortho_gsd_m": 0.5, "frame_gsd_m": None}),
                          db.height_sigma_m)
    sized = db.save(tmp_path / "sized.geojson")
    for label, matcher in (("solved", MATCHER),
                           ("failed", "tests.georef.test_georef:no_match_frame")):
        summary = georef_batch(scene.frames[:1], landmarks=sized, camera=scene.camera,
                               nav=scene.nav, out_dir=tmp_path / label, dem=scene.dem,
                               progress=False, options=GeorefOptions(matcher=matcher))
        (r,) = summary.records
        assert r.ok == (label == "solved"), r.reason
        said = [w for w in r.warnings if "ground pixel" in w]
        assert len(said) == 1 and "is 2.5 m, 5.0x coarser" in said[0], r.warnings
        assert "--frame-gsd-m 2.5" in said[0]
        # the correlator that finds nothing predicts nothing inside the frame either
        assert any("none of the database's landmarks" in w for w in r.warnings) == (
            label == "failed"), r.warnings
    # the scene's own database records no sizes: nothing said
    plain = georef_batch(scene.frames[:1], landmarks=scene.landmarks, camera=scene.camera,
                         nav=scene.nav, out_dir=tmp_path / "plain", dem=scene.dem,
                         progress=False, options=GeorefOptions(matcher=MATCHER))
    assert plain.records[0].ok and plain.records[0].warnings == []


def test_a_frame_with_few_landmarks_in_view_is_told_the_count_that_gives_it_more(scene,
                                                                               tmp_path):
    from aerial_ldp.camera import Camera

    # 8 of the landmarks frame_000 sees, and 100 it does not: a database spread thin
    db = LandmarkDatabase.load(scene.landmarks)
    camera = Camera.from_dict(json.loads(Path(scene.camera).read_text()))
    X = db.points_enu(scene.local)
    uv = camera.project(X, scene.poses["frame_000"])
    seen = camera.contains(np.nan_to_num(uv, nan=-1e9), margin=20)
    near = db.subset(np.flatnonzero(seen)[:8])
    # and 100 others 5 km east, far outside every frame
    far = db.subset(range(100))
    shift = np.array([5000.0, 0.0, 0.0])
    affine = far.chip_affine.copy()
    affine[:, :, 2] += shift
    thin = LandmarkDatabase(
        np.r_[near.ids, [f"far{i:03d}" for i in range(100)]], np.r_[near.xyz, far.xyz + shift],
        db.crs, np.r_[near.chips, far.chips], np.r_[near.chip_affine, affine],
        np.r_[near.chip_gsd, far.chip_gsd], np.r_[near.texture, far.texture],
        np.r_[near.uniqueness, far.uniqueness], dict(db.meta),
        np.r_[near.height_sigma_m, far.height_sigma_m]).save(tmp_path / "thin.geojson")
    summary = georef_batch(scene.frames[:1], landmarks=thin, camera=scene.camera, nav=scene.nav,
                           out_dir=tmp_path / "out", dem=scene.dem, progress=False,
                           options=GeorefOptions(matcher=MATCHER))
    (r,) = summary.records
    said = [w for w in r.warnings if w.startswith("landmarks: only")]
    assert len(said) == 1 and "only 8 of the database's 108 landmarks" in said[0], (r.reason, r.warnings, r.stats.get("matches"))
    assert "--count 410" in said[0]
