"""Gross-error sources: each changes the scene where it says, and says so."""

import numpy as np
import pytest

from aerial_ldp.errors import InputError
from data_synth.gross import (GrossOptions, add_clouds, pick_sites, plant_built_over,
                              plant_decoys, plant_removed, plant_world_events)


def _patch(world, xy, r_m, img=None):
    img = world.ortho if img is None else img
    c, r = world.ortho_pixel([xy])[0].astype(int)
    k = int(r_m / world.gsd_m)
    return img[r - k:r + k + 1, c - k:c + k + 1].astype(float)


def _dem_at(world, xy):
    return world.height_at([xy])[0]


def test_pick_sites_are_textured_separated_and_inside(small_world):
    l, b, r, t = small_world.bounds
    sites = pick_sites(small_world, 4, 0, within=(l, b, r, t), min_separation_m=50.0)
    assert sites.shape == (4, 2)
    d = np.hypot(*(sites[:, None] - sites[None]).transpose(2, 0, 1))
    assert d[np.triu_indices(4, 1)].min() >= 50.0
    assert np.all((sites[:, 0] > l) & (sites[:, 0] < r) & (sites[:, 1] > b) & (sites[:, 1] < t))
    cand = small_world.origin[:2] + np.array([[0.0, 0.0], [100.0, 0.0], [0.0, 100.0]])
    assert {tuple(p) for p in pick_sites(small_world, 3, 0, candidates=cand)} == {tuple(p) for p in cand}
    with pytest.raises(InputError):
        pick_sites(small_world, 5, 0, candidates=cand)


def test_plant_built_over_raises_the_surface_and_repaints(small_world):
    site = small_world.origin[:2] + [60.0, -80.0]
    changed, events = plant_built_over(small_world, [site], 0)
    (e,) = events
    assert e.kind == "built_over" and e.site_crs == pytest.approx(list(site))
    rise = _dem_at(changed, site) - _dem_at(small_world, site)
    assert rise == pytest.approx(e.details["height_m"], abs=2.0)
    assert np.abs(_patch(changed, site, 5) - _patch(small_world, site, 5)).mean() > 10
    far = small_world.origin[:2] + [-150.0, 150.0]
    np.testing.assert_array_equal(_patch(changed, far, 10), _patch(small_world, far, 10))
    assert changed.ortho is not small_world.ortho  # the original world is untouched


def test_plant_removed_wipes_texture_and_flattens(small_world):
    site = pick_sites(small_world, 1, 3)[0]
    changed, (e,) = plant_removed(small_world, [site], 0, radius_m=8.0)
    assert e.kind == "removed" and e.radius_m == 8.0
    before = _patch(small_world, site, 5).std()
    after = _patch(changed, site, 5).std()
    assert after < 0.5 * before
    assert _dem_at(changed, site) <= _dem_at(small_world, site) + 1e-3


def test_plant_decoys_copies_the_site_elsewhere(small_world):
    site = small_world.origin[:2] + [-40.0, 30.0]
    changed, (e,) = plant_decoys(small_world, [site], 1, radius_m=8.0, offset_m=(25.0, 30.0),
                                 cover_m=0.0)
    copy = np.array(e.details["copy_crs"])
    assert 24.0 <= np.hypot(*(copy - site)) <= 31.0
    src = _patch(small_world, site, 6)
    dst = _patch(changed, copy, 6)
    assert np.corrcoef(src.ravel(), dst.ravel())[0, 1] > 0.95
    np.testing.assert_array_equal(changed.dem, small_world.dem)  # paint only


def test_add_clouds_occlude_and_record_pixels():
    img = np.full((200, 300, 3), 50, np.uint8)
    out, events, alpha = add_clouds(img, 2, 0, frame="frame_0000.tif")
    assert len(events) == 2 and all(e.kind == "cloud" for e in events)
    cx, cy = (int(v) for v in events[0].details["center_px"])
    assert alpha[cy, cx] > 0.5 and out[cy, cx].mean() > 200
    assert np.all(out[alpha < 1e-3] == 50)
    assert events[0].details["frame_coverage"] == pytest.approx((alpha > 0.5).mean())


def test_plant_world_events_switches(small_world):
    same, none = plant_world_events(small_world, GrossOptions(), 0)
    assert same is small_world and none == []
    _, events = plant_world_events(small_world, GrossOptions(built_over=1, removed=1, decoys=1), 0)
    assert sorted(e.kind for e in events) == ["built_over", "decoy", "removed"]
    assert GrossOptions.from_any({"clouds": 2}).clouds == 2
    with pytest.raises(InputError, match="unknown"):
        GrossOptions.from_any({"volcano": 1})
    with pytest.raises(InputError, match="`decoys`"):
        GrossOptions(decoys=-1)
