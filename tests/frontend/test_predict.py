"""Prediction from the navigation prior: pixels and search windows."""

from __future__ import annotations

from dataclasses import replace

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


def test_a_landmark_a_wide_prior_puts_past_the_lens_fold_is_still_predicted_and_windowed():
    # a DJI lens (k3 folds it at 1.35 normalised radii) and an attitude 10 deg off: the
    # landmarks the frame shows are predicted past the fold, where the lens model is NaN;
    # their windows must still say where to look (before: NaN, never searched)
    cam = Camera.from_colmap("FULL_OPENCV", 1368, 912, [914.0, 912.0, 684.0, 456.0, -0.267,
                                                        0.112, 0.0009, 0.0001, -0.033, 0, 0, 0])
    truth = Pose.from_center(rotation_from_heading_pitch_roll(np.radians([0.0, 40.0, 0.0])),
                             [0.0, 0.0, 100.0])
    rng = np.random.default_rng(7)
    uv = np.column_stack([rng.uniform(0, 1368, 40), rng.uniform(0, 912, 40)])
    rays = cam.bearings(uv) @ truth.R
    X = truth.center + (-truth.center[2] / rays[:, 2])[:, None] * rays  # on the ground
    off = NavPrior(truth.center, heading_pitch_roll(truth) + np.radians([0.0, 10.0, 10.0]),
                   20.0, np.radians(6.0))
    assert np.isnan(cam.project(X, off.pose)).any()  # past the fold: the lens says nothing
    pred = predict(X, cam, off)
    assert np.all(np.isfinite(pred.pixels)) and np.all(np.isfinite(pred.half_window))
    # within their windows of the truth, as the prior's sigmas promise
    assert np.all(np.abs(pred.pixels - uv) <= pred.half_window)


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


def test_an_uncertain_lens_widens_the_windows_where_it_moves_the_pixels():
    # k1 known to 0.1 (a lens known only by its EXIF focal length): nothing at the
    # principal point, 8.5 px in this corner, added to the pose's part
    from aerial_ldp.camera import IntrinsicsPrior

    cam = Camera(400, 300, 400.0)
    lens = IntrinsicsPrior(k1=0.1)
    prior = NavPrior([0, 0, 240.0], [0, 0, 0], 2.0, np.radians(0.2))
    X = np.array([[0.0, 0.0, 0.0], [119.0, 89.0, 0.0], [60.0, 0.0, 0.0]])  # centre, corner
    plain = predict(X, cam, prior, margin_px=0)
    wide = predict(X, cam, replace(prior, camera_sigma=lens), margin_px=0)
    np.testing.assert_allclose(wide.pixels, plain.pixels)
    s = lens.pixel_sigma(cam, plain.pixels)
    assert s[0] < 1e-9 and s[1] > 5.0
    expected = np.sqrt(plain.covariance[:, [0, 1], [0, 1]] + s[:, None] ** 2)
    np.testing.assert_allclose(np.sqrt(wide.covariance[:, [0, 1], [0, 1]]), expected, rtol=1e-9)
    np.testing.assert_allclose(wide.half_window, 3 * expected, rtol=1e-9)
    assert wide.half_window[1, 0] > 2 * plain.half_window[1, 0]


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


def test_a_prior_from_a_pose_predicts_with_its_full_covariance():
    # a pose fitted to image points: centre and attitude errors are strongly
    # correlated and cancel in the image; the windows must follow the covariance,
    # not its diagonal (checked against poses drawn from it)
    from aerial_ldp.camera import Camera, Pose, heading_pitch_roll, rotation_from_heading_pitch_roll
    from aerial_ldp.frontend import NavPrior, predict

    cam = Camera(800, 600, 700.0)
    pose = Pose.from_center(rotation_from_heading_pitch_roll(np.radians([30.0, 2.0, -1.0])),
                            [0.0, 0.0, 300.0])
    rng = np.random.default_rng(0)
    X = np.column_stack([rng.uniform(-120, 120, (40, 2)), rng.uniform(0, 10, 40)])
    p0 = np.r_[pose.center, heading_pitch_roll(pose)]

    def pixels(p):
        return cam.project(X, Pose.from_center(rotation_from_heading_pitch_roll(p[3:]), p[:3]))

    # the direction that moves the image least (a centre error and the tilt that
    # compensates it), scaled to 1 m of centre
    step = np.r_[np.full(3, 1e-3), np.full(3, 1e-6)]
    J = np.column_stack([((pixels(p0 + np.eye(6)[k] * step[k]) - pixels(p0 - np.eye(6)[k] * step[k]))
                          / (2 * step[k])).ravel() for k in range(6)])
    a = np.linalg.svd(J / np.r_[1.0, 1, 1, 300, 300, 300])[2][-1] / np.r_[1.0, 1, 1, 300, 300, 300]
    a /= np.linalg.norm(a[:3])
    b = np.diag([0.05, 0.05, 0.05, 1e-4, 1e-4, 1e-4]) ** 2
    cov = 4.0 * np.outer(a, a) + b
    prior = NavPrior.from_pose(pose, cov)
    assert np.allclose(prior.sigmas, np.sqrt(np.diag(cov)))
    full = predict(X, cam, prior, n_sigma=3.0)
    diag = predict(X, cam, NavPrior(prior.center_enu, prior.hpr, prior.sigma_center_m,
                                    prior.sigma_hpr_rad), n_sigma=3.0)
    # Monte Carlo: the pixels of poses drawn from the covariance
    draws = rng.multivariate_normal(p0, cov, 4000)
    uv = np.stack([pixels(d) for d in draws])
    emp = np.std(uv, axis=0)
    pred = np.sqrt(np.stack([full.covariance[:, 0, 0], full.covariance[:, 1, 1]], axis=1))
    np.testing.assert_allclose(pred, emp, rtol=0.1, atol=0.02)
    assert np.median(diag.half_window / full.half_window) > 2.0


def test_a_nav_prior_covariance_is_checked():
    from aerial_ldp.errors import InputError
    from aerial_ldp.frontend import NavPrior

    with pytest.raises(InputError, match="covariance"):
        NavPrior(np.zeros(3), np.zeros(3), 1.0, 0.01, covariance=np.eye(5))
    with pytest.raises(InputError, match="diagonal"):
        NavPrior(np.zeros(3), np.zeros(3), 1.0, 0.01, covariance=np.eye(6))
    ok = NavPrior(np.zeros(3), np.zeros(3), 1.0, 0.01, covariance=np.diag([1.0] * 3 + [1e-4] * 3))
    assert ok.covariance.shape == (6, 6)
