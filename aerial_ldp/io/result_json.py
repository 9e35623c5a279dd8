"""The per-frame result JSON: one file per input frame, the batch's source of truth.

Layout (``schema: aerial_ldp.frame/1``; angles in degrees, lengths in metres):

* ``frame``, ``image``, ``status`` ("ok" | "failed"), ``reason``;
* ``crs`` (e.g. "EPSG:32610"), ``local_frame`` ({crs, origin}) and ``camera``;
* ``pose``: cam_from_world ``R``, ``t`` in the local ENU frame;
* ``center``: ``crs`` (x, y, h in the CRS), ``enu``, ``lon_lat_h`` (deg, deg,
  ellipsoidal m);
* ``attitude``: ``heading_pitch_roll`` (local NED at the camera),
  ``omega_phi_kappa`` (CRS grid axes at the camera; includes the grid
  convergence), ``grid_convergence``;
* ``std``: X, Y, Z (m, local ENU) and heading, pitch, roll (deg);
  ``covariance``: 6 x 6 (X, Y, Z, rotation vector) from RANSAC/LD;
* ``matches``: every correspondence (id, pixel, point_crs, point_enu,
  sigma_px, score, consensus, residual_px = measured - predicted); ``consensus_ids``;
  ``residual_rms_px`` over the consensus;
* ``stats`` (triples and positions considered...), ``timings`` (s), ``outputs``
  (file names relative to the output directory) and ``output_bytes`` (their
  sizes as written: a rerun redoes a frame whose files lost bytes in a crash
  of the machine);
* ``warnings``: what could not be made although the pose was solved (a
  footprint or ortho cells without DEM heights...), and, solved or not, what
  the inputs did not suit (a landmark database built for frames of another
  pixel); empty if none;
* ``fingerprint``: a digest of every input that produced the result
  (``aerial_ldp.georef.fingerprint``); a rerun redoes the frame if it differs.

References
----------
Fischler & Bolles (1981), Sec. IV.A (outputs of RANSAC/LD: the centre of
perspective with its error, the image plane's orientation) and Sec. IV.E.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from aerial_ldp.io.jsonfile import read_json
from aerial_ldp.camera import Camera, Pose
from aerial_ldp.errors import DataFileError
from aerial_ldp.geo.crs import crs_label
from aerial_ldp.geo.frame import LocalFrame
from aerial_ldp.geo.pose import geodetic_pose
from aerial_ldp.io.atomic import TextBody, write_json

__all__ = ["SCHEMA", "FrameRecord", "Match", "build_record", "failed_record",
           "write_record", "read_record", "RecordsText"]

SCHEMA = "aerial_ldp.frame/1"


@dataclass
class Match:
    """One landmark-to-pixel correspondence of a frame."""

    id: str
    pixel: list[float]
    point_crs: list[float]
    point_enu: list[float]
    sigma_px: float
    score: float
    consensus: bool
    residual_px: list[float]


@dataclass
class FrameRecord:
    """Everything known about one frame after georeferencing (or its failure)."""

    frame: str
    image: str
    status: str
    reason: str = ""
    crs: str | None = None
    local_frame: dict | None = None
    camera: dict | None = None
    pose: dict | None = None
    center: dict | None = None
    attitude: dict | None = None
    std: dict | None = None
    covariance: list | None = None
    matches: list[Match] = field(default_factory=list)
    consensus_ids: list[str] = field(default_factory=list)
    residual_rms_px: float | None = None
    stats: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)
    outputs: dict = field(default_factory=dict)
    output_bytes: dict = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    fingerprint: dict = field(default_factory=dict)
    schema: str = SCHEMA

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    def __bool__(self) -> bool:
        return self.ok

    # convenient typed views -------------------------------------------------
    def pose_enu(self) -> Pose:
        return Pose(np.array(self.pose["R"]), np.array(self.pose["t"]))

    def camera_model(self) -> Camera:
        return Camera.from_dict(self.camera)

    def frame_model(self) -> LocalFrame:
        return LocalFrame.from_dict(self.local_frame)

    def consensus_matches(self) -> list[Match]:
        return [m for m in self.matches if m.consensus]

    def to_dict(self) -> dict:
        return _finite(asdict(self))

    @classmethod
    def from_dict(cls, d: dict) -> "FrameRecord":
        d = dict(d)
        d["matches"] = [Match(**m) for m in d.get("matches", [])]
        known = set(cls.__dataclass_fields__)
        return cls(**{k: v for k, v in d.items() if k in known})


def _finite(obj):
    """NaN/inf -> None so the file is strict JSON."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    if isinstance(obj, np.generic):
        return _finite(obj.item())
    return obj


def _std_deg(std: dict | None) -> dict | None:
    if not std:
        return None
    out = {}
    for k, v in std.items():
        v = float(v)
        out[k] = math.degrees(v) if k in ("heading", "pitch", "roll") else v
    return out


def build_record(frame_name: str, image: str, camera: Camera, local_frame: LocalFrame, *,
                 pose: Pose, ids, pixels, points_enu, consensus, sigma_px=None, score=None,
                 std: dict | None = None, covariance=None, stats: dict | None = None,
                 timings: dict | None = None, status: str = "ok", reason: str = "") -> FrameRecord:
    """A :class:`FrameRecord` for a solved frame.

    Parameters
    ----------
    pose : Pose
        cam_from_world in ``local_frame``'s ENU.
    ids : (N,) sequence
        Landmark ids of the matches.
    pixels : (N, 2) array
    points_enu : (N, 3) array
    consensus : (N,) bool array
    sigma_px, score : (N,) arrays, optional
    std : dict, optional
        X, Y, Z (m) and heading, pitch, roll (rad), as ``LDResult.std``.
    """
    pixels = np.asarray(pixels, dtype=float).reshape(-1, 2)
    points_enu = np.asarray(points_enu, dtype=float).reshape(-1, 3)
    consensus = np.asarray(consensus, dtype=bool).reshape(-1)
    n = len(pixels)
    sigma = np.ones(n) if sigma_px is None else np.asarray(sigma_px, dtype=float)
    scores = np.full(n, np.nan) if score is None else np.asarray(score, dtype=float)
    ids = [str(i) for i in ids]
    residual = pixels - camera.project(points_enu, pose) if n else np.zeros((0, 2))
    points_crs = local_frame.crs_from_enu(points_enu) if n else np.zeros((0, 3))
    g = geodetic_pose(pose, local_frame)
    matches = [
        Match(ids[k], pixels[k].tolist(), points_crs[k].tolist(), points_enu[k].tolist(),
              float(sigma[k]), float(scores[k]), bool(consensus[k]), residual[k].tolist())
        for k in range(n)
    ]
    rc = residual[consensus]
    rms = float(np.sqrt(np.mean(np.sum(rc**2, axis=1)))) if len(rc) else None
    return FrameRecord(
        frame=frame_name, image=str(image), status=status, reason=reason,
        crs=crs_label(local_frame.pyproj_crs), local_frame=local_frame.as_dict(),
        camera=camera.as_dict(), pose=pose.as_dict(),
        center={"crs": g.center_crs.tolist(), "enu": pose.center.tolist(),
                "lon_lat_h": g.lon_lat_h.tolist()},
        attitude={"heading_pitch_roll": np.degrees(g.heading_pitch_roll).tolist(),
                  "omega_phi_kappa": np.degrees(g.omega_phi_kappa).tolist(),
                  "grid_convergence": math.degrees(g.grid_convergence)},
        std=_std_deg(std),
        covariance=None if covariance is None else np.asarray(covariance, dtype=float).tolist(),
        matches=matches, consensus_ids=[ids[k] for k in np.flatnonzero(consensus)],
        residual_rms_px=rms, stats=dict(stats or {}), timings=dict(timings or {}),
    )


def failed_record(frame_name: str, image: str, reason: str, **extra) -> FrameRecord:
    """A failed frame: status "failed" and the reason (anything else optional)."""
    return FrameRecord(frame=frame_name, image=str(image), status="failed", reason=reason, **extra)


def write_record(path, record: FrameRecord) -> Path:
    """Write ``record`` atomically as JSON."""
    return write_json(path, record.to_dict())


def read_record(path) -> FrameRecord:
    """Read a result JSON written by :func:`write_record`."""
    path = Path(path)
    d = read_json(path, None, "result `{path}` cannot be read: {error}")
    if d.get("schema") != SCHEMA:
        raise DataFileError(f"result `{path}` is not an aerial_ldp frame result")
    return FrameRecord.from_dict(d)


class RecordsText:
    """A text export of the solved records in one CRS, built one record at a time.

    ``add`` the records in order (failed ones are skipped), then :meth:`write`
    the file or take its :meth:`text`. The lines are spooled (to disk past
    1 MB), so a batch of any size is exported in bounded memory. A subclass
    gives a record's :meth:`lines` and the :meth:`head`, which may use
    ``crs`` and ``count`` (known once every record is in).
    """

    def __init__(self) -> None:
        self.crs: str | None = None
        self.count = 0
        self._body = TextBody()

    def lines(self, record: FrameRecord) -> str:
        raise NotImplementedError

    def head(self) -> str:
        raise NotImplementedError

    def add(self, record: FrameRecord) -> None:
        if not record.ok:
            return
        if self.crs is None:
            self.crs = record.crs
        elif record.crs != self.crs:
            raise DataFileError(f"frames are in different CRSs: {sorted({self.crs, record.crs})}")
        self._body.write(self.lines(record))
        self.count += 1

    def text(self, records=()) -> str:
        """The whole text, after adding ``records`` (any iterable, read once)."""
        for r in records:
            self.add(r)
        try:
            return self._body.text(self.head())
        finally:
            self._body.close()

    def write(self, path, records=()) -> Path:
        """Write the file atomically, after adding ``records`` (any iterable, read once)."""
        for r in records:
            self.add(r)
        return self._body.write_to(path, self.head())
