"""Atomic file writes: write a temporary file beside the target, then ``os.replace``.

A reader (or a rerun after a kill) sees either the old complete file or the
new complete file, never a partial one: ``os.replace`` is atomic within a
file system, and the temporary file lives in the target's directory so it is
on the same one. The data is flushed and fsynced before the rename.
Temporary names start with ``.`` and end with ``.part`` so that leftovers of
a killed run are easy to recognise (:func:`remove_leftovers`).
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from pathlib import Path
from typing import Iterator

from aerial_ldp.errors import DataFileError

__all__ = ["atomic_path", "write_bytes", "write_text", "write_json", "remove_leftovers",
           "check_writable_dir"]

_SUFFIX = ".part"


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


# mkstemp creates 0600 files; the final file gets the usual 0666 & ~umask
_MODE = 0o666 & ~_umask()


@contextlib.contextmanager
def atomic_path(path, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path; on a clean exit it replaces ``path`` atomically.

    For writers that want a file name (rasterio, pycolmap). On an exception
    the temporary file is removed and ``path`` is untouched.

    Parameters
    ----------
    path : path-like
        Final destination.
    suffix : str, optional
        Extension of the temporary file (some writers pick the format from
        it); defaults to the destination's.
    """
    path = Path(path)
    suffix = path.suffix if suffix is None else suffix
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix + _SUFFIX, dir=path.parent)
    os.close(fd)
    tmp = Path(tmp)
    try:
        yield tmp
        _fsync(tmp)
        os.chmod(tmp, _MODE)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise


def _fsync(path: Path) -> None:
    with contextlib.suppress(OSError):
        fd = os.open(path, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def write_bytes(path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; returns ``path``."""
    path = Path(path)
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            f.write(data)
    return path


def write_text(path, text: str) -> Path:
    """Write UTF-8 ``text`` to ``path`` atomically."""
    return write_bytes(path, text.encode("utf-8"))


def write_json(path, obj, indent: int = 2) -> Path:
    """Write ``obj`` as JSON to ``path`` atomically (NaN is refused: not JSON)."""
    return write_text(path, json.dumps(obj, indent=indent, allow_nan=False) + "\n")


def remove_leftovers(directory) -> list[Path]:
    """Delete temporary files a killed run left in ``directory``; returns them."""
    found = sorted(Path(directory).rglob(f".*{_SUFFIX}"))
    for p in found:
        with contextlib.suppress(FileNotFoundError):
            p.unlink()
    return found


def check_writable_dir(directory) -> Path:
    """Create ``directory`` if needed and check a file can be written in it.

    Raises
    ------
    DataFileError
        With a message naming the directory and the reason.
    """
    directory = Path(directory)
    try:
        directory.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".write-test.", suffix=_SUFFIX, dir=directory)
        os.close(fd)
        os.unlink(probe)
    except OSError as error:
        raise DataFileError(
            f"output directory `{directory}` is not writable: {error.strerror or error}"
        ) from error
    return directory
