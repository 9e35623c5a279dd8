"""Sensor and scene effects: each changes what it should, and only that."""

import numpy as np
import pytest

from aerial_ldp.camera import Camera, Pose, rotation_from_heading_pitch_roll
from aerial_ldp.errors import InputError
from data_synth.effects import Effects, apply_effects, relight_ratio
from data_synth.render import render_frame

CAM = Camera(300, 300, 300.0)
POSE = Pose.from_center(rotation_from_heading_pitch_roll([0.3, 0.0, 0.0]), [0.0, 0.0, 250.0])


@pytest.fixture(scope="module")
def clean(small_world):
    img, hits = render_frame(small_world, CAM, POSE, return_hits=True)
    return img, hits


def _lap_var(img):
    g = img.astype(float).mean(axis=2) if img.ndim == 3 else img.astype(float)
    lap = g[1:-1, 2:] + g[1:-1, :-2] + g[2:, 1:-1] + g[:-2, 1:-1] - 4 * g[1:-1, 1:-1]
    return lap.var()


def test_effects_default_is_the_identity(clean):
    img, _ = clean
    assert not Effects().any
    np.testing.assert_array_equal(apply_effects(img, Effects(), camera=CAM), img)


def test_effects_exposure_gain_and_gamma_brighten(clean):
    img, _ = clean
    brighter = apply_effects(img, Effects(exposure_gain=1.3), camera=CAM)
    assert brighter.mean() == pytest.approx(min(1.3 * img.mean(), 255), rel=0.05)
    lifted = apply_effects(img, Effects(gamma=0.7), camera=CAM)
    mid = (img > 30) & (img < 220)
    assert np.all(lifted[mid] >= img[mid])


def test_effects_vignetting_darkens_corners_by_its_strength(small_world):
    flat = np.full((300, 300), 200, np.uint8)
    out = apply_effects(flat, Effects(vignetting=0.3), camera=CAM).astype(float)
    assert out[150, 150] == pytest.approx(200, abs=1)
    assert out[0, 0] == pytest.approx(200 * 0.7, abs=1.5)
    assert out[150, 0] < out[150, 75] < out[150, 150]


def test_effects_blur_removes_fine_detail(clean):
    img, _ = clean
    blurred = apply_effects(img, Effects(blur_sigma_px=1.5), camera=CAM)
    assert _lap_var(blurred) < 0.3 * _lap_var(img)
    moved = apply_effects(img, Effects(motion_px=5.0, motion_deg=0.0), camera=CAM).astype(float)
    g = img.astype(float).mean(axis=2)
    m = moved.mean(axis=2)
    # horizontal motion smooths along x far more than along y
    assert np.abs(np.diff(m, axis=1)).mean() < 0.6 * np.abs(np.diff(g, axis=1)).mean()
    assert np.abs(np.diff(m, axis=0)).mean() > 0.8 * np.abs(np.diff(m, axis=1)).mean()


def test_effects_noise_has_the_requested_sigma():
    flat = np.full((300, 300), 100, np.uint8)
    out = apply_effects(flat, Effects(noise_sigma=3.0), camera=CAM, rng=0).astype(float)
    assert out.std() == pytest.approx(3.0, rel=0.05)
    assert out.mean() == pytest.approx(100.0, abs=0.1)
    shot = apply_effects(flat, Effects(shot_gain=0.25), camera=CAM, rng=0).astype(float)
    assert shot.std() == pytest.approx(np.sqrt(0.25 * 100), rel=0.05)
    a = apply_effects(flat, Effects(noise_sigma=3.0), camera=CAM, rng=5)
    np.testing.assert_array_equal(a, apply_effects(flat, Effects(noise_sigma=3.0), camera=CAM, rng=5))


def test_effects_sun_change_relights_slopes_not_flat_ground(small_world, clean):
    img, hits = clean
    fx = Effects(sun_azimuth_deg=340.0, sun_elevation_deg=35.0)
    ratio = relight_ratio(small_world, hits, img.shape[:2], fx)
    out = apply_effects(img, fx, world=small_world, hits=hits, camera=CAM).astype(float)
    assert ratio.std() > 0.02  # slopes and roofs change differently
    got = out.mean(axis=2) / np.maximum(img.astype(float).mean(axis=2), 1)
    ok = img.mean(axis=2) > 20
    assert np.corrcoef(got[ok], ratio[ok])[0, 1] > 0.9
    # the ortho's own sun gives no change on flat ground: ratio ~ 1 there
    same = Effects(sun_azimuth_deg=160.0, sun_elevation_deg=50.0)
    assert np.median(relight_ratio(small_world, hits, img.shape[:2], same)) == pytest.approx(1, abs=0.02)


def test_effects_reject_bad_strengths():
    with pytest.raises(InputError, match="`vignetting`"):
        Effects(vignetting=1.5)
    with pytest.raises(InputError, match="`noise_sigma`"):
        Effects(noise_sigma=-1)
    with pytest.raises(InputError, match="`stage`"):
        apply_effects(np.zeros((4, 4), np.uint8), Effects(), stage="late")
