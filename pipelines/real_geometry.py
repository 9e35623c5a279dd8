"""The truths and references the real pairs are built with (:mod:`pipelines.real_pairs`).

A true pose fitted to a source's own projection (:func:`fit_pose`), a frame
orthorectified on a DEM through any projection (the NGI collinearity, the
QuickBird RPC, an OpenSfM camera: :func:`orthorectify`) and a mosaic of
several frames' orthos (:func:`mosaic_ortho`), and the line of sight of a
reference's source image (:func:`line_of_sight`, which says how far a DEM
height error moves the truth of a landmark). Benchmark tools, not the
product's orthorectifier (:mod:`aerial_ldp.geo.ortho`, which takes this
package's cameras only).
"""

from __future__ import annotations

import cv2
import numpy as np
from affine import Affine
from pyproj import CRS

from aerial_ldp.camera import Camera, Pose
from aerial_ldp.geo.dem import sample_dem
from aerial_ldp.geo.frame import LocalFrame
from aerial_ldp.io.raster import Raster

__all__ = ["fit_pose", "orthorectify", "mosaic_ortho", "line_of_sight", "mosaic_line_of_sight"]


def fit_pose(project_crs, ground_crs: np.ndarray, frame: LocalFrame, camera: Camera):
    """True pose in ENU from the source's projection of CRS ground points.

    ``project_crs`` maps (N, 3) CRS points to (N, 2) package pixels. Returns
    (pose, RMS px).
    """
    uv = project_crs(ground_crs)
    inside = camera.contains(uv)
    X = frame.enu_from_crs(ground_crs[inside])
    uv = uv[inside]
    K = camera.K.copy()
    K[:2, 2] -= 0.5  # OpenCV's pixel centres are integers
    ok, rvec, tvec = cv2.solvePnP(X, uv - 0.5, K, None, flags=cv2.SOLVEPNP_EPNP)
    ok, rvec, tvec = cv2.solvePnP(X, uv - 0.5, K, None, rvec, tvec, useExtrinsicGuess=True,
                                  flags=cv2.SOLVEPNP_ITERATIVE)
    pose = Pose(cv2.Rodrigues(rvec)[0], tvec.ravel())
    rms = float(np.sqrt(np.mean(np.sum((camera.project(X, pose) - uv) ** 2, axis=1))))
    return pose, rms


def _ground_grid(bounds, gsd: float, dem: Raster | None, height: float | None):
    """(transform, x, y, z) of a north-up grid's cell centres; z NaN off the DEM."""
    x0, y0, x1, y1 = bounds
    w, h = int((x1 - x0) / gsd), int((y1 - y0) / gsd)
    tf = Affine(gsd, 0, x0, 0, -gsd, y1)
    cols, rows = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)
    x = tf.c + cols * gsd
    y = tf.f - rows * gsd
    z = (sample_dem(dem, x.ravel(), y.ravel()).reshape(h, w) if dem is not None
         else np.full((h, w), float(height)))
    return tf, x, y, z


def _resample(image: np.ndarray, project_crs, grid) -> np.ndarray:
    """``image`` sampled at the cells of ``grid`` (:func:`_ground_grid`); 0 where it has none."""
    _, x, y, z = grid
    h, w = z.shape
    z = z.ravel()
    uv = np.full((z.size, 2), np.nan)
    has_z = np.isfinite(z)  # DEM holes stay nodata
    uv[has_z] = project_crs(np.column_stack([x.ravel(), y.ravel(), z])[has_z])
    mx = (uv[:, 0] - 0.5).reshape(h, w).astype(np.float32)
    my = (uv[:, 1] - 0.5).reshape(h, w).astype(np.float32)
    bad = ~np.isfinite(mx) | ~np.isfinite(my)
    mx[bad] = my[bad] = -1e6
    out = cv2.remap(image.astype(np.float32), mx, my, cv2.INTER_LINEAR,
                    borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    return np.clip(out, 0, 255).astype(np.uint8) if image.dtype == np.uint8 else out


def orthorectify(image: np.ndarray, project_crs, dem: Raster | None, height: float | None,
                 bounds, gsd: float, crs: CRS, path: str) -> Raster:
    """North-up ortho of ``image`` on the DEM through ``project_crs`` (CRS -> package pixels).

    Pixels whose source falls outside the image are 0 (nodata).
    """
    grid = _ground_grid(bounds, gsd, dem, height)
    return Raster(_resample(image, project_crs, grid), grid[0], crs, path, 0)


def mosaic_ortho(images, projectors, centres_crs, dem: Raster, bounds, gsd: float, crs: CRS,
                 path: str) -> tuple[Raster, np.ndarray]:
    """One ortho of several frames: each cell from the frame that sees it nearest to vertically.

    ``projectors[k]`` maps CRS points to ``images[k]``'s package pixels and
    ``centres_crs[k]`` is that frame's camera centre in the CRS. The
    steepest view of a cell (the smallest angle between the ray to the
    camera and the vertical) is the one least displaced by what the DSM
    does not model, as an orthophoto mosaic chooses its seams; cells no
    frame sees are 0 (nodata). Returns the ortho and the (H, W) index of
    each cell's frame (-1: none).
    """
    grid = _ground_grid(bounds, gsd, dem, None)  # the cells and their heights, once
    ground = np.stack(grid[1:])
    best = np.full(ground.shape[1:], -np.inf)
    out = np.zeros(ground.shape[1:], np.uint8)
    source = np.full(ground.shape[1:], -1, np.int8)
    for k, (image, project, centre) in enumerate(zip(images, projectors, centres_crs,
                                                     strict=True)):
        data = _resample(image, project, grid)
        ray = np.asarray(centre, float)[:, None, None] - ground
        steep = ray[2] / np.linalg.norm(ray, axis=0)  # cos of the ray's angle to the vertical
        take = (data > 0) & (steep > best)
        out[take] = data[take]
        best[take] = steep[take]
        source[take] = k
    return Raster(out, grid[0], crs, path, 0), source


def line_of_sight(project_crs, points_crs: np.ndarray, iterations: int = 3) -> np.ndarray:
    """(N, 3) CRS step along the source image's ray through each point, per metre up.

    The displacement ``d`` with ``d_z = 1`` and ``project_crs(X + d) ==
    project_crs(X)``: where the feature an ortho shows at ``X`` really is if
    the DEM under it is one metre too low. An ortho made through
    ``project_crs`` on a DEM places a feature on its source ray; an error
    ``dh`` of the DEM's height moves the feature's true ground position by
    ``dh * d``, which a frame seen from elsewhere shows as a shift along its
    epipolar line (the projection of that ray), never across it. Any
    projection (pinhole, RPC), by Newton steps on finite differences.
    """
    X = np.asarray(points_crs, float)
    u0 = project_crs(X)
    d = np.zeros_like(X)
    d[:, 2] = 1.0
    for _ in range(iterations):
        base = X + d
        u = project_crs(base)
        J = np.stack([project_crs(base + step) - u for step in np.eye(3)[:2]], axis=-1)
        ok = np.isfinite(J).all(axis=(1, 2)) & (np.abs(np.linalg.det(np.nan_to_num(J))) > 1e-12)
        dxy = np.full((len(X), 2), np.nan)
        dxy[ok] = np.linalg.solve(J[ok], (u0 - u)[ok][..., None])[..., 0]
        d[:, :2] += dxy
    return d


def mosaic_line_of_sight(projectors, source: np.ndarray, transform: Affine):
    """:func:`line_of_sight` of a mosaic (:func:`mosaic_ortho`): each point
    through the frame its cell was taken from (NaN where none)."""
    inv = ~transform

    def los(points_crs: np.ndarray) -> np.ndarray:
        X = np.asarray(points_crs, float)
        col, row = inv * (X[:, 0], X[:, 1])
        r, c = np.floor(row).astype(int), np.floor(col).astype(int)
        inside = (r >= 0) & (c >= 0) & (r < source.shape[0]) & (c < source.shape[1])
        k = np.full(len(X), -1)
        k[inside] = source[r[inside], c[inside]]
        d = np.full_like(X, np.nan)
        for i, project in enumerate(projectors):
            sel = k == i
            if sel.any():
                d[sel] = line_of_sight(project, X[sel])
        return d
    return los
