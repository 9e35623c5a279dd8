"""Effective resolution: how sharp an image really is, not just its pixel size.

A national orthophoto resampled to 0.18 m may be as soft as a 1 m image; a
template must be compared with the frame at the resolution *both* really
have. The blur of an image is estimated from its edges by re-blurring (Zhuo &
Sim 2011): at an edge blurred by a Gaussian of ``sigma``, the gradient
maximum falls as ``1 / sigma``, so blurring again by a known ``sigma_r``
divides it by ``R = sqrt(sigma^2 + sigma_r^2) / sigma``, which gives
``sigma = sigma_r / sqrt(R^2 - 1)``. The median over the strongest edge
pixels is the image's effective blur (pixels); times the ground sample
distance it is the effective resolution on the ground.

:func:`matching_blur` turns the two blurs into what the matcher applies: the
sharper image is blurred to the softer one (in quadrature), the frame when
the reference is softer, the reference chips when the frame is softer.

References
----------
Fischler & Bolles (1981), Sec. IV.E (correlating reference imagery with a frame).
Zhuo & Sim (2011), "Defocus map estimation from a single image", Pattern
Recognition 44(9).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

__all__ = ["BlurPlan", "blur_sigma_px", "matching_blur"]

# a first blur suppresses noise (whose gradients would pass for sharp edges),
# the second, known one is the measuring re-blur; both are removed in quadrature
_PRESMOOTH_PX = 1.0
_REBLUR_PX = 1.5
# the estimate of a pixel-sharp image: sampling alone looks like ~0.5 px of blur
SHARP_SIGMA_PX = 0.5


def _gradient_magnitude(g: np.ndarray) -> np.ndarray:
    gx = cv2.filter2D(g, cv2.CV_32F, np.array([[-0.5, 0.0, 0.5]], np.float32),
                      borderType=cv2.BORDER_REPLICATE)
    gy = cv2.filter2D(g, cv2.CV_32F, np.array([[-0.5], [0.0], [0.5]], np.float32),
                      borderType=cv2.BORDER_REPLICATE)
    return cv2.magnitude(gx, gy)


def blur_sigma_px(image: np.ndarray, *, edge_fraction: float = 0.02,
                  mask: np.ndarray | None = None) -> float:
    """Effective Gaussian blur of an image (pixels), from its strongest edges.

    Parameters
    ----------
    image : (h, w) or (N, h, w) array
        A grey image, or a stack of patches (e.g. a database's chips), whose
        edges are pooled.
    edge_fraction : float
        Fraction of pixels (the highest gradient magnitudes) taken as edges.
    mask : (h, w) bool array or None
        Pixels that may count (e.g. inside a swath, not nodata).

    Returns
    -------
    float
        The median blur at the edge pixels; NaN when the image has no edges.
        A pixel-sharp image gives about ``SHARP_SIGMA_PX``.
    """
    a = np.asarray(image, dtype=np.float32)
    stack = a.reshape((-1,) + a.shape[-2:])
    if len(stack) == 0 or min(stack.shape[1:]) < 10:
        return float("nan")
    smooth = [cv2.GaussianBlur(p, (0, 0), _PRESMOOTH_PX) for p in stack]
    g = np.concatenate([_gradient_magnitude(p)[4:-4, 4:-4].ravel() for p in smooth])
    r = np.concatenate([_gradient_magnitude(cv2.GaussianBlur(p, (0, 0), _REBLUR_PX))
                        [4:-4, 4:-4].ravel() for p in smooth])
    if mask is not None:
        keep = np.asarray(mask, bool)[4:-4, 4:-4].ravel()
        g, r = g[keep], r[keep]
    if g.size == 0 or not np.any(g > 0):
        return float("nan")
    thresh = np.quantile(g, 1.0 - edge_fraction)
    edge = (g >= thresh) & (g > 0) & (r > 0)
    ratio = g[edge] / r[edge]
    ratio = ratio[ratio > 1.0 + 1e-3]
    if ratio.size == 0:
        return float("nan")
    total = float(np.median(_REBLUR_PX / np.sqrt(ratio**2 - 1.0)))
    return float(np.sqrt(max(total**2 - _PRESMOOTH_PX**2, SHARP_SIGMA_PX**2)))


@dataclass(frozen=True)
class BlurPlan:
    """What the matcher blurs so that chip and frame meet at the coarser resolution.

    Attributes
    ----------
    frame_sigma_px : float
        Gaussian applied to the frame (frame pixels; 0: none).
    chip_sigma_px : float
        Gaussian applied to the chips before warping (chip pixels; 0: none).
    downsample : int
        Power of two by which the frame is area-averaged first, when it is so
        much sharper than the reference that the blur would exceed
        ``max_frame_sigma_px`` (a UAV frame against a national ortho).
    reference_blur_px, frame_blur_px : float
        The estimates (chip pixels, frame pixels).
    chip_to_frame_scale : float
        Frame pixels per chip pixel at the landmarks (median).
    """

    frame_sigma_px: float
    chip_sigma_px: float
    downsample: int
    reference_blur_px: float
    frame_blur_px: float
    chip_to_frame_scale: float

    def as_dict(self) -> dict:
        return {k: (round(float(v), 3) if isinstance(v, float) else v)
                for k, v in self.__dict__.items()}


def matching_blur(reference_blur_px: float, frame_blur_px: float, chip_to_frame_scale: float,
                  *, max_frame_sigma_px: float = 4.0, min_sigma_px: float = 0.3,
                  tolerance_px: float = 0.0) -> BlurPlan:
    """Blur the sharper of chip and frame to the softer one (in quadrature).

    With ``tolerance_px``, only to within that much of the softer: the blur
    applied is ``sqrt(need^2 - tolerance^2)`` (pixels of the grid the frame is
    matched on), nothing when the two differ by less than it.

    Parameters
    ----------
    reference_blur_px : float
        Effective blur of the reference chips (chip pixels).
    frame_blur_px : float
        Effective blur of the frame (frame pixels).
    chip_to_frame_scale : float
        Frame pixels per chip pixel (the warp's local scale).
    max_frame_sigma_px : float
        Above this frame blur the frame is downsampled by powers of two first.
    min_sigma_px : float
        Differences below this are left alone (estimation noise).
    tolerance_px : float
        A difference (pixels of the grid the frame is matched on, in
        quadrature) left alone: what the correlation tolerates.

    Returns
    -------
    BlurPlan
    """
    ref, frm, s = float(reference_blur_px), float(frame_blur_px), float(chip_to_frame_scale)
    if not (np.isfinite(ref) and np.isfinite(frm) and np.isfinite(s) and s > 0):
        return BlurPlan(0.0, 0.0, 1, ref, frm, s)
    # the reference's blur seen on the frame grid; warping to a coarser grid
    # cannot make it sharper than the grid itself
    ref_in_frame = max(ref * s, SHARP_SIGMA_PX)
    down = 1
    frame_sigma = chip_sigma = 0.0
    tol2 = float(tolerance_px) ** 2
    if ref_in_frame > frm:
        # the blur the frame would get at full resolution, the tolerance left alone
        need = np.sqrt(max(ref_in_frame**2 - frm**2 - tol2, 0.0))
        while need / down > max_frame_sigma_px and down < 8:
            down *= 2
        # after area-averaging by `down` both blurs shrink by it; the frame's
        # own blur does not fall below the sampling blur of the new grid. The
        # tolerance is on the grid the correlation runs on
        frm_d = max(frm / down, SHARP_SIGMA_PX)
        ref_d = ref_in_frame / down
        frame_sigma = float(np.sqrt(max(ref_d**2 - frm_d**2 - tol2, 0.0)))
    else:
        chip_sigma = float(np.sqrt(max(frm**2 - ref_in_frame**2 - tol2, 0.0)) / s)
    frame_sigma = frame_sigma if frame_sigma >= min_sigma_px else 0.0
    chip_sigma = chip_sigma if chip_sigma * s >= min_sigma_px else 0.0
    return BlurPlan(frame_sigma, chip_sigma, down, ref, frm, s)
