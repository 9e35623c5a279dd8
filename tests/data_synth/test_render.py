"""The frame renderer: geometry to 0.1 px, occlusion, ray-surface hits, bad input."""

import numpy as np
import pytest

from aerial_ldp.camera import Camera, Pose, rotation_from_heading_pitch_roll
from aerial_ldp.errors import InputError
from data_synth.imagery import SceneOptions
from data_synth.render import fit_report, ground_points, render_frame, trace_pixels
from data_synth.world import make_world

CAM = Camera(300, 300, 300.0)


def _pose(hpr_deg, center):
    return Pose.from_center(rotation_from_heading_pitch_roll(np.radians(hpr_deg)), center)


def _centroids(frame, uv, half=7, background=40.0):
    out = []
    for u, v in uv:
        i0, j0 = int(v), int(u)
        win = np.clip(frame[i0 - half:i0 + half + 1, j0 - half:j0 + half + 1] - background, 0, None)
        gy, gx = np.mgrid[i0 - half:i0 + half + 1, j0 - half:j0 + half + 1] + 0.5
        out.append([(win * gx).sum() / win.sum(), (win * gy).sum() / win.sum()])
    return np.array(out)


@pytest.mark.parametrize("hpr, center", [((30.0, 0.0, 0.0), (10.0, -5.0, 400.0)),
                                         ((10.0, -25.0, 5.0), (10.0, -5.0, 350.0)),
                                         ((-70.0, 20.0, -10.0), (0.0, 20.0, 300.0))])
def test_render_frame_feature_lands_where_camera_projects_it(blob_world, hpr, center):
    world, sites = blob_world
    pose = _pose(hpr, center)
    frame = render_frame(world, CAM, pose).astype(float)
    assert frame.shape == (300, 300)
    uv = CAM.project(world.ground_enu(sites), pose)
    inside = CAM.contains(uv, margin=10)
    assert inside.sum() >= 40
    err = np.linalg.norm(_centroids(frame, uv[inside]) - uv[inside], axis=1)
    assert err.max() <= 0.1


# The renderer maps frame pixels to rays through the lens model (issue 12's lenses).
DISTORTED = {"OPENCV": Camera.from_colmap("OPENCV", 300, 300, [300.0, 300.0, 150.0, 150.0, -0.15,
                                                             0.05, 1e-3, -1e-3]),
             "RADIAL": Camera.from_colmap("RADIAL", 300, 300, [300.0, 150.0, 150.0, -0.12, 0.03])}


@pytest.mark.parametrize("model", list(DISTORTED))
def test_render_frame_through_a_distorted_lens_lands_where_the_model_projects(blob_world, model):
    world, sites = blob_world
    cam = DISTORTED[model]
    pose = _pose((30.0, 0.0, 0.0), (10.0, -5.0, 400.0))
    frame = render_frame(world, cam, pose).astype(float)
    X = world.ground_enu(sites)
    uv = cam.project(X, pose)
    inside = cam.contains(uv, margin=10)
    assert inside.sum() >= 40
    err = np.linalg.norm(_centroids(frame, uv[inside]) - uv[inside], axis=1)
    assert err.max() <= 0.15
    # the pinhole prediction misses by pixels: the distortion is really rendered
    miss = np.linalg.norm(cam.pinhole.project(X, pose)[inside] - uv[inside], axis=1)
    assert miss.max() > 3.0


def test_render_frame_tall_building_hides_the_ground_behind_it():
    world = make_world(None, size_m=(300.0, 300.0), gsd_m=0.5, dem_cell_m=1.0, relief_m=0.0,
                       seed=0, scene=SceneOptions(town_fraction=0.0, trees_per_km2=0.0,
                                                  water_fraction=0.0, orchard=False))
    dem = world.dem.copy()
    ortho = np.full(world.ortho.shape[:2], 60, np.uint8)
    # a 60 m tower, 20 x 20 m, at the origin; bright roof
    h, w = dem.shape
    dem[h // 2 - 10:h // 2 + 10, w // 2 - 10:w // 2 + 10] += 60.0
    H, W = ortho.shape
    ortho[H // 2 - 20:H // 2 + 20, W // 2 - 20:W // 2 + 20] = 250
    # a dark-on-mid marker on the ground 30 m north of the tower
    ortho[H // 2 - 70:H // 2 - 50, W // 2 - 10:W // 2 + 10] = 0
    world = world.replace(dem=dem, ortho=ortho)
    # camera 150 m south, looking north 45 deg off nadir: the marker is behind the tower
    pose = _pose((0.0, 45.0, 0.0), (0.0, -150.0, 150.0))
    marker = world.ground_enu([world.origin[:2] + [0.0, 30.0]])
    uv = CAM.project(marker, pose)
    assert CAM.contains(uv).all()
    frame, hits = render_frame(world, CAM, pose, return_hits=True)
    u, v = uv[0]
    assert frame[int(v), int(u)] > 100  # the bright tower, not the dark marker or the ground
    depth_marker = pose.transform(marker)[0, 2]
    assert hits.depth[int(v) * CAM.width + int(u)] < depth_marker - 10.0
    # from straight above, the marker is visible
    top = _pose((0.0, 0.0, 0.0), (0.0, 30.0, 200.0))
    uv2 = CAM.project(marker, top)[0]
    assert render_frame(world, CAM, top)[int(uv2[1]), int(uv2[0])] == 0


def test_ground_points_lie_on_the_surface_and_on_their_rays(small_world):
    pose = _pose((45.0, 10.0, -5.0), (0.0, 0.0, 250.0))
    px = np.random.default_rng(0).uniform(20, 280, (200, 2))
    X = ground_points(small_world, CAM, pose, px)
    ok = np.isfinite(X[:, 0])
    assert ok.mean() > 0.9
    np.testing.assert_allclose(CAM.project(X[ok], pose), px[ok], atol=1e-6)
    crs = small_world.frame.crs_from_enu(X[ok])
    np.testing.assert_allclose(crs[:, 2], small_world.height_at(crs[:, :2]), atol=1e-3)


def test_render_frame_fine_rays_agree_with_the_full_march(small_world):
    pose = _pose((20.0, -15.0, 5.0), (0.0, 20.0, 250.0))
    _, hits = render_frame(small_world, CAM, pose, return_hits=True)
    rng = np.random.default_rng(1)
    ij = rng.integers(0, 300, (500, 2))
    full = trace_pixels(small_world, CAM, pose, ij[:, ::-1] + 0.5)
    fine = hits.depth[ij[:, 0] * 300 + ij[:, 1]]
    both = np.isfinite(full.depth) & np.isfinite(fine)
    assert both.mean() > 0.9
    np.testing.assert_allclose(fine[both], full.depth[both], atol=0.02)


def test_render_frame_rays_off_the_world_are_black(small_world):
    pose = _pose((0.0, 0.0, 0.0), (190.0, 0.0, 300.0))  # half the view beyond the east edge
    frame, hits = render_frame(small_world, CAM, pose, return_hits=True)
    valid = hits.valid.reshape(300, 300)
    assert valid[:, :50].all() and not valid[:, -50:].any()
    assert (frame[~valid] == 0).all()


def test_fit_report_enu_to_grid_polynomial_is_sub_millimetre(small_world):
    assert fit_report(small_world).max_error_m < 1e-3


def test_render_frame_rejects_bad_arguments(small_world):
    pose = _pose((0.0, 0.0, 0.0), (0.0, 0.0, 300.0))
    with pytest.raises(InputError, match="`camera`"):
        render_frame(small_world, "camera", pose)
    with pytest.raises(InputError, match="`pose`"):
        render_frame(small_world, CAM, np.eye(4))
    with pytest.raises(InputError, match="`world`"):
        render_frame("world", CAM, pose)
