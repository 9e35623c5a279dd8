"""The matcher config file: MatchOptions fields as JSON, every key and type checked."""

from __future__ import annotations

import json

import pytest

from aerial_ldp.errors import DataFileError, InputError
from aerial_ldp.frontend import MatchOptions
from aerial_ldp.frontend.match_config import match_options_dict, read_match_config


def test_read_match_config_gives_the_fields_that_differ_from_the_defaults(tmp_path):
    path = tmp_path / "m.json"
    path.write_text(json.dumps({"similarity": "cfog", "n_sigma": 4, "max_peaks": 3,
                                "guide_anchors": 12, "min_score": None}))
    settings = read_match_config(path)
    # restated defaults (guide_anchors 12, min_score null) are left out; an integer is a number
    assert settings == {"similarity": "cfog", "n_sigma": 4, "max_peaks": 3}
    assert MatchOptions(**settings) == MatchOptions(similarity="cfog", n_sigma=4.0, max_peaks=3)


def test_match_resolution_takes_auto_true_or_false():
    # "auto" is the default (left out); true and false are settings
    assert match_options_dict({"match_resolution": "auto"}, "x.json") == {}
    for value in (True, False):
        assert match_options_dict({"match_resolution": value}, "x.json") == {
            "match_resolution": value}
    for bad in ("Auto", 1, None):
        with pytest.raises(InputError, match='`match_resolution` must be true, false or "auto"'):
            match_options_dict({"match_resolution": bad}, "x.json")


@pytest.mark.parametrize("settings, words", [
    ({"n_sigma": float("nan")}, "`n_sigma` must be a number"),
    ({"template_px": 33.5}, "`template_px` must be an integer"),
    ({"reference_blur_px": "soft"}, "`reference_blur_px` must be a number or null"),
    ({"max_ambiguity": 0}, "`max_ambiguity` must be in (0, 1]"),
])
def test_match_options_dict_names_where_and_the_key(settings, words):
    with pytest.raises(InputError) as error:
        match_options_dict(settings, "matcher config x.json")
    assert str(error.value).startswith("matcher config x.json: ") and words in str(error.value)


def test_missing_matcher_config_is_a_data_file_error_naming_it(tmp_path):
    with pytest.raises(DataFileError, match="matcher config .*nope.json: no such file"):
        read_match_config(tmp_path / "nope.json")
