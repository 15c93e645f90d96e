"""The batched fast path gives each query the verdict the single query's fast check gives it; its
vectorised densify and wrist look-up give exactly what the per-path versions give."""

from __future__ import annotations

import numpy as np

from neuroplan.codec import THETA_LOWER, THETA_UPPER
from neuroplan.config import SceneConfig
from neuroplan.planner.checker import HybridPlanner, passing_proposals
from neuroplan.planner.densify import densify_many
from neuroplan.planner.self_check import _wrist_clear
from neuroplan.planning.hybrid import CHECK_STEP
from neuroplan.planning.smoothing import densify
from neuroplan.sim import Scene, sample_setup
from neuroplan.sim.wrist import WristCertificate

CFG = SceneConfig()
N_WAYPOINTS = 12


def _queries(scene: Scene, n: int) -> tuple[list, np.ndarray]:
    """``n`` setups (box in most, none in some) with straight-line proposals (N, K, 7): some pass, many
    cross the box; one proposal is NaN (not eligible)."""
    rng = np.random.default_rng(41)
    setups = [sample_setup(scene, rng, with_obstacle=i % 5 != 0) for i in range(n)]
    props = np.stack([np.linspace(s.theta0, s.theta_goal, N_WAYPOINTS + 2)[1:-1] for s in setups])
    props[1] = np.nan
    return setups, props


def test_batch_verdicts_are_the_single_fast_checks(hybrid: HybridPlanner, scene: Scene) -> None:
    setups, props = _queries(scene, 30)
    passed, checked = passing_proposals(hybrid, scene, setups, props)
    assert not checked[1] and checked.sum() >= 20
    single = np.zeros(len(setups), dtype=bool)
    for i in np.flatnonzero(checked):
        single[i] = hybrid.solve(scene, setups[i], props[i], 0, fast=True).status == "ok_proposal"
    assert 0 < passed.sum() < checked.sum()  # both kinds present
    np.testing.assert_array_equal(passed, single)
    assert not passed[~checked].any()


def test_vectorised_wrist_lookup_is_the_certificates() -> None:
    rng = np.random.default_rng(5)
    thetas = rng.uniform(THETA_LOWER - 0.1, THETA_UPPER + 0.1, (1500, 7))  # some outside the limits
    one, many = WristCertificate(CFG), WristCertificate(CFG)
    expected = np.array([one.clear(q) for q in thetas])
    assert 0 < expected.sum() < len(thetas)
    np.testing.assert_array_equal(_wrist_clear(many, thetas), expected)


def test_densify_many_is_densify_row_for_row() -> None:
    rng = np.random.default_rng(1)
    paths = rng.normal(size=(12, 9, 7)) * rng.uniform(0.0, 2.0, (12, 1, 1))
    paths[3, 4] = paths[3, 3]  # a duplicate waypoint adds no row
    paths[5] = np.cumsum(np.full((9, 7), 0.01) * rng.integers(0, 4, (9, 1)), axis=0)  # exact steps
    rows, counts = densify_many(paths, CHECK_STEP)
    expected = [densify(p, CHECK_STEP) for p in paths]
    np.testing.assert_array_equal(counts, [len(e) for e in expected])
    np.testing.assert_array_equal(rows, np.vstack(expected))  # bit for bit
