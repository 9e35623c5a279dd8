"""Faults the tests plant: a disk that is full for the atomic writers."""

from __future__ import annotations

import builtins
import errno
import os


class _FullFile:
    """A file opened for writing whose every ``write`` fails as on a full disk."""

    def __init__(self, f):
        self._f = f

    def write(self, data):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    def __getattr__(self, name):
        return getattr(self._f, name)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self._f.close()


def disk_full_for_atomic_writes(monkeypatch) -> None:
    """Make every file :mod:`aerial_ldp.io.atomic` opens for writing fail with ENOSPC."""
    import aerial_ldp.io.atomic as atomic

    def full_open(path, mode="r", *args, **kwargs):
        f = builtins.open(path, mode, *args, **kwargs)
        return _FullFile(f) if "w" in mode or "a" in mode else f

    monkeypatch.setattr(atomic, "open", full_open, raising=False)
