"""Exception and warning classes.

As rasterio does, every error derives from :class:`AerialLDPError` and also
from the builtin it resembles, so ``except ValueError`` keeps working.
"""

from __future__ import annotations


class AerialLDPError(Exception):
    """Root of every error raised by aerial_ldp."""


class InputError(AerialLDPError, ValueError):
    """Bad argument or malformed input data; the message names the argument."""


class DataFileError(AerialLDPError, OSError):
    """A file that is missing, unreadable, corrupt or inconsistent; names the file."""


class CRSMismatchError(InputError):
    """Inputs in coordinate reference systems that cannot be reconciled."""


class AerialLDPWarning(UserWarning):
    """Root of the warnings issued by aerial_ldp."""


class DiskFullError(DataFileError):
    """A write failed because the file system is full (``errno`` is ``ENOSPC``)."""

    def __init__(self, path) -> None:
        import errno

        message = f"no space left on device (ENOSPC) writing `{path}`"
        super().__init__(errno.ENOSPC, message)
        self.filename = str(path)
        self._message = message

    def __str__(self) -> str:
        return self._message

    def __reduce__(self):
        return type(self), (self.filename,)


class OutputLockedError(DataFileError):
    """The output directory is in use by another run (its lock is held)."""


class ClusterError(AerialLDPError, RuntimeError):
    """The Dask cluster cannot run the batch (no worker left, scheduler lost)."""


class BatchInterrupted(KeyboardInterrupt):
    """The user stopped a batch (Ctrl-C); finished frames are kept for a rerun.

    A ``KeyboardInterrupt`` (not an :class:`AerialLDPError`), so that no
    ``except Exception`` on the way swallows it; the message says how far
    the batch got.
    """
