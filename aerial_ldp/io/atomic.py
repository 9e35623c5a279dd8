"""Atomic file writes: write a temporary file beside the target, then ``os.replace``.

A reader (or a rerun after a kill) sees either the old complete file or the
new complete file, never a partial one: ``os.replace`` is atomic within a
file system, and the temporary file lives in the target's directory so it is
on the same one. That is what a kill (Ctrl-C, SIGKILL, a lost worker) needs:
the page cache outlives the process. Surviving a crash of the machine itself
takes ``fsync``, which costs a batch of small frames 8-20 % more time (four
files per frame); it is asked for with :func:`durable_writes` (``georef
--fsync``): the data is then fsynced before the rename and the directory
after it.
Temporary names are ``.NAME.XXXXXXXX[.EXT].part`` (``tempfile.mkstemp``'s
eight random characters) so that the leftovers of a killed run can be told
from anybody else's files (:func:`remove_leftovers`).

A write that fails because the file system is full raises
:class:`~aerial_ldp.errors.DiskFullError` naming the destination, whichever
writer (Python, GDAL/libtiff, pycolmap) hit it. :func:`output_lock` makes
one run at a time own an output directory.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import os
import re
import socket
import tempfile
import time
from pathlib import Path
from typing import Iterable, Iterator

from aerial_ldp.errors import DataFileError, DiskFullError, OutputLockedError

__all__ = ["atomic_path", "durable_writes", "write_bytes", "write_text", "write_json",
           "remove_leftovers", "check_writable_dir", "output_lock", "LOCK_NAME", "TextBody",
           "json_list_item", "as_list_item", "write_json_with_list"]

_SUFFIX = ".part"
# what mkstemp(prefix=".NAME.", suffix="[.EXT].part") makes, and nothing else
_LEFTOVER = re.compile(r"^\..+\.[A-Za-z0-9_]{8}(\.[A-Za-z0-9]+)?\.part$")
LOCK_NAME = ".aerial_ldp.lock"
# below this much free space a failed write is taken for a full disk (GDAL's
# "Write failed" carries no errno)
_FULL_BYTES = 1 << 20


# durable_writes() turns it on for the writes of its block, in this process
_DURABLE = [False]


@contextlib.contextmanager
def durable_writes(enabled: bool = True) -> Iterator[None]:
    """Fsync every atomic write of the block (data before the rename, directory after).

    Without it a write survives the end of the process however it ends, not
    a crash of the machine; a batch then finds a frame whose outputs lost
    their bytes by their sizes (recorded in its result) and redoes it.
    """
    before = _DURABLE[0]
    _DURABLE[0] = bool(enabled)
    try:
        yield
    finally:
        _DURABLE[0] = before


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
        if _DURABLE[0]:
            _fsync(tmp)
        os.chmod(tmp, _MODE)
        os.replace(tmp, path)
        if _DURABLE[0]:
            _fsync(path.parent)  # the rename itself
    except BaseException as error:
        full = isinstance(error, Exception) and _disk_full(error, tmp.parent)
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        if full:
            raise DiskFullError(path) from error
        raise


def _disk_full(error: BaseException, directory: Path) -> bool:
    if isinstance(error, DiskFullError):
        return False  # already names its file
    if isinstance(error, OSError) and error.errno == errno.ENOSPC:
        return True
    try:
        st = os.statvfs(directory)
    except OSError:
        return False
    return st.f_bavail * st.f_frsize < _FULL_BYTES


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


class TextBody:
    """The body of a text file written in pieces, whose head is known only at the end.

    The pieces go to a spooled temporary file (in memory up to ``max_size``
    bytes, then on disk), so a file of any size is written in bounded
    memory; :meth:`write_to` writes the head and the body to the
    destination atomically. :meth:`text` returns it all as a string instead.
    """

    def __init__(self, max_size: int = 1 << 20) -> None:
        self._file = tempfile.SpooledTemporaryFile(max_size=max_size, mode="w+",
                                                   encoding="utf-8", newline="")

    def write(self, text: str) -> None:
        self._file.write(text)

    def lines(self) -> Iterator[str]:
        """The body's lines so far, without their newlines."""
        self._file.seek(0)
        for line in self._file:
            yield line.rstrip("\n")

    def text(self, head: str = "") -> str:
        self._file.seek(0)
        return head + self._file.read()

    def write_to(self, path, head: str = "") -> Path:
        """Write ``head`` then the body to ``path`` atomically; closes the body."""
        import shutil

        path = Path(path)
        try:
            with atomic_path(path) as tmp, open(tmp, "w", encoding="utf-8", newline="") as f:
                f.write(head)
                self._file.seek(0)
                shutil.copyfileobj(self._file, f)
        finally:
            self.close()
        return path

    def close(self) -> None:
        self._file.close()


def json_list_item(obj) -> str:
    """``obj`` laid out as :func:`write_json` lays out an item of a top-level key's list."""
    return as_list_item(json.dumps(obj, indent=2, allow_nan=False))


def as_list_item(text: str) -> str:
    """A document of :func:`write_json` (2-space indented) laid out as :func:`json_list_item`
    lays out its object, without decoding it (an indented dump has no blank lines)."""
    return "    " + text.rstrip("\n").replace("\n", "\n    ")


def write_json_with_list(path, head: dict, key: str, items: Iterable[str]) -> Path:
    """:func:`write_json` of ``{**head, key: [...]}``, the list streamed, byte for byte.

    ``items`` are :func:`json_list_item` texts (any iterable, read once): a
    document of any length is written in bounded memory, and a caller that
    keeps its items' texts does not encode them again.
    """
    text = json.dumps({**head, key: []}, indent=2, allow_nan=False)
    empty = "[]\n}"  # how the dump ends, the list being last
    body, count = TextBody(), 0
    for item in items:
        body.write(("," if count else "") + "\n" + item)
        count += 1
    body.write("\n  ]\n}\n" if count else "]\n}\n")
    return body.write_to(path, text[:-len(empty)] + "[")


def remove_leftovers(directories: Iterable) -> list[Path]:
    """Delete the temporary files a killed run of this package left; returns them.

    Only files directly in ``directories`` (not below) whose names are this
    module's temporary names are removed; any other ``*.part`` stays. Call it
    while holding :func:`output_lock`, so that no live run owns them.
    """
    found = []
    for d in directories:
        d = Path(d)
        if d.is_dir():
            found += sorted(p for p in d.iterdir() if _LEFTOVER.match(p.name) and p.is_file())
    for p in found:
        with contextlib.suppress(FileNotFoundError):
            p.unlink()
    return found


@contextlib.contextmanager
def output_lock(directory, command: str = "aerial-ldp georef") -> Iterator[Path]:
    """Hold the advisory lock of an output directory for the ``with`` block.

    ``fcntl.flock`` on ``DIRECTORY/.aerial_ldp.lock``; the kernel releases it
    when the process ends, however it ends, so a killed run never leaves a
    stale lock. The holder (pid, host, start time, command) is written into
    the file for the message another run gets.

    Raises
    ------
    OutputLockedError
        Another process holds the lock; the message names it.
    """
    directory = Path(directory)
    path = directory / LOCK_NAME
    fd = os.open(path, os.O_RDWR | os.O_CREAT, _MODE)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise OutputLockedError(
                f"output directory `{directory}` is in use by {_holder(fd)}; wait for that "
                "run to end or stop it") from None
        holder = {"pid": os.getpid(), "host": socket.gethostname(),
                  "since": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
                  "command": command}
        os.ftruncate(fd, 0)
        os.pwrite(fd, (json.dumps(holder) + "\n").encode(), 0)
        yield path
    finally:
        os.close(fd)  # releases the lock


def _holder(fd: int) -> str:
    try:
        h = json.loads(os.pread(fd, 4096, 0) or b"{}")
        return (f"{h.get('command', 'another run')} (pid {h['pid']} on {h['host']}, "
                f"since {h.get('since', '?')})")
    except (OSError, ValueError, KeyError, TypeError):
        return "another run (its lock file names no holder)"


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
