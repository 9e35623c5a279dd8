"""Omega/phi/kappa camera list in Metashape's "Omega Phi Kappa" text layout.

::

    # CoordinateSystem: WGS 84 / UTM zone 10N (EPSG::32610)
    # Units: X, Y: metre; Z: metre (ellipsoidal height)
    # Cameras (2)
    # PhotoID, X, Y, Z, Omega, Phi, Kappa, r11, r12, r13, r21, r22, r23, r31, r32, r33
    frame_000.png	570012.345600	4145001.234500	1249.1234	0.123456	-0.234567	-90.345678	...

Tab separated; X, Y, Z are the centre in the output CRS (Z in its vertical
reference: ellipsoidal metres for a 2-D CRS, whatever its horizontal unit; the
``# Units:`` line says which); angles in degrees, PATB convention (docs/conventions.md) relative
to the CRS grid axes at the camera; ``r`` is the rotation matrix
``R_photo_from_grid`` = ``(Rx(omega) Ry(phi) Rz(kappa))^T`` (row-major), the
photogrammetric "M" matrix. Failed frames are left out.

References
----------
Fischler & Bolles (1981), Sec. IV.A (output (2): the spatial orientation of
the image plane).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from aerial_ldp.camera import rotation_from_omega_phi_kappa, R_PHOTO_FROM_CAM
from aerial_ldp.errors import DataFileError
from aerial_ldp.geo.crs import as_crs, units_label
from aerial_ldp.io.result_json import FrameRecord, RecordsText

__all__ = ["OPKWriter", "format_opk", "write_opk", "read_opk"]

HEADER = "# PhotoID, X, Y, Z, Omega, Phi, Kappa, r11, r12, r13, r21, r22, r23, r31, r32, r33"


def _crs_line(crs) -> str:
    c = as_crs(crs)
    auth = c.to_authority()
    code = f" ({auth[0]}::{auth[1]})" if auth else ""
    return f"# CoordinateSystem: {c.name}{code}"


class OPKWriter(RecordsText):
    """The OPK file built one record at a time (:class:`RecordsText`)."""

    def __init__(self, photo_ids: dict[str, str] | None = None) -> None:
        super().__init__()
        self.photo_ids = photo_ids or {}

    def lines(self, r: FrameRecord) -> str:
        x, y, z = r.center["crs"]
        opk = np.array(r.attitude["omega_phi_kappa"])
        M = (rotation_from_omega_phi_kappa(opk, degrees=True).T @ R_PHOTO_FROM_CAM.T).T
        # M = R_photo_from_grid: the transpose of R_grid_from_photo
        name = self.photo_ids.get(r.frame, Path(r.image).name)
        vals = [f"{x:.6f}", f"{y:.6f}", f"{z:.6f}"] + [f"{a:.8f}" for a in opk]
        vals += [f"{m:.10f}" for m in M.ravel()]
        return "\t".join([name] + vals) + "\n"

    def head(self) -> str:
        if not self.count:
            return "\n".join(["# CoordinateSystem: (none)", "# Cameras (0)", HEADER]) + "\n"
        # the units, because a 2-D CRS in feet still has ellipsoidal heights in metres
        lines = [_crs_line(self.crs), f"# Units: {units_label(self.crs)}",
                 f"# Cameras ({self.count})", HEADER]
        return "\n".join(lines) + "\n"


def format_opk(records, photo_ids: dict[str, str] | None = None) -> str:
    """Text of the OPK file for the successful ``records`` (one CRS for all)."""
    return OPKWriter(photo_ids).text(records)


def write_opk(path, records) -> Path:
    """Write the OPK file of ``records`` (any iterable, read once)."""
    return OPKWriter().write(path, records)


def read_opk(path) -> dict[str, dict]:
    """Parse an OPK file: {photo id: {"xyz": (3,), "opk": (3,) deg, "M": (3, 3)}}."""
    out = {}
    for line in Path(path).read_text().splitlines():
        if not line.strip() or line.startswith("#"):
            continue
        f = line.split("\t")
        if len(f) != 16:
            raise DataFileError(f"`{path}`: expected 16 tab-separated fields, got {len(f)}")
        v = np.array([float(s) for s in f[1:]])
        out[f[0]] = {"xyz": v[:3], "opk": v[3:6], "M": v[6:].reshape(3, 3)}
    return out
