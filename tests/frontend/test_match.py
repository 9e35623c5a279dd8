"""The NCC matcher: subpixel accuracy, ambiguity, honesty, bad input."""

from __future__ import annotations

import inspect

import numpy as np
import pytest

from aerial_ldp.errors import InputError
from aerial_ldp.frontend import LandmarkOptions, MatchOptions, match_frame, select_landmarks
from aerial_ldp.io.raster import read_raster
from aerial_ldp.frontend.peaks import second_peak_ratio, subpixel_peaks
from tests.frontend._scene import make_scene, render


def test_match_frame_is_subpixel_accurate_on_a_clean_frame(database, scene, shot):
    pose, prior, image = shot
    m = match_frame(image, scene.camera, prior, database, scene.frame)
    assert len(m) >= 15
    err = np.linalg.norm(m.pixels - scene.camera.project(m.points_world, pose), axis=1)
    assert np.sqrt(np.mean(err**2)) < 0.3
    assert err.max() < 1.0
    assert np.all(m.score > 0.9)
    assert m.tuples().shape == (len(m), 6)
    np.testing.assert_allclose(m.tuples()[:, 5], m.sigma_px)
    # every landmark is either matched or rejected with a reason
    assert len(m) + len(m.rejected_ids) == len(database)
    assert "outside frame" in m.rejection_counts()


def test_match_frame_tight_prior_searches_at_full_resolution(database, scene, shot):
    pose, prior, image = shot
    from aerial_ldp.camera import heading_pitch_roll
    from aerial_ldp.frontend import NavPrior
    tight = NavPrior(pose.center + [0.5, 0.3, 0.0], heading_pitch_roll(pose), 1.0, 1e-3)
    m = match_frame(image, scene.camera, tight, database, scene.frame)
    err = np.linalg.norm(m.pixels - scene.camera.project(m.points_world, pose), axis=1)
    assert len(m) >= 15 and np.sqrt(np.mean(err**2)) < 0.3


def test_match_frame_reads_no_truth():
    # the matcher's inputs are the frame, the prior and the database; nothing else
    params = list(inspect.signature(match_frame).parameters)
    assert params == ["frame_image", "camera", "prior", "database", "frame", "options"]


def test_match_frame_flags_ambiguity_on_repeated_pattern(tmp_path, shot):
    _, prior, _ = shot
    periodic = make_scene(tmp_path, size=800, periodic=True)
    db = select_landmarks(read_raster(periodic.ortho_path), read_raster(periodic.dem_path),
                          options=LandmarkOptions(count=60, max_ambiguity=1.0))
    image = render(periodic, shot[0])
    m = match_frame(image, periodic.camera, prior, db, periodic.frame)
    counts = m.rejection_counts()
    visible = len(db) - counts.get("outside frame", 0)
    assert counts.get("ambiguous", 0) >= 0.8 * visible
    loose = match_frame(image, periodic.camera, prior, db, periodic.frame,
                        options=MatchOptions(max_ambiguity=1.0))
    assert np.median(loose.ambiguity) > 0.9


def test_match_frame_rejects_frame_of_wrong_size(database, scene, shot):
    _, prior, image = shot
    with pytest.raises(InputError, match="`frame_image`"):
        match_frame(image[:-1], scene.camera, prior, database, scene.frame)


def test_second_peak_ratio_unique_and_rival():
    y, x = np.mgrid[0:41, 0:41]
    one = np.exp(-((x - 20) ** 2 + (y - 20) ** 2) / 8.0)
    two = one + 0.8 * np.exp(-((x - 5) ** 2 + (y - 30) ** 2) / 8.0)
    assert second_peak_ratio(one) == 0.0
    assert second_peak_ratio(two) == pytest.approx(0.8, abs=0.01)


def test_subpixel_peaks_recover_the_maximum_of_a_quadratic():
    gy, gx = np.mgrid[-1:2, -1:2].astype(float)
    offsets = np.array([[0.3, -0.2], [-0.45, 0.1], [0.0, 0.0]])
    patches = np.stack([1 - 0.2 * (gx - dx) ** 2 - 0.1 * (gy - dy) ** 2 - 0.05 * (gx - dx) * (gy - dy)
                        for dx, dy in offsets])
    got, curvature = subpixel_peaks(patches)
    np.testing.assert_allclose(got, offsets, atol=1e-9)
    assert np.all(curvature > 0)


def test_match_frame_expected_error_grows_with_noise(database, scene, shot):
    pose, prior, image = shot
    rng = np.random.default_rng(5)
    noisy = np.clip(image + rng.normal(0, 25, image.shape), 0, 255).astype(np.uint8)
    clean = match_frame(image, scene.camera, prior, database, scene.frame)
    worse = match_frame(noisy, scene.camera, prior, database, scene.frame)
    common = np.intersect1d(clean.ids, worse.ids)
    assert len(common) >= 10
    sig_clean = clean.sigma_px[np.isin(clean.ids, common)]
    sig_noisy = worse.sigma_px[np.isin(worse.ids, common)]
    assert np.median(sig_noisy) > 1.3 * np.median(sig_clean)
    assert np.all(worse.score[np.isin(worse.ids, common)] < clean.score[np.isin(clean.ids, common)])


def test_match_frame_guided_search_agrees_with_full_windows(scene, shot):
    pose, prior, image = shot
    database = select_landmarks(read_raster(scene.ortho_path), read_raster(scene.dem_path),
                                options=LandmarkOptions(count=250, min_distance_px=24))
    guided = match_frame(image, scene.camera, prior, database, scene.frame,
                         options=MatchOptions(similarity="ncc", guide_anchors=10))
    full = match_frame(image, scene.camera, prior, database, scene.frame,
                       options=MatchOptions(similarity="ncc", guide_anchors=0))
    assert guided.stats["guided"] and guided.stats["anchor_inliers"] >= 6
    assert not full.stats["guided"]
    common, gi, fi = np.intersect1d(guided.ids, full.ids, return_indices=True)
    assert len(common) >= 0.9 * len(full)
    # same peaks; the templates are resampled at slightly different offsets
    np.testing.assert_allclose(guided.pixels[gi], full.pixels[fi], atol=0.2)
    err = np.linalg.norm(guided.pixels - scene.camera.project(guided.points_world, pose), axis=1)
    assert np.sqrt(np.mean(err**2)) < 0.3


def test_match_frame_guidance_falls_back_when_anchors_disagree(database, scene, shot):
    _, prior, image = shot
    rng = np.random.default_rng(0)
    noise = rng.integers(0, 256, image.shape, dtype=np.uint8)
    m = match_frame(noise, scene.camera, prior, database, scene.frame,
                    options=MatchOptions(guide_anchors=6))
    assert not m.stats["guided"] and m.stats["anchors"] == 6


def test_in_reach_takes_the_landmarks_a_window_can_find_in_the_frame():
    from aerial_ldp.camera import Camera
    from aerial_ldp.frontend.match import in_reach

    cam = Camera(400, 300, 400.0)
    # template 33: a centre 17.5 px inside the border; half-windows 30 px (10 px sigma)
    p = np.array([[200.0, 150.0], [10.0, 150.0], [-5.0, 150.0], [-30.0, 150.0],
                  [200.0, 300.0], [np.nan, np.nan]])
    w = np.full((len(p), 2), 30.0)
    inside = [True, False, False, False, False, False]
    assert in_reach(p, w, cam, MatchOptions()).tolist() == inside
    # their distances from the template's room: 0, 7.5, 22.5, 47.5, 17.5 px
    # one sigma: 10 px
    assert in_reach(p, w, cam, MatchOptions(off_frame_sigma=1.0)).tolist() == \
        [True, True, False, False, False, False]
    # three: the whole window (its 30 px, floored at min_search_px, capped at max_search_px)
    assert in_reach(p, w, cam, MatchOptions(off_frame_sigma=3.0)).tolist() == \
        [True, True, True, False, True, False]
    assert in_reach(p, w, cam, MatchOptions(off_frame_sigma=3.0, max_search_px=20.0)).tolist() \
        == [True, True, False, False, True, False]
    with pytest.raises(InputError, match="off_frame_sigma"):
        MatchOptions(off_frame_sigma=-1.0)


def test_template_sizes_follow_the_frame_gsd():
    from aerial_ldp.frontend.match import template_sizes

    # frame pixels per chip pixel: 0.5 m chips in 0.61 m and 1.22 m frames
    fine = np.diag([0.5 / 0.61, 0.5 / 0.61, 1.0])[None]
    coarse = np.diag([0.5 / 1.22, 0.5 / 1.22, 1.0])[None]
    assert template_sizes(fine, 129, MatchOptions()) == (33, 64)  # the options' own sizes
    tpl, ctpl = template_sizes(coarse, 129, MatchOptions())
    # the coarse template fits the chip as the frame sees it (52.9 px) in any rotation
    assert ctpl == int(129 * 0.5 / 1.22 / np.sqrt(2)) - 2 and tpl == 33


def test_match_frame_on_a_frame_coarser_than_the_ortho(tmp_path, database, shot):
    from aerial_ldp.camera import Camera

    pose, prior, _ = shot
    # the same ground through half the pixels: 1.2 m frame pixels over a 0.5 m ortho
    half = make_scene(tmp_path, seed=3, camera=Camera(200, 200, 200.0))
    image = render(half, pose)
    m = match_frame(image, half.camera, prior, database, half.frame)
    assert "chip too small for template" not in m.rejection_counts()
    err = np.linalg.norm(m.pixels - half.camera.project(m.points_world, pose), axis=1)
    assert len(m) >= 8 and np.median(err) < 0.3


def test_a_frames_ground_pixel_at_its_centre_and_the_warning_on_the_landmarks_sizes():
    from scipy.spatial.transform import Rotation

    from aerial_ldp.camera import Camera, Pose
    from aerial_ldp.frontend.reach import frame_gsd_m, landmark_sizes_warning

    cam = Camera(1000, 800, 1000.0)
    down = np.diag([1.0, -1.0, -1.0])  # cam_from_world looking straight down
    nadir = Pose.from_center(down, [0.0, 0.0, 130.0])
    # 100 m above a ground at 30 m, 1000 px focal length: 0.1 m
    assert abs(frame_gsd_m(cam, nadir, 30.0) - 0.1) < 1e-9
    # 30 deg off nadir: the slant 115.5 m, the pixel's footprint 1 / cos(30 deg) longer
    tilt = Rotation.from_euler("x", 30.0, degrees=True).as_matrix()
    oblique = Pose.from_center(down @ tilt.T, [0.0, 0.0, 130.0])
    c = np.cos(np.radians(30.0))
    assert abs(frame_gsd_m(cam, oblique, 30.0) - 100.0 / c / 1000.0 / np.sqrt(c)) < 1e-9
    assert np.isnan(frame_gsd_m(cam, nadir, 200.0))  # the ground above the camera
    # 80 deg from the vertical: its centre says little of its landmarks
    near_horizon = Rotation.from_euler("x", 80.0, degrees=True).as_matrix()
    assert np.isnan(frame_gsd_m(cam, Pose.from_center(down @ near_horizon.T, [0, 0, 130.0]),
                                30.0))
    # a 0.25 m ortho's landmarks sized for its own pixel, a 0.12 m frame: 2.1x finer
    own = {"sizes": {"ortho_gsd_m": 0.25, "frame_gsd_m": None}}
    said = landmark_sizes_warning(0.12, own)
    assert said.startswith("landmarks: this frame's ground pixel at its centre is 0.12 m, 2.1x "
                           "finer") and "(0.25 m, the ortho's pixel)" in said
    assert "--frame-gsd-m 0.12" in said
    assert landmark_sizes_warning(0.2, own) is None and landmark_sizes_warning(0.36, own) is None
    assert "coarser" in landmark_sizes_warning(0.5, own)
    # sized for 0.12 m frames: that frame is what they were made for
    built = {"sizes": {"ortho_gsd_m": 0.25, "frame_gsd_m": 0.12}}
    assert landmark_sizes_warning(0.13, built) is None
    assert "(0.12 m)" in landmark_sizes_warning(0.25, built)
    # sizes the user chose, not said for which frames: theirs to know, nothing said
    tuned = {"sizes": {"ortho_gsd_m": 0.25, "frame_gsd_m": None, "chip_px": 65,
                       "feature_px": 31, "min_distance_px": 20}}
    assert landmark_sizes_warning(0.12, tuned) is None
    defaults = {"sizes": {"ortho_gsd_m": 0.25, "frame_gsd_m": None, "chip_px": 129,
                          "feature_px": 41, "min_distance_px": 40}}
    assert landmark_sizes_warning(0.12, defaults) == said
    # a database that does not record its sizes, or no ground pixel: nothing said
    assert landmark_sizes_warning(0.12, {}) is None
    assert landmark_sizes_warning(float("nan"), own) is None


def test_the_fine_template_shrinks_where_a_far_chip_cannot_hold_it(scene, monkeypatch):
    # a 45 deg oblique frame: its far landmarks' 65 px chips appear smaller than the
    # template the frame's median chip holds; each shrinks its own (down to 17 px)
    import aerial_ldp.frontend._search as search
    from aerial_ldp.camera import heading_pitch_roll
    from aerial_ldp.frontend import NavPrior
    from tests.frontend._scene import true_pose

    db = select_landmarks(read_raster(scene.ortho_path), read_raster(scene.dem_path),
                          options=LandmarkOptions(count=80, chip_px=65))
    pose = true_pose(center=(0.0, -150.0, 240.0), hpr_deg=(0.0, 45.0, 0.0))
    prior = NavPrior(pose.center + [2.0, -1.0, 1.0],
                     heading_pitch_roll(pose) + np.radians([0.3, -0.2, 0.2]), 3.0, np.radians(0.5))
    image = render(scene, pose)
    m = match_frame(image, scene.camera, prior, db, scene.frame)
    assert "chip too small for template" not in m.rejection_counts()
    err = np.linalg.norm(m.pixels - scene.camera.project(m.points_world, pose), axis=1)
    assert len(m) >= 36 and err.max() < 0.5  # measured: 39
    # without the shrink (measured: 12 of them)
    monkeypatch.setattr(search, "MIN_FINE_PX", 10**6)
    fixed = match_frame(image, scene.camera, prior, db, scene.frame)
    assert fixed.rejection_counts().get("chip too small for template", 0) >= 8
    assert len(fixed) <= len(m) - 8


def test_match_candidates_searches_heading_cells_and_passes_several_peaks(scene, database):
    # a wide prior 14 deg off in heading: the cells put a template within 4 deg of the
    # frame's rotation, and the landmarks' peaks are pooled (one per place) for RANSAC/LD
    from aerial_ldp.camera import heading_pitch_roll
    from aerial_ldp.frontend import NavPrior
    from aerial_ldp.frontend.candidates import match_candidates
    from tests.frontend._scene import true_pose

    pose = true_pose()
    image = render(scene, pose)
    prior = NavPrior(pose.center + [15.0, -12.0, 6.0],
                     heading_pitch_roll(pose) + np.radians([14.0, 4.0, -3.0]), 20.0,
                     np.radians(6.0))
    m = match_candidates(image, scene.camera, prior, database, scene.frame, count=24)
    assert [h[0] for h in m.stats["hypotheses"]] == [-16.0, -8.0, 0.0, 8.0, 16.0]
    X = database.points_enu(scene.frame)
    truth = scene.camera.project(X[np.searchsorted(database.ids, m.ids)], pose)
    correct = np.linalg.norm(m.pixels - truth, axis=1) < 1.0
    assert len(np.unique(m.ids[correct])) >= 10
    # no landmark twice at one place (a duplicate would count twice in a consensus)
    for i in np.unique(m.ids):
        px = m.pixels[m.ids == i]
        d = np.max(np.abs(px[:, None] - px[None]), axis=2) + np.eye(len(px)) * 1e9
        assert np.all(d > 2)
    with pytest.raises(InputError, match="count"):
        match_candidates(image, scene.camera, prior, database, scene.frame, count=2)


def test_max_downsample_is_any_power_of_two():
    assert MatchOptions(max_downsample=1).max_downsample == 1
    assert MatchOptions(max_downsample=2).max_downsample == 2
    with pytest.raises(InputError, match="power of two"):
        MatchOptions(max_downsample=3)


def test_a_frame_with_few_landmarks_predicted_inside_is_told_a_denser_count():
    from aerial_ldp.frontend.reach import landmark_density_warning

    # 100 landmarks over a large ortho, 5 of them in this frame: 600 put about 30 in it
    said = landmark_density_warning(5, 100)
    assert said.startswith("landmarks: only 5 of the database's 100 landmarks are predicted")
    assert "--count 600" in said
    assert "--count 80" in landmark_density_warning(11, 29)  # 29 * 30 / 11 = 79.1, up to 80
    assert landmark_density_warning(12, 100) is None  # enough for RANSAC/LD and its sigmas
    assert "none of the database's landmarks" in landmark_density_warning(0, 100)
    assert landmark_density_warning(0, 0) is None
