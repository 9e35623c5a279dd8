"""The one reader of camera files: every format gives the same camera; bad files name the key."""

import json
import warnings

import cv2
import numpy as np
import pytest
from PIL import ExifTags, Image

from aerial_ldp.camera import Camera
from aerial_ldp.errors import AerialLDPWarning, DataFileError
from aerial_ldp.io.camera_file import (camera_caveat, camera_from_opencv, camera_sigma_of,
                                      read_camera, read_camera_file)
from tests.io._bad_files import assert_each_names_file_and_key

W, H = 320, 240
OPENCV = Camera.from_colmap("OPENCV", W, H, [300.0, 302.0, 161.0, 119.5, -0.15, 0.05, 1e-3, -1e-3])


def _opencv_K(cam):
    K = cam.K.copy()
    K[:2, 2] -= 0.5  # OpenCV: centre of the top-left pixel at (0, 0)
    return K


def _write_all(tmp_path, cam):
    """The same camera in every supported format; returns {format: path}."""
    paths = {}
    p = tmp_path / "camera.json"
    p.write_text(json.dumps(cam.as_dict()))
    paths["camera.json"] = p
    p = tmp_path / "opencv.json"
    p.write_text(json.dumps({"image_width": W, "image_height": H,
                             "camera_matrix": _opencv_K(cam).tolist(),
                             "dist_coeffs": cam.distortion.tolist()}))
    paths["opencv-json"] = p
    for suffix in ("yaml", "xml", "json"):
        p = tmp_path / f"calib_fs.{suffix}"
        fs = cv2.FileStorage(str(p), cv2.FILE_STORAGE_WRITE)
        fs.write("calibration_time", "today")
        fs.write("image_width", W)
        fs.write("image_height", H)
        fs.write("camera_matrix", _opencv_K(cam))
        fs.write("distortion_coefficients", cam.distortion.reshape(-1, 1))
        fs.write("avg_reprojection_error", 0.3)
        fs.release()
        paths[f"filestorage-{suffix}"] = p
    p = tmp_path / "cameras.txt"
    p.write_text("# Camera list with one line of data per camera:\n"
                 f"1 {cam.model} {W} {H} " + " ".join(f"{v:.17g}" for v in cam.params) + "\n")
    paths["colmap"] = p
    return paths


def test_camera_every_format_gives_the_same_camera(tmp_path):
    for fmt, path in _write_all(tmp_path, OPENCV).items():
        got = read_camera_file(path)
        assert got.camera.model == "OPENCV", fmt
        assert not got.approximate
        np.testing.assert_allclose(got.camera.params, OPENCV.params, rtol=0, atol=1e-12,
                                   err_msg=fmt)


def test_camera_opencv_dist_coeffs_lengths_pick_the_model():
    K = _opencv_K(OPENCV)
    assert camera_from_opencv(W, H, K, []).model == "PINHOLE"
    assert camera_from_opencv(W, H, K, [0.1, 0.0, 0.0, 0.0]).model == "OPENCV"
    five = camera_from_opencv(W, H, K, [0.1, 0.01, 0.0, 0.0, 0.003])
    assert five.model == "FULL_OPENCV" and five.distortion[4] == 0.003
    # the OpenCV origin shift: cx = K[0, 2] + 0.5
    assert five.principal_point[0] == pytest.approx(161.0)


def _jpeg(path, exif_ifd: dict, orientation=None, size=(W, H)):
    ex = Image.Exif()
    if orientation is not None:
        ex[ExifTags.Base.Orientation] = orientation
    sub = ex.get_ifd(ExifTags.IFD.Exif)
    for k, v in exif_ifd.items():
        sub[getattr(ExifTags.Base, k)] = v
    Image.fromarray(np.zeros((size[1], size[0], 3), np.uint8)).save(path, exif=ex)
    return path


def test_camera_from_exif_is_approximate(tmp_path):
    # 4.5 mm lens, 1000 px per cm on the focal plane (10 um pixels): f = 450 px
    src = read_camera_file(_jpeg(tmp_path / "a.jpg", {"FocalLength": 4.5,
                                                       "FocalPlaneXResolution": 1000.0,
                                                       "FocalPlaneResolutionUnit": 3}))
    assert src.approximate and "approximate" in src.note
    assert src.camera.focal_px == pytest.approx(450.0)
    with pytest.warns(AerialLDPWarning, match="approximate camera from EXIF FocalLength"):
        assert read_camera(tmp_path / "a.jpg").focal_px == pytest.approx(450.0)
    np.testing.assert_allclose(src.camera.principal_point, [W / 2, H / 2])
    # held uncertain (3 %, 2 % of the larger side, k1 and k2 0.1, p1 and p2 0.002), and the
    # caveat says so
    assert camera_sigma_of(src) == {"focal_rel": 0.03, "principal_point_px": 0.02 * W,
                                    "k1": 0.1, "k2": 0.1, "tangential": 0.002}
    assert "focal length (3 %), principal point (6.4 px) and lens (k1 0.1, k2 0.1, p1 and " \
        "p2 0.002) as uncertain" in camera_caveat(src)
    # resampled to half the sensor's width since (GDAL keeps the EXIF): half the focal
    src = read_camera_file(_jpeg(tmp_path / "half.jpg", {"FocalLength": 4.5,
                                                          "FocalPlaneXResolution": 1000.0,
                                                          "FocalPlaneResolutionUnit": 3,
                                                          "ExifImageWidth": 2 * W}))
    assert src.camera.focal_px == pytest.approx(225.0) and "resampled" in src.note
    # 35 mm equivalent 28 mm over the 43.27 mm diagonal (CIPA, as COLMAP)
    src = read_camera_file(_jpeg(tmp_path / "b.jpg", {"FocalLengthIn35mmFilm": 28}))
    assert src.camera.focal_px == pytest.approx(28 / 43.27 * np.hypot(W, H))


# an OpenSfM Brown camera, parameters normalised by max(width, height)
_BROWN = {"projection_type": "brown", "width": W, "height": H, "focal_x": 0.93, "focal_y": 0.94,
          "c_x": 0.004, "c_y": -0.003, "k1": -0.26, "k2": 0.10, "p1": 7e-4, "p2": -3e-4,
          "k3": -0.026, "focal_x_prior": 0.9}


def _opensfm_pixels(cam: dict, xy: np.ndarray) -> np.ndarray:
    """OpenSfM's projection of normalised points (its pixel origin: the centre of the
    top-left pixel), written out as its documentation gives it."""
    w, h = cam["width"], cam["height"]
    size = max(w, h)
    x, y = xy.T
    r2 = x * x + y * y
    k1, k2, k3, p1, p2 = (cam.get(k, 0.0) for k in ("k1", "k2", "k3", "p1", "p2"))
    radial = 1 + k1 * r2 + k2 * r2 ** 2 + k3 * r2 ** 3
    xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
    yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
    fx, fy = (cam["focal"], cam["focal"]) if "focal" in cam else (cam["focal_x"], cam["focal_y"])
    cx, cy = cam.get("c_x", 0.0), cam.get("c_y", 0.0)
    return np.column_stack([fx * xd * size + cx * size + (w - 1) / 2,
                            fy * yd * size + cy * size + (h - 1) / 2])


@pytest.mark.parametrize("cam, model", [
    (_BROWN, "FULL_OPENCV"),
    ({"projection_type": "perspective", "width": W, "height": H, "focal": 0.9, "k1": -0.1,
      "k2": 0.02}, "RADIAL"),
    ({"projection_type": "simple_radial", "width": W, "height": H, "focal_x": 0.9, "focal_y": 0.9,
      "c_x": 0.01, "c_y": 0.0, "k1": -0.1}, "SIMPLE_RADIAL"),
    ({"projection_type": "radial", "width": W, "height": H, "focal_x": 0.9, "focal_y": 0.92,
      "c_x": 0.01, "c_y": 0.0, "k1": -0.1, "k2": 0.02}, "OPENCV"),
])
def test_camera_opensfm_projects_as_opensfm_does(tmp_path, cam, model):
    from aerial_ldp.camera import Pose

    xy = np.random.default_rng(0).uniform(-0.35, 0.35, (50, 2))
    expect = _opensfm_pixels(cam, xy) + 0.5  # this package's origin: the pixel's corner
    cameras = tmp_path / "cameras.json"
    cameras.write_text(json.dumps({"v2 dji fc6310r 5472 3648 brown 0.6666": cam}))
    reconstruction = tmp_path / "reconstruction.json"
    reconstruction.write_text(json.dumps([{"cameras": {"c": cam}, "shots": {},
                                           "reference_lla": {}}]))
    for path in (cameras, reconstruction):
        src = read_camera_file(path)
        assert src.format == "opensfm" and src.camera.model == model and not src.approximate
        X = np.column_stack([xy, np.ones(len(xy))])
        uv = src.camera.project(X, Pose(np.eye(3), np.zeros(3)))
        np.testing.assert_allclose(uv, expect, atol=1e-9)


# the "Brown camera" of Orthority's interior parameter format (docs/file_formats/oty_int.rst)
_OTY_BROWN = {"type": "brown", "im_size": [400, 300], "focal_len": 0.8333, "cx": -0.01,
              "cy": 0.02, "k1": -0.25, "k2": 0.2, "p1": 0.01, "p2": 0.01, "k3": -0.1}


@pytest.mark.parametrize("cam, model", [
    (_OTY_BROWN, "FULL_OPENCV"),
    ({"type": "pinhole", "im_size": [150, 200], "focal_len": 120.0, "sensor_size": [75.0, 100.0],
      "cx": -0.01, "cy": 0.02}, "PINHOLE"),
    ({"type": "opencv", "im_size": [400, 300], "focal_len": [0.8, 0.81], "k1": -0.2, "k2": 0.05,
      "p1": 0.001, "p2": -0.002, "k3": 0.01, "k4": 0.02, "alpha": 0.5}, "FULL_OPENCV"),
])
def test_camera_orthority_projects_as_orthority_does(tmp_path, cam, model):
    import yaml
    from aerial_ldp.camera import Pose

    # Orthority's pixel: K with (w - 1) / 2 + c * max(w, h) (the centre of the top-left
    # pixel at 0), focal in sensor units or normalised by max(w, h), OpenCV's distortion
    w, h = cam["im_size"]
    size = max(w, h)
    f = np.broadcast_to(np.asarray(cam["focal_len"], float), (2,))
    fxy = f * np.array([w, h]) / cam["sensor_size"] if "sensor_size" in cam else f * size
    K = np.array([[fxy[0], 0, (w - 1) / 2 + cam.get("cx", 0) * size],
                  [0, fxy[1], (h - 1) / 2 + cam.get("cy", 0) * size], [0, 0, 1]])
    dist = np.array([cam.get(k, 0.0) for k in ("k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6")])
    X = np.column_stack([np.random.default_rng(0).uniform(-0.3, 0.3, (50, 2)), np.ones(50)])
    expect = cv2.projectPoints(X, np.zeros(3), np.zeros(3), K, dist)[0][:, 0] + 0.5
    path = tmp_path / "int_param.yaml"
    path.write_text(yaml.safe_dump({"my camera": cam}))
    src = read_camera_file(path)
    assert src.format == "orthority" and src.camera.model == model and not src.approximate
    np.testing.assert_allclose(src.camera.project(X, Pose(np.eye(3), np.zeros(3))), expect,
                               atol=1e-9)


def test_camera_orthority_layouts_orthority_reads(tmp_path):
    # one camera at the top level, `type` in capitals, a `name` inside: the same camera
    ref = read_camera_file(_write_yaml(tmp_path / "ref.yaml", {"c": _OTY_BROWN})).camera
    for name, doc in {"flat.yaml": _OTY_BROWN,
                      "caps.yaml": {"c": {**_OTY_BROWN, "type": "Brown", "name": "DJI"}}}.items():
        cam = read_camera_file(_write_yaml(tmp_path / name, doc)).camera
        np.testing.assert_array_equal(cam.params, ref.params)
    # a cv::FileStorage YAML is still OpenCV's
    p = tmp_path / "cv.yaml"
    fs = cv2.FileStorage(str(p), cv2.FILE_STORAGE_WRITE)
    fs.write("image_width", W)
    fs.write("image_height", H)
    fs.write("camera_matrix", _opencv_K(OPENCV))
    fs.release()
    assert read_camera_file(p).format == "opencv-filestorage"


def _write_yaml(path, doc):
    import yaml

    path.write_text(yaml.safe_dump(doc))
    return path


def test_camera_orthority_files_of_the_real_ngi_frames_are_the_benchmark_camera():
    from tests.real_data import real_dir

    d = real_dir() / "orthority_ngi_qb2"
    # 120 mm over a 165.888 mm tall sensor of 1152 rows (pipelines/real_pairs.py)
    expect = Camera(640, 1152, 120.0 / 165.888 * 1152)
    for path in (d / "io" / "ngi_int_param.yaml", d / "ngi" / "config.yaml"):
        src = read_camera_file(path)
        assert src.format == "orthority"
        assert (src.camera.width, src.camera.height) == (640, 1152)
        assert src.camera.focal_px == src.camera.focal_y == pytest.approx(expect.focal_px)
        np.testing.assert_allclose(src.camera.principal_point, expect.principal_point)
        assert not np.any(src.camera.distortion)


_DEWARP = "2020-01-02;400.0,398.0,3.0,-2.0,-0.2,0.05,0.001,-0.0005,0.01"


def _dji_jpeg(path, dewarp=_DEWARP, flag="0"):
    from data_synth.exif import dji_xmp, write_exif_jpeg

    xmp = dji_xmp([0.0, 0.0, 0.0], extra={"DewarpData": dewarp, "DewarpFlag": flag})
    return write_exif_jpeg(path, np.zeros((300, 400), np.uint8), [-122.0, 37.0, 100.0],
                           focal_35mm=24.0, xmp=xmp)


def test_camera_of_a_dji_frame_is_its_factory_calibration(tmp_path):
    from aerial_ldp.camera import Pose

    # DewarpData: fx, fy, the optical centre's offset from the photo's centre, OpenCV's
    # k1, k2, p1, p2, k3 (DJI's metadata documentation); OpenCV's pixel origin
    K = np.array([[400.0, 0.0, 200.0 + 3.0], [0.0, 398.0, 150.0 - 2.0], [0.0, 0.0, 1.0]])
    dist = np.array([-0.2, 0.05, 0.001, -0.0005, 0.01])
    X = np.column_stack([np.random.default_rng(1).uniform(-0.4, 0.4, (40, 2)), np.ones(40)])
    src = read_camera_file(_dji_jpeg(tmp_path / "a.jpg"))
    assert src.format == "dji-dewarp" and not src.approximate and "2020-01-02" in src.note
    assert src.camera.model == "FULL_OPENCV"
    expect = cv2.projectPoints(X, np.zeros(3), np.zeros(3), K, dist)[0][:, 0] + 0.5
    np.testing.assert_allclose(src.camera.project(X, Pose(np.eye(3), np.zeros(3))), expect,
                               atol=1e-9)
    with pytest.warns(AerialLDPWarning, match=r"factory calibration.*focal length \(0.5 %\) "
                                              r"and principal point \(2 px\) as uncertain"):
        read_camera(tmp_path / "a.jpg")
    # held uncertain: 0.5 % of the focal length, 0.5 % of the larger side (400 px)
    assert camera_sigma_of(src) == {"focal_rel": 0.005, "principal_point_px": 2.0, "k1": 0.0,
                                    "k2": 0.0, "tangential": 0.0}
    # DewarpFlag 1: the camera removed the distortion; the same matrix, no distortion
    flat = read_camera_file(_dji_jpeg(tmp_path / "b.jpg", flag="1")).camera
    assert flat.model == "PINHOLE" and flat.focal_px == 400.0 and flat.focal_y == 398.0


def test_camera_of_the_real_dji_frames_is_near_their_self_calibration():
    from tests.real_data import real_dir

    d = real_dir() / "orthority_ngi_qb2" / "odm"
    sfm = read_camera_file(d / "opensfm" / "reconstruction.json").camera
    for frame in sorted((d / "images").glob("*.tif")):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # rasterio: the frames have no geotransform
            src = read_camera_file(frame)
        # frames resampled by 1/4 from the 5472 px sensor the calibration is for
        assert src.format == "dji-dewarp" and "scaled by 0.25" in src.note
        u, v = np.meshgrid(np.linspace(0, sfm.width, 15), np.linspace(0, sfm.height, 11))
        uv = np.column_stack([u.ravel(), v.ravel()])
        rays = np.column_stack([sfm.cam_from_img(uv), np.ones(len(uv))])
        from aerial_ldp.camera import Pose

        off = np.linalg.norm(src.camera.project(rays, Pose(np.eye(3), np.zeros(3))) - uv, axis=1)
        # 1.42 px median, 4.87 px in the corners (the pinhole of its focal length: 44 and 284)
        assert np.median(off) < 2.0 and off.max() < 6.0, (frame.name, np.median(off), off.max())


def _bad_camera_files(tmp_path):
    """(file, text expected in the one-line error) for each bad camera file."""
    cases = []

    def js(name, d, expect):
        p = tmp_path / name
        p.write_text(json.dumps(d))
        cases.append((p, expect))

    js("k1.json", {"width": W, "height": H, "focal_px": 300.0, "k1": -0.1}, "'k1'")
    js("distortion.json", {"width": W, "height": H, "focal_px": 300.0,
                           "distortion": [0.1, 0, 0, 0]}, "'distortion'")
    js("fisheye.json", {"width": W, "height": H, "model": "OPENCV_FISHEYE",
                        "params": [300, 300, 160, 120, 0, 0, 0, 0]}, "OPENCV_FISHEYE")
    js("nparams.json", {"width": W, "height": H, "model": "RADIAL", "params": [300, 160, 120]},
       "`params` of model RADIAL")
    js("skew.json", {"width": W, "height": H, "camera_matrix": [[300, 2, 160], [0, 300, 120],
                                                                [0, 0, 1]], "dist_coeffs": []},
       "skew")
    js("prism.json", {"width": W, "height": H, "camera_matrix": _opencv_K(OPENCV).tolist(),
                      "dist_coeffs": [0.1, 0, 0, 0, 0, 0, 0, 0, 0.01, 0, 0, 0]}, "s1")
    js("ndist.json", {"width": W, "height": H, "camera_matrix": _opencv_K(OPENCV).tolist(),
                      "dist_coeffs": [0.1, 0.0]}, "`dist_coeffs`")
    js("extra.json", {"width": W, "height": H, "camera_matrix": _opencv_K(OPENCV).tolist(),
                      "dist_coeffs": [], "rational_model": True}, "'rational_model'")
    js("nosize.json", {"camera_matrix": _opencv_K(OPENCV).tolist()}, "`width`")
    p = tmp_path / "fisheye.yaml"
    fs = cv2.FileStorage(str(p), cv2.FILE_STORAGE_WRITE)
    fs.write("image_width", W)
    fs.write("image_height", H)
    fs.write("camera_matrix", _opencv_K(OPENCV))
    fs.write("distortion_coefficients", np.zeros((4, 1)))
    fs.write("fisheye_model", 1)
    fs.release()
    cases.append((p, "`fisheye_model`"))
    p = tmp_path / "unknown.yaml"
    fs = cv2.FileStorage(str(p), cv2.FILE_STORAGE_WRITE)
    fs.write("image_width", W)
    fs.write("image_height", H)
    fs.write("camera_matrix", _opencv_K(OPENCV))
    fs.write("new_camera_matrix", _opencv_K(OPENCV))
    fs.release()
    cases.append((p, "'new_camera_matrix'"))
    p = tmp_path / "cameras.txt"
    p.write_text("1 THIN_PRISM_FISHEYE 320 240 1 2 3 4 5 6 7 8 9 10 11 12\n")
    cases.append((p, "THIN_PRISM_FISHEYE"))
    p = tmp_path / "two" / "cameras.txt"
    p.parent.mkdir()
    p.write_text("1 SIMPLE_PINHOLE 320 240 300 160 120\n2 SIMPLE_PINHOLE 320 240 310 160 120\n")
    cases.append((p, "`camera_id`"))
    js("opensfm_fisheye.json", {"c": {**_BROWN, "projection_type": "fisheye"}}, "'fisheye'")
    js("opensfm_two.json", {"a": _BROWN, "b": _BROWN}, "holds 2 cameras")
    js("opensfm_not_object.json", [{"cameras": {"c": 3}, "shots": {}}], "must be an object")
    js("opensfm_extra.json", {"c": {**_BROWN, "k4": 0.0}}, "'k4'")
    js("opensfm_missing.json", [{"cameras": {"c": {k: v for k, v in _BROWN.items() if k != "p2"}},
                                 "shots": {}}], "'p2'")
    cases.append((_jpeg(tmp_path / "nofocal.jpg", {}), "`FocalLengthIn35mmFilm`"))
    cases.append((_jpeg(tmp_path / "rotated.jpg", {"FocalLengthIn35mmFilm": 28}, orientation=6),
                  "`Orientation`"))
    p = tmp_path / "broken.json"
    p.write_text("{")
    cases.append((p, "not valid JSON"))

    def oty(name, d, expect):
        import yaml

        p = tmp_path / name
        p.write_text(yaml.safe_dump(d))
        cases.append((p, expect))

    oty("oty_fisheye.yaml", {"c": {**_OTY_BROWN, "type": "fisheye"}}, "'fisheye'")
    oty("oty_two.yaml", {"a": _OTY_BROWN, "b": _OTY_BROWN}, "holds 2 cameras")
    oty("oty_extra.yaml", {"c": {**_OTY_BROWN, "k4": 0.1}}, "'k4'")
    oty("oty_prism.yaml", {"c": {**_OTY_BROWN, "type": "opencv", "s1": 0.01}}, "s1")
    oty("oty_focal.yaml", {"c": {**_OTY_BROWN, "focal_len": [1, 2, 3]}}, "`focal_len`")
    cases.append((_dji_jpeg(tmp_path / "dewarp.jpg", dewarp="2020-01-02;400,398,3"),
                  "`drone-dji:DewarpData`"))
    oty("oty_portrait.yaml", {"c": {"type": "pinhole", "im_size": [300, 400], "focal_len": 0.8}},
        "ambiguous")
    oty("oty_size.yaml", {"c": {**_OTY_BROWN, "im_size": [400.5, 300]}}, "whole numbers")
    p = tmp_path / "tab.yaml"
    p.write_text("cam:\n\ttype: pinhole\n  im_size: [1, 2\n")
    cases.append((p, "not valid YAML at line 2"))
    return cases


def test_camera_bad_files_give_one_line_naming_the_file_and_the_key(tmp_path):
    cases = _bad_camera_files(tmp_path)
    assert len(cases) == 30
    assert_each_names_file_and_key(cases, read_camera_file)


def test_read_camera_top_level_or_under_camera(tmp_path):
    cam = Camera(400, 300, 500.0)
    p = tmp_path / "camera.json"
    p.write_text(json.dumps(cam.as_dict()))
    assert read_camera(p).as_dict() == cam.as_dict()
    p.write_text(json.dumps({"camera": cam.as_dict(), "note": "as data_synth writes it"}))
    assert read_camera(p).as_dict() == cam.as_dict()


@pytest.mark.parametrize("text, message", [
    (None, "camera.json` does not exist"),
    ("{width: 3", "camera.json` is not valid JSON"),
    (json.dumps({"height": 300, "focal_px": 500}), "camera.json` lacks 'width'"),
    (json.dumps({"width": 400, "height": 300}), "camera.json`: camera needs `focal_px`"),
])
def test_read_camera_bad_files_name_the_file(tmp_path, text, message):
    p = tmp_path / "camera.json"
    if text is not None:
        p.write_text(text)
    with pytest.raises(DataFileError, match=message):
        read_camera(p)
