"""RANSAC/LD against pycolmap's resection, frame by frame, on the same matches.

For every frame of a batch, pycolmap's ``estimate_and_refine_absolute_pose``
(through :mod:`aerial_ldp.compare`) runs on exactly the correspondences
RANSAC/LD saw (read back from the result JSON), with the default 4 px
threshold. The table gives the position and attitude difference of the two
poses, their inlier agreement (both, only one, Jaccard index) and, when a
truth file exists, both poses' errors against the truth.

References
----------
Fischler & Bolles (1981), Sec. IV.A (RANSAC/LD); Schoenberger & Frahm (2016)
(COLMAP).
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from aerial_ldp.io.jsonfile import read_json
from aerial_ldp.camera import Pose, rotation_from_heading_pitch_roll
from aerial_ldp.io.atomic import write_json
from aerial_ldp.io.result_json import FrameRecord

__all__ = ["ComparisonRow", "compare_records", "write_comparison", "read_comparison",
           "load_truth", "format_table"]


@dataclass
class ComparisonRow:
    """One frame: RANSAC/LD vs pycolmap (metres, degrees; None when unknown)."""

    frame: str
    ld_ok: bool
    colmap_ok: bool
    matches: int
    ld_inliers: int
    colmap_inliers: int
    both_inliers: int
    jaccard: float | None
    position_diff_m: float | None
    rotation_diff_deg: float | None
    ld_position_error_m: float | None = None
    colmap_position_error_m: float | None = None
    ld_rotation_error_deg: float | None = None
    colmap_rotation_error_deg: float | None = None
    colmap_time_s: float | None = None
    reason: str = ""


def _pose_from_entry(e: dict) -> Pose | None:
    if "pose" in e and isinstance(e["pose"], dict):
        e = {**e, **e["pose"]}
    for rk, tk in (("R", "t"), ("R_cam_from_world", "t_cam_from_world")):
        if rk in e and tk in e:
            return Pose(np.array(e[rk], float), np.array(e[tk], float))
    center = e.get("center_enu")
    if center is not None:
        if "R" in e:
            return Pose.from_center(np.array(e["R"], float), center)
        if "hpr_rad" in e:
            return Pose.from_center(rotation_from_heading_pitch_roll(e["hpr_rad"]), center)
        if "hpr_deg" in e:
            return Pose.from_center(rotation_from_heading_pitch_roll(e["hpr_deg"], degrees=True),
                                    center)
    return None


def load_truth(path) -> dict[str, Pose]:
    """True poses (local ENU, cam_from_world) by frame name from a ``truth.json``.

    Accepts ``{"frames": [...]}`` / ``{"frames": {name: ...}}`` / a list, each
    entry with ``R``/``t`` (or ``pose: {R, t}``), or ``center_enu`` with
    ``R`` or ``hpr_deg``/``hpr_rad``.
    """
    path = Path(path)
    d = read_json(path, None, "truth file `{path}` cannot be read: {error}")
    entries = d.get("frames", d) if isinstance(d, dict) else d
    if isinstance(entries, dict):
        items = [(k, v) for k, v in entries.items() if isinstance(v, dict)]
    else:
        items = [(v.get("name") or v.get("frame") or v.get("image"), v) for v in entries]
    out = {}
    for key, v in items:
        pose = _pose_from_entry(v)
        if key is not None and pose is not None:
            out[Path(str(key)).stem] = pose
    return out


def _rot_deg(a: Pose, b: Pose) -> float:
    return float(np.degrees(a.rotation_angle_to(b)))


def compare_records(records: list[FrameRecord], *, truth: dict[str, Pose] | None = None,
                    threshold_px: float = 4.0, seed: int = 0) -> list[ComparisonRow]:
    """One :class:`ComparisonRow` per record that has matches."""
    from aerial_ldp.compare import estimate_pose

    rows = []
    for r in records:
        if not r.matches:
            continue
        X = np.array([m.point_enu for m in r.matches])
        uv = np.array([m.pixel for m in r.matches])
        ld_in = np.array([m.consensus for m in r.matches])
        camera = r.camera_model() if r.camera else None
        if camera is None:
            continue
        # pycolmap gets what RANSAC/LD got: the matches undistorted into the ideal pinhole
        uv, camera = camera.undistort_pixels(uv), camera.pinhole
        peer = estimate_pose("pycolmap", X, uv, camera, threshold_px=threshold_px,
                             confidence=0.999, max_iterations=10000, seed=seed)
        ld_pose = r.pose_enu() if r.ok else None
        cm_in = np.asarray(peer.inliers, bool) if peer.ok else np.zeros(len(X), bool)
        union = int(np.sum(ld_in | cm_in))
        row = ComparisonRow(
            frame=r.frame, ld_ok=r.ok, colmap_ok=bool(peer.ok), matches=len(X),
            ld_inliers=int(ld_in.sum()), colmap_inliers=int(cm_in.sum()),
            both_inliers=int(np.sum(ld_in & cm_in)),
            jaccard=float(np.sum(ld_in & cm_in) / union) if union else None,
            position_diff_m=(float(np.linalg.norm(ld_pose.center - peer.pose.center))
                             if ld_pose is not None and peer.ok else None),
            rotation_diff_deg=(_rot_deg(ld_pose, peer.pose)
                               if ld_pose is not None and peer.ok else None),
            colmap_time_s=float(peer.time_s), reason=peer.reason)
        true = (truth or {}).get(r.frame)
        if true is not None:
            if ld_pose is not None:
                row.ld_position_error_m = float(np.linalg.norm(ld_pose.center - true.center))
                row.ld_rotation_error_deg = _rot_deg(ld_pose, true)
            if peer.ok:
                row.colmap_position_error_m = float(np.linalg.norm(peer.pose.center - true.center))
                row.colmap_rotation_error_deg = _rot_deg(peer.pose, true)
        rows.append(row)
    return rows


def write_comparison(path, rows: list[ComparisonRow]) -> Path:
    """JSON (``rows``) and, beside it, the same table as aligned text (``.txt``)."""
    path = Path(path)
    write_json(path, {"schema": "aerial_ldp.compare_colmap/1",
                      "rows": [asdict(r) for r in rows]})
    from aerial_ldp.io.atomic import write_text

    write_text(path.with_suffix(".txt"), format_table(rows))
    return path


def read_comparison(path) -> list[ComparisonRow]:
    d = json.loads(Path(path).read_text())
    return [ComparisonRow(**r) for r in d["rows"]]


def _f(v, fmt: str) -> str:
    return "-" if v is None else format(v, fmt)


def format_table(rows: list[ComparisonRow]) -> str:
    head = ("frame", "matches", "LD in", "COLMAP in", "both", "Jaccard", "dpos m", "drot deg",
            "LD err m", "COLMAP err m", "LD err deg", "COLMAP err deg")
    body = [(r.frame, str(r.matches), str(r.ld_inliers), str(r.colmap_inliers),
             str(r.both_inliers), _f(r.jaccard, ".3f"), _f(r.position_diff_m, ".3f"),
             _f(r.rotation_diff_deg, ".4f"), _f(r.ld_position_error_m, ".3f"),
             _f(r.colmap_position_error_m, ".3f"), _f(r.ld_rotation_error_deg, ".4f"),
             _f(r.colmap_rotation_error_deg, ".4f")) for r in rows]
    widths = [max(len(h), *(len(b[k]) for b in body)) if body else len(h)
              for k, h in enumerate(head)]
    lines = ["  ".join(h.rjust(w) for h, w in zip(head, widths, strict=True))]
    lines += ["  ".join(c.rjust(w) for c, w in zip(b, widths, strict=True)) for b in body]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """``python -m aerial_ldp.georef.colmap_check DIR [--truth truth.json]``: (re)compare a batch."""
    import argparse

    from aerial_ldp.io.result_json import read_record

    parser = argparse.ArgumentParser(prog="python -m aerial_ldp.georef.colmap_check")
    parser.add_argument("directory", help="a georef output directory")
    parser.add_argument("--truth", default=None, help="truth.json (optional)")
    parser.add_argument("--threshold-px", type=float, default=4.0)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    out = Path(args.directory)
    records = [read_record(p) for p in sorted((out / "frames").glob("*.json"))]
    truth = load_truth(args.truth) if args.truth else None
    rows = compare_records(records, truth=truth, threshold_px=args.threshold_px, seed=args.seed)
    write_comparison(out / "compare_colmap.json", rows)
    print(format_table(rows), end="")
    return 0


if __name__ == "__main__":
    import sys

    sys.exit(main(sys.argv[1:]))
