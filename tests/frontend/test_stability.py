"""Landmarks that last: the permanence tests and stable_against."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from aerial_ldp.errors import InputError
from aerial_ldp.frontend.stability import PermanenceOptions, permanence


def _scene():
    """Grey ground with a building (60 px), a car-sized blob (9 x 4 px), a cast
    shadow and a green crown, each with a candidate at its corner."""
    rgb = np.full((200, 200, 3), (150, 140, 125), np.float32)
    rng = np.random.default_rng(0)
    rgb += rng.normal(0, 2, rgb.shape).astype(np.float32)
    cv2.rectangle(rgb, (20, 20), (80, 80), (200, 190, 180), -1)      # building
    cv2.rectangle(rgb, (140, 30), (148, 33), (30, 30, 200), -1)      # car
    cv2.rectangle(rgb, (100, 120), (190, 190), (40, 40, 42), -1)     # shadow (dark, grey)
    cv2.circle(rgb, (50, 150), 22, (40, 110, 35), -1)                # tree crown
    gray = cv2.cvtColor(np.clip(rgb, 0, 255).astype(np.uint8), cv2.COLOR_RGB2GRAY)
    ij = np.array([[20, 20], [140, 30], [100, 120], [50, 150]])
    return gray, rgb, ij


def test_permanence_keeps_the_building_and_drops_car_shadow_and_crown():
    gray, rgb, ij = _scene()
    # a corner of a cast shadow: a quarter of its patch is shadow
    opt = PermanenceOptions(min_persistence=0.2, shadow_max_fraction=0.2)
    keep, why = permanence(gray, ij, 21, colour=rgb, options=opt)
    assert keep.tolist() == [True, False, False, False]
    assert why == {"small blob": 1, "shadow": 1, "vegetation": 1}


def test_permanence_without_colour_cannot_see_vegetation():
    gray, _, ij = _scene()
    opt = PermanenceOptions(min_persistence=0.2, shadow_max_fraction=0.2)
    keep, why = permanence(gray, ij, 21, options=opt)
    assert keep[0] and not keep[1] and not keep[2]
    assert why["vegetation"] == 0


def test_permanence_refuses_a_colour_image_of_another_size():
    gray, rgb, ij = _scene()
    with pytest.raises(InputError, match="colour"):
        permanence(gray, ij, 21, colour=rgb[:100])
