"""Match, locate, match again from the pose (aerial_ldp.georef.passes)."""

from __future__ import annotations

import numpy as np
import pytest
from pyproj import CRS

from aerial_ldp.camera import Camera, Pose, heading_pitch_roll, rotation_from_heading_pitch_roll
from aerial_ldp.errors import InputError
from aerial_ldp.frontend import LandmarkOptions, NavPrior, select_landmarks
from aerial_ldp.frontend.match import Matches
from aerial_ldp.georef.passes import PassOptions, match_and_locate
from aerial_ldp.io.raster import Raster, read_raster, to_gray
from tests.frontend._scene import make_scene, render, true_pose


@pytest.fixture(scope="module")
def planar(tmp_path_factory):
    sc = make_scene(tmp_path_factory.mktemp("passes"), seed=3)
    db = select_landmarks(read_raster(sc.ortho_path), read_raster(sc.dem_path),
                          options=LandmarkOptions(count=80))
    pose = true_pose()
    return sc, db, pose, render(sc, pose)


def _wide_prior(pose, dh_deg):
    # the wide prior (20 m, 6 deg), drawn about 2 sigma off in heading
    return NavPrior(pose.center + [15.0, -12.0, 6.0],
                    heading_pitch_roll(pose) + np.radians([dh_deg, 4.0, -3.0]), 20.0,
                    np.radians(6.0))


@pytest.fixture(scope="module")
def two_dates():
    from data_synth.another_date import make_two_dates
    from data_synth.render import render_frame

    two = make_two_dates(size_m=(300.0, 300.0), seed=0)
    ref = two.reference
    crs = CRS.from_user_input(ref.crs)
    db = select_landmarks(Raster(to_gray(ref.ortho), ref.ortho_transform, crs),
                          Raster(ref.dem, ref.dem_transform, crs),
                          options=LandmarkOptions(count=200))
    camera = Camera(640, 480, 320.0)
    ground = float(np.nanmedian(ref.dem))
    pose = Pose.from_center(rotation_from_heading_pitch_roll(np.radians([40.0, 5.0, -4.0])),
                            np.r_[5.0, -5.0, ground - ref.frame.origin[2] + 160.0])
    return ref.frame, db, camera, pose, to_gray(render_frame(two.other, camera, pose))


def test_a_wide_prior_on_another_date_is_found_by_the_first_pass(two_dates):
    # a frame of another date, heading 11 deg off under a 6 deg prior: one pass
    # (the matcher with the prior's windows, then RANSAC/LD) finds nothing; the
    # heading cells and several peaks per landmark give a pose the narrow passes confirm
    local, db, camera, pose, image = two_dates
    prior = NavPrior(pose.center + [14.0, -10.0, 8.0],
                     heading_pitch_roll(pose) + np.radians([11.0, 4.0, -4.0]), 20.0,
                     np.radians(6.0))
    one = match_and_locate(image, camera, prior, db, local, rng=0, options=PassOptions.single())
    assert one.ld is None or not one.ld.ok
    got = match_and_locate(image, camera, prior, db, local, rng=0)
    assert got.ld is not None and got.ld.ok, got.passes
    assert [p["kind"] for p in got.passes][:2] == ["first", "pose"]
    err = np.linalg.norm(got.ld.pose.center - pose.center)
    std = np.linalg.norm([got.ld.std[k] for k in "XYZ"])
    assert err < 3.0 and err < 3 * std, (err, std)
    # the consensus: correct matches (2 px) but for a near miss on a changed place, no
    # gross error (a wrong place would be tens of pixels off)
    X = got.matches.points_world[got.ld.consensus]
    err_px = np.linalg.norm(got.matches.pixels[got.ld.consensus] - camera.project(X, pose), axis=1)
    assert np.sum(err_px < 2.0) >= 5 and np.max(err_px) < 5.0, err_px


def test_narrow_passes_make_the_pose_several_times_more_accurate(planar):
    # templates warped by a pose within a pixel: the subpixel fits' bias towards whole
    # pixels no longer adds up over neighbouring landmarks
    sc, db, pose, image = planar
    prior = _wide_prior(pose, 14.0)
    one = match_and_locate(image, sc.camera, prior, db, sc.frame, rng=0,
                           options=PassOptions.single())
    got = match_and_locate(image, sc.camera, prior, db, sc.frame, rng=0)
    assert one.ld.ok and got.ld.ok
    e1 = np.linalg.norm(one.ld.pose.center - pose.center)
    e2 = np.linalg.norm(got.ld.pose.center - pose.center)
    assert e2 < 0.3 * e1 and e2 < 0.2, (e1, e2)
    assert got.passes[-1]["kind"] == "pose" and got.timings["correlation"] > 0


def test_the_paper_preset_runs_one_pass(planar):
    sc, db, pose, image = planar
    prior = NavPrior(pose.center + [3.0, -2.0, 1.0], heading_pitch_roll(pose), 5.0,
                     np.radians(1.0))
    got = match_and_locate(image, sc.camera, prior, db, sc.frame, rng=0,
                           locate_options={"options": "paper"})
    assert [p["kind"] for p in got.passes] == ["prior"]
    assert got.ld.ok and got.ld.options.stopping == "paper"


def _nothing(frame_image, camera, prior, database, frame, *, options=None) -> Matches:
    z = np.zeros(0)
    return Matches(database.ids[:0], np.zeros((0, 3)), np.zeros((0, 2)), z, z, z,
                   np.zeros((0, 2)))


def test_a_first_pass_pose_no_narrow_pass_confirms_is_not_returned(planar):
    sc, db, pose, image = planar
    got = match_and_locate(image, sc.camera, _wide_prior(pose, 14.0), db, sc.frame, rng=0,
                           matcher=_nothing)
    assert got.passes[0]["kind"] == "first" and got.passes[0]["ok"]
    assert got.passes[1]["not_taken"] == "no pose"
    assert not got.ld.ok and "not confirmed" in got.ld.reason


def test_a_prior_that_puts_the_landmarks_off_the_frame_is_retried_with_them(planar):
    # the reference covers only the frame's left edge, and the prior's roll (8 deg off,
    # under a 3 deg sigma) puts those landmarks just off it: the prior's pass matches
    # none; the retry searches them in the part of their windows inside the frame
    sc, _, pose, image = planar
    db = select_landmarks(read_raster(sc.ortho_path), read_raster(sc.dem_path),
                          options=LandmarkOptions(count=200))
    uv = sc.camera.project(db.points_enu(sc.frame), pose)
    edge = db.subset(np.flatnonzero((uv[:, 0] > 20) & (uv[:, 0] < 90)
                                    & (uv[:, 1] > 20) & (uv[:, 1] < 380)))
    prior = NavPrior(pose.center, heading_pitch_roll(pose) + np.radians([0.0, 0.0, -8.0]), 5.0,
                     np.radians(3.0))
    once = match_and_locate(image, sc.camera, prior, edge, sc.frame, rng=0,
                            options=PassOptions(retry_off_frame_sigma=0.0))
    assert once.ld is None or not once.ld.ok
    assert once.passes[0]["matches"] == 0
    got = match_and_locate(image, sc.camera, prior, edge, sc.frame, rng=0)
    assert [p["kind"] for p in got.passes][:3] == ["prior", "prior", "pose"], got.passes
    assert got.passes[1]["off_frame_sigma"] == 3.0 and got.passes[1]["matches"] >= 6
    assert got.ld.ok and np.linalg.norm(got.ld.pose.center - pose.center) < 0.5
    X = got.matches.points_world[got.ld.consensus]
    err = np.linalg.norm(got.matches.pixels[got.ld.consensus] - sc.camera.project(X, pose), axis=1)
    assert len(X) >= 10 and err.max() < 1.0


def test_a_wide_priors_first_pass_is_retried_over_twice_its_landmarks(planar, monkeypatch):
    # both fail here (nothing matches): the retry is listed, not taken, and the result
    # keeps the first pass's matches
    import aerial_ldp.georef.passes as passes

    sc, db, pose, image = planar
    asked = []

    def recording(frame_image, camera, prior, database, frame, *, options=None, count=36,
                  **kw):
        asked.append((count, options.off_frame_sigma if options else 0.0))
        return _nothing(frame_image, camera, prior, database, frame, options=options)

    monkeypatch.setattr(passes, "match_candidates", recording)
    got = match_and_locate(image, sc.camera, _wide_prior(pose, 14.0), db, sc.frame, rng=0)
    assert asked == [(36, 0.0), (72, 3.0)]
    assert [p["kind"] for p in got.passes] == ["first", "first"]
    assert got.passes[1]["not_taken"] == "no pose" and got.ld is None


def test_a_camera_of_unknown_lens_is_retried_with_its_k1_moved(planar):
    # a camera known only by its focal length (k1 sigma 0.1): the given lens and the
    # off-frame retry find nothing, nor k1 -0.1 or +0.1; k1 -0.2 does. Its matches are
    # solved with the lens held at -0.2 and half a sigma either side, the narrow passes
    # predict with the lens of that pose, and the result says which lens found it
    from aerial_ldp.camera import IntrinsicsPrior
    from aerial_ldp.camera.lens import full_coefficients
    from aerial_ldp.frontend.match import match_frame

    sc, db, pose, image = planar
    asked = []

    def recording(frame_image, camera, prior, database, frame, *, options=None):
        k1 = float(full_coefficients(camera.model, camera.distortion)[0])
        asked.append(round(k1, 6))
        # nothing until the k1 -0.2 hypothesis "finds" the landmarks; the narrow passes
        # after it (with the camera adjusted from the given one) find them too
        if len(asked) <= 4 and not k1 < -0.15:
            return _nothing(frame_image, camera, prior, database, frame, options=options)
        return match_frame(frame_image, sc.camera, prior, database, frame, options=options)

    sigma = IntrinsicsPrior(focal_rel=0.03, principal_point_px=8.0, k1=0.1, k2=0.1)
    prior = NavPrior(pose.center + [3.0, -2.0, 1.0], heading_pitch_roll(pose), 5.0,
                     np.radians(1.0))
    got = match_and_locate(image, sc.camera, prior, db, sc.frame, rng=0, matcher=recording,
                           camera_sigma=sigma)
    assert asked[:5] == [0.0, 0.0, -0.1, 0.1, -0.2], asked
    lens = [p for p in got.passes if "lens_k1" in p]
    assert [p["lens_k1"] for p in lens] == [-0.1, 0.1, -0.2]
    assert [p.get("not_taken") for p in lens] == ["no pose", "no pose", None]
    assert lens[-1]["ok"] and lens[-1]["solved_k1"] in (-0.25, -0.2, -0.15)
    narrow = got.passes[len(lens) + 2:]
    assert narrow and all(p["kind"] == "pose" for p in narrow), got.passes
    assert "not_taken" not in narrow[0] and got.ld.ok
    # the frame is a pinhole's: the adjustment, from the given camera, finds no k1
    assert len(asked) == 5 + len(narrow) and abs(asked[5]) < 0.05, asked
    assert abs(got.camera_fit["correction"]["k1"]) < 0.05
    assert np.linalg.norm(got.ld.pose.center - pose.center) < 1.0
    # none of it without an uncertain k1, or with the retry off
    for kw in ({"camera_sigma": IntrinsicsPrior(focal_rel=0.03)},
               {"camera_sigma": sigma, "options": PassOptions(retry_lens_k1=())}):
        asked.clear()
        none = match_and_locate(image, sc.camera, prior, db, sc.frame, rng=0, matcher=recording,
                                **kw)
        assert asked == [0.0, 0.0] and not any("lens_k1" in p for p in none.passes)


def test_pass_options_are_checked():
    with pytest.raises(InputError, match="repredict"):
        PassOptions(repredict=-1)
    with pytest.raises(InputError, match="window_scale"):
        PassOptions(window_scale=0)
    with pytest.raises(InputError, match="retry_off_frame_sigma"):
        PassOptions(retry_off_frame_sigma=-1.0)
    with pytest.raises(InputError, match="retry_lens_k1"):
        PassOptions(retry_lens_k1=(0.0,))
    assert PassOptions.single().repredict == 0
    assert PassOptions.single().retry_lens_k1 == ()
    assert PassOptions.single().retry_off_frame_sigma == 0


def _similarity_recorder(asked: list, *, auto_reports: str | None = None):
    """A matcher that records the similarity each pass asks for in ``asked`` and matches
    with NCC; a pass asking "auto" is reported as ``auto_reports`` chose (if given)."""
    from dataclasses import replace

    from aerial_ldp.frontend.match import match_frame
    from aerial_ldp.frontend.match_options import MatchOptions

    def recording(frame_image, camera, prior, database, frame, *, options=None):
        opt = options or MatchOptions()
        asked.append(opt.similarity)
        got = match_frame(frame_image, camera, prior, database, frame,
                          options=replace(opt, similarity="ncc"))
        if auto_reports and opt.similarity == "auto":
            return replace(got, stats=dict(got.stats, similarity=auto_reports))
        return got

    return recording


def test_every_narrow_pass_keeps_the_similarity_auto_chose(planar):
    # "auto" decides once: on the prior pass here (its result says which it chose); the
    # narrow passes are then matched with that one, each of them, not "auto" again
    sc, db, pose, image = planar
    asked = []
    # as "auto" reports a frame it matched again with CFOG
    recording = _similarity_recorder(asked, auto_reports="cfog")
    prior = NavPrior(pose.center + [3.0, -2.0, 1.0], heading_pitch_roll(pose), 5.0,
                     np.radians(1.0))
    got = match_and_locate(image, sc.camera, prior, db, sc.frame, rng=0, matcher=recording,
                           options=PassOptions(repredict=3, settle_px=1e-9))
    assert [p["kind"] for p in got.passes] == ["prior", "pose", "pose", "pose"], got.passes
    assert asked == ["auto", "cfog", "cfog", "cfog"]


def test_after_a_wide_priors_candidates_pass_the_narrow_passes_use_cfog(planar):
    # the candidates pass decides no similarity; in the narrow windows that follow it
    # NCC "recognises" most landmarks of a frame of another date, with peaks less
    # accurate than CFOG's: they use CFOG (wide_narrow_similarity), or "auto" with None
    sc, db, pose, image = planar
    asked = []
    recording = _similarity_recorder(asked)
    for passes, first_narrow in ((PassOptions(), "cfog"),
                                 (PassOptions(wide_narrow_similarity=None), "auto")):
        asked.clear()
        got = match_and_locate(image, sc.camera, _wide_prior(pose, 14.0), db, sc.frame, rng=0,
                               matcher=recording, options=passes)
        assert got.passes[0]["kind"] == "first" and got.ld.ok, got.passes
        assert asked and asked[0] == first_narrow, asked
    with pytest.raises(InputError, match="wide_narrow_similarity"):
        PassOptions(wide_narrow_similarity="mi")


def test_a_pose_agrees_with_its_prior_under_both_covariances():
    """The narrow passes' gate: a weak pose metres from a 1 m prior agrees when its own
    standard deviation covers the gap; the same pose with decimetres of it does not."""
    from aerial_ldp.georef.passes import _agrees
    from aerial_ldp.ld import LDResult

    pose = true_pose()
    prior = NavPrior(pose.center, heading_pitch_roll(pose), 1.0, np.radians(2.0))
    off = Pose.from_center(pose.R, pose.center + [5.0, 0.0, 0.0])

    def result(std_m):
        cov = np.diag([std_m ** 2] * 3 + [np.radians(0.5) ** 2] * 3)
        return LDResult(ok=True, pose=off, center=off.center, covariance=cov,
                        consensus=np.ones(10, bool))

    assert _agrees(result(4.0), prior)
    assert not _agrees(result(0.1), prior)
    assert _agrees(LDResult(ok=True, pose=pose, center=pose.center,
                            covariance=np.diag([0.01] * 3 + [1e-6] * 3),
                            consensus=np.ones(10, bool)), prior)
