"""Executing plans in the real PyBullet scene (DIRECT): collisions, reaching, IK failures, magnet."""

from __future__ import annotations

import math

import numpy as np
import pytest

from neuroplan.config import EvalConfig, PlannerConfig, SceneConfig
from neuroplan.evaluation.execution import Episode, execute
from neuroplan.evaluation.sim_metrics import sim_metrics
from neuroplan.planning import interpolate, path_valid, plan_rrt_connect, shortcut, time_parameterise
from neuroplan.sim import Scene, Setup

# A hand-made setup: the EE starts high on the right (y < 0), the cube sits on the left (y > 0) and
# the box stands across the straight joint-space line between them (its EE path passes y = 0,
# z ~ 0.2 m at x ~ 0.59 m). Both configurations come from position+orientation IK, magnet down.
THETA0 = np.array([0.02582109, 0.83434197, -1.13740924, -1.50664642, -2.36870808, -1.29993157, -1.19634715])
THETA_GOAL = np.array(
    [1.21848592, 1.26213655, -0.85768344, -1.56013376, -1.97619559, -0.90196379, -0.08368468]
)
GOAL_XYZ = np.array([0.45, 0.35, 0.025])
ID_QUAT = np.array([0.0, 0.0, 0.0, 1.0])
BOX = Setup(THETA0, GOAL_XYZ, ID_QUAT, np.array([0.59, 0.0, 0.13]), ID_QUAT, THETA_GOAL)
FREE = Setup(THETA0, GOAL_XYZ, ID_QUAT, None, None, THETA_GOAL)
# The planner keeps 3 cm from the box: the position controller does not follow the joint-space
# segments exactly, and a path that skims the box at the default 5 mm clearance touches it.
PLAN_CLEARANCE = 0.03
EVAL = EvalConfig()


@pytest.fixture(scope="module")
def scene() -> Scene:
    with Scene(SceneConfig(clearance=PLAN_CLEARANCE)) as s:
        yield s


@pytest.fixture(scope="module")
def expert(scene: Scene) -> np.ndarray:
    """(L, 7) RRT-Connect + shortcut plan for BOX, time-parameterised into env steps."""
    scene.load_setup(BOX)
    res = plan_rrt_connect(
        THETA0, THETA_GOAL, scene.collision_free, PlannerConfig(), 0, scene.lower, scene.upper
    )
    assert res.ok, res.status
    path = shortcut(res.path, scene.collision_free, 0.01, 60, np.random.default_rng(0))
    assert path_valid(path, scene.collision_free, 0.005)  # re-checked twice as densely
    return time_parameterise(path, scene.cfg.dq_max)


def test_setup_is_valid(scene: Scene) -> None:
    scene.load_setup(BOX)
    assert scene.collision_free(THETA0) and scene.collision_free(THETA_GOAL)
    assert np.linalg.norm(scene.fk(THETA_GOAL)[0] - GOAL_XYZ) < 0.04


def test_straight_line_through_the_box_collides(scene: Scene) -> None:
    line = interpolate(THETA0, THETA_GOAL, dq_max=scene.cfg.dq_max)
    scene.load_setup(BOX)
    assert not path_valid(line, scene.collision_free, 0.01)
    ep = execute(scene, BOX, line, "cfg", EVAL)
    assert ep.collided and ep.collided_wp.any()
    assert sim_metrics([ep])["c%"] == 100.0
    # Without the box the same line is clean and ends attached.
    free = execute(scene, FREE, line, "cfg", EVAL)
    assert not free.collided and free.attached


def test_planned_path_executes_without_collision(scene: Scene, expert: np.ndarray) -> None:
    ep = execute(scene, BOX, expert, "cfg", EVAL, meta={"planner": "rrt_connect"})
    assert not ep.collided, "planned path collided in execution"
    assert ep.attached and ep.success
    assert ep.d_goal < scene.cfg.magnet_radius
    np.testing.assert_allclose(ep.predicted_xyz[-1], scene.fk(THETA_GOAL)[0])
    assert np.all(ep.repeats >= 1) and np.all(ep.repeats <= EVAL.max_repeats)
    assert ep.steps == int(ep.repeats.sum()) + 1  # + the magnet step
    m = sim_metrics([ep])
    assert m["c%"] == 0.0 and m["m%"] == 100.0
    assert m["d_exec"] < 0.05
    assert m["w%"] == 100.0, f"only {m['w%']:.0f}% of waypoints reached (r = {m['r']:.1f})"


def test_execution_is_deterministic_and_round_trips(scene: Scene, expert: np.ndarray) -> None:
    a = execute(scene, BOX, expert[::3], "cfg", EVAL, meta={"k": 1})
    b = execute(scene, BOX, expert[::3], "cfg", EVAL, meta={"k": 1})
    np.testing.assert_array_equal(a.executed_xyz, b.executed_xyz)
    np.testing.assert_array_equal(a.repeats, b.repeats)
    back = Episode.from_row(a.to_row())
    np.testing.assert_array_equal(back.executed_xyz, a.executed_xyz)
    assert back.meta == {"k": 1} and back.collided == a.collided and back.d_goal == a.d_goal


def test_ee_ik_mode_and_ik_failure(scene: Scene, expert: np.ndarray) -> None:
    xyz = np.stack([scene.fk(q)[0] for q in expert[::4]] + [scene.fk(THETA_GOAL)[0]])  # (T, 3)
    xyz = np.insert(xyz, 2, [3.0, 3.0, 3.0], axis=0)  # far out of reach: IK must fail here
    ep = execute(scene, BOX, xyz, "ee_ik", EVAL)
    assert ep.ik_failed[2] and not ep.reached[2] and ep.repeats[2] == 0
    assert np.all(np.isnan(ep.executed_xyz[2]))
    assert not ep.ik_failed[[0, 1, 3]].any()
    assert ep.ik_failed.sum() == 1
    m = sim_metrics([ep])
    assert not math.isnan(m["d_exec"]) and m["w%"] < 100.0
    everything_fails = execute(scene, BOX, np.full((3, 3), 3.0), "ee_ik", EVAL)
    assert everything_fails.ik_failed.all() and not everything_fails.attached
    assert all(math.isnan(v) for v in sim_metrics([everything_fails]).values())


def test_bad_waypoints_raise(scene: Scene) -> None:
    with pytest.raises(ValueError, match=r"\(T, 7\)"):
        execute(scene, BOX, np.zeros((4, 3)), "cfg", EVAL)
    with pytest.raises(ValueError, match="mode"):
        execute(scene, BOX, np.zeros((4, 7)), "joint", EVAL)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="NaN"):
        execute(scene, BOX, np.full((2, 7), np.nan), "cfg", EVAL)
