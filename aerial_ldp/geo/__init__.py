"""Geodesy: CRS handling, the local ENU solving frame, georeferencing outputs.

``LocalFrame`` loads eagerly (every solve needs it); the rest load on first use.
"""

from __future__ import annotations

import importlib
from typing import Any

from aerial_ldp.geo.frame import LocalFrame

__all__ = ["LocalFrame", "Dem", "Footprint", "footprint", "intersect_dem", "Ortho",
           "orthorectify", "ground_control_points", "GeodeticPose", "geodetic_pose",
           "reproject", "as_crs", "require_crs", "enu_from_grid_at", "geodesic_inverse",
           "geodesic_direct"]

_LAZY = {
    "Dem": ("aerial_ldp.geo.dem", "Dem"),
    "Footprint": ("aerial_ldp.geo.footprint", "Footprint"),
    "footprint": ("aerial_ldp.geo.footprint", "footprint"),
    "intersect_dem": ("aerial_ldp.geo.footprint", "intersect_dem"),
    "Ortho": ("aerial_ldp.geo.ortho", "Ortho"),
    "orthorectify": ("aerial_ldp.geo.ortho", "orthorectify"),
    "ground_control_points": ("aerial_ldp.geo.gcps", "ground_control_points"),
    "GeodeticPose": ("aerial_ldp.geo.pose", "GeodeticPose"),
    "geodetic_pose": ("aerial_ldp.geo.pose", "geodetic_pose"),
    "reproject": ("aerial_ldp.geo.crs", "reproject"),
    "as_crs": ("aerial_ldp.geo.crs", "as_crs"),
    "require_crs": ("aerial_ldp.geo.crs", "require_crs"),
    "enu_from_grid_at": ("aerial_ldp.geo.crs", "enu_from_grid_at"),
    "geodesic_inverse": ("aerial_ldp.geo.geodesy", "inverse"),
    "geodesic_direct": ("aerial_ldp.geo.geodesy", "direct"),
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        module, attr = _LAZY[name]
        value = getattr(importlib.import_module(module), attr)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'aerial_ldp.geo' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
