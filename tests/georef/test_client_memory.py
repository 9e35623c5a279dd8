"""The batch's client holds a small entry per frame, not its record; the exports stream."""

from __future__ import annotations

import gc
import json
import tracemalloc

import aerial_ldp.georef.batch as batch_module
from aerial_ldp.georef import GeorefOptions, georef_batch
from aerial_ldp.georef.manifest import Manifest, manifest_entry
from aerial_ldp.io.atomic import json_list_item, write_json, write_json_with_list
from tests.georef.scene import MATCHER, make_scene


def _held_when_the_exports_start(scene, frames, out, monkeypatch) -> int:
    """Bytes allocated since the batch started that are still live when its exports begin."""
    held = {}
    write = batch_module.write_batch_outputs

    def measured(*args, **kwargs):
        gc.collect()
        held["bytes"] = tracemalloc.get_traced_memory()[0] - held["start"]
        return write(*args, **kwargs)

    monkeypatch.setattr(batch_module, "write_batch_outputs", measured)
    options = GeorefOptions(matcher=MATCHER, write_ortho=False, write_gcps_tiff=False)
    gc.collect()
    tracemalloc.start()
    try:
        held["start"] = tracemalloc.get_traced_memory()[0]
        summary = georef_batch(frames, landmarks=scene.landmarks, camera=scene.camera,
                               nav=scene.nav, out_dir=out, dem=scene.dem, progress=False,
                               options=options)
    finally:
        tracemalloc.stop()
    assert summary.done >= 1
    return held["bytes"]


def test_the_client_memory_per_frame_is_a_small_entry_not_the_record(tmp_path, monkeypatch):
    scene = make_scene(tmp_path / "scene", n_frames=5)
    _held_when_the_exports_start(scene, scene.frames[:1], tmp_path / "warm", monkeypatch)
    few = _held_when_the_exports_start(scene, scene.frames[:2], tmp_path / "a", monkeypatch)
    many = _held_when_the_exports_start(scene, scene.frames, tmp_path / "b", monkeypatch)
    record = len((tmp_path / "b" / "frames" / "frame_000.json").read_bytes())
    per_frame = (many - few) / 3
    # a record (every match) is ~80 kB of JSON here and more as Python objects
    assert record > 50_000
    assert per_frame < 10_000, f"the client holds {per_frame / 1e3:.1f} kB per frame"


def test_the_streamed_json_is_byte_for_byte_write_json(tmp_path):
    head = {"schema": "x/1", "nested": {"a": [1, 2.5, None], "b": "é"}, "counts": {"done": 2}}
    items = [{"frame": "f1", "outputs": {}, "warnings": []},
             {"frame": "f2", "outputs": {"result": "frames/f2.json"}, "weak": True}]
    for frames in (items, []):
        write_json(tmp_path / "ref.json", {**head, "frames": frames})
        write_json_with_list(tmp_path / "got.json", head, "frames", map(json_list_item, frames))
        assert (tmp_path / "got.json").read_bytes() == (tmp_path / "ref.json").read_bytes()


def test_the_manifest_is_rewritten_at_most_every_interval_and_exactly_on_write(tmp_path):
    manifest = Manifest(tmp_path, {"crs": "EPSG:32610"}, every_s=3600.0)
    manifest.set("b", manifest_entry("b.png", None))
    manifest.write()
    manifest.set("a", manifest_entry("a.png", None))
    manifest.write_soon()  # within the interval: not written
    on_disk = json.loads((tmp_path / "manifest.json").read_text())
    assert [e["frame"] for e in on_disk["frames"]] == ["b"]
    manifest.write()
    on_disk = json.loads((tmp_path / "manifest.json").read_text())
    assert [e["frame"] for e in on_disk["frames"]] == ["a", "b"]
    assert on_disk["counts"] == {"done": 0, "done_with_warnings": 0, "failed": 0, "pending": 2}
