"""The camera: a central perspective projection with one of COLMAP's lens models.

Conventions (docs/conventions.md gives worked examples; tests/camera checks
every one): pixels are continuous with the origin at the top-left *corner*
of the image, the centre of the top-left pixel at (0.5, 0.5), x right, y
down, as in COLMAP and GDAL; the camera frame is x right, y down, z forward
(the looking direction), as in OpenCV and COLMAP. The lens models are
:data:`~aerial_ldp.camera.lens.CAMERA_MODELS`, with COLMAP's parameter order
and formulas (:mod:`aerial_ldp.camera.lens`).

References
----------
Fischler & Bolles (1981), Sec. III (Fig. 2).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from aerial_ldp._validate import as_array
from aerial_ldp.camera import lens
from aerial_ldp.camera.lens import CAMERA_MODELS, n_focal
from aerial_ldp.camera.pose import Pose
from aerial_ldp.errors import InputError

__all__ = ["Camera"]


@dataclass(frozen=True)
class Camera:
    """Central perspective camera: a pinhole, or one of COLMAP's distortion models.

    ``Camera(width, height, focal_px[, principal_point])`` is COLMAP's
    SIMPLE_PINHOLE (square pixels, no distortion). The other models of
    :data:`CAMERA_MODELS` (PINHOLE, SIMPLE_RADIAL, RADIAL, OPENCV,
    FULL_OPENCV) are built with :meth:`from_colmap` from COLMAP's parameter
    vector, or with ``model``, ``focal_y`` and ``distortion``. Projection
    ``x_cam -> pixel`` is COLMAP's ``ImgFromCam``: normalise (x/z, y/z),
    distort, then ``u = fx * xd + cx``, ``v = fy * yd + cy``; pixels are
    continuous with the centre of the top-left pixel at (0.5, 0.5), as in
    COLMAP, so ``pycolmap.Camera(model=cam.model, width=cam.width,
    height=cam.height, params=cam.params)`` is the same camera.

    Parameters
    ----------
    width, height : int
        Image size in pixels.
    focal_px : float
        Focal length in pixels (``f``, or ``fx`` of a two-focal model).
    principal_point : (2,) array or None
        Principal point in continuous pixel coordinates; None -> the image
        centre ``(width / 2, height / 2)``.
    model : str
        A key of :data:`CAMERA_MODELS`.
    focal_y : float or None
        ``fy`` of PINHOLE, OPENCV, FULL_OPENCV; None -> ``focal_px``. Must be
        None (or equal to ``focal_px``) for the one-focal models.
    distortion : (K,) array or None
        The model's distortion coefficients in COLMAP's order (the parameters
        after the principal point); None -> all zero.

    Examples
    --------
    The paper's aerial scenario (Sec. IV.E): a 6 in lens on a 2000 x 2000 grid
    of 76.2 um pixels is f = 2000 px.

    >>> Camera.from_lens(2000, 2000, focal_mm=152.4, pixel_pitch_um=76.2).focal_px
    2000.0
    >>> cam = Camera.from_colmap("RADIAL", 640, 480, [500.0, 320.0, 240.0, -0.1, 0.01])
    >>> cam.params.tolist()
    [500.0, 320.0, 240.0, -0.1, 0.01]
    """

    width: int
    height: int
    focal_px: float
    principal_point: np.ndarray | None = field(default=None)
    model: str = "SIMPLE_PINHOLE"
    focal_y: float | None = None
    distortion: np.ndarray | None = None

    def __post_init__(self) -> None:
        for name in ("width", "height"):
            value = getattr(self, name)
            if int(value) != value or value <= 0:
                raise InputError(f"`{name}` must be a positive integer, got {value!r}")
            object.__setattr__(self, name, int(value))
        if self.model not in CAMERA_MODELS:
            raise InputError(f"`model` {self.model!r} is not one of {', '.join(CAMERA_MODELS)}")
        focal = float(self.focal_px)
        if not np.isfinite(focal) or focal <= 0:
            raise InputError(f"`focal_px` must be positive and finite, got {self.focal_px!r}")
        object.__setattr__(self, "focal_px", focal)
        if self.focal_y is None:
            fy = focal
        else:
            fy = float(self.focal_y)
            if not np.isfinite(fy) or fy <= 0:
                raise InputError(f"`focal_y` must be positive and finite, got {self.focal_y!r}")
            if n_focal(self.model) == 1 and fy != focal:
                raise InputError(f"`focal_y`: model {self.model} has one focal length "
                                 f"(got fx = {focal:g}, fy = {fy:g}); use PINHOLE/OPENCV/FULL_OPENCV")
        object.__setattr__(self, "focal_y", fy)
        if self.principal_point is None:
            pp = np.array([self.width / 2.0, self.height / 2.0])
        else:
            pp = as_array(self.principal_point, "principal_point", (2,))
        object.__setattr__(self, "principal_point", pp)
        names = lens.distortion_names(self.model)
        if self.distortion is None:
            dist = np.zeros(len(names))
        else:
            dist = np.atleast_1d(np.asarray(self.distortion, dtype=float))
            if dist.shape != (len(names),):
                raise InputError(f"`distortion` of model {self.model} must be the "
                                 f"{len(names)} values ({', '.join(names) or 'none'}), "
                                 f"got {dist.size}")
            if not np.all(np.isfinite(dist)):
                raise InputError("`distortion` contains NaN or infinite values")
        object.__setattr__(self, "distortion", dist)
        full = lens.full_coefficients(self.model, dist)
        object.__setattr__(self, "_full", full)
        # beyond this squared normalised radius a strong negative k1 folds the
        # image back (a pixel would belong to two rays): projection is NaN there
        half_diag = 0.5 * np.hypot(self.width / focal, self.height / fy)
        object.__setattr__(self, "_max_r2", lens.monotone_radius2(full, half_diag))

    @classmethod
    def from_colmap(cls, model: str, width: int, height: int, params) -> "Camera":
        """Camera from a COLMAP model name and parameter vector (COLMAP's order).

        Parameters
        ----------
        model : str
            A key of :data:`CAMERA_MODELS`.
        params : (P,) array
            As in COLMAP's ``cameras.txt`` (e.g. OPENCV: fx, fy, cx, cy, k1, k2, p1, p2).
        """
        if model not in CAMERA_MODELS:
            raise InputError(f"`model` {model!r} is not one of {', '.join(CAMERA_MODELS)}")
        names = CAMERA_MODELS[model]
        p = np.atleast_1d(np.asarray(params, dtype=float))
        if p.shape != (len(names),):
            raise InputError(f"`params` of model {model} must be the {len(names)} values "
                             f"({', '.join(names)}), got {p.size}")
        nf = n_focal(model)
        return cls(width, height, p[0], p[nf:nf + 2], model=model,
                   focal_y=p[1] if nf == 2 else None, distortion=p[nf + 2:])

    @classmethod
    def from_lens(
        cls,
        width: int,
        height: int,
        focal_mm: float,
        pixel_pitch_um: float,
        principal_point=None,
    ) -> "Camera":
        """Camera from the lens focal length (mm) and the pixel pitch (um)."""
        if not pixel_pitch_um > 0:
            raise InputError(f"`pixel_pitch_um` must be positive, got {pixel_pitch_um!r}")
        if not focal_mm > 0:
            raise InputError(f"`focal_mm` must be positive, got {focal_mm!r}")
        return cls(width, height, focal_mm * 1000.0 / pixel_pitch_um, principal_point)

    @classmethod
    def aerial_default(cls) -> "Camera":
        """The Sec. IV.E camera: 2000 x 2000 px, 6 in lens, 76.2 um pixels."""
        return cls.from_lens(2000, 2000, focal_mm=152.4, pixel_pitch_um=76.2)

    @property
    def params(self) -> np.ndarray:
        """(P,) COLMAP parameter vector of :attr:`model`, in COLMAP's order."""
        focal = [self.focal_px, self.focal_y] if n_focal(self.model) == 2 else [self.focal_px]
        return np.array([*focal, *self.principal_point, *self.distortion])

    @property
    def has_distortion(self) -> bool:
        """True if any distortion coefficient is non-zero."""
        return bool(np.any(self.distortion != 0.0))

    @property
    def pinhole(self) -> "Camera":
        """The ideal (undistorted) square-pixel camera that RANSAC/LD solves in.

        SIMPLE_PINHOLE with this camera's size and principal point and the
        mean of ``fx`` and ``fy`` (COLMAP's mean focal length); the camera
        itself if it already is a SIMPLE_PINHOLE. :meth:`undistort_pixels`
        maps raw pixels into it.
        """
        if self.model == "SIMPLE_PINHOLE":
            return self
        return Camera(self.width, self.height, 0.5 * (self.focal_px + self.focal_y),
                      self.principal_point)

    def require_pinhole(self, what: str) -> "Camera":
        """This camera if it is a SIMPLE_PINHOLE; else an error naming ``what``.

        For the solvers, which work in an ideal square-pixel pinhole: a lens
        model handed to them would otherwise be silently ignored.
        """
        if self.model != "SIMPLE_PINHOLE":
            raise InputError(
                f"`camera`: {what} works in an ideal pinhole, and this camera is {self.model}; "
                "undistort the pixels first (camera.undistort_pixels) and pass camera.pinhole")
        return self

    @property
    def K(self) -> np.ndarray:
        """(3, 3) calibration matrix in this package's pixel convention."""
        cx, cy = self.principal_point
        return np.array([[self.focal_px, 0.0, cx], [0.0, self.focal_y, cy], [0.0, 0.0, 1.0]])

    @property
    def size(self) -> tuple[int, int]:
        return (self.width, self.height)

    def distort(self, xy) -> np.ndarray:
        """(N, 2) distorted normalised coordinates of (N, 2) ideal ones ``(x/z, y/z)``."""
        xy = as_array(xy, "xy", (None, 2))
        if not self.has_distortion:
            return xy.copy()
        return np.column_stack(lens.distort(self._full, xy[:, 0], xy[:, 1]))

    def undistort(self, xy_distorted) -> np.ndarray:
        """(N, 2) ideal normalised coordinates of (N, 2) distorted ones (inverse of :meth:`distort`).

        Newton iterations with COLMAP's trust region (``IterativeUndistortion``),
        vectorised over the points; a point that does not converge, or lands
        beyond the one-to-one radius of the distortion, is NaN.
        """
        x0 = as_array(xy_distorted, "xy_distorted", (None, 2))
        if not self.has_distortion:
            return x0.copy()
        return lens.undistort(self._full, x0, self._max_r2)

    def project(self, points_world, pose: Pose) -> np.ndarray:
        """(N, 2) pixel positions of world points; NaN for points behind the camera and
        past a lens's fold (:meth:`project_camera`)."""
        x_cam = pose.transform(points_world)
        return self.project_camera(x_cam)

    def project_camera(self, x_cam, *, beyond_fold: str = "nan") -> np.ndarray:
        """(N, 2) pixels of points in the camera frame (COLMAP's ``ImgFromCam``).

        NaN if z <= 0. Beyond the radius where a distortion stops being
        one-to-one (:func:`aerial_ldp.camera.lens.monotone_radius2`), where the
        lens model means nothing: NaN with ``beyond_fold="nan"``; with
        ``"extend"`` the distortion at the fold along the point's direction,
        scaled out by the radius over the fold's (continuous, monotone
        outwards), which says on which side of the
        frame and how far off it a point lies: where a search for a landmark
        a wide prior puts far off the frame may look, never a measurement.
        """
        if beyond_fold not in ("nan", "extend"):
            raise InputError(f"`beyond_fold` must be 'nan' or 'extend', got {beyond_fold!r}")
        x_cam = np.asarray(x_cam, dtype=float)
        z = x_cam[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            if self.model == "SIMPLE_PINHOLE":
                # this exact order of operations: the solvers' residuals repeat it bit for bit
                uv = self.focal_px * x_cam[..., :2] / z[..., None] + self.principal_point
                uv[z <= 0] = np.nan
                return uv
            xy = x_cam[..., :2] / z[..., None]
            if self.has_distortion:
                shape = xy.shape
                flat = xy.reshape(-1, 2)
                far = np.sum(flat * flat, axis=1) > self._max_r2
                out = np.column_stack(lens.distort(self._full, flat[:, 0], flat[:, 1]))
                if beyond_fold == "extend" and far.any():
                    out[far] = self._extended(flat[far])[0]
                else:
                    out[far] = np.nan
                xy = out.reshape(shape)
            uv = xy * np.array([self.focal_px, self.focal_y]) + self.principal_point
        uv[z <= 0] = np.nan
        return uv

    def _extended(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Distorted normalised coordinates of ``(n, 2)`` points past the fold: the
        distortion at the fold along each point's direction, scaled out by ``r / r_fold``
        (continuous at the fold, tangential terms included, monotone outwards), and that
        scale ``|distorted at the fold| / r_fold``, the map's local stretch."""
        r = np.sqrt(np.sum(xy * xy, axis=1))
        r_fold = np.sqrt(self._max_r2)
        u = xy * (r_fold / r)[:, None]
        d = np.column_stack(lens.distort(self._full, u[:, 0], u[:, 1]))
        return d * (r / r_fold)[:, None], np.linalg.norm(d, axis=1) / r_fold

    def cam_from_img(self, pixels) -> np.ndarray:
        """(N, 2) ideal normalised coordinates ``(x/z, y/z)`` of raw pixels (COLMAP's ``CamFromImg``)."""
        uv = as_array(pixels, "pixels", (None, 2))
        xy = (uv - self.principal_point) / np.array([self.focal_px, self.focal_y])
        return self.undistort(xy)

    def undistort_pixels(self, pixels) -> np.ndarray:
        """(N, 2) positions in :attr:`pinhole` of (N, 2) raw pixels of this camera.

        What the matches go through once before RANSAC/LD: afterwards the
        solver sees an ideal square-pixel pinhole.
        """
        ideal = self.pinhole
        return self.cam_from_img(pixels) * ideal.focal_px + ideal.principal_point

    def raw_from_pinhole_affine(self, pinhole_pixels) -> np.ndarray:
        """(N, 3, 3) local affine maps from :attr:`pinhole` pixels to raw pixels.

        The first-order (Jacobian) expansion of the distortion around each
        given point of the ideal image: what turns an ideal-camera homography
        (a landmark chip's warp) into the raw frame's geometry nearby. Beyond
        the lens's fold, the map of :meth:`project_camera`'s
        ``beyond_fold="extend"`` with its stretch as a scaling: a chip warped
        there lands where that projection predicts it.
        """
        p = as_array(pinhole_pixels, "pinhole_pixels", (None, 2))
        ideal = self.pinhole
        xy = (p - ideal.principal_point) / ideal.focal_px
        xd, yd, j00, j01, j10, j11 = lens.distort(self._full, xy[:, 0], xy[:, 1], jacobian=True)
        far = np.sum(xy * xy, axis=1) > self._max_r2
        if far.any():
            ext, k = self._extended(xy[far])
            xd, yd = xd.copy(), yd.copy()
            xd[far], yd[far] = ext[:, 0], ext[:, 1]
            j00, j11, j01, j10 = j00.copy(), j11.copy(), j01.copy(), j10.copy()
            j00[far], j11[far], j01[far], j10[far] = k, k, 0.0, 0.0
        fx, fy, s = self.focal_px, self.focal_y, 1.0 / ideal.focal_px
        out = np.zeros((len(p), 3, 3))
        out[:, 0, 0], out[:, 0, 1] = fx * j00 * s, fx * j01 * s
        out[:, 1, 0], out[:, 1, 1] = fy * j10 * s, fy * j11 * s
        raw = np.column_stack([fx * xd, fy * yd]) + self.principal_point
        out[:, :2, 2] = raw - np.einsum("nij,nj->ni", out[:, :2, :2], p)
        out[:, 2, 2] = 1.0
        return out

    def pinhole_scale(self, pixels) -> np.ndarray:
        """(N,) how much :meth:`undistort_pixels` stretches lengths near each raw pixel.

        ``sqrt(|det d(pinhole) / d(raw)|)``: a raw-pixel standard deviation
        times this is the pinhole-pixel one RANSAC/LD should use.
        """
        if self.model == "SIMPLE_PINHOLE":
            return np.ones(len(as_array(pixels, "pixels", (None, 2))))
        ideal = self.pinhole.project_camera(np.column_stack([self.cam_from_img(pixels),
                                                             np.ones(len(pixels))]))
        J = self.raw_from_pinhole_affine(ideal)[:, :2, :2]
        return 1.0 / np.sqrt(np.abs(np.linalg.det(J)))

    def bearings(self, pixels) -> np.ndarray:
        """(N, 3) unit rays in the camera frame through the given (raw) pixels."""
        xy = self.cam_from_img(pixels)
        rays = np.column_stack([xy, np.ones(len(xy))])
        return rays / np.linalg.norm(rays, axis=1, keepdims=True)

    def contains(self, pixels, margin: float = 0.0) -> np.ndarray:
        """(N,) bool: pixel inside the image, at least ``margin`` px from the border."""
        uv = np.asarray(pixels, dtype=float)
        with np.errstate(invalid="ignore"):
            return (
                (uv[:, 0] >= margin)
                & (uv[:, 0] <= self.width - margin)
                & (uv[:, 1] >= margin)
                & (uv[:, 1] <= self.height - margin)
            )

    def as_dict(self) -> dict:
        """``width, height, focal_px, principal_point`` (SIMPLE_PINHOLE) or
        ``width, height, model, params`` (any other model)."""
        if self.model == "SIMPLE_PINHOLE":
            return {
                "width": self.width,
                "height": self.height,
                "focal_px": self.focal_px,
                "principal_point": self.principal_point.tolist(),
            }
        return {"width": self.width, "height": self.height, "model": self.model,
                "params": self.params.tolist()}

    _DICT_KEYS = frozenset({"width", "height", "focal_px", "principal_point", "focal_mm",
                            "pixel_pitch_um", "model", "params"})

    @classmethod
    def from_dict(cls, d: dict) -> "Camera":
        """Camera from :meth:`as_dict` keys (or ``focal_mm`` + ``pixel_pitch_um``).

        An unknown key (``k1``, ``distortion``...) is an error: it would
        otherwise be silently dropped.
        """
        unknown = sorted(set(d) - cls._DICT_KEYS)
        if unknown:
            raise InputError(f"camera: unknown key(s) {', '.join(map(repr, unknown))} "
                             f"(accepted: {', '.join(sorted(cls._DICT_KEYS))})")
        if "model" in d or "params" in d:
            if "model" not in d or "params" not in d:
                raise InputError("camera: `model` and `params` go together")
            clash = sorted({"focal_px", "principal_point", "focal_mm", "pixel_pitch_um"} & set(d))
            if clash:
                raise InputError(f"camera: `params` already holds {', '.join(clash)}")
            return cls.from_colmap(d["model"], d["width"], d["height"], d["params"])
        if "focal_px" in d:
            return cls(d["width"], d["height"], d["focal_px"], d.get("principal_point"))
        if "focal_mm" in d and "pixel_pitch_um" in d:
            return cls.from_lens(
                d["width"], d["height"], d["focal_mm"], d["pixel_pitch_um"],
                d.get("principal_point"),
            )
        raise InputError("camera needs `focal_px`, or `focal_mm` and `pixel_pitch_um`, "
                         "or `model` and `params`")
