"""Synthetic LDPs (data_synth.ldp): geometry, noise, gross errors, counts."""

import numpy as np
import pytest

from aerial_ldp.camera import Camera, heading_pitch_roll
from data_synth.ldp import make_ldp


@pytest.mark.parametrize("view", ["nadir", "oblique"])
def test_make_ldp_landmarks_project_to_true_pixels_inside_image(view):
    p = make_ldp(200, 0.5, view=view, rng=0)
    uv = p.camera.project(p.points_world, p.pose_true)
    np.testing.assert_allclose(uv, p.pixels_true, atol=1e-6)
    assert np.all(p.camera.contains(p.pixels_true))
    # landmarks on the terrain, within the relief
    assert np.all(np.abs(p.points_world[:, 2]) <= 30.0 + 1e-9)
    np.testing.assert_allclose(p.points_world[:, 2], p.terrain.height(p.points_world[:, :2]))


def test_make_ldp_inlier_noise_and_gross_error_distance():
    p = make_ldp(2000, 0.5, noise_px=1.0, min_gross_px=10.0, rng=1)
    err = p.pixels - p.pixels_true
    good = err[p.is_inlier]
    assert good.std() == pytest.approx(1.0, rel=0.05)
    assert abs(good.mean()) < 0.05
    gross = np.linalg.norm(err[~p.is_inlier], axis=1)
    assert gross.min() >= 10.0
    assert np.all(p.camera.contains(p.pixels[~p.is_inlier]))
    assert p.sigma_px == 1.0


def test_make_ldp_outlier_count_exact_and_n_inliers_override():
    assert make_ldp(25, 0.2, rng=2).n_inliers == 20
    assert make_ldp(100, 0.8, rng=2).n_inliers == 20
    p = make_ldp(25, n_inliers=5, rng=3)
    assert p.n_inliers == 5 and p.n_points == 25


def test_make_ldp_binomial_count_varies():
    counts = {make_ldp(30, 0.4, binomial=True, rng=s).n_inliers for s in range(20)}
    assert len(counts) > 3


def test_make_ldp_views_and_altitude():
    nadir = make_ldp(10, view="nadir", heading_deg=0.0, rng=4)
    np.testing.assert_allclose(nadir.pose_true.center, [0.0, 0.0, 1219.2])
    np.testing.assert_allclose(heading_pitch_roll(nadir.pose_true), [0, 0, 0], atol=1e-12)
    obl = make_ldp(10, view="oblique", oblique_deg=30.0, heading_deg=90.0, rng=4)
    np.testing.assert_allclose(heading_pitch_roll(obl.pose_true, degrees=True), [90, 30, 0],
                               atol=1e-9)
    # the optical axis is 30 deg off the vertical
    axis_world = obl.pose_true.R.T @ [0.0, 0.0, 1.0]
    assert np.degrees(np.arccos(-axis_world[2])) == pytest.approx(30.0)


def test_make_ldp_reproducible_from_seed_and_custom_camera():
    cam = Camera(640, 480, 800.0)
    a = make_ldp(50, 0.3, camera=cam, rng=7)
    b = make_ldp(50, 0.3, camera=cam, rng=7)
    np.testing.assert_array_equal(a.pixels, b.pixels)
    np.testing.assert_array_equal(a.is_inlier, b.is_inlier)
    assert a.camera is cam


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"n_points": 0}, "n_points"),
        ({"n_points": 10, "outlier_ratio": 1.5}, "outlier_ratio"),
        ({"n_points": 10, "view": "side"}, "view"),
        ({"n_points": 10, "n_inliers": 11}, "n_inliers"),
        ({"n_points": 10, "noise_px": -1.0}, "noise_px"),
    ],
)
def test_make_ldp_bad_arguments_raise_naming_them(kwargs, name):
    with pytest.raises(ValueError, match=f"`{name}`"):
        make_ldp(**kwargs)
