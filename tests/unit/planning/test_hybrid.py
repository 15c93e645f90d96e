"""The verified hybrid planner with the real sphere checker, confirmed by PyBullet."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest

from neuroplan.codec import THETA_LOWER, THETA_UPPER
from neuroplan.config import PlannerConfig, SceneConfig
from neuroplan.planning.hybrid import CHECK_STEP, batched_shortcuts, colliding_stretches, plan_hybrid
from neuroplan.planning.interpolation import interpolate
from neuroplan.planning.smoothing import densify, path_length
from neuroplan.sim import Scene, Setup, sample_setup
from neuroplan.sim.collision_check import SphereChecker

CFG = SceneConfig()
PLANNER = PlannerConfig()


@pytest.fixture(scope="module")
def checker() -> Iterator[SphereChecker]:
    """Contact checker (margin 0): its spheres are conservative, so a pass means no PyBullet contact."""
    c = SphereChecker(CFG, 0.0, threads=1)
    yield c
    c.close()


@pytest.fixture(scope="module")
def blocked(scene: Scene, checker: SphereChecker) -> Setup:
    """An obstacle setup whose straight start-goal line hits the box (by the checker)."""
    rng = np.random.default_rng(11)
    for _ in range(30):
        setup = sample_setup(scene, rng, with_obstacle=True)
        line = interpolate(setup.theta0, setup.theta_goal, dq_max=CHECK_STEP)
        valid = checker.validity(setup.obstacle_xyz, setup.obstacle_quat)(line)
        if valid[0] and valid[-1] and not valid.all():
            return setup
    raise AssertionError("no setup with a blocked straight line in 30 draws")


def _plan(setup: Setup, checker: SphereChecker, proposal: np.ndarray, **kw: float):
    valid = checker.validity(setup.obstacle_xyz, setup.obstacle_quat)
    return plan_hybrid(
        setup.theta0, setup.theta_goal, proposal, valid, PLANNER, 5, THETA_LOWER, THETA_UPPER, **kw
    )


def test_stretches_run_between_the_nearest_valid_nodes() -> None:
    valid = np.array([1, 1, 0, 0, 1, 1, 1, 0, 1], dtype=bool)  # dense rows
    node_row = np.array([0, 2, 4, 6, 8])  # node 1 (row 2) collides
    assert colliding_stretches(valid, node_row) == [(0, 2), (3, 4)]
    # Collisions on both sides of an invalid node share one stretch.
    valid = np.array([1, 0, 1, 0, 1, 0, 1], dtype=bool)
    assert colliding_stretches(valid, np.array([0, 3, 6])) == [(0, 2)]
    assert colliding_stretches(np.ones(7, dtype=bool), np.array([0, 3, 6])) == []


def test_straight_line_through_the_box_is_repaired(
    scene: Scene, checker: SphereChecker, blocked: Setup
) -> None:
    proposal = interpolate(blocked.theta0, blocked.theta_goal, n=12)[1:-1]  # a naive "TM" proposal
    res = _plan(blocked, checker, proposal)
    assert res.status == "ok_repaired" and res.solved_by == "repair" and res.repaired >= 1
    assert res.path is not None and res.dense is not None
    np.testing.assert_array_equal(res.path[0], blocked.theta0)
    np.testing.assert_array_equal(res.path[-1], blocked.theta_goal)
    assert np.all(np.abs(np.diff(res.dense, axis=0)) <= CHECK_STEP + 1e-12)
    assert np.all((res.dense >= THETA_LOWER) & (res.dense <= THETA_UPPER))
    assert checker.validity(blocked.obstacle_xyz, blocked.obstacle_quat)(res.dense).all()
    scene.load_setup(blocked)
    assert not any(scene.penetrates(theta) for theta in res.dense)  # PyBullet agrees: no contact
    assert res.times["repair"] > 0 and res.times["total"] >= sum(res.times[k] for k in ("check", "repair"))


def test_start_inside_the_box_is_invalid_start(scene: Scene, checker: SphereChecker, blocked: Setup) -> None:
    ee, _ = scene.fk(blocked.theta0)
    inside = Setup(
        blocked.theta0, blocked.goal_xyz, blocked.goal_quat, ee, blocked.obstacle_quat, blocked.theta_goal
    )
    res = _plan(inside, checker, np.empty((0, 7)))
    assert (res.status, res.path, res.dense) == ("invalid_start", None, None)
    ee_goal, _ = scene.fk(blocked.theta_goal)
    at_goal = Setup(
        blocked.theta0,
        blocked.goal_xyz,
        blocked.goal_quat,
        ee_goal,
        blocked.obstacle_quat,
        blocked.theta_goal,
    )
    assert _plan(at_goal, checker, np.empty((0, 7))).status == "invalid_goal"


def test_clean_proposal_is_returned_as_ok_proposal(scene: Scene, checker: SphereChecker) -> None:
    setup = sample_setup(scene, np.random.default_rng(4), with_obstacle=False)
    proposal = interpolate(setup.theta0, setup.theta_goal, n=8)[1:-1]
    res = _plan(setup, checker, proposal)
    assert res.status == "ok_proposal" and res.solved_by == "proposal" and res.repaired == 0
    assert res.path is not None and len(res.path) == 2  # the collinear proposal collapses to one edge
    assert res.times["repair"] == 0.0 and res.times["rrt"] == 0.0


def test_no_time_means_no_path(checker: SphereChecker, blocked: Setup) -> None:
    proposal = interpolate(blocked.theta0, blocked.theta_goal, n=12)[1:-1]
    res = _plan(blocked, checker, proposal, budget=0.0)
    assert (res.status, res.path, res.solved_by) == ("timeout", None, None)


def test_proposal_beyond_the_joint_limits_is_clipped(scene: Scene, checker: SphereChecker) -> None:
    setup = sample_setup(scene, np.random.default_rng(5), with_obstacle=False)
    wild = interpolate(setup.theta0, setup.theta_goal, n=6)[1:-1] + 4.0  # far past every upper limit
    res = _plan(setup, checker, wild)
    assert res.ok and res.dense is not None
    assert np.all((res.dense >= THETA_LOWER) & (res.dense <= THETA_UPPER))


def test_a_non_finite_proposal_is_an_error(checker: SphereChecker, blocked: Setup) -> None:
    proposal = np.full((3, 7), np.nan)
    with pytest.raises(ValueError, match="finite"):
        _plan(blocked, checker, proposal)


def test_batched_shortcuts_shorten_a_detour_and_keep_it_valid() -> None:
    """A toy 2-D world with a wall (x in [0.4, 0.6], y < 0.5): a zig-zag path around it is shortened,
    keeps its ends, never gets longer, and every new edge stays out of the wall; one checker call."""
    calls = []

    def valid(q: np.ndarray) -> np.ndarray:
        calls.append(len(q))
        return ~((q[:, 0] >= 0.4) & (q[:, 0] <= 0.6) & (q[:, 1] < 0.5))

    path = np.array([[0.0, 0.0], [0.2, 0.9], [0.3, 0.6], [0.5, 0.95], [0.7, 0.6], [0.8, 0.9], [1.0, 0.0]])
    rng = np.random.default_rng(3)
    out = batched_shortcuts(path, valid, 0.01, 40, rng)
    assert len(calls) == 1
    np.testing.assert_array_equal(out[[0, -1]], path[[0, -1]])
    assert path_length(out) < path_length(path)
    assert valid(densify(out, 0.005)).all()
    again = batched_shortcuts(path, valid, 0.01, 40, np.random.default_rng(3))
    np.testing.assert_array_equal(out, again)  # deterministic in the generator
