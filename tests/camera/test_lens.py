"""Camera models with distortion: COLMAP's parameter order and formulas, checked against pycolmap."""

import cv2
import numpy as np
import pycolmap
import pytest

from aerial_ldp.camera import CAMERA_MODELS, Camera, Pose
from aerial_ldp.errors import InputError

W, H = 640, 480
# Realistic lenses of every model (COLMAP's parameter order).
PARAMS = {
    "SIMPLE_PINHOLE": [520.0, 318.0, 243.0],
    "PINHOLE": [520.0, 523.0, 318.0, 243.0],
    "SIMPLE_RADIAL": [520.0, 318.0, 243.0, -0.12],
    "RADIAL": [520.0, 318.0, 243.0, -0.15, 0.05],
    "OPENCV": [520.0, 523.0, 318.0, 243.0, -0.15, 0.05, 1e-3, -8e-4],
    "FULL_OPENCV": [520.0, 523.0, 318.0, 243.0, -0.15, 0.05, 1e-3, -8e-4, 0.01, 0.02, -0.01,
                    0.003],
}


def _pixels(n=500, seed=0):
    rng = np.random.default_rng(seed)
    return rng.uniform([0, 0], [W, H], size=(n, 2))


@pytest.mark.parametrize("model", list(CAMERA_MODELS))
def test_camera_model_projection_matches_pycolmap(model):
    cam = Camera.from_colmap(model, W, H, PARAMS[model])
    ref = pycolmap.Camera(model=model, width=W, height=H, params=PARAMS[model])
    assert ref.params_info.replace(" ", "").split(",") == list(CAMERA_MODELS[model])
    rng = np.random.default_rng(1)
    x_cam = np.column_stack([rng.uniform(-0.55, 0.55, (300, 2)), np.ones(300)]) * rng.uniform(
        2, 50, (300, 1))
    np.testing.assert_allclose(cam.project_camera(x_cam), ref.img_from_cam(x_cam), rtol=0,
                               atol=1e-9)


@pytest.mark.parametrize("model", list(CAMERA_MODELS))
def test_camera_model_unprojection_matches_pycolmap(model):
    cam = Camera.from_colmap(model, W, H, PARAMS[model])
    ref = pycolmap.Camera(model=model, width=W, height=H, params=PARAMS[model])
    uv = _pixels()
    np.testing.assert_allclose(cam.cam_from_img(uv), ref.cam_from_img(uv), rtol=0, atol=1e-9)
    # and back: project(unproject(uv)) is uv
    xy = cam.cam_from_img(uv)
    back = cam.project_camera(np.column_stack([xy, np.ones(len(xy))]))
    np.testing.assert_allclose(back, uv, rtol=0, atol=1e-8)


@pytest.mark.parametrize("model", ["OPENCV", "FULL_OPENCV"])
def test_camera_opencv_family_matches_cv2_undistort_points(model):
    cam = Camera.from_colmap(model, W, H, PARAMS[model])
    uv = _pixels(200)
    # OpenCV's pixel origin is the centre of the top-left pixel: subtract 0.5
    K = cam.K.copy()
    K[:2, 2] -= 0.5
    dist = cam.distortion  # OpenCV's order is COLMAP's: k1, k2, p1, p2[, k3, k4, k5, k6]
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 500, 1e-15)
    ref = cv2.undistortPoints((uv - 0.5)[:, None], K, dist, None, None, None, crit)[:, 0]
    np.testing.assert_allclose(cam.cam_from_img(uv), ref, rtol=0, atol=1e-9)
    # forward: cv2.projectPoints with the same coefficients
    xy = cam.cam_from_img(uv)
    pts, _ = cv2.projectPoints(np.column_stack([xy, np.ones(len(xy))]), np.zeros(3), np.zeros(3),
                               K, dist)
    np.testing.assert_allclose(pts[:, 0] + 0.5, uv, rtol=0, atol=1e-7)


def test_camera_pinhole_is_unchanged_by_the_models():
    # Camera(w, h, f, pp) is SIMPLE_PINHOLE: same projection, its own pinhole, old dict keys.
    cam = Camera(W, H, 520.0, [318.0, 243.0])
    assert cam.model == "SIMPLE_PINHOLE" and not cam.has_distortion and cam.pinhole is cam
    np.testing.assert_allclose(cam.params, PARAMS["SIMPLE_PINHOLE"])
    assert set(cam.as_dict()) == {"width", "height", "focal_px", "principal_point"}
    uv = _pixels(20)
    np.testing.assert_allclose(cam.undistort_pixels(uv), uv, atol=1e-12)


@pytest.mark.parametrize("model", list(CAMERA_MODELS))
def test_camera_dict_round_trip(model):
    cam = Camera.from_colmap(model, W, H, PARAMS[model])
    back = Camera.from_dict(cam.as_dict())
    assert back.model == model
    np.testing.assert_array_equal(back.params, cam.params)


def test_camera_undistort_pixels_land_on_the_ideal_pinhole():
    cam = Camera.from_colmap("OPENCV", W, H, PARAMS["OPENCV"])
    ideal = cam.pinhole
    assert ideal.model == "SIMPLE_PINHOLE"
    assert ideal.focal_px == pytest.approx(0.5 * (520.0 + 523.0))
    rng = np.random.default_rng(3)
    pose = Pose.from_center(np.diag([1.0, -1.0, -1.0]), [0.0, 0.0, 100.0])
    X = np.column_stack([rng.uniform(-50, 50, (100, 2)), rng.uniform(-5, 5, 100)])
    raw = cam.project(X, pose)
    ok = cam.contains(raw)
    np.testing.assert_allclose(cam.undistort_pixels(raw[ok]), ideal.project(X[ok], pose),
                               atol=1e-8)
    # the distortion is real: tens of pixels at the edge of the frame
    assert np.max(np.abs(raw[ok] - ideal.project(X[ok], pose))) > 10.0
    np.testing.assert_allclose(cam.bearings(raw[ok]), ideal.bearings(ideal.project(X[ok], pose)),
                               atol=1e-10)


def test_camera_projection_beyond_the_fold_is_nan():
    # k1 = -0.5: r * (1 + k1 r^2) turns back at r = sqrt(1 / (3 * 0.5)); a point far
    # outside the field of view must not wrap back into the image.
    cam = Camera.from_colmap("SIMPLE_RADIAL", W, H, [300.0, 320.0, 240.0, -0.5])
    uv = cam.project_camera([[0.5, 0.0, 1.0], [2.0, 0.0, 1.0]])
    assert np.all(np.isfinite(uv[0])) and np.all(np.isnan(uv[1]))


@pytest.mark.parametrize("model, params", [
    ("SIMPLE_RADIAL", [300.0, 320.0, 240.0, -0.5]),
    # tangential terms too: the extension starts from the full distortion at the fold
    ("OPENCV", [300.0, 300.0, 320.0, 240.0, -0.3, 0.02, 0.003, -0.002])])
def test_beyond_the_fold_extended_the_projection_is_continuous_monotone_and_warps_agree(
        model, params):
    # a wide prior's search must still see where a landmark lies far off the frame: past
    # the fold the distortion at the fold is scaled outwards
    cam = Camera.from_colmap(model, W, H, params)
    r = np.linspace(0.2, 3.0, 300)
    x_cam = np.column_stack([r, 0.3 * r, np.ones_like(r)])
    strict = cam.project_camera(x_cam)
    wide = cam.project_camera(x_cam, beyond_fold="extend")
    inside = np.isfinite(strict[:, 0])
    assert inside.any() and not inside.all()
    np.testing.assert_array_equal(wide[inside], strict[inside])
    assert np.all(np.diff(wide[:, 0]) > 0)  # outwards, never folded back
    step = np.linalg.norm(np.diff(wide, axis=0), axis=1)
    first = np.flatnonzero(~inside)[0]
    # no jump at the fold: the step across it like its neighbours'
    assert step[first - 1] < 1.5 * max(step[first - 2], step[first])
    # a chip warped past the fold lands where the extended projection puts it
    ideal = cam.pinhole.project_camera(x_cam)
    T = cam.raw_from_pinhole_affine(ideal)
    np.testing.assert_allclose(np.einsum("nij,nj->ni", T[:, :2, :2], ideal) + T[:, :2, 2], wide,
                               atol=1e-9)
    with pytest.raises(InputError, match="beyond_fold"):
        cam.project_camera(x_cam, beyond_fold="clip")


@pytest.mark.parametrize("kwargs, key", [
    (dict(model="FISHEYE"), "model"),
    (dict(model="RADIAL", distortion=[0.1]), "distortion"),
    (dict(model="SIMPLE_RADIAL", focal_y=510.0), "focal_y"),
    (dict(model="OPENCV", distortion=[0.1, 0, 0, np.nan]), "distortion"),
])
def test_camera_model_bad_arguments_name_themselves(kwargs, key):
    with pytest.raises(InputError, match=f"`{key}`"):
        Camera(W, H, 500.0, **kwargs)


def test_camera_from_dict_refuses_unknown_keys():
    # the distortion must never be silently dropped
    with pytest.raises(InputError, match="'k1'"):
        Camera.from_dict({"width": W, "height": H, "focal_px": 500.0, "k1": -0.1})
    with pytest.raises(InputError, match="`params` of model OPENCV"):
        Camera.from_dict({"width": W, "height": H, "model": "OPENCV", "params": [1, 2, 3]})


@pytest.mark.parametrize("model", ["RADIAL", "OPENCV", "FULL_OPENCV"])
def test_camera_pinhole_scale_is_the_undistortion_jacobian(model):
    cam = Camera.from_colmap(model, W, H, PARAMS[model])
    uv = _pixels(50, seed=4)
    h = 1e-4
    du = (cam.undistort_pixels(uv + [h, 0]) - cam.undistort_pixels(uv - [h, 0])) / (2 * h)
    dv = (cam.undistort_pixels(uv + [0, h]) - cam.undistort_pixels(uv - [0, h])) / (2 * h)
    det = du[:, 0] * dv[:, 1] - du[:, 1] * dv[:, 0]
    np.testing.assert_allclose(cam.pinhole_scale(uv), np.sqrt(np.abs(det)), rtol=1e-6)
    # the affine map inverts the undistortion to first order
    ideal = cam.undistort_pixels(uv)
    T = cam.raw_from_pinhole_affine(ideal)
    np.testing.assert_allclose(np.einsum("nij,nj->ni", T[:, :2, :2], ideal) + T[:, :2, 2], uv,
                               atol=1e-9)


def test_solvers_refuse_a_lens_model_instead_of_ignoring_it():
    from aerial_ldp.compare import estimate_pose
    from aerial_ldp.solvers.dlt import dlt

    cam = Camera.from_colmap("OPENCV", W, H, PARAMS["OPENCV"])
    rng = np.random.default_rng(5)
    X = np.column_stack([rng.uniform(-50, 50, (10, 2)), rng.uniform(-5, 5, 10)])
    pose = Pose.from_center(np.diag([1.0, -1.0, -1.0]), [0.0, 0.0, 100.0])
    uv = cam.project(X, pose)
    with pytest.raises(InputError, match="OPENCV; undistort the pixels first"):
        dlt(uv, X, cam)
    from aerial_ldp import locate

    with pytest.raises(InputError, match="RANSAC/LD works in an ideal pinhole"):
        locate(X, uv, cam)
    with pytest.raises(InputError, match="the peer comparison"):
        estimate_pose("opencv_ap3p", X, uv, cam, threshold_px=2.0)
    # the route that works: undistorted pixels in the ideal pinhole
    np.testing.assert_allclose(dlt(cam.undistort_pixels(uv), X, cam.pinhole).center, pose.center,
                               atol=1e-6)
