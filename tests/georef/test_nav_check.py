"""A pose against its navigation prior (aerial_ldp.georef.nav_check)."""

import numpy as np
import pytest

from aerial_ldp.camera import Pose, rotation_from_heading_pitch_roll
from aerial_ldp.frontend.predict import NavPrior
from aerial_ldp.georef.nav_check import nav_offset


def _pose(center, hpr_deg):
    return Pose.from_center(rotation_from_heading_pitch_roll(np.radians(hpr_deg)), center)


def test_the_offset_is_pose_minus_prior_and_its_distance_counts_both_covariances():
    prior = NavPrior(np.array([0.0, 0.0, 500.0]), np.radians([179.0, -20.0, 1.0]), 3.0,
                     np.radians(1.0))
    pose = _pose([6.0, 0.0, 500.0], [-179.0, -20.0, 1.0])
    alone = nav_offset(prior, pose, None)
    np.testing.assert_allclose(alone.center_m, [6.0, 0.0, 0.0], atol=1e-9)
    # heading across +-180: 2 deg, not 358
    np.testing.assert_allclose(alone.hpr_deg, [2.0, 0.0, 0.0], atol=1e-9)
    assert alone.d2 == pytest.approx(4.0) and alone.agrees and alone.warning() == ""
    cov = np.diag([4.0 ** 2, 1.0, 1.0, 1e-6, 1e-6, 1e-6])
    assert nav_offset(prior, pose, cov).d2 == pytest.approx(36.0 / 25.0)
    # a pose the prior took part in is correlated with it: the prior's covariance alone
    used = nav_offset(prior, pose, cov, prior_used=True)
    assert used.d2 == pytest.approx(4.0)


def test_a_pose_far_outside_the_prior_gets_a_warning_naming_the_offset():
    prior = NavPrior(np.zeros(3), np.radians([0.0, 2.0, 0.0]), 1.0, np.radians(2.0))
    off = nav_offset(prior, _pose([0.0, 0.0, -30.0], [0.0, 2.0, 0.0]), None)
    assert not off.agrees and off.d2 == pytest.approx(900.0)
    assert "30.0 m (east +0.0, north +0.0, up -30.0)" in off.warning()
    assert off.as_dict()["agrees"] is False and off.as_dict()["distance_m"] == 30.0


def test_a_full_prior_covariance_is_used_not_its_diagonal():
    # a prior from a pose (correlated centre): the offset along the long axis is small
    cov = np.eye(6) * 1e-6
    cov[:3, :3] = [[100.0, 99.0, 0.0], [99.0, 100.0, 0.0], [0.0, 0.0, 1.0]]
    prior = NavPrior(np.zeros(3), np.zeros(3), np.sqrt([100.0, 100.0, 1.0]), 1e-3, covariance=cov)
    along = nav_offset(prior, _pose([10.0, 10.0, 0.0], [0.0, 0.0, 0.0]), None)
    across = nav_offset(prior, _pose([10.0, -10.0, 0.0], [0.0, 0.0, 0.0]), None)
    assert along.agrees and along.d2 == pytest.approx(200.0 / 199.0)
    assert not across.agrees and across.d2 == pytest.approx(200.0)
