"""The :class:`World` record: an ortho over a surface model, its geometry and its directory I/O.

See :mod:`data_synth.world` for the on-disk layout.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import rasterio
from rasterio.transform import Affine

from aerial_ldp.io.jsonfile import read_json
from aerial_ldp.errors import DataFileError, InputError
from aerial_ldp.geo import LocalFrame
from aerial_ldp.geo.dem import bilinear
from data_synth._rasters import _bounds, _to_pixel, check_covers, read_raster

__all__ = ["World", "FORMAT"]

FORMAT = "aerial_ldp.world/1"


@dataclass(frozen=True, eq=False)
class World:
    """An ortho over a surface model, in a projected CRS, with its solving frame.

    Attributes
    ----------
    ortho : (H, W) or (H, W, 3) uint8 array
        The orthophoto (gray or RGB), north-up.
    ortho_transform : Affine
        Pixel-corner -> CRS transform of the ortho (rasterio convention).
    dem : (h, w) float32 array
        Surface heights, metres above the ellipsoid, at cell centres.
    dem_transform : Affine
        Pixel-corner -> CRS transform of the DEM.
    crs : str
        The CRS (as ``pyproj.CRS.to_string()``).
    frame : aerial_ldp.geo.LocalFrame
        The local ENU solving frame at the scene origin.
    root : Path or None
        The directory the world was loaded from / saved to.
    seed : int or None
        The generator seed (None for a user's ortho).
    meta : dict
        Everything else in ``world.json`` (sun, generator options, ...).
    """

    ortho: np.ndarray
    ortho_transform: Affine
    dem: np.ndarray
    dem_transform: Affine
    crs: str
    frame: LocalFrame
    root: Path | None = None
    seed: int | None = None
    meta: dict = field(default_factory=dict)

    # ------------------------------------------------------------------ paths
    @property
    def ortho_path(self) -> Path | None:
        return None if self.root is None else self.root / "ortho.tif"

    @property
    def dem_path(self) -> Path | None:
        return None if self.root is None else self.root / "dem.tif"

    @property
    def json_path(self) -> Path | None:
        return None if self.root is None else self.root / "world.json"

    # --------------------------------------------------------------- geometry
    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(left, bottom, right, top) of the ortho, CRS units."""
        return _bounds(self.ortho_transform, self.ortho.shape[:2])

    @property
    def gsd_m(self) -> float:
        return float(abs(self.ortho_transform.a))

    @property
    def dem_cell_m(self) -> float:
        return float(abs(self.dem_transform.a))

    @property
    def origin(self) -> np.ndarray:
        """(3,) scene origin in CRS coordinates (x, y, ellipsoidal height)."""
        return self.frame.origin

    def height_at(self, xy) -> np.ndarray:
        """(N,) bilinear surface heights at (N, 2) CRS positions (edge-clamped)."""
        xy = np.atleast_2d(np.asarray(xy, dtype=float))
        if xy.ndim != 2 or xy.shape[1] < 2:
            raise InputError(f"`xy` must have shape (N, 2), got {xy.shape}")
        col, row = _to_pixel(self.dem_transform, xy[:, 0], xy[:, 1])
        return bilinear(self.dem, col - 0.5, row - 0.5)

    def ground_enu(self, xy) -> np.ndarray:
        """(N, 3) local ENU of CRS positions (N, 2) lifted onto the surface."""
        xy = np.atleast_2d(np.asarray(xy, dtype=float))[:, :2]
        pts = np.column_stack([xy, self.height_at(xy)])
        return self.frame.enu_from_crs(pts)

    def ortho_pixel(self, xy) -> np.ndarray:
        """(N, 2) continuous ortho pixel positions (col, row) of CRS positions."""
        xy = np.atleast_2d(np.asarray(xy, dtype=float))
        return np.column_stack(_to_pixel(self.ortho_transform, xy[:, 0], xy[:, 1]))

    def crs_of_ortho_pixel(self, pixels) -> np.ndarray:
        """(N, 2) CRS positions of continuous ortho pixel positions (col, row)."""
        p = np.atleast_2d(np.asarray(pixels, dtype=float))
        a = self.ortho_transform
        return np.column_stack([a.c + a.a * p[:, 0] + a.b * p[:, 1],
                                a.f + a.d * p[:, 0] + a.e * p[:, 1]])

    def replace(self, **changes) -> "World":
        """A copy with some fields changed (e.g. a modified ``ortho`` / ``dem``)."""
        return dataclasses.replace(self, **changes)

    # --------------------------------------------------------------------- io
    def save(self, out_dir) -> "World":
        """Write ``world.json``, ``ortho.tif`` and ``dem.tif`` into ``out_dir``."""
        root = Path(out_dir)
        root.mkdir(parents=True, exist_ok=True)
        bands = 1 if self.ortho.ndim == 2 else self.ortho.shape[2]
        h, w = self.ortho.shape[:2]
        profile = dict(driver="GTiff", width=w, height=h, count=bands, dtype="uint8",
                       crs=self.crs, transform=self.ortho_transform, tiled=True,
                       blockxsize=256, blockysize=256, compress="deflate", zlevel=1)
        if bands == 3:
            profile["photometric"] = "RGB"
        with rasterio.open(root / "ortho.tif", "w", **profile) as dst:
            data = self.ortho[None] if bands == 1 else np.moveaxis(self.ortho, 2, 0)
            dst.write(data)
        dh, dw = self.dem.shape
        with rasterio.open(root / "dem.tif", "w", driver="GTiff", width=dw, height=dh, count=1,
                           dtype="float32", crs=self.crs, transform=self.dem_transform,
                           compress="deflate", zlevel=1, predictor=3) as dst:
            dst.write(self.dem.astype(np.float32)[None])
        doc = {
            "format": FORMAT,
            "crs": self.crs,
            "bounds": list(self.bounds),
            "seed": self.seed,
            "origin": self.frame.origin.tolist(),
            "frame": self.frame.as_dict(),
            "ortho": {"file": "ortho.tif", "gsd_m": self.gsd_m, "shape": list(self.ortho.shape)},
            "dem": {"file": "dem.tif", "cell_m": self.dem_cell_m, "shape": list(self.dem.shape),
                    "heights": "ellipsoidal metres, surface (terrain + buildings)"},
            **self.meta,
        }
        (root / "world.json").write_text(json.dumps(doc, indent=2))
        return self.replace(root=root)

    @classmethod
    def load(cls, world_dir) -> "World":
        """Read a world directory written by :meth:`save` (rasterio).

        Raises
        ------
        DataFileError
            A missing, corrupt or inconsistent file (the message names it).
        """
        root = Path(world_dir)
        jpath = root / "world.json"
        doc = read_json(jpath, "{path}: no world here (missing world.json)",
                        "{path}: unreadable world description ({error})")
        if doc.get("format") != FORMAT:
            raise DataFileError(f"{jpath}: format {doc.get('format')!r}, expected {FORMAT!r}")
        ortho, otr, ocrs = read_raster(root / doc["ortho"]["file"], kind="ortho")
        dem, dtr, dcrs = read_raster(root / doc["dem"]["file"], kind="dem")
        if ocrs != dcrs:
            raise DataFileError(f"{root / 'dem.tif'}: CRS {dcrs} differs from the ortho's {ocrs}")
        check_covers(dtr, dem.shape, otr, ortho.shape[:2], root / doc["dem"]["file"])
        meta = {k: v for k, v in doc.items()
                if k not in ("format", "crs", "bounds", "seed", "origin", "frame", "ortho", "dem")}
        return cls(ortho, otr, dem, dtr, ocrs, LocalFrame(ocrs, doc["origin"]), root,
                   doc.get("seed"), meta)
