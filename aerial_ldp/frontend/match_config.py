"""A matcher config file: the fields of :class:`MatchOptions` as a JSON object.

``aerial-ldp georef --match-config FILE`` (and the QGIS parameter
``MATCH_CONFIG``) reads it here; the file format is in docs/inputs.md.
"""

from __future__ import annotations

import dataclasses
import json
import math
import typing
from pathlib import Path

from aerial_ldp.errors import DataFileError, InputError
from aerial_ldp.frontend.match_options import MatchOptions
from aerial_ldp.io.jsonfile import json_type, read_json

__all__ = ["read_match_config", "match_options_dict"]

_FIELDS = {f.name: f for f in dataclasses.fields(MatchOptions)}
_HINTS = typing.get_type_hints(MatchOptions)
# a field whose values are fewer than its type's: they, and how a JSON file says them
_VALUES = {"match_resolution": ((True, False, "auto"), 'true, false or "auto"')}


def _accepts(hint, value) -> bool:
    """Whether a parsed JSON value has the type a ``MatchOptions`` field is annotated with."""
    args = typing.get_args(hint)
    if args:  # ``X | None``, ``bool | str``
        return any(value is None if a is type(None) else _accepts(a, value) for a in args)
    if hint is bool:
        return isinstance(value, bool)
    if isinstance(value, bool):  # JSON true/false is no number
        return False
    if hint is int:
        return isinstance(value, int)
    if hint is float:
        return isinstance(value, (int, float)) and math.isfinite(value)
    if hint is str:
        return isinstance(value, str)
    return isinstance(value, hint)


def _type_name(hint) -> str:
    names = {bool: "true or false", int: "an integer", float: "a number", str: "a string",
             type(None): "null"}
    args = typing.get_args(hint) or (hint,)
    return " or ".join(names.get(a, getattr(a, "__name__", str(a))) for a in args)


def match_options_dict(settings: dict, what: str) -> dict:
    """``settings`` checked as ``MatchOptions`` keyword arguments, defaults left out.

    Parameters
    ----------
    settings : dict
        Field name -> value (JSON types: ``float`` fields take integers too).
    what : str
        Where the settings come from (a file name), the start of every message.

    Returns
    -------
    dict
        The settings whose value differs from the field's default, so that a
        file restating a default fingerprints as no file (a resumed batch
        does not redo its frames for it).

    Raises
    ------
    InputError
        One line naming ``what`` and the key: a key that is no ``MatchOptions``
        field, a value of the wrong type, or one ``MatchOptions`` refuses.
    """
    for key, value in settings.items():
        if key not in _FIELDS:
            raise InputError(f"{what}: unknown matcher setting `{key}` (the settings are "
                             f"MatchOptions' fields: {', '.join(_FIELDS)})")
        hint = _HINTS[key]
        values, words = _VALUES.get(key, (None, None))
        if not _accepts(hint, value) or (values is not None and not any(
                value is v or (isinstance(v, str) and value == v) for v in values)):
            raise InputError(f"{what}: `{key}` must be {words or _type_name(hint)}, got "
                             f"{json_type(value)} {json.dumps(value)}")
    try:
        MatchOptions(**settings)
    except InputError as error:
        raise InputError(f"{what}: {error}") from None
    return {k: v for k, v in settings.items() if v != _FIELDS[k].default}


def read_match_config(path) -> dict:
    """The matcher settings of a config file, checked (:func:`match_options_dict`).

    Parameters
    ----------
    path : path-like
        A JSON object whose keys are :class:`MatchOptions` fields, e.g.
        ``{"similarity": "cfog", "match_resolution": true, "max_peaks": 3}``.

    Returns
    -------
    dict
        For ``GeorefOptions(match_options=...)``.

    Raises
    ------
    DataFileError
        The file is missing, not JSON, or not a JSON object.
    InputError
        A key or value as in :func:`match_options_dict`, naming the file.
    """
    path = Path(path)
    doc = read_json(path, missing="matcher config {path}: no such file",
                    invalid="matcher config {path}: unreadable JSON ({error})")
    if not isinstance(doc, dict):
        raise DataFileError(f"matcher config {path}: must be a JSON object of MatchOptions "
                            f"fields, got a {json_type(doc)}")
    return match_options_dict(doc, f"matcher config {path}")
