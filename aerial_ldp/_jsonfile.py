"""Reading a JSON document whose failure is a :class:`DataFileError` naming the file."""

from __future__ import annotations

import json
from pathlib import Path

from aerial_ldp.errors import DataFileError

__all__ = ["read_json"]


def read_json(path, missing: str | None = "{path}: no such file",
              invalid: str = "{path}: unreadable JSON ({error})", **fields):
    """The parsed document at ``path``.

    Parameters
    ----------
    path : path-like
    missing, invalid : str
        Messages of the :class:`DataFileError` raised when the file does not
        exist, or cannot be read or parsed; ``{path}`` and ``{error}`` are
        filled in, and any other ``fields`` (each caller keeps its own wording).
        ``missing=None``: a missing file gets the ``invalid`` message.
    """
    path = Path(path)
    try:
        return json.loads(path.read_text())
    except FileNotFoundError as error:
        raise DataFileError((invalid if missing is None else missing).format(path=str(path), error=error, **fields)) from error
    except (OSError, ValueError) as error:
        raise DataFileError(invalid.format(path=str(path), error=error, **fields)) from error
