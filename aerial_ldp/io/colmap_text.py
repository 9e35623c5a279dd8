"""A COLMAP text model (cameras.txt, images.txt, points3D.txt) of a solved batch.

The world frame is the batch's local ENU frame (metres; its CRS and origin
are written in a comment and in ``local_frame.json`` beside the model):
COLMAP wants a Cartesian frame, and UTM-sized coordinates would cost float
precision. Poses are COLMAP's own ``cam_from_world`` (QW QX QY QZ TX TY TZ),
the same direction as this package's; pixels share COLMAP's convention (the
centre of the top-left pixel is (0.5, 0.5)), so nothing is shifted. Cameras
are written with their real model (SIMPLE_PINHOLE ... FULL_OPENCV, the
parameters in COLMAP's order) and the 2-D points are the raw (distorted)
pixels, as COLMAP stores them. Every
match of a frame is a 2-D point; consensus matches reference the landmark's
3-D point, whose track lists every frame that saw it.
``landmark_ids.txt`` maps POINT3D_ID to the landmark id. There is one
camera per distinct camera of the records. COLMAP's reader ends an image
name at the first blank, so names with blanks are refused.

References
----------
Fischler & Bolles (1981), Sec. IV.A (camera location and orientation from
the consensus set of landmarks).
"""

from __future__ import annotations

import json
from array import array
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from aerial_ldp.errors import DataFileError
from aerial_ldp.io.atomic import TextBody, write_text
from aerial_ldp.io.odm import check_image_name
from aerial_ldp.io.result_json import FrameRecord

__all__ = ["ColmapTextWriter", "write_colmap_text"]


class ColmapTextWriter:
    """The model built one record at a time: ``add`` the records in order, then :meth:`write`.

    One pass over the records: the image lines are spooled (to disk past
    1 MB) with a provisional landmark number per 2-D point, renumbered at
    :meth:`write` once every landmark of the consensus sets is known (the
    3-D points are numbered in the landmark ids' sorted order). Memory: the
    cameras, one 3-D point per landmark and its track (two integers and a
    float per observation), not the records.
    """

    def __init__(self) -> None:
        self._frame: str | None = None
        self._cams: dict[str, int] = {}
        self._cam_lines: list[str] = []
        self._code: dict[str, int] = {}  # landmark id -> provisional number (first seen)
        self._xyz: list[list[float]] = []
        self._tracks: list[array] = []  # per provisional number: image id, point index, ...
        self._errors: list[array] = []
        self._images = TextBody()
        self.count = 0

    def add(self, r: FrameRecord) -> None:
        if not r.ok:
            return
        name = check_image_name(Path(r.image).name, "COLMAP's images.txt")
        frame = json.dumps(r.local_frame, sort_keys=True)
        if self._frame is None:
            self._frame = frame
        elif frame != self._frame:
            raise DataFileError("frames were solved in different local frames; one model needs one")
        key = json.dumps(r.camera, sort_keys=True)
        if key not in self._cams:
            self._cams[key] = len(self._cams) + 1
            cam = r.camera_model()  # the real lens model, COLMAP's names and parameter order
            params = " ".join(f"{v:.17g}" for v in cam.params)
            self._cam_lines.append(f"{self._cams[key]} {cam.model} {cam.width} {cam.height} "
                                   f"{params}")
        self.count += 1
        image_id = self.count
        R = np.array(r.pose["R"])
        t = np.array(r.pose["t"])
        qx, qy, qz, qw = Rotation.from_matrix(R).as_quat()
        pts = []
        for idx, m in enumerate(r.matches):
            code = -1
            if m.consensus:
                code = self._code.get(m.id, -1)
                if code < 0:
                    code = self._code[m.id] = len(self._xyz)
                    self._xyz.append(m.point_enu)
                    self._tracks.append(array("q"))
                    self._errors.append(array("d"))
                self._tracks[code].extend((image_id, idx))
                self._errors[code].append(float(np.hypot(*m.residual_px)))
            pts.append(f"{m.pixel[0]:.6f} {m.pixel[1]:.6f} {code}")
        self._images.write(f"{image_id} {qw:.15g} {qx:.15g} {qy:.15g} {qz:.15g} "
                           f"{t[0]:.15g} {t[1]:.15g} {t[2]:.15g} {self._cams[key]} {name}\n"
                           + " ".join(pts) + "\n")

    def write(self, directory) -> Path:
        """Write the model into ``directory`` (created); returns it."""
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        ids = sorted(self._code)
        pid = {lm: k + 1 for k, lm in enumerate(ids)}
        # provisional number -> POINT3D_ID (-1 stays -1)
        renumber = {str(code): str(pid[lm]) for lm, code in self._code.items()}
        renumber["-1"] = "-1"
        lf = json.loads(self._frame) if self._frame else {}
        head = (f"# aerial_ldp model; world = local ENU of {lf.get('crs')} at origin "
                f"{lf.get('origin')}\n")
        write_text(directory / "cameras.txt",
                   head + "# CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n"
                   f"# Number of cameras: {len(self._cam_lines)}\n"
                   + "".join(s + "\n" for s in self._cam_lines))
        images = TextBody()
        try:
            for k, line in enumerate(self._images.lines()):
                if k % 2:  # the 2-D points: X Y ID triples
                    tok = line.split(" ")
                    tok[2::3] = [renumber[c] for c in tok[2::3]]
                    line = " ".join(tok)
                images.write(line + "\n")
        finally:
            self._images.close()
        images.write_to(directory / "images.txt",
                        head + "# IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME\n"
                        "# POINTS2D[] as (X, Y, POINT3D_ID)\n"
                        f"# Number of images: {self.count}\n")
        points = TextBody()
        for lm in ids:
            code = self._code[lm]
            x, y, z = self._xyz[code]
            tr = self._tracks[code]
            track = " ".join(f"{tr[i]} {tr[i + 1]}" for i in range(0, len(tr), 2))
            points.write(f"{pid[lm]} {x:.6f} {y:.6f} {z:.6f} 128 128 128 "
                         f"{np.mean(np.frombuffer(self._errors[code], float)):.6f} {track}\n")
        points.write_to(directory / "points3D.txt",
                        head + "# POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[] as "
                        "(IMAGE_ID, POINT2D_IDX)\n" f"# Number of points: {len(ids)}\n")
        write_text(directory / "landmark_ids.txt",
                   "# POINT3D_ID LANDMARK_ID\n" + "".join(f"{pid[lm]} {lm}\n" for lm in ids))
        write_text(directory / "local_frame.json", json.dumps(lf, indent=2) + "\n")
        return directory


def write_colmap_text(directory, records) -> Path:
    """Write the model of the successful ``records`` (any iterable, read once) into ``directory``."""
    writer = ColmapTextWriter()
    for r in records:
        writer.add(r)
    return writer.write(directory)
