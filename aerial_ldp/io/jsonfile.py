"""Reading a JSON document whose failure is a :class:`DataFileError` naming the file."""

from __future__ import annotations

import json
from pathlib import Path

from aerial_ldp.errors import DataFileError

__all__ = ["read_json", "json_type"]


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


def json_type(value) -> str:
    """The JSON name of a parsed value's type ("object", "list", "number"...), for messages."""
    names = {dict: "object", list: "list", str: "string", int: "number", float: "number",
             bool: "boolean", type(None): "null"}
    return names.get(type(value), type(value).__name__)
