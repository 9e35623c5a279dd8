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
