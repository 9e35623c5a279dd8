"""The real pairs' truth: a match's tolerance includes the truth's own accuracy."""

from __future__ import annotations

import numpy as np

from aerial_ldp.camera import Camera, Pose
from aerial_ldp.geo.frame import LocalFrame
from pipelines.real_pairs import RealCase


def _case(pose: Pose, truth_m: float) -> RealCase:
    camera = Camera(1000, 800, 1000.0)
    local = LocalFrame("EPSG:32633", np.array([500000.0, 5800000.0, 0.0]))
    return RealCase("test", np.zeros((800, 1000), np.uint8), camera, pose, local, None, None,
                    0.0, 2.0, 0.0, truth_m=truth_m)


def test_tolerance_adds_the_truth_accuracy_in_frame_pixels():
    # nadir, 100 m up, f = 1000 px: 10 px per ground metre
    nadir = Pose.from_center(np.diag([1.0, -1.0, -1.0]), np.array([0.0, 0.0, 100.0]))
    X = np.array([[0.0, 0.0, 0.0], [20.0, -10.0, 0.0]])
    np.testing.assert_allclose(_case(nadir, 0.16).tolerance_at(X), np.hypot(2.0, 1.6),
                               rtol=1e-3)
    np.testing.assert_allclose(_case(nadir, 0.0).tolerance_at(X), 2.0)
    # 1 km up: the same ground accuracy is a tenth of the pixels
    high = Pose.from_center(nadir.R, np.array([0.0, 0.0, 1000.0]))
    np.testing.assert_allclose(_case(high, 0.16).tolerance_at(X), np.hypot(2.0, 0.16),
                               rtol=1e-3)
