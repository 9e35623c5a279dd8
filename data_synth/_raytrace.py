"""Ray-surface intersection: where pixel rays first meet a world's bilinear DEM.

Safe marching on the max pyramid, coarse-to-fine for whole frames, and Illinois
regula falsi refinement on the exact bilinear surface (all rays together); the
method is described in :mod:`data_synth.render`.

References
----------
Fischler & Bolles (1981), Sec. IV.E (the frames' geometry).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from aerial_ldp.camera import Camera, Pose
from data_synth._surface_model import _Prepared, _prepare
from data_synth.world import World

__all__ = ["trace_pixels", "ground_points", "RayHits"]

_COARSE = 8  # coarse pixel grid step
FINE_LEVELS = 0  # max-pyramid levels the full-resolution rays jump with


@dataclass
class _Rays:
    """Per-ray quadratic coefficients: coord_k(s) = c0_k + s * (c1_k + s * c2_k)."""

    c0: np.ndarray  # (3,)
    c1: np.ndarray  # (3, N)
    c2: np.ndarray  # (3, N)

    def at(self, k: int, s: np.ndarray, sel=None) -> np.ndarray:
        """Coordinate k at depths ``s`` of the rays ``sel`` (sorted unique indices)."""
        c1, c2 = self.c1[k], self.c2[k]
        # a sorted unique subset as long as the whole set is the whole set: no gather
        if sel is not None and len(sel) != len(c1):
            c1, c2 = c1[sel], c2[sel]
        return self.c0[k] + s * (c1 + s * c2)


def _rays(prep: _Prepared, center_enu: np.ndarray, d_enu: np.ndarray) -> _Rays:
    """Quadratic-in-depth coefficients of (col, row, h) along rays C + s d (d: (N, 3))."""
    C = center_enu / 1000.0
    d = d_enu / 1000.0
    c0 = prep.const + prep.lin @ C + np.einsum("i,kij,j->k", C, prep.quad, C)
    c1 = prep.lin @ d.T + 2.0 * np.einsum("i,kij->kj", C, prep.quad) @ d.T
    c2 = np.einsum("ni,kij,nj->kn", d, prep.quad, d)
    return _Rays(c0, c1, c2)


def _surface(prep: _Prepared, col: np.ndarray, row: np.ndarray) -> np.ndarray:
    """Exact bilinear DEM at index positions (edge-clamped), float32.

    The four corner heights come from exact nearest-neighbour look-ups
    (cv2.remap at integer positions, one per corner grid); the weights are
    computed here in full float32 precision.
    """
    h, w = prep.dem.shape
    n = col.size
    width = 4096
    rows = max(1, -(-n // width))
    mx = np.zeros(rows * width, np.float32)
    my = np.zeros(rows * width, np.float32)
    np.clip(col, 0.0, w - 1.0, out=mx[:n], casting="unsafe")
    np.clip(row, 0.0, h - 1.0, out=my[:n], casting="unsafe")
    fx, fy = mx.copy(), my.copy()
    np.floor(mx, out=mx)
    np.floor(my, out=my)
    fx -= mx
    fy -= my
    m1, m2 = mx.reshape(rows, width), my.reshape(rows, width)
    z00, z01, z10, z11 = (cv2.remap(c, m1, m2, cv2.INTER_NEAREST).ravel() for c in prep.corners)
    top = z00 + fx * (z01 - z00)
    bot = z10 + fx * (z11 - z10)
    return (top + fy * (bot - top))[:n]


def _surface_fast(prep: _Prepared, col: np.ndarray, row: np.ndarray) -> np.ndarray:
    """Bilinear DEM via cv2.remap (weights quantised to 1/32 cell: marching only)."""
    n = col.size
    width = 4096
    rows = max(1, -(-n // width))
    mx = np.zeros(rows * width, np.float32)
    my = np.zeros(rows * width, np.float32)
    mx[:n] = col
    my[:n] = row
    out = cv2.remap(prep.dem, mx.reshape(rows, width), my.reshape(rows, width), cv2.INTER_LINEAR,
                    borderMode=cv2.BORDER_REPLICATE)
    return out.ravel()[:n]


def _march(prep: _Prepared, rays: _Rays, s_start: np.ndarray, s_end: np.ndarray,
           sel: np.ndarray, *, cones: int | bool = True, max_iter: int = 2000,
           f_start: np.ndarray | None = None, fast: bool = False
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """First crossing of the rays ``sel`` with the surface, searched in [s_start, s_end].

    Returns (a, b, fa, fb, hit): a bracket a < b with the ray above the surface
    at a (f = h_ray - DEM = fa > 0) and on/below it at b (fb <= 0), and whether a
    crossing was found. ``cones`` is how many max-pyramid levels to jump with
    (True: all; False/0: none, half-cell steps only, for rays
    that start just above the surface); ``fast`` samples the DEM with cv2.remap.
    """
    n = len(sel)
    dt = s_start.dtype
    a = s_start.copy()
    b = np.full(n, np.nan, dt)
    fa = np.full(n, np.nan, dt)
    fb = np.full(n, np.nan, dt)
    hit = np.zeros(n, bool)
    h, w = prep.dem.shape
    g = np.hypot(rays.c1[0][sel], rays.c1[1][sel])          # cells crossed per unit depth
    with np.errstate(divide="ignore", invalid="ignore"):
        min_step = np.where(g > 1e-12, 0.5 / g, np.inf).astype(dt)
        if cones:
            v = -rays.c1[2][sel]                             # height lost per unit depth
            inv_v = (1.0 / v).astype(dt)
            inv_g = (1.0 / g).astype(dt)
    f_s = _f(prep, rays, s_start, sel, fast) if f_start is None else f_start
    # working set, compacted every iteration (position in the output: `pos`)
    # rays that never go down (at or above the horizon) have no finite range
    keep = (f_s > 0) & np.isfinite(s_end) & np.isfinite(s_start)
    pos = np.flatnonzero(keep)
    ss, fs, step0, send = s_start[keep], f_s[keep], min_step[keep], s_end[keep]
    ray = sel[keep] if len(sel) != pos.size else sel
    if cones:
        iv, ig = inv_v[keep], inv_g[keep]
    for _ in range(max_iter):
        if pos.size == 0:
            break
        step = step0
        if cones:
            step = step0.copy()
            ci = np.clip(rays.at(0, ss, ray), 0, w - 1).astype(np.intp)
            ri = np.clip(rays.at(1, ss, ray), 0, h - 1).astype(np.intp)
            flat_i = ri * w + ci
            hr = rays.at(2, ss, ray)
            levels = len(prep.maxmaps) if cones is True else int(cones)
            for r, mm in zip(prep.radii[:levels], prep.maxmaps[:levels], strict=True):
                clear = hr - mm.ravel()[flat_i]
                dk = np.minimum(clear * iv, r * ig)
                np.maximum(step, dk, out=step)  # dk < 0 where the bound is above the ray
        s_new = np.minimum(ss + step, send)
        f_new = _f(prep, rays, s_new, ray, fast)
        crossed = f_new <= 0
        if crossed.any():
            idx = pos[crossed]
            a[idx], fa[idx] = ss[crossed], fs[crossed]
            b[idx], fb[idx] = s_new[crossed], f_new[crossed]
            hit[idx] = True
        go = ~crossed & (s_new < send)
        pos, ss, fs, step0, send, ray = (pos[go], s_new[go], f_new[go], step0[go], send[go],
                                         ray[go])
        if cones:
            iv, ig = iv[go], ig[go]
    return a, b, fa, fb, hit


def _f(prep: _Prepared, rays: _Rays, s: np.ndarray, sel, fast: bool = False) -> np.ndarray:
    """Height of the ray above the surface at depth ``s``."""
    surface = _surface_fast if fast else _surface
    return rays.at(2, s, sel) - surface(prep, rays.at(0, s, sel), rays.at(1, s, sel))


def _refine(prep: _Prepared, rays: _Rays, a, b, fa, fb, sel, *, tol_m: float = 1e-4,
            max_iter: int = 12, fast: bool = False) -> np.ndarray:
    """Illinois regula falsi for f(s) = h_ray(s) - DEM(s) = 0 in [a, b].

    A ray stops when within ``tol_m`` (height) of the surface or when its bracket
    spans under 1/64 DEM cell horizontally.
    """
    g = np.hypot(rays.at(0, np.ones(1, a.dtype), sel) - rays.c0[0],
                 rays.at(1, np.ones(1, a.dtype), sel) - rays.c0[1])  # ~ cells per unit depth
    with np.errstate(divide="ignore", invalid="ignore"):
        width_tol = np.where(g > 0, (1.0 / 64.0) / g, np.inf).astype(a.dtype)
    out = np.empty(len(a), a.dtype)
    pos = np.arange(len(a))
    side = np.zeros(len(a), np.int8)
    ray = sel
    for _ in range(max_iter):
        with np.errstate(divide="ignore", invalid="ignore"):
            c = np.where(fa - fb > 0, (a * (-fb) + b * fa) / (fa - fb), 0.5 * (a + b))
        fc = _f(prep, rays, c, ray, fast)
        done = (np.abs(fc) < tol_m) | (b - a < width_tol)
        out[pos[done]] = c[done]
        left = fc > 0  # the root lies in [c, b]
        fb = np.where(left & (side == 1), fb * 0.5, fb)   # Illinois: halve a stale end
        fa = np.where(~left & (side == -1), fa * 0.5, fa)
        a, fa = np.where(left, c, a), np.where(left, fc, fa)
        b, fb = np.where(left, b, c), np.where(left, fb, fc)
        side = np.where(left, 1, -1).astype(np.int8)
        go = ~done
        pos, a, b, fa, fb, side, ray, width_tol = (pos[go], a[go], b[go], fa[go], fb[go],
                                                   side[go], ray[go], width_tol[go])
        if pos.size == 0:
            break
    if pos.size:
        with np.errstate(divide="ignore", invalid="ignore"):
            out[pos] = np.where(fa - fb > 0, (a * (-fb) + b * fa) / (fa - fb), 0.5 * (a + b))
    return out


def _depth_range(prep: _Prepared, rays: _Rays, sel) -> tuple[np.ndarray, np.ndarray]:
    """Depths where each ray is above the highest and below the lowest surface."""
    v = -rays.c1[2][sel]
    c0 = rays.c0[2]
    with np.errstate(divide="ignore", invalid="ignore"):
        s0 = np.where(v > 0, (c0 - prep.zmax - 1.0) / v, np.inf)
        s1 = np.where(v > 0, (c0 - prep.zmin + 1.0) / v, np.inf)
    # the quadratic (earth curvature) term is < 1 m over these ranges; pad for it
    return np.maximum(s0 - 2.0, 0.0), s1 + 2.0


@dataclass(frozen=True)
class RayHits:
    """Where pixel rays meet the surface.

    Attributes
    ----------
    depth : (N,) array
        Depth along the optical axis (m) of the hit; NaN where none.
    dem_index : (N, 2) array
        (col, row) DEM array-index position of the hit (NaN where none).
    valid : (N,) bool array
        The ray meets the surface inside the world.
    """

    depth: np.ndarray
    dem_index: np.ndarray
    valid: np.ndarray


def _camera_rays(camera: Camera, pose: Pose, pixels: np.ndarray) -> np.ndarray:
    xy = camera.cam_from_img(pixels)  # through the lens model: a distorted frame's rays
    d_cam = np.column_stack([xy, np.ones(len(xy))])
    return d_cam @ pose.R  # rows: R.T @ d_cam


def _finish(prep, rays, depth, valid) -> RayHits:
    col = rays.c0[0] + depth * (rays.c1[0] + depth * rays.c2[0])
    row = rays.c0[1] + depth * (rays.c1[1] + depth * rays.c2[1])
    h, w = prep.dem.shape
    inside = (col >= -0.5) & (col <= w - 0.5) & (row >= -0.5) & (row <= h - 0.5)
    valid = valid & inside
    depth = np.where(valid, depth, np.nan)
    idx = np.column_stack([np.where(valid, col, np.nan), np.where(valid, row, np.nan)])
    return RayHits(depth, idx, valid)


def trace_pixels(world: World, camera: Camera, pose: Pose, pixels) -> RayHits:
    """Intersect the rays through arbitrary (N, 2) pixels with the surface (full march)."""
    pixels = np.asarray(pixels, dtype=float).reshape(-1, 2)
    prep = _prepare(world)
    rays = _rays(prep, pose.center, _camera_rays(camera, pose, pixels))
    sel = np.arange(len(pixels))
    s0, s1 = _depth_range(prep, rays, sel)
    a, b, fa, fb, hit = _march(prep, rays, s0, s1, sel)
    depth = np.full(len(pixels), np.nan)
    if hit.any():
        depth[hit] = _refine(prep, rays, a[hit], b[hit], fa[hit], fb[hit], sel[hit])
    return _finish(prep, rays, depth, hit)


def ground_points(world: World, camera: Camera, pose: Pose, pixels) -> np.ndarray:
    """(N, 3) local ENU points seen at (N, 2) pixels; NaN rows where no surface is hit."""
    pixels = np.asarray(pixels, dtype=float).reshape(-1, 2)
    hits = trace_pixels(world, camera, pose, pixels)
    d = _camera_rays(camera, pose, pixels)
    return pose.center + hits.depth[:, None] * d


def _frame_rays(prep: _Prepared, camera: Camera, pose: Pose) -> _Rays:
    """Per-pixel ray coefficients for the whole frame, by broadcasting (float32).

    The direction through pixel (u, v) is ``d = R.T @ [x, y, 1]`` with
    ``x = (u - cx) / fx``, ``y = (v - cy) / fy`` (undistorted through the lens
    model first for a distorted camera): linear in (x, y), so the depth-linear
    coefficients are planes and the (tiny) quadratic ones are quadrics in (x, y).
    """
    W, H = camera.width, camera.height
    if camera.has_distortion:
        # the lens bends each pixel's ray: (x, y) per pixel instead of per row and column
        gx, gy = np.meshgrid(np.arange(W) + 0.5, np.arange(H) + 0.5)
        xy = camera.cam_from_img(np.column_stack([gx.ravel(), gy.ravel()])).astype(np.float32)
        x, y = xy[:, 0].reshape(H, W), xy[:, 1].reshape(H, W)
    else:
        cx, cy = camera.principal_point
        x = ((np.arange(W) + 0.5 - cx) / camera.focal_px).astype(np.float32)[None, :]
        y = ((np.arange(H) + 0.5 - cy) / camera.focal_y).astype(np.float32)[:, None]
    R = pose.R
    r0, r1, r2 = R[0] / 1000.0, R[1] / 1000.0, R[2] / 1000.0  # columns of R.T, ENU km
    C = pose.center / 1000.0
    c0 = prep.const + prep.lin @ C + np.einsum("i,kij,j->k", C, prep.quad, C)
    c1 = np.empty((3, H * W), np.float32)
    c2 = np.empty((3, H * W), np.float32)
    for k in range(3):
        m = prep.lin[k] + 2.0 * prep.quad[k] @ C
        f32 = np.float32
        c1[k] = (f32(m @ r0) * x + (f32(m @ r1) * y + f32(m @ r2))).ravel()
        Q = prep.quad[k]
        A, B, Cc = f32(r0 @ Q @ r0), f32(r1 @ Q @ r1), f32(r2 @ Q @ r2)
        D, E, F = f32(2 * r0 @ Q @ r1), f32(2 * r0 @ Q @ r2), f32(2 * r1 @ Q @ r2)
        c2[k] = ((A * x + D * y + E) * x + ((B * y + F) * y + Cc)).ravel()
    # a float64 scalar would promote every float32 evaluation to float64
    return _Rays(c0.astype(np.float32), c1, c2)


def _trace_frame(world: World, camera: Camera, pose: Pose) -> RayHits:
    """Hits for every pixel centre of the frame, coarse to fine."""
    prep = _prepare(world)
    W, H = camera.width, camera.height
    step = _COARSE
    # coarse grid including the last row/column
    cu = np.unique(np.append(np.arange(0, W, step), W - 1))
    cv = np.unique(np.append(np.arange(0, H, step), H - 1))
    cgx, cgy = np.meshgrid(cu + 0.5, cv + 0.5)
    coarse = trace_pixels(world, camera, pose, np.column_stack([cgx.ravel(), cgy.ravel()]))
    cdepth = coarse.depth.reshape(len(cv), len(cu))
    # the nearest hit depth of the 3x3 coarse neighbourhood bounds where fine rays start
    finite = np.isfinite(cdepth)
    big = np.nanmax(cdepth) if finite.any() else 0.0
    filled = np.where(finite, cdepth, big).astype(np.float32)
    near = cv2.erode(filled, np.ones((3, 3), np.uint8), borderType=cv2.BORDER_REPLICATE)
    none_near = cv2.dilate((~finite).astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
    ju = np.minimum(np.arange(W) // step, len(cu) - 1)
    iv = np.minimum(np.arange(H) // step, len(cv) - 1)
    start = near[iv[:, None], ju[None, :]].ravel()
    full = none_near[iv[:, None], ju[None, :]].ravel()

    rays = _frame_rays(prep, camera, pose)
    n = W * H
    sel = np.arange(n)
    s0, s1 = _depth_range(prep, rays, sel)
    s0, s1 = s0.astype(np.float32), s1.astype(np.float32)
    v = -rays.c1[2]
    with np.errstate(divide="ignore", invalid="ignore"):
        margin = np.where(v > 0, 2.0 / v, 0.0).astype(np.float32)  # 2 m (height) above
    s_start = np.where(full, s0, np.clip(start - margin, s0, s1))
    # a ray that would start under the surface could miss the real first crossing
    f_start = _f(prep, rays, s_start, sel, True)
    under = f_start <= 0
    a, b, fa, fb, hit = _march(prep, rays, s_start, s1, sel, cones=FINE_LEVELS, f_start=f_start,
                               fast=True)
    redo = np.flatnonzero(under | full)
    if redo.size:
        ra, rb, rfa, rfb, rhit = _march(prep, rays, s0[redo], s1[redo], redo, cones=True,
                                        fast=True)
        a[redo], b[redo], fa[redo], fb[redo], hit[redo] = ra, rb, rfa, rfb, rhit
    depth = np.full(n, np.nan, np.float32)
    idx = np.flatnonzero(hit)
    if idx.size:
        # regula falsi on the exact bilinear surface, from the fast march's bracket
        depth[idx] = _refine(prep, rays, a[idx], b[idx], fa[idx], fb[idx], idx, tol_m=1e-3)
    return _finish(prep, rays, depth, hit)
