"""Exact perspective rendering of a frame over a world's surface model and ortho.

For every pixel the ray through its centre (pixel centres at (i + 0.5, j + 0.5),
docs/conventions.md) is intersected with the bilinear DEM surface -- the
first crossing, so tall buildings and ridges occlude what lies behind them --
and the ortho is sampled there with ``cv2.remap``.

How it stays exact and fast (all rays together, numpy):

* **CRS from ENU along a ray.** The map from local ENU to (DEM column, DEM
  row, ellipsoidal height) is fitted once per world by a quadratic polynomial
  (pyproj supplies the samples; the residual over a few km is < 1 mm, checked
  and recorded). Along a ray ``P(s) = C + s d`` (``s`` = depth along the optical
  axis) each coordinate is then an exact quadratic in ``s`` with per-ray
  coefficients, so one DEM look-up costs a few multiply-adds.
* **Safe marching.** Max-filtered copies of the DEM (windows of 1, 4, 16, 64,
  256 cells) bound the terrain around the ray; the ray jumps as far as the best
  bound allows without touching it (cone stepping on a max pyramid), and
  otherwise advances by half a DEM cell horizontally, testing the bilinear
  surface -- so features of a cell or more are not skipped (a ray that only
  grazes the surface for less than half a cell can miss the graze: silhouette
  pixels, docs/data_synth.md).
* **Coarse to fine.** Rays on a coarse pixel grid are marched from the top of
  the terrain; each full-resolution ray then starts just above the lowest hit
  depth of its coarse neighbourhood (a ray that starts under the surface falls
  back to the full march).
* **Refinement.** The bracket is narrowed by Illinois regula falsi on the
  exact bilinear surface until the ray is within 1 mm (height) of it, or the
  bracket spans under 1/64 cell. Marching samples the DEM with
  ``cv2.remap`` bilinear (weights quantised to 1/32 cell, enough to find the
  crossing); the refinement uses exact corner look-ups and float32 weights.

References
----------
Fischler & Bolles (1981), Sec. IV.E: the frames the landmarks are correlated
against (2000 x 2000 px, 6 in lens, 4,000 ft).
"""


from __future__ import annotations

import cv2
import numpy as np

from aerial_ldp.camera import Camera, Pose
from aerial_ldp.errors import InputError
# the surface model and the ray tracing live in their own modules; their names
# stay importable from here
from data_synth._raytrace import (FINE_LEVELS, RayHits, _trace_frame,  # noqa: F401
                                  ground_points, trace_pixels)
from data_synth._surface_model import FitReport, _Prepared, _prepare, fit_report  # noqa: F401
from data_synth.world import World

__all__ = ["render_frame", "trace_pixels", "ground_points", "fit_report", "RayHits", "FitReport"]


def _blurred_ortho(prep: _Prepared, world: World, sigma: float) -> np.ndarray:
    if sigma < 0.3:
        return world.ortho
    key = round(sigma, 1)
    if key not in prep.blurred:
        prep.blurred.clear()
        prep.blurred[key] = cv2.GaussianBlur(world.ortho, (0, 0), key)
    return prep.blurred[key]


def render_frame(world: World, camera: Camera, pose: Pose, *, effects=None, rng=None,
                 return_hits: bool = False):
    """Render the frame a camera at ``pose`` sees over ``world``.

    Parameters
    ----------
    world : World
        Ortho + surface model.
    camera : Camera
        Pinhole camera (``Camera.aerial_default()``: 2000 x 2000 px, f = 2000 px).
    pose : Pose
        ``cam_from_world`` in the world's local ENU frame (``world.frame``).
    effects : data_synth.effects.Effects, optional
        Sensor and scene effects (noise, blur, vignetting, exposure, sun); None
        renders the clean frame.
    rng : seed or Generator
        For the random parts of ``effects`` (noise).
    return_hits : bool
        Also return the :class:`RayHits` of every pixel (row-major).

    Returns
    -------
    image : (H, W) or (H, W, 3) uint8 array
        Gray or RGB as the ortho; pixels whose ray misses the world are 0.
    hits : RayHits, only if ``return_hits``

    References
    ----------
    Fischler & Bolles (1981), Sec. IV.E.
    """
    if not isinstance(world, World):
        raise InputError(f"`world` must be a data_synth World, got {type(world).__name__}")
    if not isinstance(camera, Camera):
        raise InputError(f"`camera` must be an aerial_ldp.Camera, got {type(camera).__name__}")
    if not isinstance(pose, Pose):
        raise InputError(f"`pose` must be an aerial_ldp.Pose, got {type(pose).__name__}")
    prep = _prepare(world)
    hits = _trace_frame(world, camera, pose)
    H, W = camera.height, camera.width
    col = hits.dem_index[:, 0]
    row = hits.dem_index[:, 1]
    A = prep.ortho_from_dem
    ox = (A[0, 0] * col + A[0, 1] * row + A[0, 2]).reshape(H, W)
    oy = (A[1, 0] * col + A[1, 1] * row + A[1, 2]).reshape(H, W)
    ox = np.where(np.isfinite(ox), ox, -10.0).astype(np.float32)
    oy = np.where(np.isfinite(oy), oy, -10.0).astype(np.float32)
    # anti-aliasing: blur the ortho to the frame's median footprint per pixel
    scale = _median_scale(ox, oy)
    ortho = _blurred_ortho(prep, world, 0.5 * np.sqrt(max(scale**2 - 1.0, 0.0)))
    img = cv2.remap(ortho, ox, oy, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    if effects is not None:
        from data_synth.effects import apply_effects
        img = apply_effects(img, effects, world=world, camera=camera, hits=hits,
                            rng=np.random.default_rng(rng))
    return (img, hits) if return_hits else img


def _median_scale(ox: np.ndarray, oy: np.ndarray) -> float:
    """Median ortho pixels per frame pixel (from finite differences)."""
    dx = np.hypot(np.diff(ox[::16, ::16], axis=1), np.diff(oy[::16, ::16], axis=1)) / 16
    dx = dx[(dx > 0) & (dx < 1e3)]
    return float(np.median(dx)) if dx.size else 1.0
