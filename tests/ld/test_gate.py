"""The navigation prior's gate on a second search (aerial_ldp.ld.gate, LDOptions.prior_gate)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from aerial_ldp.camera import heading_pitch_roll
from aerial_ldp.errors import InputError
from aerial_ldp.ld import PRESETS, LDOptions, PosePrior, locate
from aerial_ldp.ld.consensus import candidate_factor_analytic
from aerial_ldp.ld.final import PRIOR_GATE_CHI2
from aerial_ldp.ld.gate import prior_gate
from aerial_ldp.ld.inputs import p3p_function
from data_synth.ldp import make_ldp

VIEWS = ("nadir", "oblique")


def _edge(trial: int, view: str = "nadir"):
    """5 good among 25 with a 5 m / 2 deg prior: the problems of the benchmarks' edge case."""
    p = make_ldp(25, view=view, n_inliers=5,
                 rng=np.random.default_rng([0, 99, VIEWS.index(view), trial]))
    rng = np.random.default_rng([0, 98, trial])
    s_a = np.radians(2.0)
    q = PosePrior(center=p.pose_true.center + rng.normal(0, 5.0, 3), center_sigma=5.0,
                  hpr=heading_pitch_roll(p.pose_true) + rng.normal(0, s_a, 3), hpr_sigma=s_a)
    return p, q


def _locate(p, q, trial, **kw):
    return locate(p.points_world, p.pixels, p.camera, rng=trial, prior=q, max_trials=10000, **kw)


def _inside_its_ellipsoid(r, truth) -> bool:
    e = r.center - truth.center
    return float(e @ np.linalg.solve(r.covariance[:3, :3], e)) <= PRIOR_GATE_CHI2


def test_a_weak_frame_refused_by_the_prior_is_found_within_it():
    # the ungated search ends on a consensus of wrong matches, 240 m from the prior
    p, q = _edge(60)
    alone = _locate(p, q, 60, prior_gate=None)
    assert not alone.ok and "disagrees with the navigation prior" in alone.reason
    assert not alone.prior_gated
    r = _locate(p, q, 60)
    assert r.ok and r.prior_gated and r.weak and r.prior_used
    assert np.array_equal(r.consensus, p.is_inlier)
    assert np.linalg.norm(r.center - p.pose_true.center) < 10
    assert _inside_its_ellipsoid(r, p.pose_true)
    # the gated-out candidates were considered, not tested; the counts add both searches
    assert r.stats.preempted > 0
    assert r.triples_considered == alone.triples_considered + r.stats.trials
    assert r.summary()["prior_gated"] is True


def test_no_consensus_large_enough_searches_again_within_the_prior():
    p, q = _edge(45)
    alone = _locate(p, q, 45, prior_gate=None)
    assert not alone.ok and "the largest consensus has 3 members" in alone.reason
    r = _locate(p, q, 45)
    assert r.ok and r.prior_gated and np.array_equal(r.consensus, p.is_inlier)
    assert np.linalg.norm(r.center - p.pose_true.center) < 10
    assert _inside_its_ellipsoid(r, p.pose_true)


def test_good_points_crowded_into_two_image_cells_are_drawn_by_the_second_search():
    # all five good points in two cells of the 3 x 3 grid: no triple of three cells holds them
    p, q = _edge(169)
    cells = {(int(u // (p.camera.width / 3)), int(v // (p.camera.height / 3)))
             for u, v in p.pixels[p.is_inlier]}
    assert len(cells) == 2
    assert not _locate(p, q, 169, prior_gate=None).ok
    r = _locate(p, q, 169)
    assert r.ok and r.prior_gated and np.linalg.norm(r.center - p.pose_true.center) < 10
    assert _inside_its_ellipsoid(r, p.pose_true)


def test_a_frame_the_first_search_solves_is_the_same_with_and_without_the_gate():
    for p, q, seed in ((*_edge(107), 107), (make_ldp(100, 0.5, rng=31), None, 0)):
        if q is None:
            # well determined, its prior 300 m off: the image-only pose, gate or not
            q = PosePrior(center=p.pose_true.center + [300.0, -200.0, 0.0], center_sigma=5.0)
        a = _locate(p, q, seed)
        b = _locate(p, q, seed, prior_gate=None)
        assert a.ok and b.ok and not a.prior_gated
        assert np.array_equal(a.center, b.center) and np.array_equal(a.covariance, b.covariance)
        assert np.array_equal(a.consensus, b.consensus)
        assert a.triples_considered == b.triples_considered


def test_the_gate_keeps_good_candidates_and_drops_wrong_ones():
    p, q = _edge(3)
    triples = np.array(list(itertools.combinations(range(25), 3)))
    xy = (p.pixels[triples] - p.camera.principal_point) / p.camera.focal_px
    rays = np.concatenate([xy, np.ones(xy.shape[:-1] + (1,))], axis=-1)
    rays /= np.linalg.norm(rays, axis=-1, keepdims=True)
    R, t, ic = map(np.asarray, p3p_function("closed")(rays, p.points_world[triples]))
    X3, s3 = p.points_world[triples][ic], np.ones((len(ic), 3))
    good = p.is_inlier[triples[ic]].all(axis=1)
    for prior in (q, PosePrior(center=q.center, center_sigma=5.0),
                  PosePrior(hpr=q.hpr, hpr_sigma=q.hpr_sigma)):
        keep = prior_gate(prior, 0.9999, p.camera)(R, t, X3, s3)
        assert keep.shape == (len(R),) and keep.dtype == bool
        kept_triples = np.unique(ic[keep & good])
        assert len(kept_triples) >= 8                       # of the 10 all-good triples
        assert np.count_nonzero(keep & ~good) <= 0.002 * np.count_nonzero(~good)
    # the candidate's own covariance is what lets a good one through: without it
    # (its factor zeroed) the good candidates far from the 5 m prior would go
    L = candidate_factor_analytic(R[good], t[good], X3[good], s3[good], p.camera.focal_px,
                                  p.camera.principal_point)
    assert np.median(np.sqrt(np.einsum("mij,mij->mi", L[:, :3], L[:, :3]))) > 5.0
    # a degenerate candidate (no finite step (3) covariance) is never kept
    bad = R[:1].copy()
    bad_X3 = np.repeat(p.points_world[:1][None], 3, axis=1)
    assert not prior_gate(q, 0.9999, p.camera)(bad, t[:1], bad_X3, s3[:1]).any()
    assert prior_gate(q, 0.9999, p.camera)(R[:0], t[:0], X3[:0], s3[:0]).shape == (0,)


@pytest.mark.parametrize("value", [0.0, 1.0, 1.5, -0.1, float("nan"), "high", True])
def test_prior_gate_is_validated(value):
    with pytest.raises(InputError, match="prior_gate"):
        LDOptions(prior_gate=value)


def test_prior_gate_defaults_and_the_paper_preset():
    assert LDOptions().prior_gate == 0.9999
    assert LDOptions(prior_gate=None).prior_gate is None
    assert PRESETS["paper"].prior_gate is None and not PRESETS["paper"].use_prior
