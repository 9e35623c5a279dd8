"""The one reader of nav.json: layouts, batch-wide sigmas, bad files."""

import json

import pytest

from aerial_ldp.errors import DataFileError
from aerial_ldp.io.navigation import read_nav


def test_read_nav_layouts_and_batch_wide_sigmas(tmp_path):
    p = tmp_path / "nav.json"
    p.write_text(json.dumps({"frame": {"crs": "EPSG:32610", "origin": [1, 2, 3]},
                             "sigma_attitude_deg": [2, 2, 2],
                             "frames": [{"frame": "a.tif", "center_enu": [0, 0, 9]}]}))
    nav = read_nav(p)
    entries, local = nav.entries, nav.local_frame
    assert local == {"crs": "EPSG:32610", "origin": [1, 2, 3]}
    assert entries == {"a": {"sigma_attitude_deg": [2, 2, 2], "frame": "a.tif",
                             "center_enu": [0, 0, 9]}}
    p.write_text(json.dumps({"b.png": {"center_enu": [0, 0, 1]}}))
    assert list(read_nav(p).entries) == ["b"]
    p.write_text("{not json")
    with pytest.raises(DataFileError, match="not valid JSON"):
        read_nav(p)
