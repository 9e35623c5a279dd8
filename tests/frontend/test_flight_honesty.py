"""The matcher on a data_synth flight: accurate, and blind to truth.json."""

from __future__ import annotations

import json

import numpy as np
import pytest

from aerial_ldp.camera import Camera, FEET
from aerial_ldp.errors import InputError
from aerial_ldp.frontend import LandmarkOptions, select_landmarks
from aerial_ldp.io.raster import read_raster
from aerial_ldp.frontend.flight import load_flight_inputs, match_flight_frame
from data_synth.flight import make_flight
from data_synth.world import make_world


@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    root = tmp_path_factory.mktemp("flight")
    world = make_world(root / "world", size_m=(520.0, 520.0), relief_m=20.0, seed=4)
    camera = Camera(400, 400, 400.0)  # same ground resolution as Sec. IV.E, lower flight
    fl = make_flight(world, root / "flight", frames=1, altitude_m=4000 * FEET / 5, camera=camera,
                     nav_sigma_m=6.0, nav_sigma_deg=1.0, seed=1)
    db = select_landmarks(read_raster(world.ortho_path), read_raster(world.dem_path),
                          options=LandmarkOptions(count=150))
    return root / "flight", fl, db


def test_match_flight_frame_is_subpixel_on_a_synth_frame(flight):
    path, fl, db = flight
    m = match_flight_frame(path, fl.names[0], db)
    err = np.linalg.norm(m.pixels - fl.camera.project(m.points_world, fl.poses[0]), axis=1)
    assert len(m) >= 8
    good = err < 3
    assert good.mean() >= 0.8
    assert np.sqrt(np.mean(err[good] ** 2)) < 0.3


def test_match_flight_frame_ignores_a_corrupted_truth_file(flight):
    path, fl, db = flight
    before = match_flight_frame(path, fl.names[0], db)
    truth = path / "truth.json"
    saved = truth.read_bytes()
    try:
        doc = json.loads(saved)
        for rec in doc["frames"]:
            rec["center_enu"] = [1e6, 1e6, 1e6]
        truth.write_text(json.dumps(doc))
        mid = match_flight_frame(path, fl.names[0], db)
        truth.write_text("{ corrupt")
        after = match_flight_frame(path, fl.names[0], db)
    finally:
        truth.write_bytes(saved)
    for other in (mid, after):
        np.testing.assert_array_equal(other.ids, before.ids)
        np.testing.assert_array_equal(other.pixels, before.pixels)
        np.testing.assert_array_equal(other.rejected_reasons, before.rejected_reasons)


def test_load_flight_inputs_unknown_frame(flight):
    path, _, _ = flight
    with pytest.raises(InputError, match="`name`"):
        load_flight_inputs(path, "frame_9999.tif")
