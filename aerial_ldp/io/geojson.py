"""Frame footprints as GeoJSON (RFC 7946: WGS84 longitude, latitude, height).

RFC 7946 fixes the coordinates to WGS84 lon/lat, so the polygons are
reprojected; each feature also carries the vertices in the output CRS
(``properties.coordinates_crs``, with ``properties.crs``) for tools that
want grid coordinates.

References
----------
Fischler & Bolles (1981), Sec. IV.E (the frame's ground coverage follows
from its recovered pose).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Iterable

import numpy as np

from aerial_ldp.io.jsonfile import read_json
from aerial_ldp.errors import DataFileError
from aerial_ldp.geo.crs import crs_label, reproject
from aerial_ldp.io.atomic import as_list_item, json_list_item, write_json, write_json_with_list

__all__ = ["footprint_feature", "feature_collection", "write_geojson", "write_feature_collection",
           "read_geojson", "read_feature_item", "write_feature_items"]


def footprint_feature(name: str, points_crs, crs, properties: dict | None = None) -> dict:
    """A GeoJSON Polygon feature of the (M, 3) footprint ``points_crs`` in ``crs``."""
    pts = np.asarray(points_crs, dtype=float).reshape(-1, 3)
    lonlat = reproject(pts, crs, "EPSG:4979") if len(pts) else pts
    ring = np.vstack([lonlat, lonlat[:1]]) if len(lonlat) else lonlat
    # RFC 7946 wants exterior rings counter-clockwise in lon/lat
    x, y = ring[:, 0], ring[:, 1]
    if len(ring) > 3 and np.sum((x[1:] - x[:-1]) * (y[1:] + y[:-1])) > 0:
        ring = ring[::-1]
    props = {"frame": name, "crs": crs_label(crs),
             "coordinates_crs": np.round(pts, 4).tolist()}
    props.update(properties or {})
    return {"type": "Feature", "id": name, "properties": props,
            "geometry": {"type": "Polygon", "coordinates": [np.round(ring, 9).tolist()]}}


def feature_collection(features: list[dict]) -> dict:
    return {"type": "FeatureCollection", "features": list(features)}


def write_feature_collection(path, features: Iterable[dict]) -> Path:
    """Write a FeatureCollection of ``features`` (any iterable, read once) atomically.

    Streamed, one feature in memory at a time; the bytes are those of
    :func:`write_geojson` on the whole collection (2-space indented JSON).
    """
    return write_feature_items(path, map(json_list_item, features))


def write_feature_items(path, items: Iterable[str]) -> Path:
    """:func:`write_feature_collection` of features already laid out as list items
    (:func:`read_feature_item`), without decoding and encoding them again."""
    return write_json_with_list(path, {"type": "FeatureCollection"}, "features", items)


def read_feature_item(path) -> str:
    """A Feature file of :func:`write_geojson` as an item of a collection's list.

    The text of the file indented as :func:`aerial_ldp.io.atomic.json_list_item`
    would lay the decoded feature out (:func:`~aerial_ldp.io.atomic.as_list_item`),
    so a collection of them is byte for byte :func:`write_feature_collection`'s:
    the Python JSON encoder that indentation needs costs a batch ten times what
    the copy does. The file is still decoded once, to refuse one that is not a
    Feature.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise DataFileError(f"GeoJSON `{path}` cannot be read: {error}") from None
    try:
        kind = json.loads(text).get("type")
    except (ValueError, AttributeError) as error:
        raise DataFileError(f"GeoJSON `{path}` cannot be read: {error}") from None
    if kind != "Feature":
        raise DataFileError(f"`{path}` is not a GeoJSON Feature")
    return as_list_item(text)


def write_geojson(path, obj: dict) -> Path:
    """Write a Feature or FeatureCollection atomically."""
    return write_json(path, obj)


def read_geojson(path) -> dict:
    path = Path(path)
    d = read_json(path, None, "GeoJSON `{path}` cannot be read: {error}")
    if d.get("type") not in ("Feature", "FeatureCollection"):
        raise DataFileError(f"`{path}` is not a GeoJSON Feature or FeatureCollection")
    return d
