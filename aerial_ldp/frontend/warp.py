"""Warping landmark chips into frame geometry by the predicted local homography.

A chip is a patch of the orthophoto on the landmark's local terrain plane:
``X = A @ [u, v, 1]`` (local ENU). Seen by a camera ``x ~ K (R X + t)``, the
chip maps to the frame through the homography ``H = K [R | t] A`` (3 x 3),
exact for planar terrain; with the predicted pose it gives a template that
looks like the landmark will look in the frame (scale, rotation, obliquity).

References
----------
Fischler & Bolles (1981), Sec. IV.E (templates correlated against the frame).
"""

from __future__ import annotations

import cv2
import numpy as np

from aerial_ldp.camera import Camera, Pose
from aerial_ldp.errors import InputError

__all__ = ["frame_from_chip", "warp_template", "template_inside_chip"]

# OpenCV puts pixel centres at integers; this package at half-integers.
_CV_FROM_PKG = np.array([[1.0, 0.0, -0.5], [0.0, 1.0, -0.5], [0.0, 0.0, 1.0]])
_PKG_FROM_CV = np.array([[1.0, 0.0, 0.5], [0.0, 1.0, 0.5], [0.0, 0.0, 1.0]])


def frame_from_chip(chip_affine_enu, camera: Camera, pose: Pose, anchor_world=None) -> np.ndarray:
    """(N, 3, 3) homographies from chip pixels to frame pixels.

    Parameters
    ----------
    chip_affine_enu : (N, 3, 3) array
        ``X_enu = A @ [u, v, 1]`` for each chip.
    camera : Camera
    pose : Pose
        ``cam_from_world`` (the predicted pose).
    anchor_world : (N, 3) array, optional
        The landmarks (ENU). Required for a camera with a lens model other
        than SIMPLE_PINHOLE: the ideal-camera homography is then composed
        with the distortion's local affine map at each landmark's predicted
        pixel (first order across a chip).
    """
    A = np.asarray(chip_affine_enu, dtype=float)
    M = np.einsum("ij,njk->nik", pose.R, A)
    M[:, :, 2] += pose.t
    if camera.model == "SIMPLE_PINHOLE":
        return np.einsum("ij,njk->nik", camera.K, M)
    if anchor_world is None:
        raise InputError(f"`anchor_world` is needed to warp chips into a {camera.model} camera")
    ideal = camera.pinhole
    H = np.einsum("ij,njk->nik", ideal.K, M)
    at = ideal.project(anchor_world, pose)
    at = np.where(np.isfinite(at), at, ideal.principal_point)  # behind: never used
    return np.einsum("nij,njk->nik", camera.raw_from_pinhole_affine(at), H)


def template_inside_chip(H_frame_from_chip: np.ndarray, origin: np.ndarray, size,
                         chip_px: int) -> np.ndarray:
    """(N,) bool: the template's corners fall inside the chip.

    ``origin`` (N, 2) is each template's top-left corner in frame pixels,
    ``size`` its side (scalar or (N,)).
    """
    n = len(H_frame_from_chip)
    size = np.broadcast_to(np.asarray(size, dtype=float), (n,))
    corners = np.array([[0, 0], [1, 0], [0, 1], [1, 1]], float)
    pts = origin[:, None, :] + corners[None] * size[:, None, None]
    hom = np.concatenate([pts, np.ones((n, 4, 1))], axis=2)
    inv = np.linalg.inv(H_frame_from_chip)
    q = np.einsum("nij,nkj->nki", inv, hom)
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = q[..., :2] / q[..., 2:3]
    ok = (q[..., 2] > 0) & np.all((uv >= 0) & (uv <= chip_px), axis=2)
    return np.all(ok, axis=1)


def warp_template(chip: np.ndarray, H_frame_from_chip: np.ndarray, origin, size: int,
                  downsample: int = 1) -> np.ndarray:
    """The chip resampled on a ``size`` x ``size`` patch of the frame grid.

    Parameters
    ----------
    chip : (P, P) array
    H_frame_from_chip : (3, 3) array
    origin : (2,) int array
        Frame pixel of the template's top-left corner.
    size : int
        Template side in frame pixels (a multiple of ``downsample``).
    downsample : int
        Return the template area-averaged by this factor (pixel blocks of the
        frame grid), to match a frame downsampled the same way.

    Returns
    -------
    (size // downsample, size // downsample) float32 array
    """
    shift = np.array([[1.0, 0.0, -origin[0]], [0.0, 1.0, -origin[1]], [0.0, 0.0, 1.0]])
    H_cv = _CV_FROM_PKG @ shift @ H_frame_from_chip @ _PKG_FROM_CV
    tpl = cv2.warpPerspective(chip.astype(np.float32, copy=False), H_cv, (size, size),
                              flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    if downsample > 1:
        tpl = cv2.resize(tpl, (size // downsample, size // downsample), interpolation=cv2.INTER_AREA)
    return tpl
