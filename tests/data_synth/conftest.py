"""Small worlds shared by the data_synth tests (session-scoped: built once)."""

import numpy as np
import pytest

from data_synth.imagery import SceneOptions
from data_synth.world import make_world


@pytest.fixture(scope="session")
def small_world():
    """400 x 400 m at 1 m (DEM 2 m), rolling terrain, a town with buildings."""
    return make_world(None, size_m=(400.0, 400.0), gsd_m=1.0, dem_cell_m=2.0, relief_m=40.0,
                      seed=1, scene=SceneOptions(town_fraction=0.3))


@pytest.fixture(scope="session")
def line_world():
    """800 x 400 m at 0.5 m: room for a short flight line of small frames."""
    return make_world(None, size_m=(800.0, 400.0), gsd_m=0.5, dem_cell_m=2.0, relief_m=30.0,
                      seed=2)


@pytest.fixture(scope="session")
def blob_world():
    """Rolling terrain, no buildings; the ortho is Gaussian blobs on a 25 m grid."""
    w = make_world(None, size_m=(400.0, 400.0), gsd_m=0.5, dem_cell_m=2.0, relief_m=40.0,
                   seed=3, scene=SceneOptions(town_fraction=0.0))
    gx, gy = np.meshgrid(np.arange(-150, 151, 25.0), np.arange(-150, 151, 25.0))
    sites = np.column_stack([gx.ravel(), gy.ravel()]) + w.origin[:2]
    pix = w.ortho_pixel(sites)
    yy, xx = np.mgrid[0:w.ortho.shape[0], 0:w.ortho.shape[1]] + 0.5
    img = np.full(yy.shape, 40.0)
    for x, y in pix:
        near = (np.abs(xx - x) < 15) & (np.abs(yy - y) < 15)
        img[near] += 200 * np.exp(-((xx[near] - x) ** 2 + (yy[near] - y) ** 2) / (2 * 3.0**2))
    return w.replace(ortho=np.clip(img, 0, 255).astype(np.uint8)), sites
