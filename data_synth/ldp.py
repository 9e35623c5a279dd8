"""Synthetic location determination problems (LDPs) with planted gross errors.

A camera flies over smooth random terrain; landmarks are where rays through
pixels drawn uniformly over the image meet the terrain, so every landmark is
inside the field of view. Good correspondences carry Gaussian pixel noise;
gross errors are placed uniformly in the image, at least ``min_gross_px`` from
where the landmark really projects -- the setting of the paper's Sec. IV.C and
IV.D experiments and of the peer benchmark (``pipelines.bench_ld``).

World frame: local ENU metres (docs/conventions.md); the terrain's mean height is 0 and
the camera flies ``altitude_m`` above it.

References
----------
Fischler & Bolles (1981), Sec. IV.C-IV.E.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from aerial_ldp.camera import Camera, Pose, rotation_from_heading_pitch_roll
from aerial_ldp.errors import InputError

__all__ = ["LDProblem", "Terrain", "make_ldp"]


@dataclass(frozen=True)
class Terrain:
    """Smooth height field ``z = h(x, y)``: a sum of a few plane waves.

    Parameters
    ----------
    wave_vectors : (K, 2) array
        Spatial angular frequencies (rad/m) of the waves.
    amplitudes : (K,) array
        Wave amplitudes (m); their sum is the relief, so ``|h| <= relief``.
    phases : (K,) array
        Phases (rad).
    """

    wave_vectors: np.ndarray
    amplitudes: np.ndarray
    phases: np.ndarray

    @classmethod
    def random(cls, relief_m: float, rng, n_waves: int = 4,
               wavelengths_m: tuple[float, float] = (400.0, 2000.0)) -> "Terrain":
        """Random terrain with ``max |h| <= relief_m`` and slopes well below 1."""
        rng = np.random.default_rng(rng)
        lam = rng.uniform(*wavelengths_m, n_waves)
        direction = rng.uniform(0.0, 2 * np.pi, n_waves)
        k = (2 * np.pi / lam)[:, None] * np.column_stack([np.cos(direction), np.sin(direction)])
        weights = rng.uniform(0.5, 1.0, n_waves)
        amplitudes = relief_m * weights / weights.sum()
        return cls(k, amplitudes, rng.uniform(0.0, 2 * np.pi, n_waves))

    def height(self, xy) -> np.ndarray:
        """(N,) terrain height (m) at (N, 2) horizontal positions."""
        xy = np.asarray(xy, dtype=float)
        return np.sin(xy @ self.wave_vectors.T + self.phases) @ self.amplitudes

    @property
    def relief(self) -> float:
        return float(np.sum(np.abs(self.amplitudes)))

    def intersect(self, origin, directions) -> np.ndarray:
        """(N, 3) first points where rays ``origin + s * d`` (going down) meet the terrain.

        Bisection between the heights +relief and -relief, which bracket every
        root; with slopes below the rays' cotangent the root is unique.
        """
        origin = np.asarray(origin, dtype=float)
        d = np.asarray(directions, dtype=float)
        if np.any(d[:, 2] >= 0):
            raise InputError("`directions` must all point downwards (d_z < 0)")
        relief = self.relief
        s_lo = (origin[2] - relief) / -d[:, 2]  # ray at z = +relief: above the terrain
        s_hi = (origin[2] + relief) / -d[:, 2]  # ray at z = -relief: below it
        for _ in range(60):
            s = 0.5 * (s_lo + s_hi)
            p = origin + s[:, None] * d
            above = p[:, 2] > self.height(p[:, :2])
            s_lo = np.where(above, s, s_lo)
            s_hi = np.where(above, s_hi, s)
        s = 0.5 * (s_lo + s_hi)
        p = origin + s[:, None] * d
        p[:, 2] = self.height(p[:, :2])  # exactly on the surface
        return p


@dataclass(frozen=True)
class LDProblem:
    """One synthetic LDP: correspondences, the planted truth and the camera.

    Attributes
    ----------
    points_world : (N, 3) array
        Landmark coordinates, local ENU metres.
    pixels : (N, 2) array
        Measured image positions (this package's convention: the centre of the
        top-left pixel is (0.5, 0.5)).
    is_inlier : (N,) bool array
        True for good correspondences (pixel noise only), False for gross errors.
    pose_true : Pose
        The true ``cam_from_world`` pose.
    camera : Camera
        The camera used.
    sigma_px : float
        Standard deviation of the pixel noise of the good correspondences.
    pixels_true : (N, 2) array
        Noise-free projections of the landmarks.
    terrain : Terrain
        The height field the landmarks lie on.
    """

    points_world: np.ndarray
    pixels: np.ndarray
    is_inlier: np.ndarray
    pose_true: Pose
    camera: Camera
    sigma_px: float
    pixels_true: np.ndarray
    terrain: Terrain

    @property
    def n_points(self) -> int:
        return len(self.points_world)

    @property
    def n_inliers(self) -> int:
        return int(self.is_inlier.sum())


def _gross_pixels(true_uv: np.ndarray, camera: Camera, min_gross_px: float,
                  rng: np.random.Generator) -> np.ndarray:
    """Uniform positions in the image, each >= min_gross_px from its true pixel."""
    size = np.array([camera.width, camera.height], dtype=float)
    out = rng.uniform(0.0, 1.0, true_uv.shape) * size
    bad = np.linalg.norm(out - true_uv, axis=1) < min_gross_px
    while np.any(bad):  # rejection: a small disc of a large image, few redraws
        out[bad] = rng.uniform(0.0, 1.0, (int(bad.sum()), 2)) * size
        bad = np.linalg.norm(out - true_uv, axis=1) < min_gross_px
    return out


def make_ldp(
    n_points: int,
    outlier_ratio: float = 0.0,
    *,
    n_inliers: int | None = None,
    binomial: bool = False,
    view: str = "nadir",
    oblique_deg: float = 30.0,
    heading_deg: float | None = None,
    altitude_m: float = 1219.2,
    relief_m: float = 30.0,
    noise_px: float = 1.0,
    min_gross_px: float = 10.0,
    camera: Camera | None = None,
    rng=None,
) -> LDProblem:
    """A synthetic LDP with planted gross errors.

    Parameters
    ----------
    n_points : int
        Number of correspondences N (>= 1).
    outlier_ratio : float
        Fraction of gross errors, in [0, 1]. The count is
        ``round(outlier_ratio * n_points)`` unless ``binomial`` is set.
    n_inliers : int, optional
        Exact number of good correspondences; overrides ``outlier_ratio``
        (e.g. 5 inliers among 25 for the "too few inliers" edge case).
    binomial : bool
        Draw each correspondence as good with probability ``1 - outlier_ratio``
        (the paper's Table I, where the good count varies from problem to problem).
    view : {'nadir', 'oblique'}
        Camera looking straight down, or pitched forward by ``oblique_deg``.
    oblique_deg : float
        Tilt of the optical axis from the vertical for ``view='oblique'``, degrees.
    heading_deg : float, optional
        Heading (clockwise from north) of the image top; None draws it uniformly.
    altitude_m : float
        Height of the centre of perspective above the terrain's mean (4,000 ft).
    relief_m : float
        Terrain heights lie within +-relief_m.
    noise_px : float
        Standard deviation of the pixel noise of good correspondences.
    min_gross_px : float
        Minimum distance of a gross error from the true projection.
    camera : Camera, optional
        Defaults to :meth:`Camera.aerial_default` (2000 x 2000 px, f = 2000 px).
    rng : seed or Generator
        Anything ``np.random.default_rng`` accepts.

    Returns
    -------
    LDProblem
        Correspondences in random order (inliers and gross errors interleaved).

    References
    ----------
    Fischler & Bolles (1981), Sec. IV.C-IV.D (synthetic LDPs, gross errors
    >= 10 px, 1 px noise), Sec. IV.E (the aerial camera).
    """
    if int(n_points) != n_points or n_points < 1:
        raise InputError(f"`n_points` must be a positive integer, got {n_points!r}")
    n_points = int(n_points)
    if not 0.0 <= outlier_ratio <= 1.0:
        raise InputError(f"`outlier_ratio` must be in [0, 1], got {outlier_ratio!r}")
    if view not in ("nadir", "oblique"):
        raise InputError(f"`view` must be 'nadir' or 'oblique', got {view!r}")
    if noise_px < 0 or not np.isfinite(noise_px):
        raise InputError(f"`noise_px` must be finite and >= 0, got {noise_px!r}")
    if min_gross_px < 0:
        raise InputError(f"`min_gross_px` must be >= 0, got {min_gross_px!r}")
    if not altitude_m > relief_m >= 0:
        raise InputError("`altitude_m` must exceed `relief_m` >= 0")
    if n_inliers is not None and not 0 <= n_inliers <= n_points:
        raise InputError(f"`n_inliers` must be in [0, n_points], got {n_inliers!r}")
    rng = np.random.default_rng(rng)
    camera = Camera.aerial_default() if camera is None else camera

    heading = rng.uniform(0.0, 360.0) if heading_deg is None else float(heading_deg)
    pitch = oblique_deg if view == "oblique" else 0.0
    R = rotation_from_heading_pitch_roll([heading, pitch, 0.0], degrees=True)
    center = np.array([0.0, 0.0, altitude_m])
    pose = Pose.from_center(R, center)
    terrain = Terrain.random(relief_m, rng)

    size = np.array([camera.width, camera.height], dtype=float)
    pixels_true = rng.uniform(0.0, 1.0, (n_points, 2)) * size
    rays_world = camera.bearings(pixels_true) @ R  # R.T @ ray, row-wise
    if np.any(rays_world[:, 2] >= -1e-3):
        raise InputError("the view reaches the horizon: reduce `oblique_deg`")
    points_world = terrain.intersect(center, rays_world)

    if n_inliers is None:
        if binomial:
            is_inlier = rng.random(n_points) >= outlier_ratio
        else:
            n_in = n_points - int(round(outlier_ratio * n_points))
            is_inlier = np.zeros(n_points, dtype=bool)
            is_inlier[rng.permutation(n_points)[:n_in]] = True
    else:
        is_inlier = np.zeros(n_points, dtype=bool)
        is_inlier[rng.permutation(n_points)[: int(n_inliers)]] = True

    pixels = pixels_true.copy()
    pixels[is_inlier] += rng.normal(0.0, noise_px, (int(is_inlier.sum()), 2))
    pixels[~is_inlier] = _gross_pixels(pixels_true[~is_inlier], camera, min_gross_px, rng)
    return LDProblem(points_world, pixels, is_inlier, pose, camera, float(noise_px),
                     pixels_true, terrain)
