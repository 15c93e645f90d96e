"""sample_setup: validity over many seeds (property test) and seeded reproducibility."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from neuroplan.config import SceneConfig
from neuroplan.errors import NeuroplanError
from neuroplan.sim import Scene, Setup, sample_setup
from neuroplan.sim.geometry import tool_offset
from neuroplan.sim.queries import quat_angle
from neuroplan.sim.sampling import (
    GOAL_HOVER,
    GOAL_IK_TOL,
    GOAL_ROT_TOL,
    OBSTACLE_CUBE_MARGIN,
    _surely_on_target,
    down_quat,
    reach_down_ik,
)

CFG = SceneConfig()


def _check_common(scene: Scene, setup: Setup) -> None:
    goal = setup.goal_xyz
    assert goal[2] == pytest.approx(CFG.cube_size / 2)
    r, az = np.hypot(goal[0], goal[1]), np.arctan2(goal[1], goal[0])
    assert CFG.goal_radius[0] <= r <= CFG.goal_radius[1] and abs(az) <= CFG.goal_azimuth
    assert setup.goal_quat[0] == 0.0 and setup.goal_quat[1] == 0.0  # yaw only
    assert np.all(setup.theta0 >= scene.lower) and np.all(setup.theta0 <= scene.upper)
    ee0, _ = scene.fk(setup.theta0)
    assert CFG.start_ee_height[0] <= ee0[2] <= CFG.start_ee_height[1]
    ee_goal, q_goal = scene.fk(setup.theta_goal)
    assert np.linalg.norm(ee_goal - goal) < CFG.magnet_radius
    assert ee_goal[2] > goal[2] + CFG.cube_size / 2  # above the top face, not inside the cube
    z_axis_down = 1 - 2 * (q_goal[0] ** 2 + q_goal[1] ** 2)  # R[2, 2] of the flange
    assert z_axis_down < -0.99
    scene.load_setup(setup)
    assert scene.collision_free(setup.theta0) and scene.collision_free(setup.theta_goal)


@settings(max_examples=50, deadline=None, derandomize=True, database=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_obstacle_setups_are_valid(scene: Scene, seed: int) -> None:
    setup = sample_setup(scene, np.random.default_rng(seed), with_obstacle=True)
    _check_common(scene, setup)
    half = np.array(CFG.obstacle_size) / 2
    assert setup.obstacle_xyz[2] >= half[2] - 1e-12  # bottom at or above the table
    assert setup.obstacle_quat[0] == 0.0 and setup.obstacle_quat[1] == 0.0
    # start and goal keep the planning clearance from the box; the box keeps off the cube.
    assert scene.obstacle_distance(setup.theta0) > CFG.clearance
    assert scene.obstacle_distance(setup.theta_goal) > CFG.clearance
    assert scene._box_cube_distance(1.0) >= OBSTACLE_CUBE_MARGIN
    # near the start-EE / goal midpoint (dropped, jittered, maybe lifted onto the table)
    ee0, _ = scene.fk(setup.theta0)
    mid = (ee0 + setup.goal_xyz) / 2 - np.array([0.0, 0.0, CFG.obstacle_drop])
    assert np.all(np.abs(setup.obstacle_xyz[:2] - mid[:2]) <= CFG.obstacle_jitter + 1e-12)


@settings(max_examples=15, deadline=None, derandomize=True, database=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_free_setups_are_valid(scene: Scene, seed: int) -> None:
    setup = sample_setup(scene, np.random.default_rng(seed), with_obstacle=False)
    assert setup.obstacle_xyz is None and setup.obstacle_quat is None
    _check_common(scene, setup)


def test_same_seed_identical_setup_regardless_of_history(scene: Scene) -> None:
    first = sample_setup(scene, np.random.default_rng(2024), with_obstacle=True)
    for seed in range(5):
        scene.load_setup(sample_setup(scene, np.random.default_rng(seed), with_obstacle=seed % 2 == 0))
    again = sample_setup(scene, np.random.default_rng(2024), with_obstacle=True)
    for name in ("theta0", "goal_xyz", "goal_quat", "obstacle_xyz", "obstacle_quat", "theta_goal"):
        assert np.array_equal(getattr(first, name), getattr(again, name)), name


def test_sampling_leaves_the_loaded_setup_in_the_query_copy(scene: Scene) -> None:
    loaded = sample_setup(scene, np.random.default_rng(5), with_obstacle=True)
    scene.load_setup(loaded)
    before = scene.obstacle_distance(loaded.theta0)
    sample_setup(scene, np.random.default_rng(6), with_obstacle=True)
    assert scene.obstacle_distance(loaded.theta0) == before


def test_impossible_params_raise_a_user_error() -> None:
    with Scene(SceneConfig(start_ee_height=[5.0, 6.0])) as s, pytest.raises(NeuroplanError):
        sample_setup(s, np.random.default_rng(0), with_obstacle=False)


def test_a_goal_settled_by_the_compiled_fk_passes_pybullets_checks(scene: Scene) -> None:
    rng = np.random.default_rng(3)
    settled = 0
    for _ in range(200):
        r, az = rng.uniform(0.2, 1.0), rng.uniform(-np.pi, np.pi)  # beyond the sampled ranges too
        goal = np.array([r * np.cos(az), r * np.sin(az), CFG.cube_size / 2])
        target = goal + np.array([0.0, 0.0, CFG.cube_size / 2 + GOAL_HOVER])
        theta = reach_down_ik(target, tool_offset(CFG))
        if theta is None or not _surely_on_target(scene, theta, target, goal):
            continue
        settled += 1
        ee, q = scene.fk(theta)
        assert np.linalg.norm(ee - target) <= GOAL_IK_TOL
        assert quat_angle(q, down_quat(theta[0])) <= GOAL_ROT_TOL
        assert np.linalg.norm(ee - goal) <= CFG.magnet_radius
    assert settled >= 50


def test_anywhere_family_is_valid_unpredictable_and_blocks_the_straight_line() -> None:
    """The "anywhere" rule: boxes clear start, goal and cube like the paper's, sit on the straight
    joint line's way (so the line collides in most setups), and their height is spread around the
    path's instead of a fixed drop below the start/goal midpoint."""
    import dataclasses

    cfg = dataclasses.replace(CFG, obstacle_placement="anywhere")
    rng = np.random.default_rng(26)
    blocked, dz = 0, []
    with Scene(cfg) as sc:
        for _ in range(30):
            setup = sample_setup(sc, rng, with_obstacle=True)
            _check_common(sc, setup)  # loads it; start and goal clear of the box by the clearance
            assert sc.obstacle_distance(setup.theta0) > cfg.clearance
            assert sc.obstacle_distance(setup.theta_goal) > cfg.clearance
            line = setup.theta0 + np.linspace(0, 1, 50)[:, None] * (setup.theta_goal - setup.theta0)
            blocked += any(sc.penetrates(th) for th in line)
            midpoint = (sc.fk(setup.theta0)[0] + setup.goal_xyz) / 2
            dz.append(setup.obstacle_xyz[2] - midpoint[2])
    assert blocked >= 20  # most setups (measured: 98 % of 150)
    assert np.std(dz) > 3 * CFG.obstacle_jitter / np.sqrt(3)  # far wider than midpoint's +-jitter
    assert min(dz) < -CFG.obstacle_drop < max(dz)


def test_midpoint_family_is_todays_rule() -> None:
    """The default family draws what the paper's rule always drew: a box within +-jitter of the
    point obstacle_drop below the start-EE/goal midpoint (or standing on the table)."""
    rng = np.random.default_rng(3)
    with Scene(CFG) as sc:
        for _ in range(10):
            setup = sample_setup(sc, rng, with_obstacle=True)
            centre = (sc.fk(setup.theta0)[0] + setup.goal_xyz) / 2 - [0, 0, CFG.obstacle_drop]
            off = setup.obstacle_xyz - centre
            assert np.all(np.abs(off[:2]) <= CFG.obstacle_jitter + 1e-12)
            assert off[2] <= CFG.obstacle_jitter + 1e-12
