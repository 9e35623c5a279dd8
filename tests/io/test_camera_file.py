"""The one reader of camera.json."""

import json

import pytest

from aerial_ldp.camera import Camera
from aerial_ldp.errors import DataFileError
from aerial_ldp.io.camera_file import read_camera


def test_read_camera_top_level_or_under_camera(tmp_path):
    cam = Camera(400, 300, 500.0)
    p = tmp_path / "camera.json"
    p.write_text(json.dumps(cam.as_dict()))
    assert read_camera(p).as_dict() == cam.as_dict()
    p.write_text(json.dumps({"camera": cam.as_dict(), "note": "as data_synth writes it"}))
    assert read_camera(p).as_dict() == cam.as_dict()


@pytest.mark.parametrize("text, message", [
    (None, "camera.json` does not exist"),
    ("{width: 3", "camera.json` is not valid JSON"),
    (json.dumps({"height": 300, "focal_px": 500}), "camera.json` lacks 'width'"),
    (json.dumps({"width": 400, "height": 300}), "camera.json`: camera needs `focal_px`"),
])
def test_read_camera_bad_files_name_the_file(tmp_path, text, message):
    p = tmp_path / "camera.json"
    if text is not None:
        p.write_text(text)
    with pytest.raises(DataFileError, match=message):
        read_camera(p)
