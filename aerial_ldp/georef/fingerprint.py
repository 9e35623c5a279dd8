"""What produced a frame's result: its fingerprint, compared by a rerun.

A frame's fingerprint has one digest per input that can change its outputs:
the frame file, the camera, the frame's navigation entry, the landmark
database, the DEM (with the nodata value used), the options, the seed, the
local frame and the package version. It is stored in the frame's result
JSON. A rerun recomputes it and redoes the frames whose fingerprint
differs, naming what changed (:func:`changes`).

Files given by the user are hashed by content (BLAKE2b), except the frames:
a frame file is known by its size, modification time and the hash of its
first and last 64 KiB, so that a rerun over thousands of frames reads only
a little of each.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

__all__ = ["digest", "file_digest", "frame_file_digest", "batch_fingerprint",
           "frame_fingerprint", "changes", "LABELS"]

# what each part is called when it changed
LABELS = {"frame": "frame file", "camera": "camera", "nav": "nav entry",
          "landmarks": "landmark database", "dem": "DEM", "options": "options", "seed": "seed",
          "local_frame": "local frame", "version": "aerial_ldp version"}
_CHUNK = 1 << 20
_END = 1 << 16


def digest(obj) -> str:
    """A short hex digest of a JSON-able object (key order does not matter)."""
    text = json.dumps(obj, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.blake2b(text.encode(), digest_size=12).hexdigest()


def file_digest(path) -> str:
    """Hex digest of a file's content."""
    h = hashlib.blake2b(digest_size=12)
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(_CHUNK), b""):
            h.update(chunk)
    return h.hexdigest()


def frame_file_digest(path) -> str:
    """``size:mtime_ns:hash`` of a frame file (hash of its first and last 64 KiB)."""
    path = Path(path)
    try:
        st = path.stat()
        with open(path, "rb") as f:
            head = f.read(_END)
            f.seek(max(st.st_size - _END, len(head)))
            tail = f.read(_END)
    except OSError:
        return "missing"
    h = hashlib.blake2b(head + tail, digest_size=12).hexdigest()
    return f"{st.st_size}:{st.st_mtime_ns}:{h}"


def batch_fingerprint(*, camera: dict, landmarks: list, dem, dem_nodata, options: dict,
                      seed: int, local_frame: dict, version: str) -> dict:
    """The parts shared by every frame of a batch.

    Parameters
    ----------
    camera : dict
        ``Camera.as_dict()``.
    landmarks : list of path
        The database's files (GeoJSON and chips).
    dem : path or None
    dem_nodata : float or None
        The nodata value given for the DEM (None: the file's own).
    options : dict
        Every option that changes a frame's outputs (not the seed).
    """
    dem_part = "none" if dem is None else digest([file_digest(dem), dem_nodata])
    return {"camera": digest(camera),
            "landmarks": digest([file_digest(p) for p in landmarks if os.path.exists(p)]),
            "dem": dem_part, "options": digest(options), "seed": int(seed),
            "local_frame": digest(local_frame), "version": version}


def frame_fingerprint(batch: dict, frame_path, nav_entry: dict | None) -> dict:
    """The full fingerprint of one frame: ``batch`` plus its file and nav entry."""
    return {"frame": frame_file_digest(frame_path), "nav": digest(nav_entry), **batch}


def changes(old: dict | None, new: dict) -> list[str]:
    """What differs between a stored fingerprint and the current one (labels)."""
    if not old:
        return ["no fingerprint (written by an older version)"]
    return [LABELS.get(k, k) for k in new if old.get(k) != new[k]] + \
           [LABELS.get(k, k) for k in old if k not in new]
