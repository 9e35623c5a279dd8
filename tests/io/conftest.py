import numpy as np
import pytest

from aerial_ldp.camera import Camera, Pose, rotation_from_heading_pitch_roll
from aerial_ldp.geo.frame import LocalFrame
from aerial_ldp.io.result_json import build_record, failed_record


@pytest.fixture
def records():
    """Three solved frames sharing landmarks, and one failed frame."""
    return _records(Camera(400, 300, 380.0, [201.0, 149.5]))


@pytest.fixture
def records_opencv():
    """The same, seen through an OPENCV lens (raw, distorted pixels)."""
    return _records(Camera.from_colmap("OPENCV", 400, 300, [380.0, 382.0, 201.0, 149.5, -0.15,
                                                            0.05, 1e-3, -1e-3]))


def _records(cam):
    frame = LocalFrame("EPSG:32610", [570000.0, 4145000.0, 30.0])
    rng = np.random.default_rng(3)
    X = np.column_stack([rng.uniform(-300, 300, (25, 2)), rng.uniform(-5, 5, 25)])
    out = []
    for k in range(3):
        pose = Pose.from_center(rotation_from_heading_pitch_roll(np.radians([10 * k, 2, -1])),
                                [60.0 * k, 5.0, 1000.0])
        uv = cam.project(X, pose) + rng.normal(0, 0.3, (25, 2))
        cons = rng.random(25) > 0.25
        out.append(build_record(f"f{k}", f"/data/f{k}.tif", cam, frame, pose=pose,
                                ids=[f"lm{i}" for i in range(25)], pixels=uv, points_enu=X,
                                consensus=cons, sigma_px=np.full(25, 0.5),
                                score=np.full(25, 0.9),
                                std={"X": 0.5, "Y": 0.6, "Z": 0.2, "heading": 1e-4,
                                     "pitch": 2e-4, "roll": 3e-4},
                                covariance=np.eye(6) * 1e-4))
    out.append(failed_record("f3", "/data/f3.tif", "RANSAC/LD failed: too few"))
    return out
