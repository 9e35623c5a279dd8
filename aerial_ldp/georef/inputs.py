"""Batch georeferencing inputs: frame names, camera and navigation files, the job context.

What the client reads once per batch and hands every worker (by value, picklable).

References
----------
Fischler & Bolles (1981), Sec. IV.E (a navigation prior of every frame).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from aerial_ldp._jsonfile import read_json
from aerial_ldp.camera import Camera
from aerial_ldp.errors import DataFileError

__all__ = ["BatchContext", "load_nav", "load_camera", "frame_name", "outputs_for", "MANIFEST",
           "MANIFEST_SCHEMA", "FRAMES_DIR"]

MANIFEST = "manifest.json"
MANIFEST_SCHEMA = "aerial_ldp.manifest/1"
FRAMES_DIR = "frames"


def frame_name(path) -> str:
    """The key of a frame in nav.json and in the outputs: its file stem."""
    return Path(path).stem


def load_camera(path) -> Camera:
    """Camera from a ``camera.json`` (``Camera.as_dict`` keys, or focal_mm/pixel_pitch_um)."""
    path = Path(path)
    d = read_json(path, "camera file `{path}` does not exist",
                  "camera file `{path}` is not valid JSON: {error}")
    try:
        return Camera.from_dict(d.get("camera", d))
    except (KeyError, TypeError) as error:
        raise DataFileError(f"camera file `{path}` lacks {error}") from error


_NAV_DEFAULTS = ("sigma_center_m", "sigma_xy_m", "sigma_z_m", "sigma_hpr_deg", "sigma_hpr_rad",
                 "sigma_attitude_deg")


def load_nav(path) -> tuple[dict[str, dict], dict | None]:
    """Navigation priors by frame name, and the local frame they refer to (if given).

    Accepted layouts: ``{"frames": [{"name"|"frame"|"image": ..., ...}, ...]}``,
    ``{"frames": {name: entry}}``, a bare list of entries, or ``{name: entry}``;
    a top-level ``"local_frame"`` / ``"frame"`` ({crs, origin}) gives the ENU
    frame that ``center_enu`` entries are in. Entries keyed by an image file
    name are matched by stem.
    """
    path = Path(path)
    d = read_json(path, "navigation file `{path}` does not exist",
                  "navigation file `{path}` is not valid JSON: {error}")
    local = None
    entries = d
    if isinstance(d, dict):
        local = d.get("local_frame") or (d.get("frame") if isinstance(d.get("frame"), dict) else None)
        entries = d.get("frames", d.get("entries", d))
    out: dict[str, dict] = {}
    # batch-wide sigmas (as data_synth writes them) are defaults for every entry
    defaults = {k: d[k] for k in _NAV_DEFAULTS if isinstance(d, dict) and k in d}
    if isinstance(entries, dict):
        for k, v in entries.items():
            if isinstance(v, dict) and k not in ("local_frame", "frame", "crs", "camera"):
                out[frame_name(k)] = {**defaults, **v}
    elif isinstance(entries, list):
        for v in entries:
            key = v.get("name") or v.get("frame") or v.get("image") or v.get("file")
            if key is None:
                raise DataFileError(f"navigation file `{path}`: an entry has no name/frame/image")
            out[frame_name(str(key))] = {**defaults, **v}
    else:
        raise DataFileError(f"navigation file `{path}` has no frame entries")
    return out, local


@dataclass(frozen=True)
class BatchContext:
    """Everything a worker needs for one frame (picklable; files by path).

    Parameters
    ----------
    landmarks : str
        Landmark database path (``NAME.geojson`` + ``NAME.chips.npz``).
    camera : Camera
    nav : dict
        Navigation entries by frame name (``NavPrior.from_nav`` keys).
    local_frame : dict
        ``LocalFrame.as_dict()`` of the solving frame; its CRS is the output CRS.
    out_dir : str
    dem : str or None
        DEM GeoTIFF for the footprint and the ortho (in any CRS; reprojected
        to the output CRS by rasterio if needed). None: no footprint/ortho.
    ortho_gsd : float or None
        Ortho cell size (m); None: the frame's mean ground sampling distance.
    write_ortho, write_gcps_tiff : bool
    seed : int
        RANSAC/LD seed; each frame draws from ``[seed, crc32(name)]``.
    locate_options : dict
        Keyword overrides for :func:`aerial_ldp.locate`.
    match_options : dict
        Fields of :class:`aerial_ldp.frontend.MatchOptions`.
    matcher : str
        ``"module:function"`` with ``match_frame``'s signature (tests swap it).
    """

    landmarks: str
    camera: Camera
    nav: dict
    local_frame: dict
    out_dir: str
    dem: str | None = None
    ortho_gsd: float | None = None
    write_ortho: bool = True
    write_gcps_tiff: bool = True
    seed: int = 0
    locate_options: dict = field(default_factory=dict)
    match_options: dict = field(default_factory=dict)
    matcher: str = "aerial_ldp.frontend.match:match_frame"


def outputs_for(name: str) -> dict[str, str]:
    """Per-frame output file names, relative to the output directory."""
    base = f"{FRAMES_DIR}/{name}"
    return {"result": f"{base}.json", "footprint": f"{base}.footprint.geojson",
            "gcps_tiff": f"{base}.gcps.tif", "ortho": f"{base}.ortho.tif"}

