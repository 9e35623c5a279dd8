"""Shared small worlds for the front-end tests (built once per module)."""

from __future__ import annotations

import numpy as np
import pytest

from aerial_ldp.camera import heading_pitch_roll
from aerial_ldp.frontend import LandmarkOptions, NavPrior, select_landmarks
from aerial_ldp.io.raster import read_raster
from tests.frontend._scene import make_scene, render, true_pose


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    return make_scene(tmp_path_factory.mktemp("scene"), seed=3)


@pytest.fixture(scope="module")
def database(scene):
    return select_landmarks(read_raster(scene.ortho_path), read_raster(scene.dem_path),
                            options=LandmarkOptions(count=80))


@pytest.fixture(scope="module")
def shot(scene):
    pose = true_pose()
    prior = NavPrior(pose.center + [8.0, -6.0, 4.0],
                     heading_pitch_roll(pose) + np.radians([1.5, -1.0, 1.0]),
                     10.0, np.radians(2.0))
    return pose, prior, render(scene, pose)
