"""Fig. 1: the "throwing out the worst residual" heuristic, to the printed digits."""

import numpy as np
import pytest

from aerial_ldp import baselines
from pipelines import paper_sec2


def test_lsq_prune_line_reproduces_fig1_iterations():
    iterations = baselines.lsq_prune_line(paper_sec2.FIG1_POINTS, 0.8)
    assert len(iterations) == 4
    for it, data_set, line in zip(iterations, paper_sec2.FIG1_PRINTED_SETS, paper_sec2.FIG1_PRINTED_LINES):
        assert tuple(int(i) + 1 for i in it.kept) == data_set
        a, b = line.replace("x", "").split(" + ")
        assert paper_sec2.same_number(it.a, a) and paper_sec2.same_number(it.b, b), (it.a, it.b, line)


def test_lsq_prune_line_reproduces_fig1_residuals():
    _, residuals = paper_sec2.fig1_heuristic()
    checked = 0
    for i, row in enumerate(paper_sec2.FIG1_PRINTED_RESIDUALS):
        for k, printed in enumerate(row):
            if printed is None:
                assert np.isnan(residuals[i, k])
                continue
            expected = paper_sec2.FIG1_MISPRINTS.get((i, k), printed)
            assert paper_sec2.same_number(residuals[i, k], expected), (i + 1, k + 1, residuals[i, k], printed)
            checked += 1
    assert checked == 22


def test_fig1_printed_residual_of_point_3_is_a_sign_misprint():
    _, residuals = paper_sec2.fig1_heuristic()
    assert residuals[:, 0].sum() == pytest.approx(0, abs=1e-12)          # least squares
    printed = np.array([float(r[0]) for r in paper_sec2.FIG1_PRINTED_RESIDUALS])
    assert printed.sum() == pytest.approx(-0.39)                          # as printed: impossible
    assert residuals[2, 0] == pytest.approx(15 / 74)                      # +0.20, not -0.20


def test_lsq_prune_line_keeps_the_gross_error():
    final = baselines.lsq_prune_line(paper_sec2.FIG1_POINTS, 0.8)[-1]
    assert paper_sec2.FIG1_GROSS_ERROR in final.kept
    assert tuple(paper_sec2.FIG1_POINTS[paper_sec2.FIG1_GROSS_ERROR]) == (10.0, 2.0)
    deviation = np.abs(paper_sec2.FIG1_POINTS[final.kept, 1] - (final.a + final.b * paper_sec2.FIG1_POINTS[final.kept, 0]))
    assert deviation.max() <= 0.8


def test_lsq_prune_line_stops_when_too_few_remain():
    pts = np.array([[0.0, 0], [1, 5], [2, -4], [3, 9]])
    iterations = baselines.lsq_prune_line(pts, 0.01, min_points=3)
    assert [len(it.kept) for it in iterations] == [4, 3]


def test_lsq_prune_line_clean_data_is_one_iteration():
    x = np.arange(10.0)
    iterations = baselines.lsq_prune_line(np.column_stack([x, 3 - x]), 0.1)
    assert len(iterations) == 1 and iterations[0].a == pytest.approx(3) and iterations[0].b == pytest.approx(-1)


@pytest.mark.parametrize("points,tolerance,name", [
    (np.array([[0.0, np.nan], [1, 1], [2, 2]]), 0.8, "`points`"),
    (np.zeros((3, 3)), 0.8, "`points`"),
    (np.array([[1.0, 0], [1, 1], [1, 2]]), 0.8, "`points`"),
    (np.array([[0.0, 0], [1, 1], [2, 2]]), 0.0, "`tolerance`"),
    (np.array([[0.0, 0], [1, 1]]), 0.8, "`points`"),
])
def test_lsq_prune_line_rejects_bad_input(points, tolerance, name):
    with pytest.raises(ValueError, match=name):
        baselines.lsq_prune_line(points, tolerance)


def test_fig1_points_follow_from_the_printed_tables():
    # solved from the printed lines and residuals, point 3's iteration-1 value left out
    points, cost = paper_sec2.reconstruct_fig1(starts=10)
    assert cost < 5                                            # consistent to the print's rounding
    assert np.array_equal(np.round(points), paper_sec2.FIG1_POINTS)
    assert np.abs(points - paper_sec2.FIG1_POINTS).max() < 0.2
    _, cost_all = paper_sec2.reconstruct_fig1(leave_out=(), starts=10)
    assert cost_all > 500                                      # with all 22 the table is inconsistent
