"""Prediction from the navigation prior: pixels and search windows."""

from __future__ import annotations

import numpy as np
import pytest

from aerial_ldp.camera import Camera, Pose, heading_pitch_roll, rotation_from_heading_pitch_roll
from aerial_ldp.errors import InputError
from aerial_ldp.frontend import NavPrior, predict
from aerial_ldp.geo.frame import LocalFrame


def _points(rng, n=50):
    rng = np.random.default_rng(rng)
    return np.column_stack([rng.uniform(-100, 100, (n, 2)), rng.uniform(-5, 5, n)])


def test_predict_centre_is_the_projection_through_the_prior_pose():
    cam = Camera(400, 400, 400.0)
    prior = NavPrior([3.0, -2.0, 240.0], np.radians([30.0, 1.0, -2.0]), 10.0, np.radians(2.0))
    X = _points(0)
    np.testing.assert_allclose(predict(X, cam, prior).pixels, cam.project(X, prior.pose), atol=1e-9)


def test_predict_covariance_matches_monte_carlo_of_the_prior():
    cam = Camera(400, 400, 400.0)
    prior = NavPrior([0.0, 0.0, 240.0], np.radians([10.0, 0.0, 0.0]), [5.0, 3.0, 4.0],
                     np.radians([1.0, 0.5, 0.8]))
    X = _points(1, 10)
    pred = predict(X, cam, prior)
    rng = np.random.default_rng(2)
    draws = prior.params + rng.normal(size=(4000, 6)) * prior.sigmas
    uv = np.stack([cam.project(X, Pose.from_center(rotation_from_heading_pitch_roll(d[3:]), d[:3]))
                   for d in draws])
    emp = np.einsum("kni,knj->nij", uv - uv.mean(0), uv - uv.mean(0)) / len(draws)
    np.testing.assert_allclose(np.sqrt(pred.covariance[:, [0, 1], [0, 1]]),
                               np.sqrt(emp[:, [0, 1], [0, 1]]), rtol=0.06)


def test_predict_window_scales_with_prior_sigma():
    cam = Camera(400, 400, 400.0)
    X = _points(3)
    small = NavPrior([0, 0, 240.0], [0, 0, 0], 2.0, np.radians(0.2))
    large = NavPrior([0, 0, 240.0], [0, 0, 0], 20.0, np.radians(2.0))
    w_small = predict(X, cam, small, margin_px=0).half_window
    w_large = predict(X, cam, large, margin_px=0).half_window
    np.testing.assert_allclose(w_large, 10 * w_small, rtol=1e-3)
    assert np.all(predict(X, cam, small, n_sigma=6, margin_px=0).half_window
                  == pytest.approx(2 * w_small))


def test_navprior_from_nav_entry_in_degrees_and_crs():
    frame = LocalFrame("EPSG:32610", [570000.0, 4145000.0, 30.0])
    entry = {"easting": 570010.0, "northing": 4145020.0, "height": 1249.2,
             "heading_deg": 90.0, "pitch_deg": 1.0, "roll_deg": -2.0,
             "sigma_xy_m": 15.0, "sigma_z_m": 10.0, "sigma_hpr_deg": [2.0, 1.0, 1.0]}
    prior = NavPrior.from_nav(entry, frame)
    np.testing.assert_allclose(prior.center_enu, frame.enu_from_crs([[570010.0, 4145020.0, 1249.2]])[0])
    np.testing.assert_allclose(np.degrees(prior.hpr), [90.0, 1.0, -2.0])
    np.testing.assert_allclose(prior.sigma_center_m, [15.0, 15.0, 10.0])
    np.testing.assert_allclose(heading_pitch_roll(prior.pose), prior.hpr, atol=1e-12)


def test_navprior_rejects_nan_and_negative_sigma():
    with pytest.raises(InputError, match="`center_enu`"):
        NavPrior([np.nan, 0, 0], [0, 0, 0], 1.0, 0.1)
    with pytest.raises(InputError, match="`sigma_hpr_rad`"):
        NavPrior([0, 0, 0], [0, 0, 0], 1.0, -0.1)


def test_navprior_from_nav_entry_needs_sigmas():
    with pytest.raises(InputError, match="sigma"):
        NavPrior.from_nav({"center_enu": [0, 0, 100], "hpr_deg": [0, 0, 0]})


def test_landmarks_in_view_keeps_every_landmark_a_pose_within_three_sigma_can_see():
    from aerial_ldp.frontend.database import LandmarkDatabase
    from aerial_ldp.frontend.predict import landmarks_in_view

    frame = LocalFrame("EPSG:32610", [570000.0, 4145000.0, 30.0])
    g = np.linspace(-3000, 3000, 61)
    X, Y = np.meshgrid(g, g)
    enu = np.column_stack([X.ravel(), Y.ravel(), 20 * np.sin(X.ravel() / 500)])
    xyz = frame.crs_from_enu(enu)
    affine = np.tile(np.array([[0.5, 0, 0], [0, -0.5, 0], [0, 0, 0]], float), (len(xyz), 1, 1))
    affine[:, :, 2] = xyz
    db = LandmarkDatabase([f"L{i:04d}" for i in range(len(xyz))], xyz, "EPSG:32610",
                          np.zeros((len(xyz), 5, 5), np.uint8), affine, 0.5, 1.0, 1.0)
    cam = Camera(400, 400, 400.0)
    prior = NavPrior([100.0, -50.0, 600.0], np.radians([30.0, 2.0, -1.0]), 10.0, np.radians(2.0))
    near = landmarks_in_view(db, cam, prior, frame)
    assert 0 < len(near) < 0.1 * len(db)
    kept = set(near.ids)
    rng = np.random.default_rng(0)
    for _ in range(200):  # poses anywhere within 3 sigma of the prior
        c = prior.center_enu + rng.uniform(-3, 3, 3) * prior.sigma_center_m
        hpr = prior.hpr + rng.uniform(-3, 3, 3) * prior.sigma_hpr_rad
        pose = Pose.from_center(rotation_from_heading_pitch_roll(hpr), c)
        uv = cam.project(enu, pose)
        seen = cam.contains(np.nan_to_num(uv, nan=-1e9))
        assert set(db.ids[seen]) <= kept
