"""Seed derivation and the scalar uniform draw."""

from __future__ import annotations

import numpy as np

from neuroplan.seeding import derive_seed, seed_sequence, uniform


def test_derived_seeds_are_stable_and_distinct_per_key() -> None:
    assert derive_seed(7, "tm", "rectify") == derive_seed(7, "tm", "rectify")
    assert len({derive_seed(7, k) for k in ("a", "b", 0, 1)}) == 4
    assert seed_sequence(7, "a").entropy == seed_sequence(7, "a").entropy


def test_uniform_is_numpys_draw_bit_for_bit_and_leaves_the_stream_where_numpy_does() -> None:
    bounds = [(0.0, 1.0), (-np.pi, np.pi), (0.2, 1.0), (0.45, 0.75), (-0.3, 0.3), (5.0, 5.0)]
    ours, theirs = np.random.default_rng(3), np.random.default_rng(3)
    for k in range(2000):
        low, high = bounds[k % len(bounds)]
        assert uniform(ours, low, high) == theirs.uniform(low, high)
    assert ours.random() == theirs.random()


def test_golden_values_of_the_derivation() -> None:
    """Recorded values: a change to the derivation changes every dataset and model, so it must be
    seen here (and the datasets regenerated on purpose), never pass silently."""
    assert derive_seed(0) == 2968811710
    assert derive_seed(7, "tm", "rectify") == 4149654518
    assert derive_seed(7, "data", 3) == 764278417
    assert seed_sequence(7, "a").entropy == [7, 3904355907]  # a string key is hashed stably
    rng = np.random.default_rng(seed_sequence(7, "data", 3))
    assert rng.integers(0, 2**31, 3).tolist() == [215317423, 1232520332, 601967908]
    assert uniform(rng, -1.0, 1.0) == -0.08391398127140381
