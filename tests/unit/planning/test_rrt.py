"""RRT-Connect through OMPL on toy 7-D validity functions (no simulator)."""

from __future__ import annotations

import dataclasses
import time

import numpy as np
import pytest

from neuroplan.config import PlannerConfig
from neuroplan.planning import path_valid, plan_rrt_connect

LIMITS = np.array([2.967, 2.094, 2.967, 2.094, 2.967, 2.094, 3.054])
LOWER, UPPER = -LIMITS, LIMITS


def slab_valid(q: np.ndarray) -> bool:
    """Invalid slab |q0| < 0.3 that can only be crossed where q1 > 1.0 (a 'window')."""
    return not (abs(q[0]) < 0.3 and q[1] < 1.0)


START = np.array([-1.0, -0.5, 0.2, -0.3, 0.1, 0.4, -0.2])
GOAL = np.array([1.0, -0.4, -0.2, 0.5, -0.1, -0.3, 0.6])


def test_straight_line_is_blocked() -> None:
    assert not path_valid(np.stack([START, GOAL]), slab_valid, 0.005)


def test_path_is_valid_when_rechecked_densely() -> None:
    res = plan_rrt_connect(START, GOAL, slab_valid, PlannerConfig(), seed=3, lower=LOWER, upper=UPPER)
    assert res.status == "ok" and res.ok
    assert res.path is not None and res.path.shape[1] == 7 and len(res.path) >= 3
    np.testing.assert_array_equal(res.path[0], START)
    np.testing.assert_array_equal(res.path[-1], GOAL)
    assert np.all(res.path >= LOWER) and np.all(res.path <= UPPER)
    # OMPL checks every 0.01 rad; the slab has no thin features, so 0.005 rad agrees.
    assert path_valid(res.path, slab_valid, 0.005)
    assert 0.0 < res.time_s < PlannerConfig().timeout + 1.0


def test_same_seed_same_path_other_seed_other_path() -> None:
    cfg = PlannerConfig()
    a = plan_rrt_connect(START, GOAL, slab_valid, cfg, seed=11, lower=LOWER, upper=UPPER)
    other = plan_rrt_connect(START, GOAL, slab_valid, cfg, seed=12, lower=LOWER, upper=UPPER)
    b = plan_rrt_connect(START, GOAL, slab_valid, cfg, seed=11, lower=LOWER, upper=UPPER)
    assert a.path is not None and b.path is not None and other.path is not None
    np.testing.assert_array_equal(a.path, b.path)  # bit for bit, despite planning in between
    assert a.path.shape != other.path.shape or not np.array_equal(a.path, other.path)


def test_seed_zero_is_deterministic() -> None:
    # OMPL ignores a zero seed; the wrapper must map it to a real one.
    cfg = PlannerConfig()
    a = plan_rrt_connect(START, GOAL, slab_valid, cfg, seed=0, lower=LOWER, upper=UPPER)
    b = plan_rrt_connect(START, GOAL, slab_valid, cfg, seed=0, lower=LOWER, upper=UPPER)
    np.testing.assert_array_equal(a.path, b.path)


def test_edges_respect_edge_resolution() -> None:
    """A thin wall (0.03 rad) is found by 0.01 rad edge checks, not skipped over."""
    calls: list[np.ndarray] = []

    def wall(q: np.ndarray) -> bool:
        calls.append(q)
        return not (0.0 < q[0] < 0.03 and q[1] < 1.5)

    cfg = PlannerConfig(range=1.0)
    res = plan_rrt_connect(START, GOAL, wall, cfg, seed=5, lower=LOWER, upper=UPPER)
    assert res.ok and path_valid(res.path, wall, 0.005)


def test_invalid_start_goal_and_timeout() -> None:
    cfg = PlannerConfig(timeout=0.2)
    bad_start = plan_rrt_connect(START, GOAL, lambda q: q[0] > 0, cfg, 0, LOWER, UPPER)
    assert bad_start.status == "invalid_start" and bad_start.path is None
    bad_goal = plan_rrt_connect(START, GOAL, lambda q: q[0] < 0, cfg, 0, LOWER, UPPER)
    assert bad_goal.status == "invalid_goal"
    out_of_bounds = START.copy()
    out_of_bounds[6] = 4.0
    assert plan_rrt_connect(out_of_bounds, GOAL, slab_valid, cfg, 0, LOWER, UPPER).status == "invalid_start"

    def separated(q: np.ndarray) -> bool:  # a full wall: no path exists
        return not (-0.2 < q[0] < 0.2)

    spent = plan_rrt_connect(START, GOAL, separated, PlannerConfig(max_iterations=400), 0, LOWER, UPPER)
    assert (spent.status, spent.path, spent.iterations) == ("exhausted", None, 400)
    clock = dataclasses.replace(cfg, max_iterations=10**9)
    res = plan_rrt_connect(START, GOAL, separated, clock, 0, LOWER, UPPER)
    assert res.status == "timeout" and res.path is None
    assert 0.15 < res.time_s < 1.5


def test_iteration_limit_makes_the_outcome_independent_of_the_clock() -> None:
    def slow_wall(q: np.ndarray) -> bool:  # a narrow gap, slowed down like a loaded machine
        time.sleep(2e-5)
        return not (-0.2 < q[0] < 0.2 and abs(q[1]) > 0.05)

    runs = [
        plan_rrt_connect(START, GOAL, slow_wall, PlannerConfig(max_iterations=60, timeout=t), 3, LOWER, UPPER)
        for t in (5.0, 50.0)
    ]
    assert runs[0].status == runs[1].status and runs[0].iterations == runs[1].iterations <= 60
    if runs[0].ok:
        np.testing.assert_array_equal(runs[0].path, runs[1].path)


def test_validity_exceptions_propagate() -> None:
    def boom(q: np.ndarray) -> bool:
        if q[0] > -0.9:
            raise RuntimeError("checker broke")
        return True

    with pytest.raises(RuntimeError, match="checker broke"):
        plan_rrt_connect(START, GOAL, boom, PlannerConfig(timeout=0.5), 0, LOWER, UPPER)


def test_bad_shapes_raise() -> None:
    with pytest.raises(ValueError, match="start"):
        plan_rrt_connect(START[:6], GOAL, slab_valid, PlannerConfig(), 0, LOWER, UPPER)


def test_same_seed_same_path_across_processes() -> None:
    """Dataset shards plan in worker processes: a fresh interpreter must reproduce the path."""
    import subprocess
    import sys

    code = (
        "import numpy as np\n"
        "from neuroplan.config import PlannerConfig\n"
        "from neuroplan.planning import plan_rrt_connect\n"
        f"START, GOAL = np.array({START.tolist()}), np.array({GOAL.tolist()})\n"
        f"LIM = np.array({LIMITS.tolist()})\n"
        "def slab_valid(q):\n"
        "    return not (abs(q[0]) < 0.3 and q[1] < 1.0)\n"
        "r = plan_rrt_connect(START, GOAL, slab_valid, PlannerConfig(), 11, -LIM, LIM)\n"
        "print(r.path.tobytes().hex())\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    here = plan_rrt_connect(START, GOAL, slab_valid, PlannerConfig(), 11, LOWER, UPPER)
    assert out.stdout.strip() == here.path.tobytes().hex()


def test_batched_edge_checks_give_a_valid_path_in_fewer_calls() -> None:
    calls = {"batch": 0, "states": 0}

    def slab_batch(q: np.ndarray) -> np.ndarray:
        calls["batch"] += 1
        calls["states"] += len(q)
        return ~((np.abs(q[:, 0]) < 0.3) & (q[:, 1] < 1.0))

    res = plan_rrt_connect(
        START, GOAL, slab_valid, PlannerConfig(), seed=3, lower=LOWER, upper=UPPER, is_valid_batch=slab_batch
    )
    assert res.ok and res.path is not None
    assert path_valid(res.path, slab_valid, 0.005)
    assert calls["states"] > 5 * calls["batch"] > 0  # whole edges per call, not single states
