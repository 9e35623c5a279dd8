"""The multi-temporal similarity (CFOG channels) and the effective-resolution estimate."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from aerial_ldp.errors import InputError
from aerial_ldp.frontend import MatchOptions, match_frame
from aerial_ldp.frontend.resolution import blur_sigma_px, matching_blur
from aerial_ldp.frontend.similarity import cfog, correlate
from tests.frontend._scene import texture


def test_correlate_equals_opencv_normalised_ccoeff_on_three_channels():
    rng = np.random.default_rng(0)
    window = rng.random((60, 70, 3)).astype(np.float32)
    template = window[10:30, 15:35] + 0.1 * rng.random((20, 20, 3)).astype(np.float32)
    ours = correlate(window, template)
    ref = cv2.matchTemplate(window, template, cv2.TM_CCOEFF_NORMED)
    np.testing.assert_allclose(ours, ref, atol=1e-4)
    assert np.unravel_index(np.argmax(ours), ours.shape) == (10, 15)


def test_cfog_survives_a_contrast_reversal_that_defeats_ncc():
    img = texture(240, 3).astype(np.float32)
    # another sensor: inverted, non-linear response, offset
    other = 255.0 - 255.0 * (img / 255.0) ** 0.5
    tpl = img[100:133, 90:123]
    ncc = cv2.matchTemplate(other, tpl, cv2.TM_CCOEFF_NORMED)
    score_cfog = correlate(cfog(other), cfog(tpl))
    # descriptors of a crop differ at its border only: the peak is where it should be
    j, i = np.unravel_index(np.argmax(score_cfog), score_cfog.shape)
    assert (j, i) == (100, 90)
    assert score_cfog[100, 90] > 0.7
    assert ncc[100, 90] < 0  # NCC sees the reversal as anti-correlation


@pytest.mark.parametrize("sigma", [1.0, 2.0, 3.0])
def test_blur_sigma_px_recovers_a_known_gaussian_blur(sigma):
    rng = np.random.default_rng(1)
    sharp = np.full((400, 400), 120, np.float32)
    for _ in range(400):
        x, y = rng.integers(0, 400, 2)
        w, h = rng.integers(3, 25, 2)
        cv2.rectangle(sharp, (int(x), int(y)), (int(x + w), int(y + h)), float(rng.integers(20, 235)), -1)
    blurred = cv2.GaussianBlur(sharp, (0, 0), sigma) + rng.normal(0, 2, sharp.shape).astype(np.float32)
    est = blur_sigma_px(blurred)
    assert abs(est - sigma) < 0.25 * sigma + 0.15


def test_matching_blur_blurs_the_sharper_side_and_downsamples_a_far_sharper_frame():
    # a soft reference (1.9 chip px) seen 1:1 by a sharp frame: blur the frame
    p = matching_blur(1.9, 0.6, 1.0)
    assert p.chip_sigma_px == 0 and p.downsample == 1
    assert p.frame_sigma_px == pytest.approx(np.sqrt(1.9**2 - 0.36), rel=1e-6)
    # a frame softer than the chips: blur the chips (in chip pixels)
    p = matching_blur(0.6, 2.0, 0.5)
    assert p.frame_sigma_px == 0 and p.chip_sigma_px > 0
    # a 3 cm UAV frame against a soft 20 cm ortho: downsample the frame first
    p = matching_blur(2.0, 0.6, 20 / 3)
    assert p.downsample >= 4


def test_matching_blur_leaves_a_difference_within_its_tolerance_alone():
    # a reference 1.1 px softer than the frame in quadrature is left as it is under 1.5 px
    assert matching_blur(1.2, 0.5, 1.0, tolerance_px=1.5).frame_sigma_px == 0
    # one 3.9 px softer is blurred to within 1.5 px of it: 3.6 px, not 3.9
    p = matching_blur(2.0, 0.5, 2.0, tolerance_px=1.5)
    need = np.sqrt(4.0**2 - 0.5**2)
    assert p.frame_sigma_px == pytest.approx(np.sqrt(need**2 - 1.5**2), rel=1e-6)
    assert p.frame_sigma_px < matching_blur(2.0, 0.5, 2.0).frame_sigma_px
    # the chips' side too (in chip pixels), and the tolerance on the downsampled grid
    assert matching_blur(0.6, 1.5, 1.0, tolerance_px=1.5).chip_sigma_px == 0
    assert matching_blur(0.6, 2.5, 1.0, tolerance_px=1.5).chip_sigma_px == pytest.approx(
        np.sqrt(2.5**2 - 0.6**2 - 1.5**2), rel=1e-6)
    far = matching_blur(2.0, 0.6, 20 / 3, tolerance_px=1.5)
    assert far.downsample == matching_blur(2.0, 0.6, 20 / 3).downsample >= 4


def test_the_frames_blur_is_estimated_once_per_frame_content(monkeypatch):
    import aerial_ldp.frontend.match as match

    calls = []

    def counting(image, **kw):
        calls.append(np.shape(image))
        return 0.7

    monkeypatch.setattr(match, "blur_sigma_px", counting)
    monkeypatch.setattr(match, "_FRAME_BLUR", {})
    rng = np.random.default_rng(0)
    frame = rng.integers(0, 255, (700, 900), dtype=np.uint8)
    assert match._frame_blur(frame) == match._frame_blur(frame.copy()) == 0.7
    assert calls == [(9, 192, 192)]  # 3 x 3 patches, once: the copy is the same frame
    other = frame.copy()
    other[::7, ::7] = 255 - other[::7, ::7]
    match._frame_blur(other)
    small = frame[:300, :400]
    match._frame_blur(small)  # smaller than 3 x 3 patches: the whole of it
    assert calls[1:] == [(9, 192, 192), (300, 400)]
    for k in range(40):  # the cache stays bounded
        match._frame_blur(rng.integers(0, 255, (50, 60), dtype=np.uint8))
    assert len(match._FRAME_BLUR) <= match._FRAME_BLUR_SIZE


def test_match_options_take_auto_true_or_false_for_match_resolution():
    from aerial_ldp.errors import InputError
    from aerial_ldp.frontend.match_options import MatchOptions

    assert MatchOptions().match_resolution == "auto"
    for bad in (1, "yes", None):
        with pytest.raises(InputError, match="match_resolution"):
            MatchOptions(match_resolution=bad)
    with pytest.raises(InputError, match="resolution_tolerance_px"):
        MatchOptions(resolution_tolerance_px=-1.0)


def test_match_frame_cfog_and_resolution_keep_subpixel_accuracy(database, scene, shot):
    pose, prior, image = shot
    for opt in (MatchOptions(similarity="cfog"), MatchOptions(similarity="cfog", match_resolution=True)):
        m = match_frame(image, scene.camera, prior, database, scene.frame, options=opt)
        err = np.linalg.norm(m.pixels - scene.camera.project(m.points_world, pose), axis=1)
        assert len(m) >= 15
        assert np.sqrt(np.mean(err**2)) < 0.3
        assert len(m.rejected_scores) == len(m.rejected_ids)


def test_match_frame_on_a_far_sharper_frame_downsamples_and_scales_back(tmp_path, shot):
    from aerial_ldp.camera import Camera
    from aerial_ldp.frontend import LandmarkOptions, select_landmarks
    from aerial_ldp.io.raster import read_raster
    from tests.frontend._scene import make_scene, render

    pose, prior, _ = shot
    # 0.15 m frame pixels against the 0.5 m ortho declared 2.5 px soft (a UAV
    # against a national ortho): ~12 frame px of blur, so the frame is matched at 1/4
    sharp = make_scene(tmp_path, seed=3, camera=Camera(800, 800, 1600.0))
    db = select_landmarks(read_raster(sharp.ortho_path), read_raster(sharp.dem_path),
                          options=LandmarkOptions(count=200, min_distance_px=20))
    image = render(sharp, pose)
    m = match_frame(image, sharp.camera, prior, db, sharp.frame,
                    options=MatchOptions(similarity="ncc", match_resolution=True,
                                         reference_blur_px=2.5))
    assert m.stats["downsample"] >= 2
    err = np.linalg.norm(m.pixels - sharp.camera.project(m.points_world, pose), axis=1)
    assert len(m) >= 5
    assert np.sqrt(np.mean(err**2)) < 1.0  # full-resolution pixels, matched at 1/2 or 1/4


def test_match_options_refuse_an_unknown_similarity():
    with pytest.raises(InputError, match="similarity"):
        MatchOptions(similarity="mutual_information")
    assert MatchOptions(similarity="cfog").min_score == 0.25
    assert MatchOptions(similarity="ncc").min_score == 0.5
    # "auto" leaves them to each of its passes
    assert MatchOptions().min_score is None and MatchOptions().error_scale is None


def test_auto_matches_a_same_date_frame_with_ncc_and_another_sensor_with_cfog(database, scene, shot):
    pose, prior, image = shot
    same = match_frame(image, scene.camera, prior, database, scene.frame)
    assert same.stats["similarity"] == "ncc" and same.stats["ncc_rate"] >= 0.8
    # another sensor: inverted, non-linear response
    other = (255.0 - 255.0 * (image / 255.0) ** 0.6).astype(np.float32)
    m = match_frame(other, scene.camera, prior, database, scene.frame)
    assert m.stats["similarity"] == "cfog" and m.stats["ncc_rate"] < 0.8
    err = np.linalg.norm(m.pixels - scene.camera.project(m.points_world, pose), axis=1)
    assert len(m) >= 0.8 * len(same) and np.median(err) < 0.5
