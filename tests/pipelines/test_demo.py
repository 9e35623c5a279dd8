"""The demo's chain at a small size: world -> landmarks -> rendered flight -> georef (real
correlator and RANSAC/LD) -> report."""

import json

import numpy as np

from aerial_ldp.georef import GeorefOptions, georef_batch
from aerial_ldp.georef.report import build_report


def test_demo_chain_small_world_real_correlator(tmp_path):
    from aerial_ldp.camera import Camera
    from aerial_ldp.frontend import LandmarkOptions, select_landmarks
    from aerial_ldp.io.raster import read_raster
    from data_synth.flight import make_flight
    from data_synth.world import make_world

    world = make_world(tmp_path / "world", size_m=(1400.0, 900.0), gsd_m=1.0, dem_cell_m=4.0,
                       relief_m=40.0, seed=3)
    db = select_landmarks(read_raster(world.ortho_path, what="ortho"),
                          read_raster(world.dem_path, what="DEM"),
                          options=LandmarkOptions(count=200, min_distance_px=20))
    landmarks = db.save(tmp_path / "landmarks")
    flight = make_flight(world, tmp_path / "flight", frames=2, altitude_m=500.0,
                         camera=Camera(400, 400, 400.0), overlap=0.7, seed=3)
    frames = [tmp_path / "flight" / n for n in flight.names]
    nav, truth = tmp_path / "flight" / "nav.json", tmp_path / "flight" / "truth.json"
    summary = georef_batch(frames, landmarks=landmarks, camera=tmp_path / "flight" / "camera.json",
                           nav=nav, out_dir=tmp_path / "out", dem=world.dem_path, progress=False,
                           truth=truth, options=GeorefOptions(compare_colmap=True))
    assert summary.ok, [r.reason for r in summary.records]
    true = {e["frame"].split(".")[0]: np.array(e["center_enu"])
            for e in json.loads(truth.read_text())["frames"]}
    for r in summary.records:
        assert len(r.consensus_ids) >= 8
        assert np.linalg.norm(r.pose_enu().center - true[r.frame]) < 3.0
        assert r.timings["correlation"] > 0 and "ortho" in r.outputs
    page = build_report(tmp_path / "out")
    assert "frame-frame_0001" in page.read_text()
