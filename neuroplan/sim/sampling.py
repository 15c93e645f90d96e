"""Random scene setups (SPEC §2): goal cube, goal configuration, start configuration, obstacle.

Every random number comes from the ``rng`` passed in, drawn in a fixed order, and every check is a
deterministic query on the scene's static query copy -- so the same seed gives the same
:class:`~neuroplan.sim.scene.Setup`, bit for bit, whatever the scene did before.
"""

from __future__ import annotations

import numpy as np

from neuroplan.errors import NeuroplanError
from neuroplan.sim.scene import Scene, Setup

# EE point above the cube's top face at the goal (m): inside magnet_radius of the cube centre
# (cube_size / 2 + 0.01 = 0.035 m for the reference 5 cm cube) without touching the cube.
GOAL_HOVER = 0.01
GOAL_IK_TOL = 0.003  # m
GOAL_ROT_TOL = 0.05  # rad, magnet axis vs straight down
# Start configurations are drawn within this many radians of theta_goal per joint (and the joint
# limits): an expert then needs at most ~START_SPREAD / dq_max steps per joint, which keeps expert
# trajectories inside max_states (52) with room for a detour around the obstacle.
START_SPREAD = 1.2
START_MIN_GOAL_DIST = 0.2  # m, start EE point to cube centre: no trivial queries
START_CUBE_CLEARANCE = 0.05  # m, start arm to cube
OBSTACLE_CUBE_MARGIN = 0.03  # m, box to cube: the cube stays graspable and never overlaps
START_ATTEMPTS = 200
OBSTACLE_ATTEMPTS = 40
SETUP_ATTEMPTS = 60


def yaw_quat(yaw: float) -> np.ndarray:
    """(4,) xyzw rotation by ``yaw`` (rad) about world z."""
    return np.array([0.0, 0.0, np.sin(yaw / 2.0), np.cos(yaw / 2.0)])


def down_quat(yaw: float) -> np.ndarray:
    """(4,) xyzw flange orientation with its z axis (the magnet axis) pointing straight down.

    ``yaw_quat(yaw) * Ry(pi)``: the flange x axis points back toward the base for a goal at
    azimuth ``yaw``, which is what :func:`goal_rest_pose` gives with joint 7 at 0 (no wrist twist).
    """
    return np.array([-np.sin(yaw / 2.0), np.cos(yaw / 2.0), 0.0, 0.0])


def goal_rest_pose(azimuth: float) -> np.ndarray:
    """(7,) elbow-up reach-down posture facing ``azimuth``: IK seed and null-space rest pose."""
    return np.array([azimuth, 0.7, 0.0, -1.4, 0.0, 1.0, 0.0])


def goal_configuration(scene: Scene, goal_xyz: np.ndarray, azimuth: float | None = None) -> np.ndarray | None:
    """(7,) collision-agnostic IK with the EE point ``GOAL_HOVER`` above the top of the cube centred at
    ``goal_xyz`` (3,), magnet straight down; None if IK fails or the EE point is outside
    ``magnet_radius`` of the cube centre. ``azimuth`` defaults to the cube's direction from the base."""
    cfg = scene.cfg
    goal_xyz = np.asarray(goal_xyz, dtype=np.float64)
    if azimuth is None:
        azimuth = float(np.arctan2(goal_xyz[1], goal_xyz[0]))
    target = goal_xyz + np.array([0.0, 0.0, cfg.cube_size / 2.0 + GOAL_HOVER])
    theta_goal = scene.ik(
        target, down_quat(azimuth), seed_theta=goal_rest_pose(azimuth), tol=GOAL_IK_TOL, rot_tol=GOAL_ROT_TOL
    )
    if theta_goal is None:
        return None
    ee, _ = scene.fk(theta_goal)
    return theta_goal if np.linalg.norm(ee - goal_xyz) <= cfg.magnet_radius else None


def _sample_goal(scene: Scene, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """Cube pose and theta_goal above it, or None if IK fails."""
    cfg = scene.cfg
    radius = rng.uniform(cfg.goal_radius[0], cfg.goal_radius[1])
    azimuth = rng.uniform(-cfg.goal_azimuth, cfg.goal_azimuth)
    yaw = rng.uniform(-np.pi, np.pi)
    goal_xyz = np.array([radius * np.cos(azimuth), radius * np.sin(azimuth), cfg.cube_size / 2.0])
    theta_goal = goal_configuration(scene, goal_xyz, azimuth)
    if theta_goal is None:
        return None
    return goal_xyz, yaw_quat(yaw), theta_goal


def _sample_start(
    scene: Scene, rng: np.random.Generator, theta_goal: np.ndarray, goal_xyz: np.ndarray
) -> tuple[np.ndarray, np.ndarray] | None:
    """(theta0 (7,), start EE point (3,)) satisfying height, distance and clearance rules, or None."""
    cfg = scene.cfg
    lo = np.maximum(scene.lower, theta_goal - START_SPREAD)
    hi = np.minimum(scene.upper, theta_goal + START_SPREAD)
    for _ in range(START_ATTEMPTS):
        theta0 = rng.uniform(lo, hi)
        ee, _ = scene.fk(theta0)
        if not cfg.start_ee_height[0] <= ee[2] <= cfg.start_ee_height[1]:
            continue
        if np.linalg.norm(ee - goal_xyz) < START_MIN_GOAL_DIST:
            continue
        if not scene.collision_free(theta0):
            continue
        if scene._cube_distance(theta0, START_CUBE_CLEARANCE) < START_CUBE_CLEARANCE:
            continue
        return theta0, ee
    return None


def _sample_obstacle(
    scene: Scene,
    rng: np.random.Generator,
    start_ee: np.ndarray,
    goal_xyz: np.ndarray,
    goal_quat: np.ndarray,
    theta0: np.ndarray,
    theta_goal: np.ndarray,
) -> tuple[np.ndarray, np.ndarray] | None:
    """Box pose near the start-EE/goal midpoint keeping start, goal and cube clear, or None."""
    cfg = scene.cfg
    half_z = cfg.obstacle_size[2] / 2.0
    centre = (start_ee + goal_xyz) / 2.0 - np.array([0.0, 0.0, cfg.obstacle_drop])
    for _ in range(OBSTACLE_ATTEMPTS):
        xyz = centre + rng.uniform(-cfg.obstacle_jitter, cfg.obstacle_jitter, size=3)
        quat = yaw_quat(rng.uniform(-np.pi, np.pi))
        xyz[2] = max(xyz[2], half_z)  # the box stands on (or floats above) the table, never below it
        scene._set_query_scene(goal_xyz, goal_quat, xyz, quat)
        if scene._box_cube_distance(OBSTACLE_CUBE_MARGIN) < OBSTACLE_CUBE_MARGIN:
            continue
        if scene.collision_free(theta0) and scene.collision_free(theta_goal):
            return xyz, quat
    return None


def sample_setup(scene: Scene, rng: np.random.Generator, with_obstacle: bool) -> Setup:
    """Draw a valid random setup; raises :class:`NeuroplanError` after bounded retries.

    The simulation client is not touched; the query copy is restored to the loaded setup on return.
    """
    try:
        for _ in range(SETUP_ATTEMPTS):
            scene._set_query_scene(np.array([0.6, 0.0, scene.cfg.cube_size / 2.0]), yaw_quat(0.0), None, None)
            goal = _sample_goal(scene, rng)
            if goal is None:
                continue
            goal_xyz, goal_quat, theta_goal = goal
            scene._set_query_scene(goal_xyz, goal_quat, None, None)
            start = _sample_start(scene, rng, theta_goal, goal_xyz)
            if start is None:
                continue
            theta0, start_ee = start
            obs_xyz = obs_quat = None
            if with_obstacle:
                obstacle = _sample_obstacle(scene, rng, start_ee, goal_xyz, goal_quat, theta0, theta_goal)
                if obstacle is None:
                    continue
                obs_xyz, obs_quat = obstacle
            return Setup(theta0, goal_xyz, goal_quat, obs_xyz, obs_quat, theta_goal)
    finally:
        scene._restore_query_scene()
    raise NeuroplanError(
        f"could not sample a valid scene setup in {SETUP_ATTEMPTS} attempts; check the scene params "
        "(goal_radius, start_ee_height, obstacle_size)"
    )
