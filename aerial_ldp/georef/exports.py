"""Batch exports rebuilt from the frames' result records.

OPK text, ODM's gcp_list.txt, the COLMAP text model, all footprints, and
optionally the pycolmap comparison -- written from the records alone, so a
resumed batch rebuilds them identically.
"""

from __future__ import annotations

from pathlib import Path

from aerial_ldp.io.result_json import FrameRecord

__all__ = ["write_batch_outputs"]


def write_batch_outputs(out: Path, records: list[FrameRecord], *, compare_colmap: bool = False,
                        seed: int = 0, truth=None) -> dict:
    """Write the batch files from the frames' result records.

    Parameters
    ----------
    out : Path
        The batch's output directory (the records' outputs are relative to it).
    records : list of FrameRecord
        Every frame of the batch, in order; only the ``ok`` ones are exported.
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
    from aerial_ldp.io.colmap_text import write_colmap_text
    from aerial_ldp.io.geojson import feature_collection, read_geojson, write_geojson
    from aerial_ldp.io.odm import write_gcp_list
    from aerial_ldp.io.opk import write_opk

    out = Path(out)
    ok = [r for r in records if r.ok]
    written = {}
    if not ok:
        return written
    write_opk(out / "cameras_opk.txt", ok)
    written["opk"] = "cameras_opk.txt"
    write_gcp_list(out / "gcp_list.txt", ok)
    written["odm_gcp_list"] = "gcp_list.txt"
    write_colmap_text(out / "colmap", ok)
    written["colmap"] = "colmap"
    feats = [read_geojson(out / r.outputs["footprint"]) for r in ok if "footprint" in r.outputs]
    if feats:
        write_geojson(out / "footprints.geojson", feature_collection(feats))
        written["footprints"] = "footprints.geojson"
    if compare_colmap:
        from aerial_ldp.georef.colmap_check import compare_records, load_truth, write_comparison

        truth_poses = load_truth(truth) if truth is not None and Path(truth).exists() else None
        rows = compare_records(records, truth=truth_poses, seed=seed)
        write_comparison(out / "compare_colmap.json", rows)
        written["compare_colmap"] = "compare_colmap.json"
    return written

