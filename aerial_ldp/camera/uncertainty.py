"""How well a camera's interior orientation is known.

A calibration of the flight is exact for the adjustment; a frame's EXIF
focal length or a manufacturer's factory calibration is not, and its
standard deviations enter the pose's adjustment
(:func:`aerial_ldp.solvers.self_calibration.resection_with_intrinsics`).

References
----------
Fischler & Bolles (1981), Sec. IV.A step (5): the pose's uncertainty from its
least-squares fit, here with the camera's own among its sources.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from aerial_ldp.errors import InputError

__all__ = ["IntrinsicsPrior"]


@dataclass(frozen=True)
class IntrinsicsPrior:
    """Standard deviations of a camera's interior orientation.

    Parameters
    ----------
    focal_rel : float >= 0
        Of the focal length, as a fraction of it (0.005: 0.5 %); ``fx`` and
        ``fy`` move together.
    principal_point_px : float >= 0
        Of each principal-point coordinate, pixels.
    k1 : float >= 0
        Of the first radial distortion coefficient (normalised coordinates).
    """

    focal_rel: float = 0.0
    principal_point_px: float = 0.0
    k1: float = 0.0

    def __post_init__(self) -> None:
        for name in ("focal_rel", "principal_point_px", "k1"):
            v = getattr(self, name)
            if not np.isfinite(v) or v < 0:
                raise InputError(f"`{name}` must be a finite number >= 0, got {v!r}")

    def __bool__(self) -> bool:
        return self.focal_rel > 0 or self.principal_point_px > 0 or self.k1 > 0

    def as_dict(self) -> dict:
        return {"focal_rel": self.focal_rel, "principal_point_px": self.principal_point_px,
                "k1": self.k1}
