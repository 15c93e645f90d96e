"""TM+hybrid evaluation: a proposal through the box is repaired, executed clear of it (real PyBullet);
an unplanned episode counts as a failure, not as a collision-free run."""

from __future__ import annotations

import numpy as np
import pytest

from neuroplan.config import EvalConfig, PlannerConfig, SceneConfig
from neuroplan.evaluation.execution import Episode, execute
from neuroplan.evaluation.sim_metrics import episodes_frame, sim_metrics
from neuroplan.planner.checker import HybridPlanner, sphere_rrt_waypoints
from neuroplan.planning import interpolate
from neuroplan.sim import Scene, Setup, sample_setup
from neuroplan.sim.collision_check import SphereChecker

CFG = SceneConfig()


def make_episode(attached: bool, collided: bool, **meta: object) -> Episode:
    """A 3-waypoint Cfg episode that reached every waypoint, standing still at the origin."""
    zeros = np.zeros((3, 3))
    return Episode("cfg", np.ones(3, bool), np.ones(3, np.int64), np.zeros(3, bool), np.zeros(3, bool),
                   zeros, zeros.copy(), np.zeros(3), np.zeros(3), collided, False, False, attached, 4,
                   dict(meta))  # fmt: skip


def _blocked_setup(scene: Scene) -> Setup:
    """An obstacle setup whose straight joint line from start to goal enters the box."""
    for seed in range(200):
        setup = sample_setup(scene, np.random.default_rng(seed), with_obstacle=True)
        scene.load_setup(setup)
        line = interpolate(setup.theta0, setup.theta_goal, dq_max=0.01)
        if any(scene.penetrates(q) for q in line[::5]):
            return setup
    raise AssertionError("no sampled setup blocks the straight line")


@pytest.fixture(scope="module")
def blocked(scene: Scene) -> Setup:
    return _blocked_setup(scene)


def test_proposal_through_the_box_is_repaired_and_executes_clear(scene: Scene, blocked: Setup) -> None:
    planner = HybridPlanner(CFG, PlannerConfig(), budget=2.0)
    proposal = interpolate(blocked.theta0, blocked.theta_goal, n=12)[1:-1]
    hp = planner.plan(scene, blocked, proposal, seed=0)
    assert hp.result.ok and hp.result.solved_by in ("repair", "rrt"), hp.result.status
    rec = hp.record()
    assert rec["hybrid_status"] == hp.result.status and rec["hybrid_time_s"] > 0
    w = hp.waypoints
    assert np.abs(np.diff(w, axis=0)).max() <= CFG.dq_max + 1e-9
    assert np.allclose(w[0], blocked.theta0) and np.allclose(w[-1], blocked.theta_goal)
    scene.load_setup(blocked)
    assert all(scene.clear_of_obstacle(q) for q in hp.result.dense)  # tiered = PyBullet's verdict
    episode = execute(scene, blocked, w, "cfg", EvalConfig())
    assert not episode.collided
    planner.close()


def test_invalid_start_gives_a_status_and_no_waypoints(scene: Scene, blocked: Setup) -> None:
    planner = HybridPlanner(CFG, PlannerConfig(), budget=0.5)
    scene.load_setup(blocked)
    line = interpolate(blocked.theta0, blocked.theta_goal, dq_max=0.01)
    inside = next(q for q in line if scene.penetrates(q))
    bad = Setup(inside, blocked.goal_xyz, blocked.goal_quat, blocked.obstacle_xyz, blocked.obstacle_quat,
                blocked.theta_goal)  # fmt: skip
    hp = planner.plan(scene, bad, np.zeros((0, 7)), seed=0)
    assert hp.waypoints is None and hp.result.status == "invalid_start"
    assert hp.record()["hybrid_solved_by"] == ""


def test_sphere_rrt_plans_clear_of_the_box(scene: Scene, blocked: Setup) -> None:
    planner = HybridPlanner(CFG, PlannerConfig(), budget=1.0)
    w = sphere_rrt_waypoints(planner, scene, blocked, PlannerConfig(), seed=1)
    assert w is not None and np.allclose(w[-1], blocked.theta_goal)
    scene.load_setup(blocked)
    assert not any(scene.penetrates(q) for q in w)


def test_unplanned_episodes_are_failures_outside_c() -> None:
    ok = make_episode(attached=True, collided=False)
    crashed = make_episode(attached=False, collided=True)
    unplanned = make_episode(attached=True, collided=True, planned=False)
    m = sim_metrics([ok, crashed, unplanned])
    assert m["c%"] == pytest.approx(50.0)  # over the two planned episodes
    assert m["m%"] == pytest.approx(100.0 / 3) and m["m_raw%"] == pytest.approx(100.0 / 3)
    again = sim_metrics(episodes_frame([ok, crashed, unplanned]))  # survives the Parquet row form
    assert again == pytest.approx(m, nan_ok=True)
    only = sim_metrics([unplanned])
    assert only["m%"] == 0.0 and np.isnan(only["c%"])


def test_table_check_keeps_goals_and_rejects_an_arm_in_the_table(scene: Scene) -> None:
    clear = SphereChecker(CFG, CFG.clearance).table_validity()
    rng = np.random.default_rng(5)
    setups = [sample_setup(scene, rng, with_obstacle=False) for _ in range(5)]
    assert clear(np.stack([s.theta_goal for s in setups] + [s.theta0 for s in setups])).all()
    down = np.array([0.0, 2.0, 0.0, 0.0, 0.0, 0.0, 0.0])  # shoulder bent 115 deg: the arm dips below z = 0
    assert not clear(down[None])[0]
