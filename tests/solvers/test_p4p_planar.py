"""App. B: planar P4P; the worked example, random round trips, parallel planes."""

import numpy as np
import pytest

from aerial_ldp import solvers
from aerial_ldp.camera import Pose, rotation_from_heading_pitch_roll
from data_synth.paper_figures import APPENDIX_B_PRINTED as PAPER
from data_synth.paper_figures import appendix_b_unrounded_images


def test_p4p_planar_paper_example_printed_digits():
    s = solvers.p4p_planar_steps(appendix_b_unrounded_images(), PAPER["Q"], PAPER["f"])
    assert s.DI == pytest.approx(0.255758, abs=5e-7)
    assert np.rad2deg(s.tilt) == pytest.approx(50.0, abs=1e-9)
    assert s.DO == pytest.approx(711.196, abs=5e-4)
    assert np.rad2deg(s.pan) == pytest.approx(-30.0, abs=1e-9)
    assert (s.XSGN, s.YSGN) == (-1, -1)
    assert s.DCP == pytest.approx(544.8081, abs=5e-5)
    np.testing.assert_allclose(s.centre, [-400.202, -300.117, 350.196], atol=5e-4)
    np.testing.assert_allclose(s.VLI, PAPER["VLI"], atol=5e-6)
    np.testing.assert_allclose(s.PPO, PAPER["PPO"], atol=5e-4)
    np.testing.assert_allclose(s.VLO, PAPER["VLO"], atol=5e-7)
    np.testing.assert_allclose(s.T.T[:2], np.array(PAPER["T'"])[:2], atol=5e-7)


def test_p4p_planar_paper_example_printed_inputs():
    centre = solvers.p4p_planar(PAPER["P"], PAPER["Q"], PAPER["f"])
    np.testing.assert_allclose(centre, [-400.202, -300.117, 350.196], atol=0.05)


def _random_case(rng, tilt_max=1.2):
    hpr = [rng.uniform(-np.pi, np.pi), rng.uniform(-tilt_max, tilt_max) / 2, rng.uniform(-0.5, 0.5)]
    R = rotation_from_heading_pitch_roll(hpr)
    C = np.array([*rng.uniform(-200, 200, 2), rng.uniform(300, 1500)])
    # four points on Z = 0 inside the view
    xy = rng.uniform(-0.5, 0.5, (4, 2))
    rays = np.column_stack([xy, np.ones(4)]) @ R           # world directions
    s = -C[2] / rays[:, 2]
    Q = C + s[:, None] * rays
    return xy, Q[:, :2], C


def test_p4p_planar_random_round_trip():
    rng = np.random.default_rng(31)
    for _ in range(200):
        xy, Q, C = _random_case(rng)
        centre = solvers.p4p_planar(xy, Q, 1.0)
        np.testing.assert_allclose(centre, C, rtol=1e-8, atol=1e-7)


def test_p4p_planar_focal_scales():
    rng = np.random.default_rng(32)
    xy, Q, C = _random_case(rng)
    np.testing.assert_allclose(solvers.p4p_planar(0.3048 * xy, Q, 0.3048), C, atol=1e-6)


def test_p4p_planar_parallel_planes():
    C = np.array([12.0, -30.0, 800.0])
    pose = Pose.from_center(rotation_from_heading_pitch_roll([0.7, 0.0, 0.0]), C)
    Q = np.array([[0.0, 0.0], [100.0, 10.0], [-50.0, 120.0], [60.0, -90.0]])
    x = pose.transform(np.column_stack([Q, np.zeros(4)]))
    s = solvers.p4p_planar_steps(x[:, :2] / x[:, 2:], Q, 1.0)
    assert s.parallel and s.tilt == 0.0
    np.testing.assert_allclose(s.centre, C, atol=1e-8)


def test_p4p_planar_collinear_points_no_solution():
    Q = [(0, 0), (1, 1), (2, 2), (5, 0)]
    P = [(0, 0), (0.1, 0.1), (0.2, 0.2), (0.5, 0.0)]
    result = solvers.p4p_planar(P, Q, 1.0)
    assert not result and len(result) == 0 and "collinear" in result.reason


@pytest.mark.parametrize("args, name", [
    (([(0, 0)] * 3, [(0, 0)] * 4, 1.0), "image_xy"),
    (([(0, 0)] * 4, [(0, np.nan)] * 4, 1.0), "object_xy"),
    (([(0, 0)] * 4, [(0, 0)] * 4, -1.0), "focal"),
])
def test_p4p_planar_bad_input(args, name):
    with pytest.raises(ValueError, match=name):
        solvers.p4p_planar(*args)
