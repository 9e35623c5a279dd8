"""``ransac(data, model_class, ...)``: the scikit-image-style entry point.

Wraps a model class (``from_estimate(*data)`` -> model or falsy failure,
``model.residuals(*data)``) as an estimator for :func:`~aerial_ldp.ransac.run`.
Classes with the batch hooks of :mod:`aerial_ldp.ransac.models`
(``minimal_batch``, ``residuals_batch``, ``from_params``) take the vectorised
path; any other class (e.g. ``skimage.measure.LineModelND``) is fitted one
sample at a time and scored with its own ``residuals``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from aerial_ldp.errors import InputError
from aerial_ldp.ransac.engine import run
from aerial_ldp.ransac.options import RansacOptions, RansacResult

__all__ = ["ransac", "ModelEstimator"]


def _as_data(data) -> tuple[np.ndarray, ...]:
    arrays = tuple(data) if isinstance(data, (tuple, list)) else (data,)
    if not arrays:
        raise InputError("`data` must hold at least one array")
    out = []
    for arr in arrays:
        a = np.asarray(arr, dtype=float)
        if a.ndim == 0:
            raise InputError("`data` must be an array of shape (N, ...), got a scalar")
        if not np.all(np.isfinite(a)):
            raise InputError("`data` contains NaN or infinite values")
        out.append(a)
    if len({len(a) for a in out}) != 1:
        raise InputError(f"`data` arrays have different lengths: {[len(a) for a in out]}")
    return tuple(out)


class ModelEstimator:
    """Estimator protocol for a scikit-image-style model class on fixed data."""

    def __init__(self, data, model_class, min_samples: int, residual_threshold: float,
                 is_data_valid=None, is_model_valid=None):
        self.data = _as_data(data)
        self.model_class = model_class
        self.num_data = len(self.data[0])
        if isinstance(min_samples, bool) or int(min_samples) != min_samples or min_samples < 1:
            raise InputError(f"`min_samples` must be a positive integer, got {min_samples!r}")
        if self.num_data < min_samples:
            raise InputError(f"`data` has {self.num_data} points, fewer than `min_samples` = {min_samples}")
        thr = float(residual_threshold)
        if not (math.isfinite(thr) and thr > 0):
            raise InputError(f"`residual_threshold` must be a positive finite number, got {residual_threshold!r}")
        self.sample_size, self.threshold = int(min_samples), thr
        self.is_model_valid = is_model_valid
        self.fast = (is_model_valid is None and hasattr(model_class, "minimal_batch")
                     and hasattr(model_class, "residuals_batch") and hasattr(model_class, "from_params")
                     and getattr(model_class, "sample_size", min_samples) == min_samples)
        if is_data_valid is not None:
            self.valid_samples = lambda samples: np.array(
                [bool(is_data_valid(*(d[row] for d in self.data))) for row in samples], dtype=bool)

    def fit_minimal(self, samples):
        if self.fast:
            return self.model_class.minimal_batch(samples, *self.data)
        models, index = [], []
        minimal = getattr(self.model_class, "from_minimal", None)
        for k, row in enumerate(samples):
            sub = tuple(d[row] for d in self.data)
            for model in (minimal(*sub) if minimal else [self.model_class.from_estimate(*sub)]):
                if model and (self.is_model_valid is None or self.is_model_valid(model, *sub)):
                    models.append(model)
                    index.append(k)
        return models, np.asarray(index, dtype=np.int64)

    def inliers(self, models):
        if self.fast and hasattr(self.model_class, "inliers_batch"):
            return self.model_class.inliers_batch(models, *self.data, self.threshold)
        return self.residuals(models) <= self.threshold

    def residuals(self, models):
        if self.fast:
            return self.model_class.residuals_batch(models, *self.data)
        if len(models) == 0:
            return np.empty((0, self.num_data))
        return np.stack([np.abs(np.asarray(m.residuals(*self.data), dtype=float)) for m in models])

    def as_model(self, model):
        """A parameter row from the fast path becomes a model instance."""
        return self.model_class.from_params(model) if isinstance(model, np.ndarray) else model

    def refit(self, mask, model):
        return self.model_class.from_estimate(*(d[mask] for d in self.data))

    def refit_inliers(self, model):
        return np.abs(np.asarray(self.as_model(model).residuals(*self.data))) <= self.threshold


def ransac(data, model_class, min_samples: int, residual_threshold: float, *, rng=None,
           is_data_valid=None, is_model_valid=None, options: RansacOptions | None = None,
           **option_overrides) -> RansacResult:
    """Fit ``model_class`` to ``data`` with RANSAC (Sec. II).

    Parameters
    ----------
    data : (N, ...) array or tuple of (N, ...) arrays
        The data; a tuple is passed to the model's methods as separate arguments.
    model_class : type
        ``from_estimate(*data)`` -> model or falsy failure, ``model.residuals(*data)``;
        optionally ``from_minimal(*data)`` -> list of models and the batch hooks
        of :mod:`aerial_ldp.ransac.models`.
    min_samples : int
        Data per minimal sample (the paper's n).
    residual_threshold : float > 0
        Error tolerance: a datum with ``|residual| <= residual_threshold`` joins
        the consensus (Sec. II.A).
    rng : seed or numpy Generator, optional
    is_data_valid : callable, optional
        ``is_data_valid(*sample_data) -> bool``; a refused sample is degenerate.
    is_model_valid : callable, optional
        ``is_model_valid(model, *sample_data) -> bool``.
    options : RansacOptions, optional
    **option_overrides
        Any :class:`RansacOptions` field, e.g. ``max_trials=500``,
        ``sampler="exhaustive"``, ``accept_consensus=7``.

    Returns
    -------
    RansacResult
        ``model`` (an instance of ``model_class``, or None), ``inliers``
        ((N,) bool), ``stats``, ``ok``, ``reason``; unpacks as
        ``model, inliers``.

    Examples
    --------
    >>> import numpy as np
    >>> from aerial_ldp.ransac import ransac, LineModel
    >>> x = np.arange(10.0)
    >>> pts = np.column_stack([x, 2 * x + 1])
    >>> pts[3] = (3, 40)
    >>> model, inliers = ransac(pts, LineModel, 2, 0.1, rng=0)
    >>> int(inliers.sum()), [round(v, 6) for v in model.slope_intercept()]
    (9, [1.0, 2.0])
    """
    options = options or RansacOptions()
    if option_overrides:
        known = {f.name for f in dataclasses.fields(RansacOptions)}
        unknown = sorted(set(option_overrides) - known)
        if unknown:
            raise TypeError(f"ransac() got unexpected keyword argument(s) {unknown}")
        options = dataclasses.replace(options, **option_overrides)
    estimator = ModelEstimator(data, model_class, min_samples, residual_threshold,
                               is_data_valid, is_model_valid)
    result = run(estimator, options, rng)
    if result.model is not None:
        result.model = estimator.as_model(result.model)
    return result
