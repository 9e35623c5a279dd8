"""Small planar test worlds: an ortho + flat DEM GeoTIFF pair and exact frames.

For flat terrain the perspective image of the ground plane is a homography of
the ortho, so ``cv2.warpPerspective`` renders an exact frame.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import rasterio
from rasterio.transform import from_origin

from aerial_ldp.camera import Camera, Pose, rotation_from_heading_pitch_roll
from aerial_ldp.geo.frame import LocalFrame

CRS = "EPSG:32610"
ORIGIN = np.array([570000.0, 4145000.0, 30.0])
GSD = 0.5
_CV_FROM_PKG = np.array([[1.0, 0.0, -0.5], [0.0, 1.0, -0.5], [0.0, 0.0, 1.0]])
_PKG_FROM_CV = np.array([[1.0, 0.0, 0.5], [0.0, 1.0, 0.5], [0.0, 0.0, 1.0]])


@dataclass
class Scene:
    ortho_path: Path
    dem_path: Path
    ortho: np.ndarray
    transform: object
    frame: LocalFrame
    camera: Camera


def texture(size: int, rng, *, periodic: bool = False) -> np.ndarray:
    """uint8 procedural imagery: rectangles and disks of random grey, blurred."""
    rng = np.random.default_rng(rng)
    img = np.full((size, size), 120, np.uint8)
    if periodic:
        # a lattice of identical crosses: every landmark has perfect rivals
        for y in range(10, size, 24):
            for x in range(10, size, 24):
                cv2.rectangle(img, (x, y), (x + 12, y + 3), 230, -1)
                cv2.rectangle(img, (x + 4, y - 4), (x + 7, y + 8), 30, -1)
        return cv2.GaussianBlur(img, (0, 0), 1.0)
    n = size * size // 400
    xy = rng.integers(0, size, (n, 2))
    wh = rng.integers(3, 25, (n, 2))
    grey = rng.integers(20, 235, n)
    for (x, y), (w, h), g in zip(xy, wh, grey):
        if rng.random() < 0.5:
            cv2.rectangle(img, (int(x), int(y)), (int(x + w), int(y + h)), int(g), -1)
        else:
            cv2.circle(img, (int(x), int(y)), int(w // 2 + 1), int(g), -1)
    img = cv2.GaussianBlur(img, (0, 0), 1.0)
    noise = cv2.GaussianBlur(rng.normal(0, 8, img.shape).astype(np.float32), (0, 0), 1.5)
    return np.clip(img + noise, 0, 255).astype(np.uint8)


def make_scene(tmp: Path, *, size: int = 800, seed: int = 0, periodic: bool = False,
               camera: Camera | None = None) -> Scene:
    ortho = texture(size, seed, periodic=periodic)
    transform = from_origin(ORIGIN[0] - size * GSD / 2, ORIGIN[1] + size * GSD / 2, GSD, GSD)
    ortho_path = Path(tmp) / "ortho.tif"
    with rasterio.open(ortho_path, "w", driver="GTiff", width=size, height=size, count=1,
                       dtype="uint8", crs=CRS, transform=transform) as ds:
        ds.write(ortho, 1)
    dem_size = int(size * GSD / 10) + 4
    dem_tf = from_origin(ORIGIN[0] - dem_size * 5, ORIGIN[1] + dem_size * 5, 10, 10)
    dem_path = Path(tmp) / "dem.tif"
    with rasterio.open(dem_path, "w", driver="GTiff", width=dem_size, height=dem_size, count=1,
                       dtype="float32", crs=CRS, transform=dem_tf) as ds:
        ds.write(np.full((dem_size, dem_size), ORIGIN[2], np.float32), 1)
    return Scene(ortho_path, dem_path, ortho, transform, LocalFrame(CRS, ORIGIN),
                 camera or Camera(400, 400, 400.0))


def true_pose(center=(0.0, 0.0, 240.0), hpr_deg=(30.0, 1.0, -1.5)) -> Pose:
    return Pose.from_center(rotation_from_heading_pitch_roll(np.radians(hpr_deg)), center)


def render(scene: Scene, pose: Pose) -> np.ndarray:
    """Exact frame of the flat scene (ground plane z = 0 in local ENU)."""
    cam = scene.camera
    u, v = np.meshgrid(np.linspace(0, cam.width, 11), np.linspace(0, cam.height, 11))
    pix = np.column_stack([u.ravel(), v.ravel()])
    rays = cam.bearings(pix) @ pose.R  # world directions
    c = pose.center
    s = -c[2] / rays[:, 2]
    ground = c + s[:, None] * rays
    crs = scene.frame.crs_from_enu(ground)
    inv = ~scene.transform
    col = inv.a * crs[:, 0] + inv.b * crs[:, 1] + inv.c
    row = inv.d * crs[:, 0] + inv.e * crs[:, 1] + inv.f
    H, _ = cv2.findHomography(pix, np.column_stack([col, row]), 0)
    H_cv = _CV_FROM_PKG @ H @ _PKG_FROM_CV
    return cv2.warpPerspective(scene.ortho, H_cv, (cam.width, cam.height),
                               flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP)
