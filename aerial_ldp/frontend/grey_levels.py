"""An ortho's grey levels as the landmarks are cut from them.

8-bit values are used as they are; a 16-bit or float ortho is stretched from its
0.5 / 99.5 % over its data pixels (not its nodata value, nor NaN), once for the
whole ortho so that every tile and chip has the same grey levels.

References
----------
Fischler & Bolles (1981), Sec. IV.E: the landmark chips the correlator matches.
"""

from __future__ import annotations

import numpy as np

__all__ = ["stretch_of", "to_gray_u8"]


def to_gray_u8(data: np.ndarray, lo_hi: tuple[float, float] | None) -> np.ndarray:
    """uint8 grey levels: as they are, or stretched from ``lo_hi`` (the ortho's 0.5 / 99.5 %);
    NaN (no data) becomes 0."""
    if lo_hi is None:
        return np.asarray(data)
    lo, hi = lo_hi
    g = np.clip((data - lo) * (255.0 / max(hi - lo, 1e-9)), 0, 255)
    return np.nan_to_num(g, nan=0.0).astype(np.uint8)


def stretch_of(sample: np.ndarray, valid: np.ndarray | None = None
               ) -> tuple[float, float] | None:
    """Grey stretch of a non-uint8 ortho from a decimated sample of it (None for uint8),
    over its data pixels only (``valid``, and finite values)."""
    if sample.dtype == np.uint8:
        return None
    values = np.asarray(sample if valid is None else sample[valid], dtype=float)
    values = values[np.isfinite(values)]
    if values.size == 0:
        return 0.0, 1.0  # no data in the sample: nothing to stretch
    lo, hi = np.percentile(values, [0.5, 99.5])
    return float(lo), float(hi)
