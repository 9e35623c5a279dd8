"""Decoys are look-alikes: the paper's correlator is fooled, the default matcher says so."""

import numpy as np
import pytest

from aerial_ldp.camera import (
    FEET,
    Camera,
    Pose,
    heading_pitch_roll,
    rotation_from_heading_pitch_roll,
)
from aerial_ldp.errors import InputError
from aerial_ldp.frontend import (LandmarkOptions, MatchOptions, NavPrior, match_frame,
                                 select_landmarks)
from aerial_ldp.io.raster import read_raster
from aerial_ldp.io.raster import to_gray
from data_synth.gross import GrossOptions, decoy_cover_m, plant_at_sites, plant_decoys
from data_synth.render import render_frame
from data_synth.world import make_world

# the Sec. IV.E correlator: every landmark over its whole window, best peak reported
PAPER = MatchOptions(similarity="ncc", max_ambiguity=1.0, guide_anchors=0)


@pytest.fixture(scope="module")
def decoy_scene(tmp_path_factory):
    """700 m world, 80 landmarks, a 640 px frame at the Sec. IV.E scale (0.61 m/px).

    80: the selection spreads landmarks evenly over the world (one per spread cell
    first), so the frame's inner 440 px need that many for the sites tested here.
    """
    w = make_world(tmp_path_factory.mktemp("decoys") / "w", size_m=(700.0, 700.0), seed=4)
    db = select_landmarks(read_raster(w.ortho_path, what="ortho"),
                          read_raster(w.dem_path, what="DEM"), options=LandmarkOptions(count=80))
    cam = Camera(640, 640, 2000.0)
    ground = float(np.nanmean(w.dem))
    pose = Pose.from_center(rotation_from_heading_pitch_roll(np.radians([30, 1, -1])),
                            np.r_[0, 0, ground - w.frame.origin[2] + 4000 * FEET])
    uv = cam.project(db.points_enu(w.frame), pose)
    inside = np.flatnonzero(cam.contains(uv, margin=100))
    return w, db.subset(inside), cam, pose


def _prior(pose, seed):
    rng = np.random.default_rng(seed)
    return NavPrior(pose.center + rng.normal(0, 20, 3),
                    heading_pitch_roll(pose) + np.radians(rng.normal(0, 2, 3)), 20.0, np.radians(2.0))


def _look(scene, k, seed, **decoy):
    """(paper matches, default matches, landmark id, true pixel, copy pixel)."""
    w, db, cam, pose = scene
    changed, (e,) = plant_decoys(w, [db.xyz[k, :2]], seed, **decoy)
    img = to_gray(render_frame(changed, cam, pose))
    copy = np.r_[e.details["copy_crs"], db.xyz[k, 2]]
    copy_uv = cam.project(w.frame.enu_from_crs(copy[None]), pose)[0]
    true_uv = cam.project(db.points_enu(w.frame)[k:k + 1], pose)[0]
    prior = _prior(pose, seed)
    return (match_frame(img, cam, prior, db, w.frame, options=PAPER),
            match_frame(img, cam, prior, db, w.frame), db.ids[k], true_uv, copy_uv)


def test_decoy_cover_m_spans_the_coarse_template_at_any_heading():
    cover = decoy_cover_m()
    gsd = 4000 * FEET / Camera.aerial_default().focal_px
    assert cover >= MatchOptions().coarse_template_px * gsd / np.sqrt(2)
    assert decoy_cover_m(altitude_m=2 * 4000 * FEET) == pytest.approx(2 * cover)


@pytest.mark.parametrize("k, seed", [(0, 0), (2, 2), (4, 4)])
def test_decoy_fools_the_paper_correlator_and_the_default_matcher_rejects(decoy_scene, k, seed):
    paper, default, lid, true_uv, copy_uv = _look(decoy_scene, k, seed)
    i = list(paper.ids).index(lid)
    at_copy = np.linalg.norm(paper.pixels[i] - copy_uv) < 3
    assert at_copy or paper.ambiguity[i] > 0.9  # the copy is a rival as good as the site
    assert 100 < np.linalg.norm(copy_uv - true_uv) < 200  # inside the ~200 px search window
    reasons = dict(zip(default.rejected_ids, default.rejected_reasons, strict=True))
    assert reasons.get(lid) == "ambiguous"


def test_decoy_without_a_copy_is_unambiguous(decoy_scene):
    w, db, cam, pose = decoy_scene
    img = to_gray(render_frame(w, cam, pose))
    m = match_frame(img, cam, _prior(pose, 0), db, w.frame)
    i = list(m.ids).index(db.ids[0])
    assert m.ambiguity[i] < 0.8
    assert np.linalg.norm(m.pixels[i] - cam.project(db.points_enu(w.frame)[:1], pose)[0]) < 1


def test_decoy_shade_makes_the_copy_win(decoy_scene):
    paper, _, lid, true_uv, copy_uv = _look(decoy_scene, 0, 0, shade=0.5)
    i = list(paper.ids).index(lid)
    assert np.linalg.norm(paper.pixels[i] - copy_uv) < 3  # a gross error ~130 px off
    assert np.linalg.norm(paper.pixels[i] - true_uv) > 100


def test_decoy_events_record_the_copy_and_options_switch(decoy_scene):
    w, db, _, _ = decoy_scene
    opts = GrossOptions(decoys=1, decoy_shade=0.3)
    changed, (e,) = plant_at_sites(w, db.xyz[:1, :2], opts, 0)
    assert e.kind == "decoy" and e.site_crs == pytest.approx(list(db.xyz[0, :2]))
    lo = 2 * e.details["cover_m"] + e.details["feather_m"]
    assert lo <= e.details["offset_m"] <= lo + 22
    assert np.hypot(*(np.array(e.details["copy_crs"]) - db.xyz[0, :2])) == pytest.approx(
        e.details["offset_m"], abs=1.0)
    assert e.details["shade"] == 0.3 and len(e.details["shade_crs"]) == 2
    assert e.radius_m == pytest.approx(decoy_cover_m())
    assert changed.ortho is not w.ortho


def test_plant_decoys_bad_arguments(decoy_scene):
    w, db, _, _ = decoy_scene
    with pytest.raises(InputError, match="`offset_m`"):
        plant_decoys(w, db.xyz[:1, :2], 0, offset_m=(20.0, 45.0))
    with pytest.raises(InputError, match="`shade`"):
        plant_decoys(w, db.xyz[:1, :2], 0, shade=1.5)
