"""The compiled stratified sampler draws exactly the numpy reference's samples."""

import numpy as np

from aerial_ldp.ransac.samplers import (
    QuasiRandomSampler,
    _strata_candidates_numpy,
    _strata_layout,
)


def _layout_unique(labels):
    order = np.argsort(labels, kind="stable")
    _, starts, counts = np.unique(labels[order], return_index=True, return_counts=True)
    return order, starts, counts


def test_samplers_strata_layout_matches_unique():
    rng = np.random.default_rng(3)
    for labels in (rng.integers(0, 9, 25), rng.integers(2, 7, 100), np.array([5, 5, 1, 8, 1, 0]),
                   np.array([-3, 4, -3, 2, 9, 4]), np.array([10**9, 3, 3, 10**9])):
        for got, want in zip(_strata_layout(labels), _layout_unique(labels)):
            np.testing.assert_array_equal(got, want)


def test_samplers_stratified_candidates_same_stream_as_numpy():
    for seed in range(20):
        labels = np.random.default_rng(100 + seed).integers(0, 3 + seed % 7, 10 + 7 * seed)
        layout = _strata_layout(labels)
        if len(layout[1]) < 3:
            continue
        state = QuasiRandomSampler(strata=labels).bind(3, len(labels))
        rng_a, rng_b = np.random.default_rng(seed), np.random.default_rng(seed)
        for count in (1, 8, 64, 5):
            got = state.draw(count, rng_a)
            want = _strata_candidates_numpy(rng_b, count, 3, *layout)
            np.testing.assert_array_equal(got, want)
        # the generators are left in the same state: later draws agree too
        assert rng_a.random() == rng_b.random()


def test_samplers_stratified_draw_with_accept_same_as_reference():
    labels = np.random.default_rng(7).integers(0, 9, 40)
    layout = _strata_layout(labels)

    def accept(samples):
        return samples.sum(axis=1) % 3 != 0

    state = QuasiRandomSampler(accept=accept, strata=labels).bind(3, 40)
    rng_a, rng_b = np.random.default_rng(11), np.random.default_rng(11)
    for count in (8, 64, 3):
        got = state.draw(count, rng_a)
        kept, have = [], 0
        while have < count:
            cand = _strata_candidates_numpy(rng_b, 2 * (count - have), 3, *layout)
            good = cand[accept(cand)][: count - have]
            kept.append(good)
            have += len(good)
        np.testing.assert_array_equal(got, np.concatenate(kept))
    assert state.rejected > 0


def test_samplers_strata_layout_counting_sort_large_labels_fall_back():
    labels = np.array([3, 500, 3, 0])  # 500 >= 4 N + 64: np.unique's path
    for got, want in zip(_strata_layout(labels), _layout_unique(labels)):
        np.testing.assert_array_equal(got, want)
