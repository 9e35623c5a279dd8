"""The check of every table of bad input files: one line naming the file and the key."""

import pytest

from aerial_ldp.errors import DataFileError, InputError


def assert_each_names_file_and_key(cases, read) -> None:
    """``read(path)`` raises for every ``(path, expected text)`` of ``cases``, in one line."""
    for path, expect in cases:
        with pytest.raises((DataFileError, InputError)) as info:
            read(path)
        message = str(info.value)
        assert "\n" not in message, message
        assert str(path) in message, message
        assert expect in message, (path.name, message)
