"""The landmark database: control points with 3-D coordinates and image chips.

Two on-disk layouts, chosen by the file name (docs/frontend.md):

``NAME.gpkg`` + ``NAME.chips.npy`` (the scalable one, written for ``.gpkg``)
    A GeoPackage layer ``landmarks`` of Point Z features with an R-tree
    spatial index (GIS tools read it as it is; a bounding-box query reads
    only the landmarks inside), the same properties as below with the chip
    affine as nine columns ``a00 .. a22``; and the chips as one ``(N, P, P)``
    ``.npy`` array that is memory-mapped on load, so only the chips a frame
    touches are ever read from disk.
``NAME.geojson`` + ``NAME.chips.npz`` (the original one, still read and written):

``NAME.geojson``
    A GeoJSON FeatureCollection of Point features ``[x, y, height]`` in the
    database CRS, which is carried explicitly in a top-level ``"crs"`` member
    (``{"type": "name", "properties": {"name": <CRS string or WKT>}}``).
    Each feature's properties: ``id``, ``chip_index``, ``chip_gsd`` (CRS units
    per chip pixel), ``chip_affine`` (3 x 3, maps chip pixel ``(u, v, 1)``,
    corner origin, to CRS ``(x, y, height)`` on the local terrain plane),
    ``texture`` (minimum-eigenvalue corner response), ``uniqueness``
    (1 - second / best autocorrelation peak within the search radius),
    ``height_sigma_m`` (the standard deviation of the landmark's height: the
    DEM's stated accuracy with its roughness under the feature; absent in
    older databases, read as 0).
    A top-level ``"aerial_ldp"`` member records the format name, version
    and the chip archive's file name.
``NAME.chips.npz``
    ``chips`` (N, P, P) grey chips, ``ids`` (N,) landmark ids.

A database without a CRS is refused (:class:`~aerial_ldp.errors.DataFileError`).
On read, ``crs=`` reprojects the points and their chip geometry (pyproj).

References
----------
Fischler & Bolles (1981), Sec. IV.E: landmarks with known ground coordinates,
located in the image by cross correlation.
"""

from __future__ import annotations

import json
import os
import warnings
import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pyproj import CRS, Transformer

from aerial_ldp.io.jsonfile import read_json
from aerial_ldp.errors import DataFileError, InputError
from aerial_ldp.geo.frame import LocalFrame
from aerial_ldp.io.atomic import atomic_path, write_text

__all__ = ["LandmarkDatabase", "FORMAT_NAME", "FORMAT_VERSION", "GPKG_LAYER", "convert_database",
           "read_database_meta"]

FORMAT_NAME = "aerial_ldp.landmarks"
FORMAT_VERSION = 1
GPKG_LAYER = "landmarks"
_AFFINE_COLUMNS = [f"a{i}{j}" for i in range(3) for j in range(3)]
# ISO WKB of a Point Z: byte order (1 = little endian), type 1001, x, y, z
_WKB_POINT_Z = np.dtype([("order", "u1"), ("type", "<u4"), ("x", "<f8"), ("y", "<f8"), ("z", "<f8")])
_CHUNK = 4096  # chips copied per step when writing the chip store


def _is_gpkg(path) -> bool:
    return Path(path).suffix.lower() == ".gpkg"


def _gpkg_paths(path) -> tuple[Path, Path]:
    p = Path(path)
    return p, p.with_name(p.stem + ".chips.npy")


def _paths(path: str | os.PathLike) -> tuple[Path, Path]:
    p = Path(path)
    if p.suffix.lower() in (".geojson", ".json"):
        base = p.with_suffix("")
    else:
        base = p
    return base.with_suffix(".geojson"), base.with_name(base.name + ".chips.npz")


@dataclass(frozen=True)
class LandmarkDatabase:
    """Landmarks in one CRS, with chips from the orthophoto.

    Parameters
    ----------
    ids : (N,) array of str
    xyz : (N, 3) array
        CRS x, y and height of each landmark.
    crs : pyproj.CRS
        The CRS of ``xyz`` and ``chip_affine``; mandatory.
    chips : (N, P, P) array
        Grey chips, north-up in the source CRS, centred on the landmark.
    chip_affine : (N, 3, 3) array
        ``[x, y, h] = A @ [u, v, 1]``: chip pixel (corner origin) to CRS
        coordinates on the landmark's local terrain plane.
    chip_gsd : (N,) array
        CRS units per chip pixel.
    texture, uniqueness : (N,) arrays
        Selection scores (see :mod:`aerial_ldp.frontend.landmarks`).
    meta : dict
        The database's metadata (sources, options; ``ortho_sigma_m``: the
        reference ortho's stated horizontal accuracy, m).
    height_sigma_m : (N,) array, optional
        Standard deviation of each landmark's height, m (default 0): how well
        the DEM gives the height of the feature the chip shows
        (:mod:`aerial_ldp.frontend.control`).
    """

    ids: np.ndarray
    xyz: np.ndarray
    crs: CRS
    chips: np.ndarray
    chip_affine: np.ndarray
    chip_gsd: np.ndarray
    texture: np.ndarray
    uniqueness: np.ndarray
    meta: dict = field(default_factory=dict)
    height_sigma_m: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.crs is None:
            raise InputError("`crs` is required: a landmark database must carry its CRS")
        object.__setattr__(self, "crs", CRS.from_user_input(self.crs))
        ids = np.asarray(self.ids).astype(str)
        n = len(ids)
        xyz = np.asarray(self.xyz, dtype=float).reshape(-1, 3)
        chips = np.asarray(self.chips)
        affine = np.asarray(self.chip_affine, dtype=float).reshape(-1, 3, 3)
        for name, arr, lead in (("xyz", xyz, n), ("chips", chips, n), ("chip_affine", affine, n)):
            if len(arr) != lead:
                raise InputError(f"`{name}` has {len(arr)} rows but there are {n} ids")
        if chips.ndim != 3 or (n and chips.shape[1] != chips.shape[2]):
            raise InputError(f"`chips` must have shape (N, P, P), got {chips.shape}")
        if len(set(ids.tolist())) != n:
            raise InputError("`ids` must be unique")
        object.__setattr__(self, "ids", ids)
        object.__setattr__(self, "xyz", xyz)
        object.__setattr__(self, "chips", chips)
        object.__setattr__(self, "chip_affine", affine)
        if self.height_sigma_m is None:
            object.__setattr__(self, "height_sigma_m", np.zeros(n))
        for name in ("chip_gsd", "texture", "uniqueness", "height_sigma_m"):
            arr = np.broadcast_to(np.asarray(getattr(self, name), dtype=float), (n,)).copy()
            object.__setattr__(self, name, arr)

    def __len__(self) -> int:
        return len(self.ids)

    @property
    def chip_px(self) -> int:
        return int(self.chips.shape[1]) if len(self) else 0

    def subset(self, index) -> "LandmarkDatabase":
        """The landmarks selected by a boolean mask or an index array."""
        idx = np.asarray(index)
        return LandmarkDatabase(
            self.ids[idx], self.xyz[idx], self.crs, self.chips[idx], self.chip_affine[idx],
            self.chip_gsd[idx], self.texture[idx], self.uniqueness[idx], dict(self.meta),
            self.height_sigma_m[idx],
        )

    def points_enu(self, frame: LocalFrame) -> np.ndarray:
        """(N, 3) landmark positions in the local ENU solving frame."""
        return frame.enu_from_crs(self._in_crs(frame.pyproj_crs, self.xyz))

    def chip_affine_enu(self, frame: LocalFrame) -> np.ndarray:
        """(N, 3, 3) ``A`` with ``X_enu = A @ [u, v, 1]`` near each landmark.

        Linearised from the chip centre and two points half a chip away along
        the chip axes, so grid convergence and scale of the CRS are included.
        """
        n = len(self)
        if n == 0:
            return np.zeros((0, 3, 3))
        c = self.chip_px / 2.0
        step = max(c, 1.0)
        uv1 = np.array([[c, c, 1.0], [c + step, c, 1.0], [c, c + step, 1.0]])
        crs_pts = np.einsum("nij,kj->nki", self.chip_affine, uv1).reshape(-1, 3)
        enu = frame.enu_from_crs(self._in_crs(frame.pyproj_crs, crs_pts)).reshape(n, 3, 3)
        a_u = (enu[:, 1] - enu[:, 0]) / step
        a_v = (enu[:, 2] - enu[:, 0]) / step
        b = enu[:, 0] - c * a_u - c * a_v
        return np.stack([a_u, a_v, b], axis=2)

    def _in_crs(self, crs: CRS, pts: np.ndarray) -> np.ndarray:
        if crs == self.crs:
            return pts
        tr = Transformer.from_crs(self.crs, crs, always_xy=True)
        return np.column_stack(tr.transform(pts[:, 0], pts[:, 1], pts[:, 2]))

    def reprojected(self, crs) -> "LandmarkDatabase":
        """The same landmarks with points and chip geometry in another CRS."""
        target = CRS.from_user_input(crs)
        if target == self.crs or len(self) == 0:
            return LandmarkDatabase(self.ids, self.xyz, target if len(self) == 0 else self.crs,
                                    self.chips, self.chip_affine, self.chip_gsd, self.texture,
                                    self.uniqueness, dict(self.meta), self.height_sigma_m)
        n, c = len(self), self.chip_px / 2.0
        step = max(c, 1.0)
        uv1 = np.array([[c, c, 1.0], [c + step, c, 1.0], [c, c + step, 1.0]])
        pts = np.einsum("nij,kj->nki", self.chip_affine, uv1).reshape(-1, 3)
        moved = self._in_crs(target, pts).reshape(n, 3, 3)
        a_u = (moved[:, 1] - moved[:, 0]) / step
        a_v = (moved[:, 2] - moved[:, 0]) / step
        b = moved[:, 0] - c * a_u - c * a_v
        affine = np.stack([a_u, a_v, b], axis=2)
        xyz = self._in_crs(target, self.xyz)
        gsd = np.sqrt(np.abs(a_u[:, 0] * a_v[:, 1] - a_u[:, 1] * a_v[:, 0]))
        return LandmarkDatabase(self.ids, xyz, target, self.chips, affine, gsd,
                                self.texture, self.uniqueness, dict(self.meta),
                                self.height_sigma_m)

    # -- files -------------------------------------------------------------------------
    def save(self, path: str | os.PathLike) -> Path:
        """Write the database; returns the path of its points file.

        ``NAME.gpkg``: GeoPackage + memory-mappable ``NAME.chips.npy``; any
        other name: ``NAME.geojson`` + ``NAME.chips.npz``. Both atomically.
        """
        if _is_gpkg(path):
            return self._save_gpkg(path)
        geojson_path, chips_path = _paths(path)
        geojson_path.parent.mkdir(parents=True, exist_ok=True)
        features = [
            {
                "type": "Feature",
                "id": str(i),
                "geometry": {"type": "Point", "coordinates": [float(v) for v in xyz]},
                "properties": {
                    "id": str(i),
                    "chip_index": k,
                    "height": float(xyz[2]),
                    "chip_gsd": float(g),
                    "chip_affine": a.tolist(),
                    "texture": float(t),
                    "uniqueness": float(u),
                    "height_sigma_m": float(hs),
                },
            }
            for k, (i, xyz, g, a, t, u, hs) in enumerate(zip(
                self.ids, self.xyz, self.chip_gsd, self.chip_affine, self.texture,
                self.uniqueness, self.height_sigma_m, strict=True))
        ]
        doc = {
            "type": "FeatureCollection",
            "crs": {"type": "name", "properties": {"name": self.crs.to_string()}},
            "aerial_ldp": {
                "format": FORMAT_NAME,
                "version": FORMAT_VERSION,
                "chips": chips_path.name,
                "chip_px": self.chip_px,
                "crs_wkt": self.crs.to_wkt(),
                **self.meta,
            },
            "features": features,
        }
        write_text(geojson_path, json.dumps(doc, indent=1))
        with atomic_path(chips_path) as tmp, open(tmp, "wb") as fh:
            np.savez_compressed(fh, chips=np.asarray(self.chips), ids=self.ids)
        return geojson_path

    def _meta_doc(self, chips_name: str) -> dict:
        return {"format": FORMAT_NAME, "version": FORMAT_VERSION, "chips": chips_name,
                "chip_px": self.chip_px, "count": len(self), "crs_wkt": self.crs.to_wkt(),
                **self.meta}

    def _save_gpkg(self, path) -> Path:
        from pyogrio.raw import write

        gpkg_path, chips_path = _gpkg_paths(path)
        gpkg_path.parent.mkdir(parents=True, exist_ok=True)
        n = len(self)
        wkb = np.empty(n, _WKB_POINT_Z)
        wkb["order"], wkb["type"] = 1, 1001
        wkb["x"], wkb["y"], wkb["z"] = self.xyz.T
        raw = wkb.tobytes()
        size = _WKB_POINT_Z.itemsize
        geometry = np.array([raw[k * size:(k + 1) * size] for k in range(n)], dtype=object)
        affine = self.chip_affine.reshape(n, 9)
        fields = ["id", "chip_index", "height", "chip_gsd", "texture", "uniqueness",
                  "height_sigma_m", *_AFFINE_COLUMNS]
        data = [self.ids.astype(object), np.arange(n, dtype=np.int64), self.xyz[:, 2],
                self.chip_gsd, self.texture, self.uniqueness, self.height_sigma_m, *affine.T]
        with atomic_path(chips_path) as tmp:
            store = np.lib.format.open_memmap(tmp, mode="w+", dtype=self.chips.dtype,
                                              shape=(n, self.chip_px, self.chip_px))
            for k in range(0, n, _CHUNK):  # bounded memory for a memory-mapped source too
                store[k:k + _CHUNK] = self.chips[k:k + _CHUNK]
            store.flush()
            del store
        with atomic_path(gpkg_path) as tmp, warnings.catch_warnings():
            # the temporary name ends in .part; the final one is .gpkg
            warnings.filterwarnings("ignore", message="The filename extension should be")
            tmp.unlink()  # GDAL creates the file itself
            write(str(tmp), geometry, data, fields, layer=GPKG_LAYER, driver="GPKG",
                  geometry_type="Point Z", crs=self.crs.to_wkt(),
                  layer_metadata={"aerial_ldp": json.dumps(self._meta_doc(chips_path.name))})
        return gpkg_path

    @classmethod
    def load(cls, path: str | os.PathLike, *, crs=None, bbox=None) -> "LandmarkDatabase":
        """Read a database written by :meth:`save`; ``crs=`` reprojects it.

        Parameters
        ----------
        path : path-like
            ``NAME.gpkg`` or ``NAME.geojson`` (the chip file beside it).
        crs : CRS-like, optional
            Reproject the points and chip geometry into this CRS.
        bbox : (xmin, ymin, xmax, ymax), optional
            Only the landmarks inside, in the database's own CRS (a GeoPackage
            answers it from its spatial index, reading only those points and
            chips).

        A GeoPackage database's chips stay memory-mapped: a chip is read from
        disk when it is used.

        Raises
        ------
        DataFileError
            Missing or malformed file, a database without a CRS, or a chip
            archive that does not match the points.
        """
        if _is_gpkg(path):
            db = cls._load_gpkg(path, bbox)
            return db.reprojected(crs) if crs is not None else db
        db = cls._load_geojson(path)
        if bbox is not None:
            x, y = db.xyz[:, 0], db.xyz[:, 1]
            db = db.subset((x >= bbox[0]) & (y >= bbox[1]) & (x <= bbox[2]) & (y <= bbox[3]))
        return db.reprojected(crs) if crs is not None else db

    @classmethod
    def _load_gpkg(cls, path, bbox) -> "LandmarkDatabase":
        import pyogrio
        from pyogrio.errors import DataSourceError, DataLayerError

        gpkg_path, chips_path = _gpkg_paths(path)
        name = str(gpkg_path)
        if not gpkg_path.exists():
            raise DataFileError(f"landmark database {name!r} does not exist")
        try:
            info = pyogrio.read_info(name, layer=GPKG_LAYER)
            meta = json.loads((info.get("layer_metadata") or {}).get("aerial_ldp", "{}"))
            _, _, geometry, values = pyogrio.raw.read(
                name, layer=GPKG_LAYER, bbox=None if bbox is None else tuple(map(float, bbox)))
        except (DataSourceError, DataLayerError, ValueError) as error:
            raise DataFileError(f"landmark database {name!r} is not a landmark GeoPackage: "
                                f"{error}") from error
        crs_text = meta.get("crs_wkt") or info.get("crs")
        if not crs_text:
            raise DataFileError(f"landmark database {name!r} has no CRS")
        try:
            db_crs = CRS.from_user_input(crs_text)
        except Exception as error:  # pyproj CRSError
            raise DataFileError(f"landmark database {name!r} has an invalid CRS {crs_text!r}") from error
        fields = list(info["fields"])
        try:
            col = {f: values[fields.index(f)] for f in
                   ("id", "chip_index", "chip_gsd", "texture", "uniqueness", *_AFFINE_COLUMNS)}
        except ValueError as error:
            raise DataFileError(f"landmark database {name!r} lacks a column: {error}") from error
        n = len(geometry)
        if n and any(len(g) != _WKB_POINT_Z.itemsize for g in geometry[:1]):
            raise DataFileError(f"landmark database {name!r}: geometries are not 3-D points")
        pts = np.frombuffer(b"".join(geometry), dtype=_WKB_POINT_Z) if n else np.zeros(0, _WKB_POINT_Z)
        xyz = np.column_stack([pts["x"], pts["y"], pts["z"]])
        chips_file = gpkg_path.with_name(meta.get("chips", chips_path.name))
        try:
            store = np.load(chips_file, mmap_mode="r")
        except FileNotFoundError as error:
            raise DataFileError(f"chip store {str(chips_file)!r} does not exist") from error
        except (OSError, ValueError) as error:
            raise DataFileError(f"chip store {str(chips_file)!r} is corrupt: {error}") from error
        index = np.asarray(col["chip_index"], dtype=np.int64)
        if store.ndim != 3 or (meta.get("count") is not None and len(store) != meta["count"]) \
                or (n and index.max() >= len(store)):
            raise DataFileError(f"chip store {str(chips_file)!r} does not match {name!r}")
        whole = bbox is None and np.array_equal(index, np.arange(len(store)))
        chips = store if whole else store[np.sort(index)][np.argsort(np.argsort(index))]
        affine = np.column_stack([col[c] for c in _AFFINE_COLUMNS]).reshape(-1, 3, 3)
        extra = {k: v for k, v in meta.items()
                 if k not in ("format", "version", "chips", "chip_px", "count", "crs_wkt")}
        # databases written before the landmarks' height sigma: 0, the DEM taken as exact
        height_sigma = (values[fields.index("height_sigma_m")] if "height_sigma_m" in fields
                        else np.zeros(n))
        return cls(np.asarray(col["id"]).astype(str), xyz, db_crs, chips, affine,
                   col["chip_gsd"], col["texture"], col["uniqueness"], extra,
                   np.asarray(height_sigma, dtype=float))

    @classmethod
    def _load_geojson(cls, path) -> "LandmarkDatabase":
        geojson_path, chips_path = _paths(path)
        doc = read_json(geojson_path, "landmark database {path!r} does not exist",
                        "landmark database {path!r} is not valid JSON: {error}")
        try:
            meta = doc.get("aerial_ldp", {})
            crs_text = meta.get("crs_wkt") or (doc.get("crs") or {}).get("properties", {}).get("name")
        except AttributeError as error:
            raise DataFileError(
                f"landmark database {str(geojson_path)!r} is not a FeatureCollection") from error
        if not crs_text:
            raise DataFileError(
                f"landmark database {str(geojson_path)!r} has no CRS (a top-level \"crs\" "
                "member is required)")
        try:
            db_crs = CRS.from_user_input(crs_text)
        except Exception as error:  # pyproj CRSError
            raise DataFileError(
                f"landmark database {str(geojson_path)!r} has an invalid CRS {crs_text!r}") from error
        chips_file = geojson_path.with_name(meta.get("chips", chips_path.name))
        try:
            with np.load(chips_file, allow_pickle=False) as archive:
                chips, chip_ids = archive["chips"], archive["ids"].astype(str)
        except FileNotFoundError as error:
            raise DataFileError(f"chip archive {str(chips_file)!r} does not exist") from error
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile, zlib.error) as error:
            # a truncated .npz is a BadZipFile (not an OSError)
            raise DataFileError(f"chip archive {str(chips_file)!r} is corrupt or truncated: "
                                f"{error}") from error
        try:
            feats = doc["features"]
            ids = np.array([f["properties"]["id"] for f in feats], dtype=str)
            xyz = np.array([f["geometry"]["coordinates"] for f in feats], dtype=float).reshape(-1, 3)
            index = np.array([f["properties"]["chip_index"] for f in feats], dtype=int)
            props = {k: np.array([f["properties"][k] for f in feats], dtype=float)
                     for k in ("chip_gsd", "texture", "uniqueness")}
            height_sigma = np.array([f["properties"].get("height_sigma_m", 0.0) for f in feats],
                                    dtype=float)
            affine = np.array([f["properties"]["chip_affine"] for f in feats],
                              dtype=float).reshape(-1, 3, 3)
        except (KeyError, TypeError, ValueError) as error:
            raise DataFileError(
                f"landmark database {str(geojson_path)!r} has a malformed feature: {error!r}"
            ) from error
        if len(index) and (index.max() >= len(chips) or np.any(chip_ids[index] != ids)):
            raise DataFileError(
                f"chip archive {str(chips_file)!r} does not match {str(geojson_path)!r}")
        extra = {k: v for k, v in meta.items()
                 if k not in ("format", "version", "chips", "chip_px", "crs_wkt")}
        return cls(ids, xyz, db_crs, chips[index] if len(index) else chips[:0], affine,
                   props["chip_gsd"], props["texture"], props["uniqueness"], extra, height_sigma)


def read_database_meta(path) -> dict:
    """The ``aerial_ldp`` metadata of a database (format, chips, source files); {} if unreadable.

    Reads only the header (GeoPackage layer metadata or the GeoJSON's member).
    """
    try:
        if _is_gpkg(path):
            import pyogrio

            info = pyogrio.read_info(str(path), layer=GPKG_LAYER)
            meta = json.loads((info.get("layer_metadata") or {}).get("aerial_ldp", "{}"))
        else:
            meta = json.loads(Path(path).read_text()).get("aerial_ldp", {})
    except Exception:  # noqa: BLE001 - any unreadable file: no metadata
        return {}
    return meta if isinstance(meta, dict) else {}


def convert_database(source, target) -> Path:
    """Rewrite a database in the layout ``target``'s name asks for (e.g. GeoJSON -> GeoPackage)."""
    if Path(source).resolve() == Path(target).resolve():
        raise InputError(f"`target` {str(target)!r} is the source itself")
    return LandmarkDatabase.load(source).save(target)
