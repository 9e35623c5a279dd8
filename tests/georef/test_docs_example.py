"""The Python API example of docs/georef.md runs as written, on a small world laid
out as `make demo` lays out its output (demo_out/world, landmarks, flight)."""

import json
import re
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]


def _example() -> str:
    text = (REPO / "docs" / "georef.md").read_text()
    section = text.split("## Python API", 1)[1]
    blocks = re.findall(r"```python\n(.*?)```", section, flags=re.S)
    assert blocks, "docs/georef.md has no python block under 'Python API'"
    return blocks[0]


def _demo_layout(root: Path) -> Path:
    """demo_out/ with world/, landmarks.gpkg (+ chips) and flight/ (real rendering)."""
    from aerial_ldp.camera import Camera
    from aerial_ldp.frontend import LandmarkOptions, select_landmarks
    from aerial_ldp.io.raster import read_raster
    from data_synth.flight import make_flight
    from data_synth.world import make_world

    demo = root / "demo_out"
    world = make_world(demo / "world", size_m=(1400.0, 900.0), gsd_m=1.0, dem_cell_m=4.0,
                       relief_m=40.0, seed=3)
    db = select_landmarks(read_raster(world.ortho_path, what="ortho"),
                          read_raster(world.dem_path, what="DEM"),
                          options=LandmarkOptions(count=200, min_distance_px=20))
    db.save(demo / "landmarks.gpkg")
    make_flight(world, demo / "flight", frames=2, altitude_m=500.0, camera=Camera(400, 400, 400.0),
                overlap=0.7, seed=3)
    return demo


def test_docs_georef_python_example_runs(tmp_path, monkeypatch, capsys):
    demo = _demo_layout(tmp_path)
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    exec(compile(_example(), "docs/georef.md", "exec"), namespace)  # noqa: S102 - the doc's code
    summary, record = namespace["summary"], namespace["record"]
    assert summary.ok and summary.done == 2, [r.reason for r in summary.records]
    assert (tmp_path / "georef_out" / "manifest.json").exists()
    assert (tmp_path / "georef_out" / "cameras_opk.txt").exists()
    assert "2 of 2 frames georeferenced" in capsys.readouterr().out
    # georef_frame: the same job as the batch's first frame, same seed stream, same pose
    assert record.ok and record.frame == "frame_0000"
    assert (tmp_path / "one_frame" / "frames" / "frame_0000.json").exists()
    assert not (tmp_path / "one_frame" / "manifest.json").exists()
    batch_first = summary.records[0]
    np.testing.assert_allclose(record.pose_enu().center, batch_first.pose_enu().center, atol=1e-9)
    true = {e["frame"].split(".")[0]: np.array(e["center_enu"])
            for e in json.loads((demo / "flight" / "truth.json").read_text())["frames"]}
    assert np.linalg.norm(record.pose_enu().center - true["frame_0000"]) < 3.0
