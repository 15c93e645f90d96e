"""Shortcutting, dense edge checks and time parameterisation on toy validity functions."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from neuroplan.config import PlannerConfig
from neuroplan.planning import (
    densify,
    edge_valid,
    path_length,
    path_valid,
    plan_rrt_connect,
    remove_collinear,
    shortcut,
    time_parameterise,
)

LIMITS = np.array([2.967, 2.094, 2.967, 2.094, 2.967, 2.094, 3.054])


def slab_valid(q: np.ndarray) -> bool:
    return not (abs(q[0]) < 0.3 and q[1] < 1.0)


START = np.array([-1.0, -0.5, 0.2, -0.3, 0.1, 0.4, -0.2])
GOAL = np.array([1.0, -0.4, -0.2, 0.5, -0.1, -0.3, 0.6])


def test_edge_valid_finds_thin_obstacles_at_resolution() -> None:
    a, b = np.zeros(7), np.zeros(7)
    b[0] = 1.0

    def thin(q: np.ndarray) -> bool:  # a 0.012 rad wide invalid band
        return not (0.500 < q[0] < 0.512)

    assert not edge_valid(a, b, thin, 0.01)
    assert edge_valid(a, b, slab_valid, 0.01) is False  # q0 in (0, 0.3) with q1 = 0 is blocked
    assert edge_valid(a + 0.4, b + 0.4, lambda _q: True, 0.01)
    with pytest.raises(ValueError):
        edge_valid(a, b, thin, 0.0)


def test_shortcut_keeps_validity_endpoints_and_never_lengthens() -> None:
    for seed in range(4):
        res = plan_rrt_connect(START, GOAL, slab_valid, PlannerConfig(), seed, -LIMITS, LIMITS)
        assert res.path is not None
        short = shortcut(res.path, slab_valid, 0.01, 80, np.random.default_rng(seed))
        assert path_valid(short, slab_valid, 0.005)
        assert path_length(short) <= path_length(res.path) + 1e-12
        np.testing.assert_array_equal(short[0], START)
        np.testing.assert_array_equal(short[-1], GOAL)
        assert len(short) <= len(res.path)


def test_shortcut_is_deterministic_given_rng() -> None:
    res = plan_rrt_connect(START, GOAL, slab_valid, PlannerConfig(), 1, -LIMITS, LIMITS)
    a = shortcut(res.path, slab_valid, 0.01, 50, np.random.default_rng(9))
    b = shortcut(res.path, slab_valid, 0.01, 50, np.random.default_rng(9))
    np.testing.assert_array_equal(a, b)


def test_shortcut_straightens_a_detour_in_free_space() -> None:
    path = np.array([np.zeros(7), np.r_[0.5, 1.0, np.zeros(5)], np.r_[1.0, np.zeros(6)]])
    out = shortcut(path, lambda _q: True, 0.01, 200, np.random.default_rng(0))
    # Continuous shortcuts converge to (nearly) the straight line 0 -> e0.
    assert path_length(out) < 1.02
    assert path_length(shortcut(path, lambda _q: True, 0.01, 0, np.random.default_rng(0))) == path_length(
        path
    )


def test_remove_collinear_drops_only_redundant_points() -> None:
    e0, e1 = np.eye(7)[0], np.eye(7)[1]
    path = np.stack([0 * e0, 0.5 * e0, 0.5 * e0, e0, e0 + e1, e0 + 2 * e1, 2 * e1])
    out = remove_collinear(path)
    np.testing.assert_allclose(out, np.stack([0 * e0, e0, e0 + 2 * e1, 2 * e1]))
    # A reversal is not collinear-redundant: going there and back must be kept.
    back = np.stack([0 * e0, e0, 0.5 * e0])
    assert len(remove_collinear(back)) == 3


@pytest.mark.parametrize("dq_max", [0.0625, 0.03, 0.2])
def test_time_parameterise_respects_dq_max_and_keeps_waypoints(dq_max: float) -> None:
    rng = np.random.default_rng(0)
    path = np.cumsum(rng.uniform(-0.4, 0.4, size=(6, 7)), axis=0)
    path[2] = path[1]  # a duplicate waypoint needs no env step
    out = time_parameterise(path, dq_max)
    assert np.max(np.abs(np.diff(out, axis=0))) <= dq_max + 1e-12
    np.testing.assert_array_equal(out[0], path[0])
    np.testing.assert_array_equal(out[-1], path[-1])
    for q in path:  # every original waypoint is a row of the schedule
        assert np.min(np.max(np.abs(out - q), axis=1)) == 0.0
    # No more env steps than needed: each segment uses ceil(max|dq| / dq_max) steps.
    need = sum(int(np.ceil(np.max(np.abs(b - a)) / dq_max - 1e-12)) for a, b in itertools.pairwise(path))
    assert len(out) - 1 == need


def test_densify_exact_multiple_and_degenerate() -> None:
    out = densify(np.stack([np.zeros(7), np.full(7, 0.25)]), 0.0625)
    assert len(out) == 5
    single = densify(np.zeros((1, 7)), 0.1)
    assert single.shape == (1, 7)
    with pytest.raises(ValueError):
        densify(np.zeros((2, 7)), 0.0)


def test_farthest_shortcut_is_valid_never_longer_and_cheap() -> None:
    from neuroplan.planning.smoothing import densify, farthest_shortcut

    calls = []

    def batch(thetas: np.ndarray) -> np.ndarray:
        calls.append(len(thetas))
        return np.array([slab_valid(q) for q in thetas])

    for seed in range(4):
        res = plan_rrt_connect(START, GOAL, slab_valid, PlannerConfig(), seed, -LIMITS, LIMITS)
        dense = densify(res.path, 0.05)  # many waypoints on a valid path, as a proposal has
        calls.clear()
        short = farthest_shortcut(dense, batch, 0.01)
        assert path_valid(short, slab_valid, 0.005)
        assert path_length(short) <= path_length(dense) + 1e-12
        np.testing.assert_array_equal(short[[0, -1]], dense[[0, -1]])
        # One try per halving per kept edge: logarithmic in the waypoints, not linear.
        assert len(calls) <= (len(short) - 1) * int(np.ceil(np.log2(len(dense))) + 1)
    # Nothing in the way: one call joins start and goal.
    calls.clear()
    line = densify(np.stack([START + 2.0 * np.eye(7)[1], GOAL + 2.0 * np.eye(7)[1]]), 0.05)
    assert len(farthest_shortcut(line, batch, 0.01)) == 2 and len(calls) == 1
