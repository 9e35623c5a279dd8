"""The HTML report, opened in headless Chromium."""

import re
import shutil
import subprocess

import pytest

from aerial_ldp.georef import GeorefOptions, georef_batch
from aerial_ldp.georef.report import build_report, image_covariances
from tests.georef.scene import MATCHER, make_scene


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    root = tmp_path_factory.mktemp("rep")
    s = make_scene(root / "scene", n_frames=3)
    frames = s.frames + [root / "scene" / "frame_lost.png"]
    georef_batch(frames, landmarks=s.landmarks, camera=s.camera, nav=s.nav, out_dir=root / "out",
                 dem=s.dem, progress=False,
                 options=GeorefOptions(matcher=MATCHER, compare_colmap=True))
    return root, build_report(root / "out")


def _chromium(url, profile, *extra):
    exe = shutil.which("chromium")
    assert exe, "chromium missing: install the Debian package chromium (make test does)"
    return subprocess.run([exe, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                           "--no-first-run", "--disable-background-networking",
                           "--disable-component-update", "--disable-sync",
                           f"--user-data-dir={profile}", *extra, url],
                          capture_output=True, text=True, timeout=120)


def test_report_renders_every_frame_in_chromium(report):
    root, page = report
    out = _chromium(page.as_uri(), root / "profile", "--dump-dom")
    assert out.returncode == 0, out.stderr[-2000:]
    check = re.search(r'id="render-check">rendered: frames=(\d+) images=(\d+)/(\d+)<', out.stdout)
    assert check, "the page's render check did not run"
    frames, ok, total = map(int, check.groups())
    assert frames == 4  # three solved frames and the failed one
    assert ok == total and total >= 3 + 3  # a residual figure per solved frame + batch figures
    for name in ("frame_000", "frame_001", "frame_002", "frame_lost"):
        assert f'id="frame-{name}"' in out.stdout
    assert "does not exist" in out.stdout  # the failed frame shows its reason


def test_report_is_one_self_contained_file(report):
    _, page = report
    text = page.read_text()
    assert "data:image/png;base64," in text
    assert not re.search(r'src="(?!data:)', text) and "<link" not in text
    # frame-to-frame legs from GeographicLib: the scene's frames are 150 m (and 20 m) apart
    legs = re.findall(r"<td>(\d+\.\d\d)</td><td>(-?\d+\.\d\d)</td><td></td></tr>", text)
    assert len(legs) == 2 and all(abs(float(d) - 151.3) < 3.0 for d, _ in legs)


def test_report_image_covariance_grows_with_the_pose_covariance(report):
    import numpy as np

    from aerial_ldp.camera import Camera, Pose, rotation_from_heading_pitch_roll

    cam = Camera(400, 400, 400.0)
    pose = Pose.from_center(rotation_from_heading_pitch_roll([0, 0, 0]), [0, 0, 1000.0])
    X = np.array([[0.0, 0.0, 0.0], [400.0, 0.0, 0.0]])
    small = image_covariances(pose, cam, X, np.eye(6) * 1e-6)
    big = image_covariances(pose, cam, X, np.eye(6) * 1e-2)
    assert np.all(np.linalg.eigvalsh(big) > np.linalg.eigvalsh(small))
    # a 1 m^2 variance in X alone moves a nadir point by f / H px per metre in u
    cov = np.zeros((6, 6))
    cov[0, 0] = 1.0
    c = image_covariances(pose, cam, X[:1], cov)[0]
    assert c[0, 0] == pytest.approx((400.0 / 1000.0) ** 2, rel=1e-3) and abs(c[1, 1]) < 1e-9
