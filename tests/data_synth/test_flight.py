"""Flight lines: layout, truth fields, navigation priors, files, gross events."""

import json

import numpy as np
import pytest

from aerial_ldp.camera import (Camera, heading_pitch_roll, omega_phi_kappa,
                               rotation_from_heading_pitch_roll)
from aerial_ldp.errors import InputError
from data_synth.effects import Effects
from data_synth.flight import make_flight, pose_record
from data_synth.io import read_frame

CAM = Camera(200, 200, 300.0)
ALT = 300.0  # footprint 200 m


def test_make_flight_line_spacing_overlap_and_jitter(line_world):
    f = make_flight(line_world, None, frames=3, altitude_m=ALT, camera=CAM, overlap=0.5,
                    jitter_deg=0.5, position_jitter_m=1.0, seed=0)
    assert len(f.images) == 3 and f.images[0].shape == (200, 200, 3)
    centers = np.array([p.center for p in f.poses])
    steps = np.diff(centers[:, 0])
    assert steps == pytest.approx([100.0, 100.0], abs=5.0)  # (1 - overlap) * footprint, eastwards
    assert np.abs(centers[:, 1]).max() < 5.0 and centers[:, 2] == pytest.approx(ALT, abs=3.0)
    hpr = np.degrees([heading_pitch_roll(p) for p in f.poses])
    assert hpr[:, 0] == pytest.approx(90.0, abs=2.0)
    assert np.abs(hpr[:, 1:]).max() < 2.0 and np.abs(hpr[:, 1:]).max() > 0.0


def test_make_flight_truth_fields_match_the_pose(line_world):
    f = make_flight(line_world, None, frames=2, altitude_m=ALT, camera=CAM, seed=1)
    rec = f.truth["frames"][1]
    pose = f.poses[1]
    np.testing.assert_allclose(rec["R_cam_from_world"], pose.R)
    np.testing.assert_allclose(rec["center_enu"], pose.center)
    np.testing.assert_allclose(line_world.frame.enu_from_crs([rec["center_crs"]])[0], pose.center,
                               atol=1e-6)
    R = rotation_from_heading_pitch_roll(np.radians([rec["heading_deg"], rec["pitch_deg"],
                                                     rec["roll_deg"]]))
    np.testing.assert_allclose(R, pose.R, atol=1e-9)
    R_grid = pose.R @ line_world.frame.rotation_enu_from_grid()
    np.testing.assert_allclose(np.radians([rec["omega_deg"], rec["phi_deg"], rec["kappa_deg"]]),
                               omega_phi_kappa(R_grid), atol=1e-9)
    assert rec["height_m"] == pytest.approx(rec["center_crs"][2], abs=1e-6)
    assert 37.3 < rec["lat_deg"] < 37.6 and -122.3 < rec["lon_deg"] < -122.1
    assert pose_record(line_world, pose)["t_cam_from_world"] == pytest.approx(list(pose.t))


def test_make_flight_nav_priors_have_gps_ins_like_errors(line_world):
    f = make_flight(line_world, None, frames=3, altitude_m=ALT, camera=CAM, nav_sigma_m=20.0,
                    nav_sigma_deg=2.0, seed=2)
    dc = np.array([np.subtract(n["center_enu"], p.center) for n, p in zip(f.nav["frames"], f.poses)])
    da = np.array([np.subtract([n["heading_deg"], n["pitch_deg"], n["roll_deg"]],
                               np.degrees(heading_pitch_roll(p)))
                   for n, p in zip(f.nav["frames"], f.poses)])
    assert 1.0 < np.abs(dc).max() < 100.0 and 0.05 < np.abs(da).max() < 10.0
    assert f.nav["frames"][0]["sigma_center_m"] == [20.0] * 3
    assert f.nav["frames"][0]["sigma_attitude_deg"] == [2.0] * 3


def test_make_flight_writes_frames_camera_nav_truth(line_world, tmp_path):
    f = make_flight(line_world, tmp_path / "fl", frames=2, altitude_m=ALT, camera=CAM,
                    effects=Effects.realistic(), seed=3)
    names = sorted(p.name for p in (tmp_path / "fl").iterdir())
    assert names == ["camera.json", "frame_0000.tif", "frame_0001.tif", "nav.json", "truth.json"]
    img = read_frame(tmp_path / "fl" / "frame_0001.tif")
    assert img.shape == (200, 200, 3) and img.dtype == np.uint8
    assert Camera.from_dict(json.loads((tmp_path / "fl" / "camera.json").read_text())) .focal_px == 300.0
    truth = json.loads((tmp_path / "fl" / "truth.json").read_text())
    assert truth["effects"]["noise_sigma"] == 2.0 and truth["frames"][0]["frame"] == "frame_0000.tif"
    nav = json.loads((tmp_path / "fl" / "nav.json").read_text())
    assert nav["frame"] == line_world.frame.as_dict() and len(nav["frames"]) == 2
    assert f.images is None


def test_make_flight_plants_and_records_every_gross_source(line_world):
    f = make_flight(line_world, None, frames=2, altitude_m=ALT, camera=CAM, seed=4,
                    gross={"built_over": 1, "removed": 1, "decoys": 1, "clouds": 1})
    kinds = sorted(e["kind"] for e in f.truth["events"])
    assert kinds == ["built_over", "cloud", "cloud", "decoy", "removed"]
    seen = {e["id"] for fr in f.truth["frames"] for e in fr["events"]}
    assert seen == {"built_over-0", "removed-0", "decoy-0"}
    for fr, img in zip(f.truth["frames"], f.images):
        (cid,) = fr["clouds"]
        cloud = next(e for e in f.truth["events"] if e["id"] == cid)
        u, v = (int(x) for x in cloud["details"]["center_px"])
        assert img[v, u].mean() > 200 and fr["cloud_coverage"] > 0
    # the clean flight differs only where the sources are
    clean = make_flight(line_world, None, frames=2, altitude_m=ALT, camera=CAM, seed=4)
    assert not np.array_equal(clean.images[0], f.images[0])


def test_make_flight_is_reproducible(line_world):
    a = make_flight(line_world, None, frames=2, altitude_m=ALT, camera=CAM, seed=5,
                    effects=Effects(noise_sigma=2.0))
    b = make_flight(line_world, None, frames=2, altitude_m=ALT, camera=CAM, seed=5,
                    effects=Effects(noise_sigma=2.0))
    np.testing.assert_array_equal(a.images[1], b.images[1])
    assert a.nav == b.nav


def test_make_flight_oblique_looks_right_of_track(line_world):
    f = make_flight(line_world, None, frames=1, altitude_m=200.0, camera=CAM, oblique_deg=20.0,
                    jitter_deg=0.0, position_jitter_m=0.0, seed=6)
    axis = f.poses[0].R.T @ [0.0, 0.0, 1.0]
    # heading east: right of track is south (-north)
    assert axis[1] < 0 and np.degrees(np.arccos(-axis[2])) == pytest.approx(20.0, abs=1e-6)


def test_make_flight_rejects_a_line_that_leaves_the_world(line_world):
    with pytest.raises(InputError, match="`frames`"):
        make_flight(line_world, None, frames=12, altitude_m=ALT, camera=CAM)
    with pytest.raises(InputError, match="`overlap`"):
        make_flight(line_world, None, frames=2, overlap=1.0, camera=CAM)


def test_make_flight_footprint_corners_are_what_the_corner_pixels_see(line_world):
    from data_synth.render import ground_points

    f = make_flight(line_world, None, frames=1, altitude_m=ALT, camera=CAM, seed=7)
    corners = np.array(f.truth["frames"][0]["footprint_crs"])
    px = np.array([[0.5, 0.5], [199.5, 0.5], [199.5, 199.5], [0.5, 199.5]])
    want = line_world.frame.crs_from_enu(ground_points(line_world, CAM, f.poses[0], px))
    np.testing.assert_allclose(corners, want, atol=1e-3)
