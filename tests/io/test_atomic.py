import json
import os
from pathlib import Path

import pytest

from aerial_ldp.errors import DataFileError
from aerial_ldp.io.atomic import atomic_path, check_writable_dir, remove_leftovers, write_json, write_text


def test_atomic_write_replaces_the_whole_file(tmp_path):
    p = tmp_path / "a.txt"
    write_text(p, "old")
    write_text(p, "new")
    assert p.read_text() == "new"
    assert [f.name for f in tmp_path.iterdir()] == ["a.txt"]


def test_atomic_path_failure_keeps_the_old_file_and_no_temporary(tmp_path):
    p = tmp_path / "a.json"
    write_json(p, {"v": 1})
    with pytest.raises(RuntimeError):
        with atomic_path(p) as tmp:
            tmp.write_text('{"v": 2, "trunc')
            raise RuntimeError("killed")
    assert p.read_text().strip().endswith("}") and '"v": 1' in p.read_text()
    assert sorted(f.name for f in tmp_path.iterdir()) == ["a.json"]


def test_atomic_write_json_refuses_nan(tmp_path):
    with pytest.raises(ValueError):
        write_json(tmp_path / "n.json", {"x": float("nan")})
    assert not (tmp_path / "n.json").exists()


def test_remove_leftovers_deletes_only_this_modules_temporary_files(tmp_path):
    import tempfile

    (tmp_path / "keep.json").write_text("{}")
    (tmp_path / "sub").mkdir()
    ours = [Path(tempfile.mkstemp(prefix=".a.json.", suffix=".json.part", dir=tmp_path)[1]),
            Path(tempfile.mkstemp(prefix=".b.", suffix=".part", dir=tmp_path)[1])]
    others = [tmp_path / "keep.part", tmp_path / ".notes.txt.part", tmp_path / "x.abcdefgh.part",
              tmp_path / "sub" / ".keep.json.abcdefgh.json.part"]
    for p in others:
        p.write_text("mine")
    gone = remove_leftovers([tmp_path])
    assert sorted(gone) == sorted(ours)
    assert all(p.read_text() == "mine" for p in others)  # not ours, or not in the directory


def test_output_lock_refuses_a_second_holder_naming_the_first(tmp_path):
    import socket
    import subprocess
    import sys

    from aerial_ldp.errors import OutputLockedError
    from aerial_ldp.io.atomic import output_lock

    with output_lock(tmp_path):
        holder = json.loads((tmp_path / ".aerial_ldp.lock").read_text())
        assert holder["pid"] == os.getpid() and holder["host"] == socket.gethostname()
        # flock locks are per open file: another process is refused
        code = ("import sys; from aerial_ldp.io.atomic import output_lock\n"
                "try:\n    output_lock(sys.argv[1]).__enter__()\n"
                "except OSError as e:\n    print(e); sys.exit(3)")
        p = subprocess.run([sys.executable, "-c", code, str(tmp_path)], capture_output=True,
                           text=True, timeout=60)
        assert p.returncode == 3, p.stderr
        assert f"pid {os.getpid()} on {socket.gethostname()}" in p.stdout
        assert str(tmp_path) in p.stdout and "in use" in p.stdout
    with output_lock(tmp_path):  # released at the end of the block
        pass
    assert issubclass(OutputLockedError, OSError)


def test_check_writable_dir_names_an_unwritable_directory(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(DataFileError, match="not writable"):
        check_writable_dir(blocker / "out")
    ro = tmp_path / "ro"
    ro.mkdir()
    os.chmod(ro, 0o500)
    try:
        if os.access(ro, os.W_OK):  # root ignores modes: use a path under a file instead
            target = blocker / "deeper"
        else:
            target = ro
        with pytest.raises(DataFileError, match="not writable"):
            check_writable_dir(target)
    finally:
        os.chmod(ro, 0o700)


def test_atomic_write_gives_the_usual_permissions(tmp_path):
    mask = os.umask(0o022)
    os.umask(mask)
    p = write_text(tmp_path / "m.txt", "x")
    from aerial_ldp.io.atomic import _MODE

    assert (p.stat().st_mode & 0o777) == _MODE and _MODE & 0o044  # readable by others


def test_writes_are_fsynced_only_inside_durable_writes(tmp_path, monkeypatch):
    from aerial_ldp.io.atomic import durable_writes

    synced = []
    real = os.fsync
    monkeypatch.setattr(os, "fsync", lambda fd: synced.append(os.readlink(f"/proc/self/fd/{fd}"))
                        or real(fd))
    write_text(tmp_path / "plain.txt", "a")
    assert synced == []  # a kill loses nothing without it: the page cache outlives the process
    with durable_writes():
        write_text(tmp_path / "durable.txt", "b")
        with durable_writes(False):
            write_text(tmp_path / "inner.txt", "c")
    write_text(tmp_path / "after.txt", "d")
    # the data before the rename (the temporary file), the directory after it
    assert len(synced) == 2 and ".durable.txt." in synced[0] and synced[1] == str(tmp_path)
    assert (tmp_path / "durable.txt").read_text() == "b"
