"""OpenDroneMap's ``gcp_list.txt`` from the consensus matches.

::

    EPSG:32610
    570123.456 4145234.567 31.234 812.50 403.25 frame_000.png lm_17

First line: the CRS (``EPSG:<code>``, else a PROJ string); then one line per
(landmark, frame) consensus correspondence: ``geo_x geo_y geo_z im_x im_y
image_name gcp_name``, space separated. Image coordinates are this package's
pixels (origin at the top-left corner of the image, x right, y down).

References
----------
Fischler & Bolles (1981), Sec. IV.A: the final consensus set, i.e. control
points whose image locations agree with the recovered camera.
"""

from __future__ import annotations

from pathlib import Path

from aerial_ldp.errors import DataFileError
from aerial_ldp.geo.crs import as_crs
from aerial_ldp.io.atomic import write_text
from aerial_ldp.io.result_json import FrameRecord

__all__ = ["format_gcp_list", "write_gcp_list", "read_gcp_list"]


def _srs(crs) -> str:
    c = as_crs(crs)
    auth = c.to_authority()
    return f"{auth[0]}:{auth[1]}" if auth and auth[0] == "EPSG" else c.to_proj4()


def format_gcp_list(records: list[FrameRecord]) -> str:
    ok = [r for r in records if r.ok]
    crss = {r.crs for r in ok}
    if len(crss) > 1:
        raise DataFileError(f"frames are in different CRSs: {sorted(crss)}")
    if not ok:
        return ""
    lines = [_srs(ok[0].crs)]
    for r in ok:
        name = Path(r.image).name
        for m in r.consensus_matches():
            x, y, z = m.point_crs
            u, v = m.pixel
            lines.append(f"{x:.4f} {y:.4f} {z:.4f} {u:.3f} {v:.3f} {name} {m.id}")
    return "\n".join(lines) + "\n"


def write_gcp_list(path, records: list[FrameRecord]) -> Path:
    return write_text(path, format_gcp_list(records))


def read_gcp_list(path) -> tuple[str, list[dict]]:
    """Parse as ODM does: the SRS line, then whitespace-split rows."""
    lines = [ln for ln in Path(path).read_text().splitlines() if ln.strip()]
    if not lines:
        raise DataFileError(f"`{path}` is empty")
    rows = []
    for ln in lines[1:]:
        f = ln.split()
        if len(f) < 6:
            raise DataFileError(f"`{path}`: a GCP line needs >= 6 fields: {ln!r}")
        rows.append({"xyz": tuple(map(float, f[:3])), "pixel": (float(f[3]), float(f[4])),
                     "image": f[5], "id": f[6] if len(f) > 6 else ""})
    return lines[0], rows
