"""The georef job hands the navigation prior to locate (unless its options do not use one)."""

import numpy as np

from aerial_ldp.frontend.predict import NavPrior
from aerial_ldp.georef.manifest import manifest_entry
from aerial_ldp.georef.job import _pose_prior
from aerial_ldp.io.result_json import FrameRecord
from aerial_ldp.ld import LDOptions, PosePrior


def _nav(sigma_m=5.0):
    return NavPrior([10.0, -4.0, 1200.0], np.radians([30.0, 1.0, -2.0]), sigma_m,
                    np.radians(2.0))


def test_pose_prior_from_the_nav_prior():
    q = _pose_prior(_nav(), {})
    assert isinstance(q, PosePrior)
    assert np.allclose(q.center, [10.0, -4.0, 1200.0]) and np.allclose(q.center_sigma, 5.0)
    assert np.allclose(q.hpr, np.radians([30.0, 1.0, -2.0]))
    assert np.allclose(q.hpr_sigma, np.radians(2.0))


def test_no_pose_prior_for_the_paper_preset_or_a_zero_sigma():
    assert _pose_prior(_nav(), {"options": "paper"}) is None
    assert _pose_prior(_nav(), {"use_prior": False}) is None
    assert _pose_prior(_nav(), {"options": LDOptions.preset("paper"), "use_prior": True}) is not None
    assert _pose_prior(_nav(sigma_m=0.0), {}) is None


def test_manifest_says_weak():
    rec = FrameRecord(frame="f1", image="f1.tif", status="ok", stats={"weak": True})
    assert manifest_entry("f1.tif", rec)["weak"] is True
    rec = FrameRecord(frame="f2", image="f2.tif", status="ok", stats={})
    assert manifest_entry("f2.tif", rec)["weak"] is False
