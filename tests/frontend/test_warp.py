"""Chip warping by the predicted local homography."""

from __future__ import annotations

import numpy as np

from aerial_ldp.frontend.warp import frame_from_chip, template_inside_chip, warp_template


def test_frame_from_chip_maps_chip_centre_to_landmark_projection(database, scene, shot):
    pose, _, _ = shot
    A = database.chip_affine_enu(scene.frame)
    H = frame_from_chip(A, scene.camera, pose)
    c = database.chip_px / 2
    q = H @ np.array([c, c, 1.0])
    uv = q[:, :2] / q[:, 2:3]
    np.testing.assert_allclose(uv, scene.camera.project(database.points_enu(scene.frame), pose),
                               atol=1e-6)


def test_warp_template_with_true_pose_reproduces_the_frame(database, scene, shot):
    pose, _, image = shot
    H = frame_from_chip(database.chip_affine_enu(scene.frame), scene.camera, pose)
    uv = scene.camera.project(database.points_enu(scene.frame), pose)
    inside = scene.camera.contains(uv, margin=30)
    k = int(np.flatnonzero(inside)[0])
    origin = np.floor(uv[k]).astype(int) - 16
    tpl = warp_template(database.chips[k], H[k], origin, 33)
    patch = image[origin[1]:origin[1] + 33, origin[0]:origin[0] + 33].astype(np.float32)
    # interior pixels (both are bilinear resamplings of the same ortho)
    diff = np.abs(tpl - patch)[2:-2, 2:-2]
    assert np.median(diff) < 4 and np.corrcoef(tpl.ravel(), patch.ravel())[0, 1] > 0.97


def test_warp_template_downsample_is_block_average():
    chip = np.arange(64 * 64, dtype=np.float32).reshape(64, 64)
    H = np.eye(3)
    full = warp_template(chip, H, np.array([8, 8]), 16)
    coarse = warp_template(chip, H, np.array([8, 8]), 16, downsample=4)
    np.testing.assert_allclose(coarse, full.reshape(4, 4, 4, 4).mean(axis=(1, 3)), rtol=1e-5)


def test_template_inside_chip_detects_uncovered_templates():
    H = np.eye(3)[None]
    assert template_inside_chip(H, np.array([[10.0, 10.0]]), 20, 64)[0]
    assert not template_inside_chip(H, np.array([[50.0, 10.0]]), 20, 64)[0]


def test_frame_from_chip_through_a_distorted_lens_follows_the_model(database, scene, shot):
    # the chip's warp into an OPENCV camera: the ideal homography times the local
    # affine of the distortion; across +-16 chip pixels it matches the exact model
    # far better than the pinhole homography would.
    from aerial_ldp.camera import Camera

    pose, _, _ = shot
    c0 = scene.camera
    cam = Camera.from_colmap("OPENCV", c0.width, c0.height,
                             [c0.focal_px, c0.focal_px, *c0.principal_point, -0.15, 0.05, 1e-3,
                              -1e-3])
    A = database.chip_affine_enu(scene.frame)
    X = database.points_enu(scene.frame)
    H = frame_from_chip(A, cam, pose, X)
    H0 = frame_from_chip(A, c0, pose)
    c = database.chip_px / 2
    offsets = np.array([[c + du, c + dv, 1.0] for du in (-16, 0, 16) for dv in (-16, 0, 16)])
    q, q0 = np.einsum("nij,kj->nki", H, offsets), np.einsum("nij,kj->nki", H0, offsets)
    uv, uv0 = q[..., :2] / q[..., 2:], q0[..., :2] / q0[..., 2:]
    ground = np.einsum("nij,kj->nki", A, offsets).reshape(-1, 3)
    exact = cam.project(ground, pose).reshape(uv.shape)
    inside = cam.contains(exact.reshape(-1, 2), margin=5).reshape(uv.shape[:2]).all(axis=1)
    assert inside.sum() >= 10
    err = np.linalg.norm(uv - exact, axis=2)[inside]
    err0 = np.linalg.norm(uv0 - exact, axis=2)[inside]
    assert err.max() < 0.05 * err0.max() and err.max() < 0.5
    np.testing.assert_allclose(uv[inside][:, 4], exact[inside][:, 4], atol=1e-6)
