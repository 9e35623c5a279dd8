"""The 6-good-of-30 poses that land > 10 m off: right consensus, weak geometry."""

from pipelines.paper_sec4 import format_weak, weak_geometry


def test_weak_geometry_far_poses_have_exactly_the_good_consensus():
    rows = weak_geometry(trials=10)
    assert rows, "the first 10 problems hold far poses (problems 6 and 8)"
    for row in rows:
        assert row["good"] == 6
        assert row["gross_in_consensus"] == 0 and row["exact"]
        assert max(row["std_m"]) > 2.0  # the reported uncertainty says the geometry is weak
    assert "| 6 | 6 | 6 | 0 | yes |" in format_weak(rows)
