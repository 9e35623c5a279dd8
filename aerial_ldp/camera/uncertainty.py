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

__all__ = ["IntrinsicsPrior", "with_radial", "perturbed"]

# the parameters, in the order of IntrinsicsPrior.sigmas and of perturbed's q
PARAMETERS = ("focal_rel", "cx", "cy", "k1", "k2", "p1", "p2")

# a model without the lens terms that are uncertain gains them (zero): OPENCV holds k1, k2,
# p1, p2; RADIAL k1, k2
_WITH_RADIAL = {"SIMPLE_PINHOLE": "RADIAL", "SIMPLE_RADIAL": "RADIAL", "PINHOLE": "OPENCV"}
_WITH_TANGENTIAL = {"SIMPLE_PINHOLE": "OPENCV", "SIMPLE_RADIAL": "OPENCV", "RADIAL": "OPENCV",
                    "PINHOLE": "OPENCV"}
_SLOTS = {"f": 0, "fx": 0, "fy": 0, "cx": 1, "cy": 2, "k": 3, "k1": 3, "k2": 4, "p1": 5,
          "p2": 6}


def with_radial(camera, tangential: bool = False):
    """``camera`` with k1 and k2 slots (``tangential``: also p1, p2), the added terms zero
    (the same projection): SIMPLE_PINHOLE and SIMPLE_RADIAL -> RADIAL, PINHOLE -> OPENCV
    (with ``tangential``, every model without p1, p2 -> OPENCV); the others unchanged."""
    from aerial_ldp.camera.lens import CAMERA_MODELS
    from aerial_ldp.camera.model import Camera

    table = _WITH_TANGENTIAL if tangential else _WITH_RADIAL
    if camera.model not in table:
        return camera
    model = table[camera.model]
    names, p = CAMERA_MODELS[camera.model], camera.params
    values = dict(zip(names, p))
    values.setdefault("k1", values.get("k", 0.0))
    if "fx" in CAMERA_MODELS[model] and "f" in values:
        values["fx"] = values["fy"] = values["f"]
    params = [values.get(n, 0.0) for n in CAMERA_MODELS[model]]
    return Camera.from_colmap(model, camera.width, camera.height, params)


def perturbed(camera, q):
    """``camera`` with its focal length(s) times ``1 + q[0]``, principal point ``+ q[1:3]``,
    k1, k2, p1, p2 ``+ q[3:7]`` (:data:`PARAMETERS`; a model without a term ignores its
    ``q``: see :func:`with_radial`)."""
    from aerial_ldp.camera.lens import CAMERA_MODELS
    from aerial_ldp.camera.model import Camera

    p = camera.params.copy()
    for i, n in enumerate(CAMERA_MODELS[camera.model]):
        k = _SLOTS.get(n)
        if k == 0:
            p[i] *= 1.0 + q[0]
        elif k is not None:
            p[i] += q[k]
    return Camera.from_colmap(camera.model, camera.width, camera.height, p)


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
    k1, k2 : float >= 0
        Of the first and second radial distortion coefficients (normalised
        coordinates; COLMAP's and OpenCV's ``k1``, ``k2``).
    tangential : float >= 0
        Of each decentring coefficient, OpenCV's ``p1`` and ``p2``.
    """

    focal_rel: float = 0.0
    principal_point_px: float = 0.0
    k1: float = 0.0
    k2: float = 0.0
    tangential: float = 0.0

    def __post_init__(self) -> None:
        for name in ("focal_rel", "principal_point_px", "k1", "k2", "tangential"):
            v = getattr(self, name)
            if not np.isfinite(v) or v < 0:
                raise InputError(f"`{name}` must be a finite number >= 0, got {v!r}")

    @classmethod
    def from_text(cls, text: str) -> "IntrinsicsPrior":
        """From ``"focal=0.5%,pp=6.8,k1=0.1,k2=0.1,p=0.002"`` (any subset, comma- or
        space-separated; a term not named is exact) or ``"exact"``.

        ``focal`` in percent (the ``%`` required), ``pp`` in pixels (an optional
        ``px``), ``k1``, ``k2`` and ``p`` (p1 and p2 each) as numbers.

        Raises
        ------
        InputError
            An unknown term, a term given twice, or a value that is not a number >= 0.
        """
        import re

        keys = {"focal": "focal_rel", "pp": "principal_point_px", "k1": "k1", "k2": "k2",
                "p": "tangential"}
        text = str(text).strip()
        if text.lower() == "exact":
            return cls()
        values: dict[str, float] = {}
        for item in filter(None, re.split(r"[\s,]+", text)):
            key, sep, value = item.partition("=")
            key = key.strip().lower()
            if not sep or key not in keys:
                raise InputError(f"camera sigma {item!r}: give terms as focal=0.5%, pp=6.8, "
                                 "k1=0.1, k2=0.1, p=0.002 (or 'exact')")
            if keys[key] in values:
                raise InputError(f"camera sigma: {key} is given twice")
            value = value.strip()
            if key == "focal":
                if not value.endswith("%"):
                    raise InputError(f"camera sigma {item!r}: the focal length's in percent "
                                     "(focal=0.5%)")
                value = value[:-1]
            elif key == "pp" and value.lower().endswith("px"):
                value = value[:-2]
            try:
                number = float(value)
            except ValueError:
                raise InputError(f"camera sigma {item!r}: {value!r} is not a number") from None
            values[keys[key]] = number / 100.0 if key == "focal" else number
        if not values:
            raise InputError("camera sigma: empty (give 'exact' for a camera held exact)")
        return cls(**values)

    def __bool__(self) -> bool:
        return bool(np.any(self.sigmas > 0))

    @property
    def lens(self) -> bool:
        """A distortion term (k1, k2, p1, p2) is uncertain."""
        return bool(np.any(self.sigmas[3:] > 0))

    def lens_model(self, camera):
        """``camera`` in a model that holds every uncertain term (:func:`with_radial`)."""
        return with_radial(camera, tangential=self.tangential > 0) if self.lens else camera

    def radial_hypotheses(self, camera, steps) -> list:
        """``[(k1, camera), ...]``: ``camera`` with its k1 moved by each of ``steps`` times
        this prior's k1 sigma (in :meth:`lens_model`'s model); ``[]`` when k1 is exact.

        What a frame of a camera known only by its EXIF focal length may be
        matched with when the camera as given finds it nothing: a drone lens's
        k1 of -0.3 moves the frame's edge by a fifth of its radius, which puts
        the landmarks there off the frame and shrinks them against their
        templates. The pose's adjustment still starts from the given camera and
        its prior (:func:`aerial_ldp.solvers.self_calibration.resection_with_intrinsics`).
        """
        if not self.k1 > 0:
            return []
        from aerial_ldp.camera.lens import full_coefficients

        base = self.lens_model(camera)
        k1 = float(full_coefficients(base.model, base.distortion)[0])
        out = []
        for step in steps:
            q = np.zeros(7)
            q[3] = float(step) * self.k1
            out.append((float(k1 + q[3]), perturbed(base, q)))
        return out

    def as_dict(self) -> dict:
        return {"focal_rel": self.focal_rel, "principal_point_px": self.principal_point_px,
                "k1": self.k1, "k2": self.k2, "tangential": self.tangential}

    @property
    def sigmas(self) -> np.ndarray:
        """(7,) focal scale, principal point x and y, k1, k2, p1, p2 (:data:`PARAMETERS`,
        the order of :func:`perturbed`)."""
        return np.array([self.focal_rel, self.principal_point_px, self.principal_point_px,
                         self.k1, self.k2, self.tangential, self.tangential])

    def pixel_sigma(self, camera, pixels) -> np.ndarray:
        """(N,) how far the lens terms' sigmas move each raw pixel's place in the ideal pinhole.

        The ideal position of a raw pixel (:meth:`Camera.undistort_pixels`) with each
        of k1, k2, p1, p2 moved by its sigma, differenced from the camera's own, their
        root sum of squares: nothing at the centre, tens of pixels in the corners for
        a k1 sigma of 0.1. The focal length's and the principal point's sigmas are
        left out: to first order they scale and shift the whole image, which the
        pose absorbs (a height, a small rotation), while a distortion it cannot.
        """
        pixels = np.asarray(pixels, dtype=float)
        total = np.zeros(len(pixels))
        if not self.lens:
            return total
        base = self.lens_model(camera)
        ref = base.cam_from_img(pixels)
        for k in range(3, 7):
            q = np.zeros(7)
            q[k] = self.sigmas[k]
            if q[k] > 0:
                d = (perturbed(base, q).cam_from_img(pixels) - ref) * base.pinhole.focal_px
                d2 = np.sum(d * d, axis=1)
                # a pixel the moved lens gives no ray is as uncertain as the worst that has one
                worst = np.nanmax(d2) if np.isfinite(d2).any() else 0.0
                total += np.where(np.isfinite(d2), d2, worst)
        return np.sqrt(total)
