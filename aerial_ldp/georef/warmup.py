"""Compile the numba kernels once, at set-up, so that no frame pays for it.

Every kernel is ``numba.njit(cache=True)``: numba writes the machine code of
each signature it compiles next to the source (``__pycache__/*.nbi|*.nbc``),
and a later process loads it in milliseconds instead of compiling for
~30 s. ``make venv`` runs ``python -m aerial_ldp.georef.warmup`` after the install,
which runs RANSAC/LD (both presets, with and without per-tuple sigmas), the
pose standard deviations and a tiny orthorectification on a small synthetic
problem -- the calls a frame makes -- so the first frame after ``make`` finds
every kernel cached.
The batch engine calls :func:`warm_kernels` too (progress bar: "compiling
kernels"): free when the cache is there, and it puts the one-off compile of
an install without a cache before the first frame rather than inside it.

References
----------
Fischler & Bolles (1981), Sec. IV.A (RANSAC/LD, whose inner loops these kernels are).
"""

from __future__ import annotations

import time

import numpy as np

__all__ = ["warm_kernels"]


def warm_kernels() -> float:
    """Run every compiled kernel once on a small problem; returns the seconds it took.

    Deterministic (fixed seed) and independent of any file.
    """
    from aerial_ldp.ld import locate
    from aerial_ldp.camera import Camera, Pose, rotation_from_heading_pitch_roll

    t0 = time.perf_counter()
    rng = np.random.default_rng(0)
    camera = Camera(1000, 1000, 1000.0)
    pose = Pose.from_center(rotation_from_heading_pitch_roll(np.radians([30.0, 2.0, -1.0])),
                            np.array([10.0, -20.0, 1200.0]))
    X = np.column_stack([rng.uniform(-500, 500, (40, 2)), rng.uniform(0, 40, 40)])
    uv = camera.project(X, pose)
    uv += rng.normal(0.0, 0.3, uv.shape)
    uv[:10] = rng.uniform(50, 950, (10, 2))  # gross errors, as a correlator makes them
    sigma = np.full(len(X), 0.5)
    score = rng.uniform(0.5, 1.0, len(X))
    for preset in ("default", "paper"):
        locate(X, uv, camera, sigma=sigma, scores=score, rng=1, options=preset)
    locate(X, uv, camera, rng=2)
    _warm_ortho(camera, pose)
    return time.perf_counter() - t0


def _warm_ortho(camera, pose) -> None:
    """A tiny orthorectification: the ortho's compiled per-cell pass."""
    from affine import Affine

    from aerial_ldp.geo.dem import Dem
    from aerial_ldp.geo.frame import LocalFrame
    from aerial_ldp.geo.ortho import orthorectify

    origin = np.array([500000.0, 4000000.0, 0.0])
    dem = Dem(np.full((50, 50), 20.0), Affine(40.0, 0, origin[0] - 1000, 0, -40.0, origin[1] + 1000),
              "EPSG:32610")
    image = np.zeros((camera.height, camera.width), np.uint8)
    orthorectify(image, camera, pose, dem, LocalFrame("EPSG:32610", origin),
                 (origin[0] - 200, origin[1] - 200, origin[0] + 200, origin[1] + 200), 4.0)


def main() -> None:
    seconds = warm_kernels()
    print(f"aerial_ldp: numba kernels compiled and cached ({seconds:.1f} s)")


if __name__ == "__main__":
    main()
