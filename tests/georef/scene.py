"""A tiny synthetic batch for the georeferencing tests (no renderer needed).

A gently rolling DEM GeoTIFF in UTM 10N, a landmark database of points on
it (blank chips), a 400 x 400 px camera, noise frames and a nav file whose
priors are the true poses; :func:`fake_match_frame` stands in for the
correlator: it projects the landmarks through the prior (= truth) with 0.3 px
noise and plants 20 % gross errors, so the pipeline's plumbing is tested in
milliseconds per frame.
"""

from __future__ import annotations

import json
import zlib
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import rasterio
from affine import Affine
from pyproj import CRS

from aerial_ldp.camera import Camera, Pose, rotation_from_heading_pitch_roll
from aerial_ldp.frontend.database import LandmarkDatabase
from aerial_ldp.frontend.match import Matches
from aerial_ldp.frontend.predict import NavPrior
from aerial_ldp.geo.frame import LocalFrame

CRS_UTM = "EPSG:32610"
ORIGIN = np.array([570000.0, 4145000.0, 30.0])
MATCHER = "tests.georef.scene:fake_match_frame"


def dem_heights(x, y):
    return 30.0 + 8.0 * np.sin((x - ORIGIN[0]) / 300.0) * np.cos((y - ORIGIN[1]) / 400.0)


@dataclass
class Scene:
    root: Path
    frames: list[Path]
    camera: Path
    nav: Path
    landmarks: Path
    dem: Path
    truth: Path
    poses: dict[str, Pose]
    local: LocalFrame


def write_dem(path: Path, crs=CRS_UTM, cell=10.0, half=1500.0) -> Path:
    n = int(2 * half / cell)
    x0, y1 = ORIGIN[0] - half, ORIGIN[1] + half
    xs = x0 + (np.arange(n) + 0.5) * cell
    ys = y1 - (np.arange(n) + 0.5) * cell
    X, Y = np.meshgrid(xs, ys)
    h = dem_heights(X, Y).astype(np.float32)
    with rasterio.open(path, "w", driver="GTiff", width=n, height=n, count=1, dtype="float32",
                       crs=crs, transform=Affine(cell, 0, x0, 0, -cell, y1)) as dst:
        dst.write(h, 1)
    return path


def make_scene(root, n_frames: int = 3, seed: int = 0, size: int = 400) -> Scene:
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    local = LocalFrame(CRS_UTM, ORIGIN)
    dem = write_dem(root / "dem.tif")
    # landmarks on the DEM over the flight area
    xy = ORIGIN[:2] + rng.uniform(-700, 700, (300, 2))
    xyz = np.column_stack([xy, dem_heights(xy[:, 0], xy[:, 1])])
    chip_affine = np.tile(np.array([[0.5, 0, 0], [0, -0.5, 0], [0, 0, 0]], float), (len(xyz), 1, 1))
    chip_affine[:, :, 2] = xyz
    db = LandmarkDatabase([f"lm{i:03d}" for i in range(len(xyz))], xyz, CRS.from_user_input(CRS_UTM),
                          np.zeros((len(xyz), 8, 8), np.uint8), chip_affine, 0.5, 1.0, 1.0)
    landmarks = db.save(root / "landmarks.geojson")
    camera = Camera(size, size, float(size))
    cam_path = root / "camera.json"
    cam_path.write_text(json.dumps(camera.as_dict()))
    frames, nav, truth, poses = [], [], [], {}
    for k in range(n_frames):
        name = f"frame_{k:03d}"
        center = np.array([-150.0 + 150.0 * k, 20.0 * k, 1000.0])
        hpr = np.radians([90.0 + 3 * k, 1.0, -1.0])
        pose = Pose.from_center(rotation_from_heading_pitch_roll(hpr), center)
        poses[name] = pose
        img = (rng.random((size, size)) * 255).astype(np.uint8)
        path = root / f"{name}.png"
        cv2.imwrite(str(path), img)
        frames.append(path)
        nav.append({"name": f"{name}.png", "center_enu": center.tolist(),
                    "hpr_deg": np.degrees(hpr).tolist(), "sigma_center_m": 10.0,
                    "sigma_hpr_deg": 1.0})
        truth.append({"name": name, "R": pose.R.tolist(), "t": pose.t.tolist()})
    nav_path = root / "nav.json"
    nav_path.write_text(json.dumps({"local_frame": local.as_dict(), "frames": nav}))
    truth_path = root / "truth.json"
    truth_path.write_text(json.dumps({"frames": truth}))
    return Scene(root, frames, cam_path, nav_path, landmarks, dem, truth_path, poses, local)


def fake_match_frame(frame_image, camera, prior, database, frame, *, options=None) -> Matches:
    """Project the landmarks through the prior (the truth here), add noise and gross errors."""
    X = database.points_enu(frame)
    uv = camera.project(X, prior.pose)
    keep = np.all(np.isfinite(uv), axis=1) & camera.contains(np.nan_to_num(uv, nan=-1), margin=5)
    X, uv, ids = X[keep], uv[keep], database.ids[keep]
    rng = np.random.default_rng(zlib.crc32(prior.center_enu.tobytes()))
    uv = uv + rng.normal(0, 0.3, uv.shape)
    gross = rng.random(len(uv)) < 0.2
    uv[gross] = rng.uniform(20, camera.width - 20, (gross.sum(), 2))
    n = len(uv)
    return Matches(ids, X, uv, np.full(n, 0.5), np.full(n, 0.9), np.zeros(n), uv.copy())


def slow_match_frame(frame_image, camera, prior, database, frame, *, options=None) -> Matches:
    """:func:`fake_match_frame` that takes a second, so a test can kill the batch mid-run."""
    import time

    time.sleep(1.0)
    return fake_match_frame(frame_image, camera, prior, database, frame, options=options)


# the navigation of `lagging_match_frame`'s frames lies this far from the truth (ENU, m)
NAV_LAG_M = np.array([60.0, 0.0, 0.0])


def lagging_match_frame(frame_image, camera, prior, database, frame, *, options=None) -> Matches:
    """`fake_match_frame` for a navigation ``NAV_LAG_M`` off the truth: the landmarks
    are seen where the true pose (the prior moved back) puts them."""
    true = NavPrior(prior.center_enu - NAV_LAG_M, prior.hpr, prior.sigma_center_m,
                    prior.sigma_hpr_rad)
    return fake_match_frame(frame_image, camera, true, database, frame, options=options)

