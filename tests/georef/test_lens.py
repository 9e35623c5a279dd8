"""Real lenses end to end (issue 12): flights rendered through distorted lenses, georeferenced.

One small world (1100 x 480 m, a town), one landmark database, and three
8-frame flights of 400 x 400 px frames from 244 m, rendered through a
pinhole, COLMAP OPENCV (k1 = -0.15, k2 = 0.05, p1 = 1e-3, p2 = -1e-3) and
RADIAL (k1 = -0.12, k2 = 0.03) lens, all with the same poses and priors.
"""

from __future__ import annotations

import json

import cv2
import numpy as np
import pycolmap
import pytest
import rasterio

from aerial_ldp.camera import FEET, Camera
from aerial_ldp.frontend import LandmarkOptions, select_landmarks
from aerial_ldp.io.raster import read_frame_bands, read_raster
from data_synth.flight import make_flight
from data_synth.imagery import SceneOptions
from data_synth.world import make_world
from aerial_ldp.georef import GeorefOptions, georef_batch

LENSES = {
    "pinhole": Camera(400, 400, 400.0),
    "opencv": Camera.from_colmap("OPENCV", 400, 400, [400.0, 400.0, 200.0, 200.0, -0.15, 0.05,
                                                      1e-3, -1e-3]),
    "radial": Camera.from_colmap("RADIAL", 400, 400, [400.0, 200.0, 200.0, -0.12, 0.03]),
}


@pytest.fixture(scope="module")
def lens_flights(tmp_path_factory):
    root = tmp_path_factory.mktemp("lens")
    world = make_world(root / "world", size_m=(1100.0, 480.0), relief_m=20.0, seed=4,
                       scene=SceneOptions(town_fraction=0.3))
    db = select_landmarks(read_raster(world.ortho_path), read_raster(world.dem_path),
                          options=LandmarkOptions(count=400, min_distance_px=24, max_relief_m=3.0))
    landmarks = db.save(root / "db" / "landmarks")
    flights = {name: make_flight(world, root / name, frames=8, heading_deg=90.0,
                                 altitude_m=4000 * FEET / 5, camera=cam, nav_sigma_m=6.0,
                                 nav_sigma_deg=1.0, seed=1)
               for name, cam in LENSES.items()}
    return root, world, landmarks, flights


def run_batch(frames, *, landmarks, camera, nav, out_dir, dem=None, **options):
    return georef_batch(frames, landmarks=landmarks, camera=camera, nav=nav, out_dir=out_dir,
                        dem=dem, options=GeorefOptions(**options), progress=False)


def _run(root, landmarks, flight, camera_file, out, n=None, dem=None, nav=None, **options):
    frames = [flight.out_dir / name for name in flight.names[:n]]
    return run_batch(frames, landmarks=landmarks, camera=camera_file,
                     nav=nav or flight.out_dir / "nav.json", out_dir=root / out, dem=dem,
                     write_ortho=dem is not None, write_gcps_tiff=dem is not None, **options)


def _centre_errors(summary, flight) -> np.ndarray:
    truth = {n: p.center for n, p in zip(flight.names, flight.poses)}
    return np.array([np.linalg.norm(np.array(r.center["enu"]) - truth[r.image.split("/")[-1]])
                     if r.ok else np.inf for r in summary.records])


def _camera_json(path, camera):
    path.write_text(json.dumps(camera.as_dict()))
    return path


def test_distorted_flights_georeference_as_accurately_as_the_pinhole_one(lens_flights):
    root, world, landmarks, flights = lens_flights
    rms, solved = {}, {}
    for name, fl in flights.items():
        s = _run(root, landmarks, fl, fl.out_dir / "camera.json", f"out_{name}")
        assert s.ok, [r.reason for r in s.records]
        rms[name] = float(np.sqrt(np.mean(_centre_errors(s, fl) ** 2)))
        if name != "pinhole":  # the same frames with the distortion dropped from the camera file
            s0 = _run(root, landmarks, fl, _camera_json(root / f"{name}_nodist.json",
                                                        LENSES[name].pinhole), f"out_{name}_0")
            e0 = _centre_errors(s0, fl)
            solved[name] = int(np.isfinite(e0).sum())
            rms[f"{name} without distortion"] = float(np.sqrt(np.mean(e0[np.isfinite(e0)] ** 2)))
    print("centre error rms (m):", {k: round(v, 4) for k, v in rms.items()},
          "frames solved without the distortion (of 8):", solved)
    for name in ("opencv", "radial"):
        # measured: pinhole 0.126 m, opencv 0.139 m, radial 0.146 m (with each landmark's
        # height uncertainty in its weight; before, 0.140, 0.146 and 0.151 m: all three
        # better now, the pinhole one the most)
        assert rms[name] <= 1.2 * rms["pinhole"], rms
        assert rms[f"{name} without distortion"] > 5.0 * rms[name], rms


def test_a_distorted_flight_with_an_approximate_camera_is_adjusted_to_honest_poses(lens_flights):
    # the OPENCV flight (k1 -0.15) with only its pinhole, as a frame's EXIF focal length gives
    # it: held exact the poses are metres off at decimetres of standard deviation; with the
    # camera uncertain (3 % focal length, 8 px principal point, k1 and k2 0.1, p1 and p2
    # 0.002: an EXIF camera's default) RANSAC/LD widens the corners' tolerance by k1's sigma, each pass adjusts the
    # camera, and the poses are near the truth with standard deviations that cover them
    root, world, landmarks, flights = lens_flights
    fl = flights["opencv"]
    pinhole = _camera_json(root / "opencv_pinhole.json", LENSES["opencv"].pinhole)
    truth = {n: p.center for n, p in zip(fl.names, fl.poses)}
    got = {}
    uncertain = {"focal_rel": 0.03, "principal_point_px": 8.0, "k1": 0.1, "k2": 0.1,
                 "tangential": 0.002}
    for label, sigma in (("exact", None), ("uncertain", uncertain)):
        s = _run(root, landmarks, fl, pinhole, f"out_approx_{label}", camera_sigma=sigma)
        ok = [r for r in s.records if r.ok]
        err = np.array([np.array(r.center["enu"]) - truth[r.image.split("/")[-1]] for r in ok])
        std = np.array([[r.std[k] for k in "XYZ"] for r in ok])
        got[label] = len(ok), err, std, ok
    n, err, std, _ = got["exact"]
    assert np.sum(np.any(np.abs(err) > 3 * std, axis=1)) >= n // 2  # false poses
    n, err, std, ok = got["uncertain"]
    assert n == 8 and np.all(np.abs(err) < 3 * std), (err, std)
    # across the ground within metres; in height as well as a focal length known to 3 %
    # allows over gentle relief (the standard deviations say so: 5-7 m at 244 m)
    assert np.sqrt(np.mean(np.sum(err[:, :2] ** 2, axis=1))) < 2.0, err
    # the adjusted camera found the lens's radial distortion
    k1 = [r.stats["camera_fit"]["correction"]["k1"] for r in ok]
    assert np.all(np.abs(np.array(k1) + 0.15) < 0.05), k1
    assert all(r.camera["model"] == "OPENCV" for r in ok)


def test_distorted_flight_outputs_use_the_real_lens(lens_flights):
    root, world, landmarks, flights = lens_flights
    fl = flights["opencv"]
    s = _run(root, landmarks, fl, fl.out_dir / "camera.json", "out_opencv_dem", n=2,
             dem=world.dem_path, compare_colmap=True)
    assert s.ok
    # pycolmap, given the same undistorted matches, finds the same pose
    rows = json.loads((root / "out_opencv_dem" / "compare_colmap.json").read_text())["rows"]
    assert all(row["colmap_ok"] and row["jaccard"] >= 0.9 for row in rows), rows
    assert all(row["colmap_position_error_m"] < 2.0 for row in rows), rows
    r = s.records[0]
    # the GCP GeoTIFF keeps the raw (distorted) pixels; they reproject through the lens
    with rasterio.open(root / "out_opencv_dem" / r.outputs["gcps_tiff"]) as src:
        gcps, _ = src.gcps
    raw = np.array([[g.col, g.row] for g in gcps])
    cons = r.consensus_matches()
    np.testing.assert_allclose(raw, [m.pixel for m in cons], atol=1e-6)
    assert r.residual_rms_px < 1.0
    # the COLMAP export carries the OPENCV model; pycolmap reads it back
    rec = pycolmap.Reconstruction(str(root / "out_opencv_dem" / "colmap"))
    cam = next(iter(rec.cameras.values()))
    assert cam.model.name == "OPENCV"
    np.testing.assert_allclose(cam.params, LENSES["opencv"].params)
    assert rec.compute_mean_reprojection_error() < 1.0
    # the footprint follows the distorted border rays: barrel distortion widens it
    fp = json.loads((root / "out_opencv_dem" / r.outputs["footprint"]).read_text())
    assert fp["properties"]["area_m2"] > 1.1 * (244.0 * 400 / 400) ** 2


def test_every_camera_file_format_gives_the_same_poses(lens_flights, tmp_path):
    root, world, landmarks, flights = lens_flights
    fl = flights["opencv"]
    cam = LENSES["opencv"]
    K = cam.K.copy()
    K[:2, 2] -= 0.5  # OpenCV's pixel origin
    files = {"camera.json": _camera_json(tmp_path / "camera.json", cam)}
    files["opencv.json"] = tmp_path / "opencv.json"
    files["opencv.json"].write_text(json.dumps({"width": 400, "height": 400,
                                                "camera_matrix": K.tolist(),
                                                "dist_coeffs": cam.distortion.tolist()}))
    files["calib.yaml"] = tmp_path / "calib.yaml"
    fs = cv2.FileStorage(str(files["calib.yaml"]), cv2.FILE_STORAGE_WRITE)
    fs.write("image_width", 400)
    fs.write("image_height", 400)
    fs.write("camera_matrix", K)
    fs.write("distortion_coefficients", cam.distortion.reshape(-1, 1))
    fs.release()
    files["cameras.txt"] = tmp_path / "cameras.txt"
    files["cameras.txt"].write_text("1 OPENCV 400 400 " + " ".join(f"{v:.17g}" for v in cam.params))
    poses = {}
    for label, path in files.items():
        s = _run(root, landmarks, fl, path, f"fmt_{label}", n=3)
        assert s.ok, label
        poses[label] = np.array([r.center["enu"] for r in s.records])
    for label, c in poses.items():
        np.testing.assert_allclose(c, poses["camera.json"], atol=1e-9, err_msg=label)


def test_every_navigation_source_gives_the_same_poses(lens_flights, tmp_path):
    # The OPENCV flight's first 3 frames as a drone writes them: JPEG with EXIF GPS and
    # DJI gimbal XMP; the same priors also as nav.json (UTM), nav.json (lon/lat) and geo.txt.
    from pyproj import Transformer

    from data_synth.exif import write_exif_jpeg

    root, world, landmarks, flights = lens_flights
    fl = flights["opencv"]
    nav = json.loads((fl.out_dir / "nav.json").read_text())
    entries = nav["frames"][:3]
    crs = nav["crs"]
    to_ll = Transformer.from_crs(crs, "EPSG:4979", always_xy=True)
    frames = []
    for e in entries:
        image = cv2.imread(str(fl.out_dir / e["frame"]), cv2.IMREAD_UNCHANGED)
        lonlat = np.array(to_ll.transform(*e["center_crs"]))
        hpr = [e["heading_deg"], e["pitch_deg"], e["roll_deg"]]
        frames.append(write_exif_jpeg(tmp_path / (e["frame"].rsplit(".", 1)[0] + ".jpg"), image,
                                      lonlat, hpr_deg=hpr, quality=95))
        e["lonlat"] = lonlat.tolist()
    sources = {"nav.json": fl.out_dir / "nav.json"}
    ll = [{"frame": e["frame"], "center_crs": e["lonlat"], "heading_deg": e["heading_deg"],
           "pitch_deg": e["pitch_deg"], "roll_deg": e["roll_deg"]} for e in entries]
    sources["nav.json lon/lat"] = tmp_path / "nav_lonlat.json"
    sources["nav.json lon/lat"].write_text(json.dumps({
        "crs": "EPSG:4979", "sigma_center_m": [6.0] * 3, "sigma_attitude_deg": [1.0] * 3,
        "frames": ll}))
    sources["geo.txt"] = tmp_path / "geo.txt"
    sources["geo.txt"].write_text(crs + "\n" + "".join(
        f"{e['frame']} {' '.join(f'{v:.6f}' for v in e['center_crs'])} {e['heading_deg']:.9f} "
        f"{e['pitch_deg']:.9f} {e['roll_deg']:.9f} 6 6\n" for e in entries))
    sources["EXIF + XMP"] = None
    centres = {}
    for label, src in sources.items():
        s = run_batch(frames, landmarks=landmarks, camera=fl.out_dir / "camera.json", nav=src,
                      out_dir=tmp_path / f"out_{label}", write_ortho=False,
                      write_gcps_tiff=False, nav_sigma_m=6.0, nav_sigma_deg=1.0)
        assert s.ok, (label, [r.reason for r in s.records])
        centres[label] = np.array([r.center["crs"] for r in s.records])
    truth = np.array([p.center for p in fl.poses[:3]])
    err = np.linalg.norm(np.array([r for r in centres["nav.json"]]) -
                         world.frame.crs_from_enu(truth), axis=1)
    assert np.all(err < 2.0), err
    # the priors agree to millimetres (EXIF rationals); the poses to a centimetre
    for label, c in centres.items():
        np.testing.assert_allclose(c, centres["nav.json"], atol=1e-2, err_msg=label)


def test_a_frame_whose_exif_gives_no_prior_fails_alone(lens_flights, tmp_path):
    # navigation from the frames' own EXIF: a zero-byte file and a JPEG without the DJI
    # XMP attitude each fail with their reason; the batch goes on with the others
    from pyproj import Transformer

    from data_synth.exif import write_exif_jpeg

    root, world, landmarks, flights = lens_flights
    fl = flights["opencv"]
    nav = json.loads((fl.out_dir / "nav.json").read_text())
    to_ll = Transformer.from_crs(nav["crs"], "EPSG:4979", always_xy=True)
    frames = []
    for k, e in enumerate(nav["frames"][:3]):
        image = cv2.imread(str(fl.out_dir / e["frame"]), cv2.IMREAD_UNCHANGED)
        hpr = [e["heading_deg"], e["pitch_deg"], e["roll_deg"]] if k != 2 else None
        frames.append(write_exif_jpeg(tmp_path / f"f{k}.jpg", image,
                                      np.array(to_ll.transform(*e["center_crs"])), hpr_deg=hpr))
    frames[1].write_bytes(b"")
    s = run_batch(frames, landmarks=landmarks, camera=fl.out_dir / "camera.json", nav=None,
                  out_dir=tmp_path / "out", write_ortho=False, write_gcps_tiff=False,
                  nav_sigma_m=6.0, nav_sigma_deg=1.0)
    got = {r.frame: r for r in s.records}
    assert not s.ok and got["f0"].ok and not got["f1"].ok and not got["f2"].ok
    assert "f1.jpg" in got["f1"].reason
    assert "frame `f2` has no attitude" in got["f2"].reason and "--nav" in got["f2"].reason
    assert f"`{frames[2]}`" in got["f2"].reason            # the frame's own file, not its folder
    manifest = json.loads((tmp_path / "out" / "manifest.json").read_text())
    assert manifest["counts"]["failed"] == 2
    # and when no frame has one, the batch says so at once, naming the first reason
    with pytest.raises(Exception, match=r"no frame has a usable navigation record \(2 frames\); "
                                        r"the first: image `.*f1.jpg` cannot be read"):
        run_batch(frames[1:], landmarks=landmarks, camera=fl.out_dir / "camera.json", nav=None,
                  out_dir=tmp_path / "none", write_ortho=False, nav_sigma_m=6.0,
                  nav_sigma_deg=1.0)


def test_rgb_16_bit_frames_stay_16_bit_rgb_in_the_outputs(lens_flights, tmp_path):
    import tifffile

    root, world, landmarks, flights = lens_flights
    fl = flights["radial"]
    img = read_frame_bands(fl.out_dir / fl.names[0]).astype(np.uint16)
    rgb = (img[..., :3] if img.ndim == 3 else np.stack([img] * 3, axis=-1)) * np.uint16(257)
    frame = tmp_path / fl.names[0]
    tifffile.imwrite(frame, rgb, photometric="rgb")
    s = run_batch([frame], landmarks=landmarks, camera=fl.out_dir / "camera.json",
                  nav=fl.out_dir / "nav.json", out_dir=tmp_path / "out", dem=world.dem_path)
    assert s.ok, s.records[0].reason
    r = s.records[0]
    for key in ("gcps_tiff", "ortho"):
        with rasterio.open(tmp_path / "out" / r.outputs[key]) as src:
            assert src.count == 3 and src.dtypes == ("uint16",) * 3, key
            assert int(src.read(1).max()) > 255, key
    with rasterio.open(tmp_path / "out" / r.outputs["gcps_tiff"]) as src:
        np.testing.assert_array_equal(np.moveaxis(src.read(), 0, -1), rgb)


def test_priors_far_from_the_landmarks_are_refused_at_once(lens_flights, tmp_path):
    root, world, landmarks, flights = lens_flights
    fl = flights["pinhole"]
    nav = json.loads((fl.out_dir / "nav.json").read_text())
    for e in nav["frames"]:
        e["center_crs"][0] += 50000.0  # another site, 50 km east
    path = tmp_path / "nav.json"
    path.write_text(json.dumps(nav))
    with pytest.raises(ValueError, match="no prior centre lies within .* of the landmark database"):
        run_batch([fl.out_dir / fl.names[0]], landmarks=landmarks, camera=fl.out_dir / "camera.json",
                  nav=path, out_dir=tmp_path / "out")
