import numpy as np

from aerial_ldp.georef import GeorefOptions, georef_batch
from aerial_ldp.georef.colmap_check import (compare_records, format_table, load_truth,
                                           read_comparison)
from tests.georef.scene import MATCHER, make_scene


def test_compare_colmap_agrees_with_ransac_ld_and_reports_truth_errors(tmp_path):
    s = make_scene(tmp_path / "scene", n_frames=2)
    summary = georef_batch(s.frames, landmarks=s.landmarks, camera=s.camera, nav=s.nav,
                           out_dir=tmp_path / "out", dem=s.dem, progress=False,
                           options=GeorefOptions(matcher=MATCHER, compare_colmap=True))
    rows = read_comparison(tmp_path / "out" / "compare_colmap.json")
    assert [r.frame for r in rows] == ["frame_000", "frame_001"]
    for r in rows:
        assert r.ld_ok and r.colmap_ok
        assert r.jaccard > 0.9  # the planted gross errors are far outside both thresholds
        assert r.position_diff_m < 3.0 and r.rotation_diff_deg < 0.2
        assert r.ld_position_error_m is not None and r.colmap_position_error_m < 5.0
    # the same rows recomputed in-process
    again = compare_records(summary.records, truth=load_truth(s.truth))
    assert np.allclose([r.ld_position_error_m for r in again], [r.ld_position_error_m for r in rows])
    assert "Jaccard" in format_table(rows).splitlines()[0]


def test_compare_colmap_load_truth_accepts_centre_and_angles(tmp_path):
    p = tmp_path / "truth.json"
    p.write_text('{"frames": {"a.png": {"center_enu": [1, 2, 3], "hpr_deg": [90, 0, 0]}}}')
    t = load_truth(p)
    assert np.allclose(t["a"].center, [1, 2, 3])


def test_compare_colmap_main_recomputes_an_existing_batch(tmp_path, capsys):
    from aerial_ldp.georef.colmap_check import main

    s = make_scene(tmp_path / "scene", n_frames=1)
    georef_batch(s.frames, landmarks=s.landmarks, camera=s.camera, nav=s.nav,
                 out_dir=tmp_path / "out", dem=s.dem, progress=False,
                 options=GeorefOptions(matcher=MATCHER))
    assert main([str(tmp_path / "out"), "--truth", str(s.truth)]) == 0
    rows = read_comparison(tmp_path / "out" / "compare_colmap.json")
    assert len(rows) == 1 and rows[0].colmap_position_error_m < 5.0
    assert "frame_000" in capsys.readouterr().out
