"""Batch exports rebuilt from the frames' result records.

OPK text, ODM's gcp_list.txt, the COLMAP text model, all footprints, and
optionally the pycolmap comparison -- written from the records alone, so a
resumed batch rebuilds them identically. The records are read once, one at
a time (a :class:`~aerial_ldp.georef.directory.RecordsOnDisk` reads each
from its result JSON), and every export is streamed, so the exports of a
batch of any size take memory for one record plus what the files need to
hold at once (the COLMAP model's 3-D points and their tracks).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from aerial_ldp.io.result_json import FrameRecord

__all__ = ["write_batch_outputs"]


def write_batch_outputs(out: Path, records: Sequence[FrameRecord], *,
                        compare_colmap: bool = False, seed: int = 0, truth=None) -> dict:
    """Write the batch files from the frames' result records.

    Parameters
    ----------
    out : Path
        The batch's output directory (the records' outputs are relative to it).
    records : sequence of FrameRecord
        Every frame of the batch, in order; only the ``ok`` ones are exported.
        Iterated once (twice with ``compare_colmap``).
    compare_colmap : bool
        Also run pycolmap on the same matches (``compare_colmap.json``).
    seed : int
        Seed of pycolmap's RANSAC in the comparison.
    truth : path, optional
        ``truth.json`` for the comparison.

    Returns
    -------
    dict
        ``{kind: path relative to out}`` of what was written.
    """
    from aerial_ldp.io.colmap_text import ColmapTextWriter
    from aerial_ldp.io.geojson import read_feature_item, write_feature_items
    from aerial_ldp.io.odm import GCPListWriter
    from aerial_ldp.io.opk import OPKWriter

    out = Path(out)
    opk, gcps, colmap = OPKWriter(), GCPListWriter(), ColmapTextWriter()
    footprints = []
    for r in records:
        if not r.ok:
            continue
        opk.add(r)
        gcps.add(r)
        colmap.add(r)
        if "footprint" in r.outputs:
            footprints.append(out / r.outputs["footprint"])
    written = {}
    if not opk.count:
        return written
    opk.write(out / "cameras_opk.txt")
    written["opk"] = "cameras_opk.txt"
    gcps.write(out / "gcp_list.txt")
    written["odm_gcp_list"] = "gcp_list.txt"
    colmap.write(out / "colmap")
    written["colmap"] = "colmap"
    if footprints:
        write_feature_items(out / "footprints.geojson", map(read_feature_item, footprints))
        written["footprints"] = "footprints.geojson"
    if compare_colmap:
        from aerial_ldp.georef.colmap_check import compare_records, load_truth, write_comparison

        truth_poses = load_truth(truth) if truth is not None and Path(truth).exists() else None
        rows = compare_records(records, truth=truth_poses, seed=seed)
        write_comparison(out / "compare_colmap.json", rows)
        written["compare_colmap"] = "compare_colmap.json"
    return written
