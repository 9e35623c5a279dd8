"""The export formats in their readers' own conventions (issue 13, item 7), and a full disk.

OpenSfM reads ODM's ``gcp_list.txt`` with ``opensfm/io.py::_read_gcp_list_lines``:
``words = line.split(None, 5)``, the image name is the first token of
``words[5]``, and the pixel goes through
``opensfm/features.py::normalized_image_coordinates``,
``(x + 0.5 - width / 2) / max(width, height)``: integer pixel centres, the
centre of the top-left pixel at (0, 0). This package's pixels put that centre
at (0.5, 0.5), so the file must hold ``u - 0.5``. The reading below follows
those two functions line by line (OpenSfM is not pip-installable here).
"""

from __future__ import annotations

import dataclasses
import errno

import numpy as np
import pytest

from aerial_ldp.errors import DataFileError
from aerial_ldp.io.colmap_text import write_colmap_text
from aerial_ldp.io.odm import read_gcp_list, write_gcp_list
from tests.faults import disk_full_for_atomic_writes


def _opensfm_gcp_observations(path, sizes: dict[str, tuple[int, int]]):
    """(shot_id, normalized (2,)) per line, as OpenSfM's reader computes them."""
    lines = [ln for ln in path.read_text().splitlines() if ln.strip() and ln.strip()[0] != "#"]
    obs = []
    for line in lines[1:]:  # the first line is the projection
        words = line.split(None, 5)
        _e, _n, _a, px, py = map(float, words[:5])
        shot_id = words[5].split(None)[0]
        w, h = sizes[shot_id]
        size = max(w, h)
        obs.append((shot_id, np.array([(px + 0.5 - w / 2.0) / size, (py + 0.5 - h / 2.0) / size])))
    return obs


def test_odm_gcp_list_read_through_opensfm_gives_our_pixels(records, tmp_path):
    path = write_gcp_list(tmp_path / "gcp_list.txt", records)
    ok = [r for r in records if r.ok]
    sizes = {r.image.split("/")[-1]: (r.camera["width"], r.camera["height"]) for r in ok}
    expected = []
    for r in ok:
        w, h = r.camera["width"], r.camera["height"]
        for m in r.consensus_matches():
            u, v = m.pixel  # continuous, top-left corner at (0, 0)
            expected.append((r.image.split("/")[-1],
                             np.array([(u - w / 2.0) / max(w, h), (v - h / 2.0) / max(w, h)])))
    got = _opensfm_gcp_observations(path, sizes)
    assert [s for s, _ in got] == [s for s, _ in expected]
    err = np.array([np.abs(a - b).max() for (_, a), (_, b) in zip(got, expected)])
    assert err.max() < 1e-5  # 3 decimals written, over a 400 px size
    # our own reader gives this package's pixels back
    _, rows = read_gcp_list(path)
    pix = np.array([m.pixel for r in ok for m in r.consensus_matches()])
    assert np.abs(np.array([row["pixel"] for row in rows]) - pix).max() < 1e-3


def _with_image(record, image: str):
    return dataclasses.replace(record, image=image)


@pytest.mark.parametrize("write, target", [(write_gcp_list, "gcp_list.txt"),
                                           (write_colmap_text, "colmap")])
def test_names_with_whitespace_are_refused_by_the_odm_and_colmap_writers(records, tmp_path,
                                                                        write, target):
    bad = [_with_image(records[0], "/data/my frame.tif"), *records[1:]]
    with pytest.raises(DataFileError, match="my frame.tif"):
        write(tmp_path / target, bad)
    assert not (tmp_path / target).exists()


def test_a_full_disk_names_enospc_and_the_file_and_leaves_no_part(tmp_path, monkeypatch):
    import aerial_ldp.io.atomic as atomic

    disk_full_for_atomic_writes(monkeypatch)
    target = tmp_path / "result.json"
    with pytest.raises(OSError) as info:
        atomic.write_json(target, {"a": 1})
    assert info.value.errno == errno.ENOSPC
    assert str(target) in str(info.value) and ".part" not in str(info.value)
    assert not list(tmp_path.iterdir())
