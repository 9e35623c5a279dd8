"""Planted-outlier data for the engine tests (fixed seeds)."""

from __future__ import annotations

import numpy as np
import pytest


def planted_line(n=300, outlier_frac=0.4, noise=0.1, seed=0):
    """Points near y = 0.5 x + 2 on x in [0, 100] plus uniform gross errors."""
    rng = np.random.default_rng(seed)
    x = rng.uniform(0, 100, n)
    y = 0.5 * x + 2 + rng.normal(0, noise, n)
    outlier = np.zeros(n, bool)
    outlier[rng.choice(n, int(round(outlier_frac * n)), replace=False)] = True
    y[outlier] = rng.uniform(-20, 80, outlier.sum())
    # keep gross errors gross: at least 2 units from the line
    y[outlier] += np.where(np.abs(y[outlier] - (0.5 * x[outlier] + 2)) < 2, 5.0, 0.0)
    return np.column_stack([x, y]), ~outlier


@pytest.fixture
def line_data():
    return planted_line()


@pytest.fixture
def small_line_data():
    return planted_line(n=30, outlier_frac=0.3, seed=3)
