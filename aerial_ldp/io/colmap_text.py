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
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from aerial_ldp.errors import DataFileError
from aerial_ldp.io.atomic import write_text
from aerial_ldp.io.odm import check_image_name
from aerial_ldp.io.result_json import FrameRecord

__all__ = ["write_colmap_text"]


def write_colmap_text(directory, records: list[FrameRecord]) -> Path:
    """Write the model of the successful ``records`` into ``directory``; returns it."""
    directory = Path(directory)
    ok = [r for r in records if r.ok]
    for r in ok:
        check_image_name(Path(r.image).name, "COLMAP's images.txt")
    directory.mkdir(parents=True, exist_ok=True)
    frames = {json.dumps(r.local_frame, sort_keys=True) for r in ok}
    if len(frames) > 1:
        raise DataFileError("frames were solved in different local frames; one model needs one")
    cams: dict[str, int] = {}
    cam_lines = []
    for r in ok:
        key = json.dumps(r.camera, sort_keys=True)
        if key not in cams:
            cams[key] = len(cams) + 1
            cam = r.camera_model()  # the real lens model, COLMAP's names and parameter order
            params = " ".join(f"{v:.17g}" for v in cam.params)
            cam_lines.append(f"{cams[key]} {cam.model} {cam.width} {cam.height} {params}")
    # one 3-D point per landmark seen in some consensus set
    landmark_xyz: dict[str, list[float]] = {}
    for r in ok:
        for m in r.consensus_matches():
            landmark_xyz.setdefault(m.id, m.point_enu)
    pid = {lm: k + 1 for k, lm in enumerate(sorted(landmark_xyz))}
    tracks: dict[str, list[tuple[int, int]]] = {lm: [] for lm in pid}
    img_lines = []
    for image_id, r in enumerate(ok, start=1):
        R = np.array(r.pose["R"])
        t = np.array(r.pose["t"])
        qx, qy, qz, qw = Rotation.from_matrix(R).as_quat()
        cam_id = cams[json.dumps(r.camera, sort_keys=True)]
        name = Path(r.image).name
        img_lines.append(f"{image_id} {qw:.15g} {qx:.15g} {qy:.15g} {qz:.15g} "
                         f"{t[0]:.15g} {t[1]:.15g} {t[2]:.15g} {cam_id} {name}")
        pts = []
        for idx, m in enumerate(r.matches):
            p3 = pid[m.id] if m.consensus else -1
            if m.consensus:
                tracks[m.id].append((image_id, idx))
            pts.append(f"{m.pixel[0]:.6f} {m.pixel[1]:.6f} {p3}")
        img_lines.append(" ".join(pts))
    pt_lines = []
    err = {lm: [] for lm in pid}
    for r in ok:
        for m in r.consensus_matches():
            err[m.id].append(float(np.hypot(*m.residual_px)))
    for lm, k in pid.items():
        x, y, z = landmark_xyz[lm]
        track = " ".join(f"{i} {j}" for i, j in tracks[lm])
        pt_lines.append(f"{k} {x:.6f} {y:.6f} {z:.6f} 128 128 128 {np.mean(err[lm]):.6f} {track}")
    lf = json.loads(next(iter(frames))) if frames else {}
    head = f"# aerial_ldp model; world = local ENU of {lf.get('crs')} at origin {lf.get('origin')}\n"
    write_text(directory / "cameras.txt",
               head + "# CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n"
               f"# Number of cameras: {len(cam_lines)}\n" + "".join(s + "\n" for s in cam_lines))
    write_text(directory / "images.txt",
               head + "# IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME\n"
               "# POINTS2D[] as (X, Y, POINT3D_ID)\n"
               f"# Number of images: {len(ok)}\n" + "".join(s + "\n" for s in img_lines))
    write_text(directory / "points3D.txt",
               head + "# POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[] as (IMAGE_ID, POINT2D_IDX)\n"
               f"# Number of points: {len(pt_lines)}\n" + "".join(s + "\n" for s in pt_lines))
    write_text(directory / "landmark_ids.txt",
               "# POINT3D_ID LANDMARK_ID\n" + "".join(f"{k} {lm}\n" for lm, k in pid.items()))
    write_text(directory / "local_frame.json", json.dumps(lf, indent=2) + "\n")
    return directory
