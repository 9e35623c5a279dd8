import json
import math

import numpy as np
import pytest

from aerial_ldp.camera import omega_phi_kappa
from aerial_ldp.errors import DataFileError
from aerial_ldp.io.result_json import SCHEMA, read_record, write_record


def test_result_json_round_trips_through_json(records, tmp_path):
    r = records[1]
    write_record(tmp_path / "f1.json", r)
    d = json.loads((tmp_path / "f1.json").read_text())
    assert d["schema"] == SCHEMA and d["status"] == "ok" and d["crs"] == "EPSG:32610"
    for key in ("center", "attitude", "std", "matches", "consensus_ids", "residual_rms_px"):
        assert d[key] is not None
    back = read_record(tmp_path / "f1.json")
    assert back.pose == r.pose and len(back.matches) == 25
    assert back.consensus_ids == [m.id for m in back.matches if m.consensus]


def test_result_json_angles_are_degrees_and_std_converted(records):
    r = records[1]
    hpr = r.attitude["heading_pitch_roll"]
    assert hpr == pytest.approx([10.0, 2.0, -1.0], abs=0.05)  # near the origin
    assert r.std["heading"] == pytest.approx(math.degrees(1e-4))
    assert r.std["X"] == 0.5


def test_result_json_opk_is_in_the_grid_not_enu(records):
    r = records[0]
    opk_enu = np.degrees(omega_phi_kappa(np.array(r.pose["R"])))
    # kappa in the UTM grid differs from kappa in ENU by the grid convergence
    dk = r.attitude["omega_phi_kappa"][2] - opk_enu[2]
    assert dk == pytest.approx(r.attitude["grid_convergence"], abs=1e-3)


def test_result_json_residuals_are_measured_minus_predicted(records):
    r = records[0]
    cam, pose = r.camera_model(), r.pose_enu()
    m = r.matches[0]
    pred = cam.project(np.array([m.point_enu]), pose)[0]
    assert np.allclose(m.residual_px, np.array(m.pixel) - pred)


def test_result_json_failed_frame_keeps_its_reason(records, tmp_path):
    write_record(tmp_path / "f3.json", records[3])
    back = read_record(tmp_path / "f3.json")
    assert not back and back.status == "failed" and "too few" in back.reason


def test_read_record_rejects_foreign_json(tmp_path):
    (tmp_path / "x.json").write_text('{"a": 1}')
    with pytest.raises(DataFileError, match="not an aerial_ldp frame result"):
        read_record(tmp_path / "x.json")
