"""Simple models for the RANSAC engine: 2-D line, circle (Sec. II's example), plane.

Each follows scikit-image's protocol -- ``Model.from_estimate(data)`` returns a
model or a falsy :class:`FailedEstimate` carrying a message, and
``model.residuals(data)`` gives one value per datum -- and adds the batch hooks
the engine's fast path uses:

``Model.minimal_batch(samples (K, n), data) -> (params (M, p), sample_index (M,))``
    the minimal fit of K samples at once; a degenerate sample (coincident or
    collinear points) yields no row.
``Model.residuals_batch(params (M, p), data) -> (M, N)``
    absolute residuals of M hypotheses against every datum in one call.
``Model.from_params(params (p,))`` and ``model.params``
    between a model and its parameter row.
``Model.from_minimal(sample_data) -> list of models``
    the minimal-fit hook (a problem such as P3P may give several models).
"""

from __future__ import annotations

import numpy as np

__all__ = ["FailedEstimate", "LineModel", "CircleModel", "PlaneModel"]

_EPS = 1e-12


class FailedEstimate:
    """Falsy result of a failed estimate, carrying the reason (as scikit-image's)."""

    def __init__(self, message: str):
        self.message = message

    def __bool__(self) -> bool:
        return False

    def __repr__(self) -> str:
        return f"FailedEstimate({self.message!r})"

    def __str__(self) -> str:
        return self.message


def _points(data, dim: int, name: str = "data") -> np.ndarray:
    arr = np.asarray(data, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != dim:
        raise ValueError(f"`{name}` must have shape (N, {dim}), got {arr.shape}")
    return arr


class _BatchModel:
    """Shared plumbing: a model is its parameter row."""

    sample_size: int
    _dim: int

    def __init__(self, params):
        self._params = np.asarray(params, dtype=float).copy()

    @property
    def params(self) -> np.ndarray:
        return self._params.copy()

    @classmethod
    def from_params(cls, params):
        return cls._from_row(np.asarray(params, dtype=float))

    @classmethod
    def _from_row(cls, row):
        obj = cls.__new__(cls)
        obj._params = row.copy()
        return obj

    @classmethod
    def inliers_batch(cls, params, data, threshold: float, chunk: int = 8192) -> np.ndarray:
        """``residuals_batch(params, data) <= threshold`` as an (M, N) bool array.

        Evaluated over blocks of ``chunk`` data so that the float residuals of a
        block stay in cache instead of streaming an (M, N) float array through
        memory several times (the profile in docs/benchmarks.md).
        """
        pts = np.asarray(data, dtype=float)
        out = np.empty((len(params), len(pts)), dtype=bool)
        for start in range(0, len(pts), chunk):
            block = slice(start, start + chunk)
            np.less_equal(cls.residuals_batch(params, pts[block]), threshold, out=out[:, block])
        return out

    def residuals(self, data) -> np.ndarray:
        """Absolute distance of each datum from the model, shape (N,)."""
        return self.residuals_batch(self._params[None], _points(data, self._dim))[0]

    @classmethod
    def from_minimal(cls, data) -> list:
        """Every model through a minimal sample (empty if degenerate)."""
        pts = _points(data, cls._dim)
        params, _ = cls.minimal_batch(np.arange(len(pts))[None], pts)
        return [cls._from_row(row) for row in params]

    def __repr__(self) -> str:
        return f"{type(self).__name__}.from_params({np.array2string(self._params, precision=6)})"


def _scale(pts: np.ndarray) -> float:
    return float(np.abs(pts).max()) if pts.size else 0.0


class LineModel(_BatchModel):
    """2-D line ``nx*x + ny*y = c`` with unit normal; residual = perpendicular distance.

    Parameters
    ----------
    normal : (2,) array
        Normal direction (normalised here).
    offset : float
        ``c``, the signed distance of the line from the origin.
    """

    sample_size = 2
    _dim = 2

    def __init__(self, normal, offset):
        nrm = np.asarray(normal, dtype=float)
        length = np.hypot(*nrm)
        if not length > 0:
            raise ValueError("`normal` must be non-zero")
        super().__init__(np.r_[nrm / length, float(offset) / length])

    @property
    def normal(self) -> np.ndarray:
        return self._params[:2].copy()

    @property
    def offset(self) -> float:
        return float(self._params[2])

    def slope_intercept(self) -> tuple[float, float]:
        """``(a, b)`` of ``y = a + b x`` (inf for a vertical line)."""
        nx, ny, c = self._params
        if abs(ny) < _EPS:
            return float("inf"), float("inf")
        return float(c / ny), float(-nx / ny)

    @classmethod
    def from_estimate(cls, data):
        """Total least squares (orthogonal regression) through ``data (N, 2)``."""
        pts = _points(data, 2)
        if len(pts) < 2:
            return FailedEstimate(f"a line needs 2 points, got {len(pts)}")
        centre = pts.mean(axis=0)
        _, s, vt = np.linalg.svd(pts - centre, full_matrices=False)
        if s[0] <= _EPS * max(1.0, _scale(pts)):
            return FailedEstimate("all points coincide")
        normal = vt[-1]
        return cls._from_row(np.r_[normal, normal @ centre])

    @classmethod
    def minimal_batch(cls, samples, data):
        pts = _points(data, 2)
        p, q = pts[samples[:, 0]], pts[samples[:, 1]]
        d = q - p
        length = np.hypot(d[:, 0], d[:, 1])
        ok = length > _EPS * max(1.0, _scale(pts))
        normal = np.stack([-d[ok, 1], d[ok, 0]], axis=1) / length[ok, None]
        offset = np.einsum("ij,ij->i", normal, p[ok])
        return np.column_stack([normal, offset]), np.flatnonzero(ok)

    @staticmethod
    def residuals_batch(params, data):
        params = np.asarray(params, dtype=float)
        r = params[:, :2] @ np.asarray(data, dtype=float).T
        r -= params[:, 2:3]
        return np.abs(r, out=r)


class CircleModel(_BatchModel):
    """Circle ``|p - centre| = radius``; residual = ``| |p - centre| - radius |``.

    Three points determine it (Sec. II's example); the least-squares fit is the
    algebraic (Kasa) circle refined by Gauss-Newton on the geometric distance.
    """

    sample_size = 3
    _dim = 2

    def __init__(self, center, radius):
        super().__init__(np.r_[np.asarray(center, dtype=float), float(radius)])

    @property
    def center(self) -> np.ndarray:
        return self._params[:2].copy()

    @property
    def radius(self) -> float:
        return float(self._params[2])

    @classmethod
    def minimal_batch(cls, samples, data):
        pts = _points(data, 2)
        a, b, c = pts[samples[:, 0]], pts[samples[:, 1]], pts[samples[:, 2]]
        ab, ac = b - a, c - a
        det = 2.0 * (ab[:, 0] * ac[:, 1] - ab[:, 1] * ac[:, 0])
        scale = max(1.0, _scale(pts))
        ok = np.abs(det) > 1e-9 * scale * scale
        ab2, ac2 = (ab * ab).sum(1), (ac * ac).sum(1)
        ux = (ac[:, 1] * ab2 - ab[:, 1] * ac2)[ok] / det[ok]
        uy = (ab[:, 0] * ac2 - ac[:, 0] * ab2)[ok] / det[ok]
        centre = a[ok] + np.column_stack([ux, uy])
        return np.column_stack([centre, np.hypot(ux, uy)]), np.flatnonzero(ok)

    @staticmethod
    def residuals_batch(params, data):
        params = np.asarray(params, dtype=float)
        pts = np.asarray(data, dtype=float)
        dx = pts[None, :, 0] - params[:, 0:1]
        dy = pts[None, :, 1] - params[:, 1:2]
        r = np.hypot(dx, dy)
        r -= params[:, 2:3]
        return np.abs(r, out=r)

    @classmethod
    def from_estimate(cls, data, iterations: int = 20):
        pts = _points(data, 2)
        if len(pts) < 3:
            return FailedEstimate(f"a circle needs 3 points, got {len(pts)}")
        centre0 = pts.mean(axis=0)
        q = pts - centre0
        design = np.column_stack([q, np.ones(len(q))])
        rhs = (q * q).sum(1)
        sol, *_ = np.linalg.lstsq(design, rhs, rcond=None)
        if np.linalg.matrix_rank(design) < 3:
            return FailedEstimate("points are collinear or coincide")
        cx, cy = sol[0] / 2.0, sol[1] / 2.0
        r2 = sol[2] + cx * cx + cy * cy
        if not r2 > 0:
            return FailedEstimate("points are collinear")
        x = np.array([cx, cy, np.sqrt(r2)])
        for _ in range(iterations):                   # Gauss-Newton, geometric distance
            d = q - x[:2]
            dist = np.hypot(d[:, 0], d[:, 1])
            if np.any(dist < _EPS):
                break
            jac = np.column_stack([-d / dist[:, None], -np.ones(len(q))])
            step, *_ = np.linalg.lstsq(jac, -(dist - x[2]), rcond=None)
            x += step
            if np.linalg.norm(step) < 1e-12 * max(1.0, x[2]):
                break
        if not (np.all(np.isfinite(x)) and x[2] > 0):
            return FailedEstimate("the fit diverged (points nearly collinear)")
        return cls._from_row(np.r_[x[:2] + centre0, x[2]])


class PlaneModel(_BatchModel):
    """Plane ``n . X = d`` in 3-D with unit normal; residual = perpendicular distance."""

    sample_size = 3
    _dim = 3

    def __init__(self, normal, offset):
        nrm = np.asarray(normal, dtype=float)
        length = np.linalg.norm(nrm)
        if not length > 0:
            raise ValueError("`normal` must be non-zero")
        super().__init__(np.r_[nrm / length, float(offset) / length])

    @property
    def normal(self) -> np.ndarray:
        return self._params[:3].copy()

    @property
    def offset(self) -> float:
        return float(self._params[3])

    @classmethod
    def minimal_batch(cls, samples, data):
        pts = _points(data, 3)
        a, b, c = pts[samples[:, 0]], pts[samples[:, 1]], pts[samples[:, 2]]
        nrm = np.cross(b - a, c - a)
        length = np.linalg.norm(nrm, axis=1)
        scale = max(1.0, _scale(pts))
        ok = length > 1e-9 * scale * scale
        unit = nrm[ok] / length[ok, None]
        return np.column_stack([unit, np.einsum("ij,ij->i", unit, a[ok])]), np.flatnonzero(ok)

    @staticmethod
    def residuals_batch(params, data):
        params = np.asarray(params, dtype=float)
        r = params[:, :3] @ np.asarray(data, dtype=float).T
        r -= params[:, 3:4]
        return np.abs(r, out=r)

    @classmethod
    def from_estimate(cls, data):
        pts = _points(data, 3)
        if len(pts) < 3:
            return FailedEstimate(f"a plane needs 3 points, got {len(pts)}")
        centre = pts.mean(axis=0)
        _, s, vt = np.linalg.svd(pts - centre, full_matrices=False)
        if s[1] <= 1e-9 * max(1.0, _scale(pts)):
            return FailedEstimate("points are collinear or coincide")
        return cls._from_row(np.r_[vt[-1], vt[-1] @ centre])
