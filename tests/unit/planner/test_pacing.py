"""Execution pacing: near the box the env steps are split, elsewhere the schedule is the plain time
parameterisation; and four verified plans that touched the box when executed at full speed (the
default run's TM+hybrid collisions, stored in data/grazing_plans.json) execute clear of it paced."""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import numpy as np
import pytest

from neuroplan.config import EvalConfig, SceneConfig
from neuroplan.evaluation.execution import execute
from neuroplan.planner.checker import HybridPlanner
from neuroplan.planner.pacing import SLOW_SPLIT, paced_waypoints
from neuroplan.planning.smoothing import time_parameterise
from neuroplan.sim import Scene, Setup

CFG = SceneConfig()
CASES = json.loads((Path(__file__).parent / "data" / "grazing_plans.json").read_text())
DQ = 0.0625
EPS = 1e-12


def _path() -> np.ndarray:
    """(4, 7): three segments; joint 0 crosses 0.5 (the 'box' of the toy lower bound) on the second."""
    path = np.zeros((4, 7))
    path[:, 0] = [0.0, 0.3, 0.8, 1.0]
    path[:, 1] = [0.0, 0.4, 0.1, 0.2]
    return path


def _toy_lower(thetas: np.ndarray) -> np.ndarray:
    return np.abs(thetas[:, 0] - 0.5)  # "distance" to a wall at joint 0 = 0.5


def test_near_steps_are_split_and_far_steps_kept() -> None:
    path, near = _path(), 0.15
    plain = time_parameterise(path, DQ)
    w = paced_waypoints(path, DQ, _toy_lower, near)
    assert np.array_equal(w[0], path[0]) and np.array_equal(w[-1], path[-1])
    steps = np.abs(np.diff(w, axis=0)).max(axis=1)  # (L-1,)
    assert steps.max() <= DQ + EPS
    close = _toy_lower(w) < near
    for j in np.flatnonzero(close[:-1] | close[1:]):  # a step touching the near zone
        assert steps[j] <= DQ / SLOW_SPLIT + EPS
    # Every plain row is kept, in order, and the new rows are midpoints of plain steps.
    idx = [int(np.flatnonzero(np.all(w == r, axis=1))[0]) for r in plain]
    assert idx == sorted(idx) and len(set(idx)) == len(plain)
    assert len(w) > len(plain)
    for a, b in itertools.pairwise(idx):
        inner = w[a + 1 : b]
        if len(inner):
            frac = np.arange(1, SLOW_SPLIT)[:, None] / SLOW_SPLIT
            np.testing.assert_allclose(inner, w[a] + (w[b] - w[a]) * frac)
    far = paced_waypoints(path, DQ, lambda t: np.full(len(t), 1.0), near)
    np.testing.assert_array_equal(far, plain)  # nothing near: the plain schedule, bit for bit
    np.testing.assert_array_equal(paced_waypoints(path, DQ, None, near), plain)


@pytest.mark.parametrize("case", CASES, ids=[c["source"] for c in CASES])
def test_plans_that_grazed_at_full_speed_execute_clear_paced(
    case: dict, hybrid: HybridPlanner, scene: Scene
) -> None:
    setup = Setup.from_state(np.array(case["s0"]), np.array(case["theta_goal"]))
    path = np.array(case["path"])
    scene.load_setup(setup)
    assert all(scene.obstacle_distance(q) > CFG.clearance for q in path[1:-1])  # a verified path
    fast = execute(scene, setup, time_parameterise(path, CFG.dq_max), "cfg", EvalConfig())
    assert fast.collided  # the failure this pacing exists for, still reproduced
    paced = hybrid.schedule(setup, path)
    assert len(paced) > len(time_parameterise(path, CFG.dq_max))
    episode = execute(scene, setup, paced, "cfg", EvalConfig())
    assert not episode.collided and episode.reached.all()
