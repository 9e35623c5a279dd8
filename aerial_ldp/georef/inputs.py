"""Names and places of a batch's files: frame names, per-frame outputs, the manifest.

Camera and navigation files are read by :mod:`aerial_ldp.io.camera_file` and
:mod:`aerial_ldp.io.navigation`.
"""

from __future__ import annotations

from aerial_ldp.io.navigation import frame_name

__all__ = ["frame_name", "outputs_for", "MANIFEST", "MANIFEST_SCHEMA", "FRAMES_DIR"]

MANIFEST = "manifest.json"
MANIFEST_SCHEMA = "aerial_ldp.manifest/1"
FRAMES_DIR = "frames"


def outputs_for(name: str) -> dict[str, str]:
    """Per-frame output file names, relative to the output directory."""
    base = f"{FRAMES_DIR}/{name}"
    return {"result": f"{base}.json", "footprint": f"{base}.footprint.geojson",
            "gcps_tiff": f"{base}.gcps.tif", "ortho": f"{base}.ortho.tif"}
