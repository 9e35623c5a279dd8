"""Frame files and JSON: round trip and bad files named in the error."""

import numpy as np
import pytest

from aerial_ldp.errors import DataFileError, InputError
from data_synth.io import read_frame, read_json, write_frame, write_json
from data_synth.world import World


def test_frame_round_trip_rgb_and_gray(tmp_path):
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 255, (20, 30, 3), dtype=np.uint8)
    gray = rng.integers(0, 255, (20, 30), dtype=np.uint8)
    np.testing.assert_array_equal(read_frame(write_frame(tmp_path / "a.tif", rgb)), rgb)
    np.testing.assert_array_equal(read_frame(write_frame(tmp_path / "b.tif", gray)), gray)
    with pytest.raises(InputError, match="`image`"):
        write_frame(tmp_path / "c.tif", rgb.astype(float))


def test_read_frame_and_json_name_bad_files(tmp_path):
    (tmp_path / "bad.tif").write_bytes(b"II*\x00garbage")
    with pytest.raises(DataFileError, match="bad.tif"):
        read_frame(tmp_path / "bad.tif")
    with pytest.raises(DataFileError, match="missing.tif"):
        read_frame(tmp_path / "missing.tif")
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(DataFileError, match="bad.json"):
        read_json(tmp_path / "bad.json")
    assert read_json(write_json(tmp_path / "ok.json", {"a": [1, 2]})) == {"a": [1, 2]}


def test_gray_world_round_trip(blob_world, tmp_path):
    world, _ = blob_world
    back = World.load(world.save(tmp_path / "gray").root)
    assert back.ortho.ndim == 2
    np.testing.assert_array_equal(back.ortho, world.ortho)
