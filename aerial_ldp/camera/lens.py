"""COLMAP's lens models: parameter order, distortion and its vectorised inverse.

Every model is evaluated as FULL_OPENCV, which contains all the others: a
model's distortion coefficients are placed in the FULL_OPENCV vector
``(k1, k2, p1, p2, k3, k4, k5, k6)`` by :func:`full_coefficients` and the
unused ones stay zero. Normalised coordinates are ``(x/z, y/z)`` in the
camera frame (x right, y down, z forward). docs/conventions.md writes the
formulas; :class:`~aerial_ldp.camera.model.Camera` applies them to pixels.

References
----------
Fischler & Bolles (1981), Sec. III (the image of a real lens before the LDP).
"""

from __future__ import annotations

import numpy as np

__all__ = ["CAMERA_MODELS", "n_focal", "distortion_names", "full_coefficients", "radial",
           "distort", "undistort", "monotone_radius2"]

#: COLMAP camera models honoured here, with their parameter order (COLMAP's
#: ``src/colmap/sensor/models.h``). docs/conventions.md writes the formulas.
CAMERA_MODELS: dict[str, tuple[str, ...]] = {
    "SIMPLE_PINHOLE": ("f", "cx", "cy"),
    "PINHOLE": ("fx", "fy", "cx", "cy"),
    "SIMPLE_RADIAL": ("f", "cx", "cy", "k"),
    "RADIAL": ("f", "cx", "cy", "k1", "k2"),
    "OPENCV": ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2"),
    "FULL_OPENCV": ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6"),
}
# Position of each model's distortion coefficients in the FULL_OPENCV vector
# (k1, k2, p1, p2, k3, k4, k5, k6), which contains every other model.
_FULL_SLOTS = {"k": 0, "k1": 0, "k2": 1, "p1": 2, "p2": 3, "k3": 4, "k4": 5, "k5": 6, "k6": 7}
_NEWTON_ITERATIONS = 100
_NEWTON_STEP2 = 1e-26  # squared step (normalised units) at which a point has converged


def n_focal(model: str) -> int:
    """Number of focal lengths (1: ``f``; 2: ``fx, fy``) of a key of :data:`CAMERA_MODELS`."""
    return 2 if CAMERA_MODELS[model][1] == "fy" else 1


def distortion_names(model: str) -> tuple[str, ...]:
    """The model's distortion coefficients (the parameters after the principal point)."""
    return CAMERA_MODELS[model][n_focal(model) + 2:]


def full_coefficients(model: str, distortion: np.ndarray) -> np.ndarray:
    """(8,) FULL_OPENCV coefficients of ``model``'s ``(K,)`` distortion vector."""
    full = np.zeros(8)
    for name, value in zip(distortion_names(model), distortion):
        full[_FULL_SLOTS[name]] = value
    return full


def radial(coeffs: np.ndarray, r2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Radial factor ``(1 + k1 r^2 + k2 r^4 + k3 r^6) / (1 + k4 r^2 + k5 r^4 + k6 r^6)``
    and its derivative with respect to ``r^2``.

    Parameters
    ----------
    coeffs : (8,) array
        FULL_OPENCV coefficients (:func:`full_coefficients`).
    r2 : (N,) array
        Squared normalised radii.
    """
    k1, k2, _, _, k3, k4, k5, k6 = coeffs
    num = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
    den = 1.0 + r2 * (k4 + r2 * (k5 + r2 * k6))
    dnum = k1 + r2 * (2.0 * k2 + 3.0 * r2 * k3)
    dden = k4 + r2 * (2.0 * k5 + 3.0 * r2 * k6)
    return num / den, (dnum * den - num * dden) / (den * den)


def distort(coeffs: np.ndarray, x: np.ndarray, y: np.ndarray, jacobian: bool = False):
    """Distorted normalised coordinates (and the 2 x 2 Jacobian) of the FULL_OPENCV model.

    Parameters
    ----------
    coeffs : (8,) array
        FULL_OPENCV coefficients (:func:`full_coefficients`).
    x, y : (N,) array
        Ideal normalised coordinates.
    jacobian : bool
        Also return the entries ``j00, j01, j10, j11`` of ``d(xd, yd) / d(x, y)``.

    Returns
    -------
    xd, yd : (N,) array
        Distorted normalised coordinates; followed by the four (N,) Jacobian
        entries if ``jacobian``.
    """
    _, _, p1, p2 = coeffs[:4]
    x2, y2, xy = x * x, y * y, x * y
    r2 = x2 + y2
    rad, drad = radial(coeffs, r2)
    xd = x * rad + 2.0 * p1 * xy + p2 * (r2 + 2.0 * x2)
    yd = y * rad + 2.0 * p2 * xy + p1 * (r2 + 2.0 * y2)
    if not jacobian:
        return xd, yd
    j00 = rad + 2.0 * x2 * drad + 2.0 * p1 * y + 6.0 * p2 * x
    j01 = 2.0 * xy * drad + 2.0 * p1 * x + 2.0 * p2 * y
    j10 = 2.0 * xy * drad + 2.0 * p2 * y + 2.0 * p1 * x
    j11 = rad + 2.0 * y2 * drad + 2.0 * p2 * x + 6.0 * p1 * y
    return xd, yd, j00, j01, j10, j11


def undistort(coeffs: np.ndarray, x0: np.ndarray, max_r2: float) -> np.ndarray:
    """(N, 2) ideal normalised coordinates of (N, 2) distorted ones (inverse of :func:`distort`).

    Newton iterations with COLMAP's trust region (``IterativeUndistortion``),
    vectorised over the points; a point that does not converge, or lands
    beyond ``max_r2`` (the one-to-one radius, :func:`monotone_radius2`), is NaN.
    """
    x = x0.copy()
    active = np.arange(len(x))
    for _ in range(_NEWTON_ITERATIONS):
        if active.size == 0:
            break
        xa, ya = x[active, 0], x[active, 1]
        xd, yd, j00, j01, j10, j11 = distort(coeffs, xa, ya, jacobian=True)
        ex, ey = xd - x0[active, 0], yd - x0[active, 1]
        det = j00 * j11 - j01 * j10
        with np.errstate(divide="ignore", invalid="ignore"):
            sx = (j11 * ex - j01 * ey) / det
            sy = (j00 * ey - j10 * ex) / det
        step2 = sx * sx + sy * sy
        radius2 = np.maximum((xa * xa + ya * ya) * 0.01, 0.01)
        shrink = np.sqrt(np.minimum(1.0, radius2 / np.where(step2 > 0, step2, 1.0)))
        x[active, 0] = xa - sx * shrink
        x[active, 1] = ya - sy * shrink
        active = active[~(step2 < _NEWTON_STEP2)]
    x[active] = np.nan  # did not converge (or a singular Jacobian)
    x[np.sum(x * x, axis=1) > max_r2] = np.nan
    return x


def monotone_radius2(coeffs: np.ndarray, half_diag: float) -> float:
    """Squared normalised radius up to which the radial distortion is one-to-one.

    Beyond the first turning point of ``r * radial(r)`` (a strong negative
    k1 folds the image back) a world point would land on a pixel that
    belongs to another ray; projection returns NaN there. Searched up to
    four times ``half_diag``, the normalised half-diagonal of the image.
    """
    if not np.any(coeffs[[0, 1, 4, 5, 6, 7]]):
        return np.inf
    r = np.linspace(0.0, 4.0 * half_diag + 1.0, 4001)
    rad, drad = radial(coeffs, r * r)
    slope = rad + 2.0 * r * r * drad  # d(r * radial(r)) / dr
    bad = np.flatnonzero((slope <= 0) | (rad <= 0))
    return float(r[bad[0] - 1] ** 2) if bad.size else np.inf
