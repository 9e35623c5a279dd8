"""Scene and sensor effects between the ortho and a frame.

Applied in this order (``apply_effects``):

1. **sun** (scene): the ortho was shaded by its own sun (``world.meta['sun']``);
   the frame is re-lit by the ratio of Lambertian shadings of the surface model
   (terrain, roofs) under the new and the old sun. Cast shadows painted in the
   ortho do not move (a documented limit).
2. **exposure** (sensor): ``I' = 255 * (gain * I / 255) ** gamma + offset``.
3. **vignetting**: ``cos^4`` fall-off of the off-axis angle, scaled so the
   corners lose ``vignetting`` of their brightness.
4. **blur**: Gaussian PSF ``blur_sigma_px`` and optional linear motion blur
   ``motion_px`` along ``motion_deg`` (image x axis = 0, clockwise).
5. **noise**: Gaussian read noise ``noise_sigma`` DN plus shot noise of variance
   ``shot_gain * I``; then rounding to uint8.

``Effects()`` is the clean frame (every effect off); ``Effects.realistic()`` a
typical aerial frame.

References
----------
Fischler & Bolles (1981), Sec. IV.E: the correlator must cope with the ortho and
the frame differing in light, focus and noise.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import cv2
import numpy as np

from aerial_ldp.errors import InputError

__all__ = ["Effects", "apply_effects", "relight_ratio"]


@dataclass(frozen=True)
class Effects:
    """Switches and strengths of the frame effects (all off by default)."""

    sun_azimuth_deg: float | None = None
    sun_elevation_deg: float = 45.0
    exposure_gain: float = 1.0
    gamma: float = 1.0
    offset: float = 0.0
    vignetting: float = 0.0
    blur_sigma_px: float = 0.0
    motion_px: float = 0.0
    motion_deg: float = 0.0
    noise_sigma: float = 0.0
    shot_gain: float = 0.0

    def __post_init__(self) -> None:
        for name in ("exposure_gain", "gamma"):
            if not getattr(self, name) > 0:
                raise InputError(f"`{name}` must be positive, got {getattr(self, name)!r}")
        for name in ("vignetting",):
            if not 0 <= getattr(self, name) < 1:
                raise InputError(f"`{name}` must be in [0, 1), got {getattr(self, name)!r}")
        for name in ("blur_sigma_px", "motion_px", "noise_sigma", "shot_gain"):
            if not getattr(self, name) >= 0:
                raise InputError(f"`{name}` must be >= 0, got {getattr(self, name)!r}")

    @classmethod
    def realistic(cls) -> "Effects":
        """A plausible frame: another sun, brighter exposure, vignetting, blur, noise."""
        return cls(sun_azimuth_deg=210.0, sun_elevation_deg=40.0, exposure_gain=1.12,
                   gamma=0.92, vignetting=0.25, blur_sigma_px=0.7, noise_sigma=2.0,
                   shot_gain=0.05)

    @property
    def any(self) -> bool:
        return self != Effects()

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict | None) -> "Effects":
        return cls(**(d or {}))


def _shade(grad_c: np.ndarray, grad_r: np.ndarray, cell_m: float, azimuth_deg: float,
           elevation_deg: float) -> np.ndarray:
    nx, ny = -grad_c / cell_m, grad_r / cell_m  # east = +col, north = -row
    az, el = np.radians(azimuth_deg), np.radians(elevation_deg)
    s = (nx * np.sin(az) * np.cos(el) + ny * np.cos(az) * np.cos(el) + np.sin(el))
    return np.clip(s / np.sqrt(nx * nx + ny * ny + 1.0), 0.02, 1.0)


def relight_ratio(world, hits, shape: tuple[int, int], effects: Effects) -> np.ndarray:
    """(H, W) float32 brightness ratio new sun / ortho sun at each pixel's ground point.

    The ratio is computed on the DEM grid (surface normals from central
    differences) and sampled bilinearly at the pixels' ground points.
    """
    if effects.sun_azimuth_deg is None:
        return np.ones(shape, np.float32)
    dem = world.dem.astype(np.float32)
    gr, gc = np.gradient(dem)
    cell = world.dem_cell_m
    new = _shade(gc, gr, cell, effects.sun_azimuth_deg, effects.sun_elevation_deg)
    new = new / np.sin(np.radians(effects.sun_elevation_deg))
    sun = (world.meta or {}).get("sun")
    if sun:
        old = _shade(gc, gr, cell, sun["azimuth_deg"], sun["elevation_deg"])
        # the ortho's shading was normalised by the flat-ground value (imagery.paint_ortho)
        ratio = new / np.clip(old / np.sin(np.radians(sun["elevation_deg"])), 0.3, 1.6)
    else:
        ratio = new
    ratio = np.clip(ratio, 0.25, 2.0).astype(np.float32)
    col = np.nan_to_num(hits.dem_index[:, 0], nan=-10.0).astype(np.float32).reshape(shape)
    row = np.nan_to_num(hits.dem_index[:, 1], nan=-10.0).astype(np.float32).reshape(shape)
    return cv2.remap(ratio, col, row, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)


def apply_effects(image: np.ndarray, effects: Effects, *, world=None, camera=None, hits=None,
                  rng=None, stage: str = "all") -> np.ndarray:
    """Apply ``effects`` to a rendered frame.

    Parameters
    ----------
    image : (H, W) or (H, W, 3) uint8 array
    effects : Effects
    world, hits : World and RayHits, needed for the sun change only
    camera : Camera, for the vignetting's off-axis angles (default: f = max(W, H))
    rng : seed or Generator, for the noise
    stage : {'all', 'scene', 'sensor'}
        'scene' applies the sun change only, 'sensor' everything else.

    Returns
    -------
    (H, W) or (H, W, 3) uint8 array
    """
    if stage not in ("all", "scene", "sensor"):
        raise InputError(f"`stage` must be 'all', 'scene' or 'sensor', got {stage!r}")
    rng = np.random.default_rng(rng)
    img = image.astype(np.float32)
    H, W = img.shape[:2]
    expand = (lambda a: a[..., None]) if img.ndim == 3 else (lambda a: a)
    if stage in ("all", "scene") and effects.sun_azimuth_deg is not None:
        if world is None or hits is None:
            raise InputError("`world` and `hits` are needed for a sun change")
        img *= expand(relight_ratio(world, hits, (H, W), effects))
    if stage == "scene":
        return np.clip(np.rint(img), 0, 255).astype(np.uint8)
    if effects.exposure_gain != 1 or effects.gamma != 1 or effects.offset != 0:
        img = 255.0 * np.power(np.clip(effects.exposure_gain * img / 255.0, 0, None),
                               effects.gamma) + effects.offset
    if effects.vignetting > 0:
        f = camera.focal_px if camera is not None else float(max(W, H))
        cx, cy = (camera.principal_point if camera is not None else (W / 2, H / 2))
        x = (np.arange(W, dtype=np.float32) + 0.5 - cx) / f
        y = (np.arange(H, dtype=np.float32) + 0.5 - cy) / f
        cos4 = 1.0 / (1.0 + x[None, :] ** 2 + y[:, None] ** 2) ** 2
        corner = cos4.min()
        fall = 1.0 - effects.vignetting * (1.0 - cos4) / max(1.0 - corner, 1e-9)
        img *= expand(fall.astype(np.float32))
    if effects.blur_sigma_px > 0:
        img = cv2.GaussianBlur(img, (0, 0), effects.blur_sigma_px)
    if effects.motion_px > 0:
        n = int(np.ceil(effects.motion_px)) | 1
        k = np.zeros((n, n), np.float32)
        a = np.radians(effects.motion_deg)
        c = (n - 1) / 2
        t = np.linspace(-effects.motion_px / 2, effects.motion_px / 2, 4 * n)
        np.add.at(k, (np.rint(c + t * np.sin(a)).astype(int), np.rint(c + t * np.cos(a)).astype(int)), 1)
        img = cv2.filter2D(img, -1, k / k.sum(), borderType=cv2.BORDER_REFLECT)
    if effects.noise_sigma > 0 or effects.shot_gain > 0:
        var = effects.noise_sigma**2 + effects.shot_gain * np.clip(img, 0, None)
        img = img + np.sqrt(var) * rng.standard_normal(img.shape).astype(np.float32)
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)
