"""OpenDroneMap's ``gcp_list.txt`` from the consensus matches.

::

    EPSG:32610
    570123.456 4145234.567 31.234 812.50 403.25 frame_000.png lm_17

First line: the CRS (``EPSG:<code>``, else a PROJ string); then one line per
(landmark, frame) consensus correspondence: ``geo_x geo_y geo_z im_x im_y
image_name gcp_name``, space separated.

Image coordinates are in the convention of the file's reader, OpenSfM
(which ODM runs): ``opensfm/io.py::_read_gcp_list_lines`` passes ``im_x,
im_y`` to ``opensfm/features.py::normalized_image_coordinates``, which adds
0.5 -- integer pixel *centres*, the centre of the top-left pixel at (0, 0).
This package's pixels put that centre at (0.5, 0.5), so the file holds
``u - 0.5, v - 0.5`` and :func:`read_gcp_list` adds the 0.5 back. The same
reader splits a line on whitespace and takes the first token after the
pixel as the image name, so a name with whitespace cannot be written.

References
----------
Fischler & Bolles (1981), Sec. IV.A: the final consensus set, i.e. control
points whose image locations agree with the recovered camera.
OpenSfM, github.com/mapillary/OpenSfM, ``opensfm/io.py`` (``read_gcp_list``,
``_read_gcp_list_lines``) and ``opensfm/features.py``
(``normalized_image_coordinates``).
"""

from __future__ import annotations

import warnings
from pathlib import Path

from aerial_ldp.errors import DataFileError
from aerial_ldp.geo.crs import as_crs
from aerial_ldp.io.result_json import FrameRecord, RecordsText

__all__ = ["GCPListWriter", "format_gcp_list", "write_gcp_list", "read_gcp_list", "check_image_name",
           "OPENSFM_PIXEL_OFFSET"]

# this package's pixel minus OpenSfM's (pixel centres at integers)
OPENSFM_PIXEL_OFFSET = 0.5


def check_image_name(name: str, what: str) -> str:
    """``name`` if a whitespace-split text format can hold it, else a DataFileError.

    ODM/OpenSfM's gcp_list.txt and COLMAP's images.txt both end an image
    name at the first blank.
    """
    if not name or any(c.isspace() for c in name):
        raise DataFileError(f"image name `{name}` has a space or other blank, which {what} "
                            "cannot hold (its reader splits on blanks); rename the file")
    return name


def _srs(crs) -> str:
    """The header of gcp_list.txt: ``EPSG:code``, else a PROJ string (what ODM reads)."""
    c = as_crs(crs)
    auth = c.to_authority()
    if auth and auth[0] == "EPSG":
        return f"{auth[0]}:{auth[1]}"
    with warnings.catch_warnings():
        # pyproj warns that a PROJ string loses the WKT's names; ODM's header takes nothing else
        warnings.filterwarnings("ignore", "You will likely lose important projection", UserWarning)
        return c.to_proj4()


class GCPListWriter(RecordsText):
    """ODM's gcp_list.txt built one record at a time (:class:`RecordsText`)."""

    def lines(self, r: FrameRecord) -> str:
        name = check_image_name(Path(r.image).name, "ODM's gcp_list.txt")
        lines = []
        for m in r.consensus_matches():
            x, y, z = m.point_crs
            u, v = (p - OPENSFM_PIXEL_OFFSET for p in m.pixel)
            lines.append(f"{x:.4f} {y:.4f} {z:.4f} {u:.3f} {v:.3f} {name} {m.id}\n")
        return "".join(lines)

    def head(self) -> str:
        return "" if self.crs is None else _srs(self.crs) + "\n"


def format_gcp_list(records) -> str:
    return GCPListWriter().text(records)


def write_gcp_list(path, records) -> Path:
    """Write the gcp_list.txt of ``records`` (any iterable, read once)."""
    return GCPListWriter().write(path, records)


def read_gcp_list(path) -> tuple[str, list[dict]]:
    """Parse as ODM does: the SRS line, then whitespace-split rows.

    ``pixel`` is returned in this package's convention (OpenSfM's + 0.5).
    """
    lines = [ln for ln in Path(path).read_text().splitlines() if ln.strip()]
    if not lines:
        raise DataFileError(f"`{path}` is empty")
    rows = []
    for ln in lines[1:]:
        f = ln.split()
        if len(f) < 6:
            raise DataFileError(f"`{path}`: a GCP line needs >= 6 fields: {ln!r}")
        rows.append({"xyz": tuple(map(float, f[:3])),
                     "pixel": (float(f[3]) + OPENSFM_PIXEL_OFFSET, float(f[4]) + OPENSFM_PIXEL_OFFSET),
                     "image": f[5], "id": f[6] if len(f) > 6 else ""})
    return lines[0], rows
