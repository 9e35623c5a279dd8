"""Shared small problems for the adapter tests."""

import pytest

from data_synth.ldp import make_ldp


@pytest.fixture(scope="module")
def clean_problem():
    return make_ldp(60, 0.0, view="oblique", noise_px=0.0, rng=11)


@pytest.fixture(scope="module")
def noisy_problem():
    return make_ldp(100, 0.5, view="oblique", rng=12)
