"""The front end on frames of another date: synthetic two-date worlds and the real pairs.

The real pairs are read in place from ``../shared/real`` (tests/real_data.py);
their licences keep them out of the repository.
"""

from __future__ import annotations

import numpy as np
import pytest

from pipelines import bench_real
from tests.real_data import real_dir


def _rows(out, matcher):
    return [r for p in out["pairs"].values() for r in p["rows"][matcher]]


def test_another_date_frames_match_most_permanent_landmarks_without_a_false_pose():
    # soft reference, moved vehicles, trees, another sun, season and sensor
    out = bench_real.run(priors=1, cases=["synth-date"],
                         matchers=["auto (default)", "ncc one pass"], synth_seeds=(0, 1),
                         wide=False)
    rows = _rows(out, "auto (default)")
    assert len(rows) == 2
    visible = sum(r["permanent_visible"] for r in rows)
    correct = sum(r["permanent_correct"] for r in rows)
    # 34 of 40 with the passes (docs/benchmarks.md); the paper's correlator, NCC in
    # one pass, recognises fewer than half of them
    assert visible >= 10 and correct >= 0.8 * visible
    assert sum(r["permanent_correct"] for r in _rows(out, "ncc one pass")) <= 0.5 * visible
    for r in rows:
        assert r["ok"] and r["centre_err_m"] < 3 * r["std_centre_m"]


def test_sentinel2_two_dates_cross_date_chips_locate_the_frame():
    out = bench_real.run(priors=1, cases=["s2"], matchers=["auto (default)", "ncc"], root=real_dir())
    for r in _rows(out, "auto (default)"):
        assert r["ok"] and r["consensus_gross"] == 0
        assert r["correct"] >= 0.6 * r["visible"]
        # within the accuracy the geometry allows (the pose's own standard deviation)
        assert r["centre_err_m"] < 3 * r["std_centre_m"]
    # NCC alone matches fewer landmarks on the cloudy pair
    cloudy = out["pairs"]["s2 cloudy"]["rows"]
    assert cloudy["auto (default)"][0]["correct"] > cloudy["ncc"][0]["correct"]


def test_ngi_frames_against_quickbird_of_another_decade_and_sensor():
    out = bench_real.run(priors=1, cases=["ngi-qb2"], matchers=["auto (default)"], root=real_dir())
    solved = 0
    for name, pair in out["pairs"].items():
        r = pair["rows"]["auto (default)"][0]
        # RPC bias from the GCPs as SOURCE.md states: about (3, 2) px, 0.1 px after
        assert "'gcp_rms_after_px': 0.09" in pair["note"]
        # 0253: 22 visible, its mountains fail the planarity rule; located from 13
        assert r["ok"] and r["correct"] >= (15 if r["visible"] >= 30 else 10), (name, r)
        assert r["centre_err_m"] < 3 * r["std_centre_m"]
        assert np.isfinite(r["rot_err_deg"]) and r["rot_err_deg"] < 0.5
        solved += 1
    assert solved == 4


@pytest.mark.slow
def test_odm_frames_against_one_other_frame_are_located_or_not_never_falsely():
    # RANSAC/LD as `aerial-ldp georef` runs it (navigation prior: weak poses from 4);
    # correct = within 2 px plus the truth's own 0.16 m (SOURCE.md), 2-4 px on these frames
    out = bench_real.run(priors=2, cases=["odm-pair"], matchers=["auto (default)"],
                         root=real_dir(), ld_prior=True, wide=False)
    rows = _rows(out, "auto (default)")
    located = [r for r in rows if r["ok"]]
    # every one: 0136<-0142 and 0018<-0136, whose reference covers the frame's edge, each
    # failed from one prior (6/8) until the retry with the landmarks predicted off the frame
    assert len(located) == 8, [r["passes"] for r in rows if not r["ok"]]
    for r in located:
        assert r["correct"] >= 4 and r["centre_err_m"] < 3 * r["std_centre_m"], r
    # 4-15 correct matches per frame: gross matches of 2.6 and 4.6 px in the consensus of
    # 0140<-0142 (docs/benchmarks.md), none in the others
    assert sum(r["consensus_gross"] for r in located) <= 4, located


@pytest.mark.slow
def test_odm_frames_against_the_mosaic_of_the_others_are_located_to_decimetres():
    # the frames as stored (distorted), as georef reads them, priors drawn 5 m / 2 deg
    out = bench_real.run(priors=2, cases=["odm"], matchers=["auto (default)"], root=real_dir(),
                         ld_prior=True, wide=False)
    assert sorted(out["pairs"]) == [f"odm {n}<-mosaic" for n in ("0018", "0136", "0140", "0142")]
    for pair, p in out["pairs"].items():
        for r in p["rows"]["auto (default)"]:
            assert r["ok"] and r["correct"] >= 10, (pair, r)
            assert r["centre_err_m"] < min(0.3, 3 * r["std_centre_m"]), (pair, r)
            # near misses at most: every member within 5.5 px of the truth, the part of
            # it along the epipolar line a DSM height error of up to 3 m (measured: up to
            # 2.8 m, 0140's 2.6 px near miss, weighed as its landmark on a rough DSM; 1.9 m
            # before the landmarks' height uncertainty entered the weights)
            assert all(e < 5.5 for e in r["consensus_gross_err_px"]), (pair, r)
            assert all(abs(h) < 3.0 for h in r["consensus_gross_dh_m"]), (pair, r)


@pytest.mark.slow
def test_odm_frames_from_a_wide_prior_are_located_or_not_never_falsely():
    # 20 m in each axis and 6 deg at 100 m above ground: the camera 30-50 m off, the
    # landmarks 200-500 px from their predictions; the first pass searches half the frame
    out = bench_real.run(priors=2, cases=["odm"], matchers=["auto (default)"], root=real_dir(),
                         ld_prior=True)
    wide = [r for pair, p in out["pairs"].items() if "wide" in pair
            for r in p["rows"]["auto (default)"]]
    assert len(wide) == 8
    located = [r for r in wide if r["ok"]]
    # 8 of 8 (docs/benchmarks.md; 6 before the retry with the landmarks predicted off the
    # frame and twice the landmarks, 5 with the frames undistorted to a cropped pinhole,
    # 3 when the windows stopped at 400 px)
    assert len(located) == 8, [r["passes"] for r in wide if not r["ok"]]
    for r in located:
        # never falsely (3 of its stds); 0.05-0.17 m, and 0018 0.46 m against 0.25 m whose
        # last pass lost a landmark to a rival peak in its window (a priori, not shrunk,
        # since its second pass's 10 members lie in few cells: docs/benchmarks.md)
        assert r["centre_err_m"] < min(0.5, 3 * r["std_centre_m"]), r


@pytest.mark.slow
def test_odm_frames_as_stored_with_their_own_exif_are_all_located():
    # as a user runs them: the stored (distorted) frame, the camera of reconstruction.json,
    # the EXIF RTK position (its 1 cm raised to georef's 1 m) and gimbal angles as the prior
    out = bench_real.run(cases=["odm-exif"], matchers=["auto (default)"], root=real_dir(),
                         ld_prior=True)
    assert sorted(out["pairs"]) == [f"odm-exif {n}<-mosaic (EXIF prior)"
                                    for n in ("0018", "0136", "0140", "0142")]
    gross = 0
    for pair, p in out["pairs"].items():
        (r,) = p["rows"]["auto (default)"]
        # the narrow passes ran: the EXIF pose is 2.0-2.5 m from the truth, within 1 m sigmas
        assert [q["kind"] for q in r["passes"]][:2] == ["prior", "pose"], (pair, r["passes"])
        assert r["ok"] and r["correct"] >= 10, (pair, r)
        assert r["centre_err_m"] < min(0.3, 3 * r["std_centre_m"]), (pair, r)
        gross += r["consensus_gross"]
    # near misses of 2.4-3.1 px and one of 5.0 px over the four consensus sets of 13-25
    # (docs/benchmarks.md); 11 when the second narrow pass ran "auto" again
    assert gross <= 4


@pytest.mark.slow
def test_odm_frames_with_only_their_exif_focal_length_are_all_located():
    # the camera of a frame without a calibration: the EXIF focal length, the principal
    # point at the centre, no distortion, where the lens has k1 -0.27. Frame 0018's
    # landmarks lie on its right edge, a fifth of the radius from where that camera puts
    # them: it is found by the first pass with the camera's k1 moved by its sigma
    out = bench_real.run(cases=["odm-approx"], matchers=["auto (default)"], root=real_dir(),
                         ld_prior=True)
    for pair, p in out["pairs"].items():
        (r,) = p["rows"]["auto (default)"]
        assert r["ok"] and r["correct"] >= 7, (pair, r)
        assert r["centre_err_m"] < 3 * r["std_centre_m"], (pair, r)
        # the adjustment found the lens's barrel distortion
        assert -0.3 < r["camera_fit"]["correction"]["k1"] < -0.18, (pair, r["camera_fit"])
        if "0018" in pair:
            assert any(q.get("lens_k1", 0.0) < 0 and "not_taken" not in q for q in r["passes"])


@pytest.mark.slow
def test_odm_frames_against_a_soft_reference_of_another_sensor_are_located():
    # the mosaic as a national ortho of another sensor is against a UAV frame: blurred by
    # 0.5 m (a Gaussian's sigma: 2.5-4 of the frames' 0.12-0.2 m pixels), another
    # response curve and noise. Matched at the resolution both have (match_resolution
    # "auto": the frame blurred to within 1 px of the reference); not so, 1 of 8 located
    out = bench_real.run(priors=1, cases=["odm-soft"], matchers=["auto (default)"],
                         root=real_dir(), ld_prior=True, wide=False)
    assert len(out["pairs"]) == 4
    for pair, p in out["pairs"].items():
        (r,) = p["rows"]["auto (default)"]
        assert r["ok"] and r["correct"] >= 10, (pair, r)
        assert r["centre_err_m"] < min(0.5, 3 * r["std_centre_m"]), (pair, r)
        assert r["stats"]["resolution"]["frame_sigma_px"] > 1.0, r["stats"]


@pytest.mark.slow
def test_odm_frames_with_landmarks_sized_for_their_pixel_are_located_to_decimetres():
    # the landmarks' defaults but one option, as a user gives it: the frames' ground pixel
    # at their centre (0.12 m) over the mosaic's 0.25 m; with the defaults alone 5 of 8
    # runs are located (38-51 landmarks per mosaic, docs/benchmarks.md), 0018 from
    # neither prior, 0142 from one: these two
    out = bench_real.run(priors=2, cases=["odm 0018<-mosaic", "odm 0142<-mosaic"],
                         matchers=["auto (default)"], root=real_dir(), ld_prior=True,
                         wide=False, frame_gsd_m=0.12)
    assert len(out["pairs"]) == 2
    for pair, p in out["pairs"].items():
        for r in p["rows"]["auto (default)"]:
            assert r["ok"] and r["correct"] >= 15, (pair, r)
            assert r["centre_err_m"] < min(0.3, 3 * r["std_centre_m"]), (pair, r)
            assert r["consensus_gross"] <= 1, (pair, r)
