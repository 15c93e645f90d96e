"""Random scene setups (SPEC §2): goal cube, goal configuration, start configuration, obstacle.

Every random number comes from the ``rng`` passed in, drawn in a fixed order, and every check is a
deterministic query on the scene's static query copy -- so the same seed gives the same
:class:`~neuroplan.sim.scene.Setup`, bit for bit, whatever the scene did before.
"""

from __future__ import annotations

import math

import numpy as np

from neuroplan.errors import NeuroplanError
from neuroplan.seeding import uniform
from neuroplan.sim.collision_check import quat_rows
from neuroplan.sim.queries import quat_angle
from neuroplan.sim.scene import Scene, Setup
from neuroplan.sim.world import tool_offset

# EE point above the cube's top face at the goal (m): inside magnet_radius of the cube centre
# (cube_size / 2 + 0.01 = 0.035 m for the reference 5 cm cube) without touching the cube.
GOAL_HOVER = 0.01
GOAL_IK_TOL = 0.003  # m
GOAL_ROT_TOL = 0.05  # rad, magnet axis vs straight down
# Planar chain of kuka_iiwa/model.urdf with joints 3, 5, 7 at zero (joint origins, m).
SHOULDER_Z = 0.1575 + 0.2025  # base to the joint-2 axis
UPPER_ARM = 0.2045 + 0.2155  # joint 2 to joint 4
FOREARM = 0.1845 + 0.2155  # joint 4 to joint 6
WRIST_TO_FLANGE = 0.081  # joint 6 to the link-7 frame
JOINT_2_4_6_LIMIT = 2.094  # rad (URDF: +-2.0944)
# Start configurations are drawn within this many radians of theta_goal per joint (and the joint
# limits): an expert then needs at most ~START_SPREAD / dq_max steps per joint, which keeps expert
# trajectories inside max_states (52) with room for a detour around the obstacle.
START_SPREAD = 1.2
START_MIN_GOAL_DIST = 0.2  # m, start EE point to cube centre: no trivial queries
START_CUBE_CLEARANCE = 0.05  # m, start arm to cube
OBSTACLE_CUBE_MARGIN = 0.03  # m, box to cube: the cube stays graspable and never overlaps
START_ATTEMPTS = 200
OBSTACLE_ATTEMPTS = 40
PREFILTER_SLACK = 1e-4  # m: the sphere prefilter settles only boxes clearly off the clearance
# m (and rad): the sphere model's FK (within ~2e-7 of PyBullet's) settles only clear-cut checks.
FK_PREFILTER_SLACK = 1e-5
SETUP_ATTEMPTS = 60
# The "anywhere" family (docs/DECISIONS.md, "Scene families"): the box centre sits on the EE path of
# the straight joint line at a uniform fraction ANYWHERE_ALONG of the way, then moves across that way
# (horizontally, +-ANYWHERE_ACROSS), along it (+-ANYWHERE_ALONG_JITTER) and up or down
# (ANYWHERE_VERTICAL, relative to the EE point). Start and goal leave its place open, and a box that
# straddles the path's own height blocks the straight line in most setups.
ANYWHERE_ALONG = (0.2, 0.8)
ANYWHERE_ACROSS = 0.10  # m
ANYWHERE_ALONG_JITTER = 0.05  # m
ANYWHERE_VERTICAL = (-0.12, 0.12)  # m


def yaw_quat(yaw: float) -> np.ndarray:
    """(4,) xyzw rotation by ``yaw`` (rad) about world z."""
    return np.array([0.0, 0.0, np.sin(yaw / 2.0), np.cos(yaw / 2.0)])


def down_quat(yaw: float) -> np.ndarray:
    """(4,) xyzw flange orientation with its z axis (the magnet axis) pointing straight down.

    ``yaw_quat(yaw) * Ry(pi)``: the flange x axis points back toward the base for a goal at
    azimuth ``yaw``, which is what :func:`reach_down_ik` gives (joint 7 at 0, no wrist twist).
    """
    return np.array([-np.sin(yaw / 2.0), np.cos(yaw / 2.0), 0.0, 0.0])


def reach_down_ik(target: np.ndarray, flange_to_ee: float) -> np.ndarray | None:
    """(7,) closed-form configuration with the EE point at ``target`` (3,) and the magnet straight down.

    With joints 3, 5 and 7 at zero the iiwa is a planar 3R arm in the vertical plane at azimuth
    ``theta_1`` (every link offset of ``kuka_iiwa/model.urdf`` lies along its link); pointing the
    tool down fixes the third link, leaving the two-link elbow-up triangle. ``flange_to_ee`` (m):
    link-7 frame to the EE point along the tool axis (:func:`~neuroplan.sim.world.tool_offset`).
    None if out of reach or beyond the joint limits.
    """
    x, y, z = (float(v) for v in target)
    wx = float(np.hypot(x, y))
    wz = z + WRIST_TO_FLANGE + flange_to_ee - SHOULDER_Z  # wrist centre relative to the shoulder
    cos_elbow = (wx * wx + wz * wz - UPPER_ARM**2 - FOREARM**2) / (2.0 * UPPER_ARM * FOREARM)
    if abs(cos_elbow) > 1.0:
        return None
    elbow = float(np.arccos(cos_elbow))  # > 0: elbow up
    inner = np.arctan2(FOREARM * np.sin(elbow), UPPER_ARM + FOREARM * np.cos(elbow))
    upper = float(np.arctan2(wx, wz) - inner)
    # Link directions from vertical are theta_2, theta_2 - theta_4 and theta_2 - theta_4 + theta_6.
    wrist = float(np.pi - upper - elbow)
    if max(abs(upper), elbow, abs(wrist)) > JOINT_2_4_6_LIMIT:  # elbow >= 0
        return None
    return np.array([np.arctan2(y, x), upper, 0.0, -elbow, 0.0, wrist, 0.0])


def goal_configuration(scene: Scene, goal_xyz: np.ndarray) -> np.ndarray | None:
    """(7,) configuration with the EE point ``GOAL_HOVER`` above the top of the cube centred at
    ``goal_xyz`` (3,), magnet straight down, collision-agnostic; None if unreachable.

    Closed form (:func:`reach_down_ik`), checked by the simulator's FK: position within
    ``GOAL_IK_TOL``, magnet axis within ``GOAL_ROT_TOL`` of straight down, EE point inside
    ``magnet_radius`` of the cube centre.
    """
    cfg = scene.cfg
    goal_xyz = np.asarray(goal_xyz, dtype=np.float64)
    target = goal_xyz + np.array([0.0, 0.0, cfg.cube_size / 2.0 + GOAL_HOVER])
    theta_goal = reach_down_ik(target, tool_offset(cfg))
    if theta_goal is None:
        return None
    if _surely_on_target(scene, theta_goal, target, goal_xyz):
        return theta_goal  # what PyBullet's FK below would say, as the closed form nearly always is
    ee, q = scene.fk(theta_goal)
    if np.linalg.norm(ee - target) > GOAL_IK_TOL or quat_angle(q, down_quat(theta_goal[0])) > GOAL_ROT_TOL:
        return None
    return theta_goal if np.linalg.norm(ee - goal_xyz) <= cfg.magnet_radius else None


def _surely_on_target(scene: Scene, theta_goal: np.ndarray, target: np.ndarray, goal_xyz: np.ndarray) -> bool:
    """Whether the compiled FK passes :func:`goal_configuration`'s three checks by more than its own
    error (~2e-7): then PyBullet's FK passes them too. Plain floats: 5.5 us a call, 12 us with arrays."""
    frame = scene._ee_estimate(theta_goal).tolist()
    ee = [frame[0][3], frame[1][3], frame[2][3]]
    down = quat_rows(*down_quat(float(theta_goal[0])).tolist())
    # Rotation angle a between the flange and straight down: trace(R_down^T R) = 1 + 2 cos(a).
    trace = sum(down[r][c] * frame[r][c] for r in range(3) for c in range(3))
    return bool(
        math.dist(ee, target.tolist()) < GOAL_IK_TOL - FK_PREFILTER_SLACK
        and (trace - 1.0) / 2.0 > math.cos(GOAL_ROT_TOL - FK_PREFILTER_SLACK)
        and math.dist(ee, goal_xyz.tolist()) < scene.cfg.magnet_radius - FK_PREFILTER_SLACK
    )


def _sample_goal(scene: Scene, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """Cube pose and theta_goal above it, or None if IK fails."""
    cfg = scene.cfg
    radius = uniform(rng, cfg.goal_radius[0], cfg.goal_radius[1])
    azimuth = uniform(rng, -cfg.goal_azimuth, cfg.goal_azimuth)
    yaw = uniform(rng, -np.pi, np.pi)
    goal_xyz = np.array([radius * np.cos(azimuth), radius * np.sin(azimuth), cfg.cube_size / 2.0])
    theta_goal = goal_configuration(scene, goal_xyz)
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
    h_lo, h_hi = cfg.start_ee_height
    span = hi - lo
    for _ in range(START_ATTEMPTS):
        # = rng.uniform(lo, hi), the same doubles: numpy's uniform computes low + (high - low) * U
        # from the same stream, and its array-bounds path costs 8 us against 1 us here.
        theta0 = lo + span * rng.random(7)
        # Most draws break the height or distance rule: the compiled FK settles those without
        # PyBullet (the same decisions), which then answers for the rest exactly.
        guess = scene._ee_estimate(theta0)[:3, 3]
        if not h_lo - FK_PREFILTER_SLACK <= guess[2] <= h_hi + FK_PREFILTER_SLACK:
            continue
        if np.linalg.norm(guess - goal_xyz) < START_MIN_GOAL_DIST - FK_PREFILTER_SLACK:
            continue
        ee, _ = scene.fk(theta0)
        if not h_lo <= ee[2] <= h_hi:
            continue
        if np.linalg.norm(ee - goal_xyz) < START_MIN_GOAL_DIST:
            continue
        if not scene.collision_free(theta0):
            continue
        if (
            not scene._surely_clear_of_cube(theta0, START_CUBE_CLEARANCE)
            and scene._cube_distance(theta0, START_CUBE_CLEARANCE) < START_CUBE_CLEARANCE
        ):
            continue
        return theta0, ee
    return None


def _sample_obstacle(
    scene: Scene,
    rng: np.random.Generator,
    start_ee: np.ndarray,
    goal_xyz: np.ndarray,
    theta0: np.ndarray,
    theta_goal: np.ndarray,
) -> tuple[np.ndarray, np.ndarray] | None:
    """Box pose by ``scene.cfg.obstacle_placement`` keeping start, goal and cube clear, or None."""
    cfg = scene.cfg
    half = np.asarray(cfg.obstacle_size, dtype=np.float64) / 2.0
    # All draws at once, then the collision spheres of the arm at the goal (where ~9 in 10 draws hit
    # it) and at the start settle most draws without PyBullet: within clearance for sure (rejected)
    # or beyond it for sure (no query). The decisions are the same as querying every draw.
    n = OBSTACLE_ATTEMPTS
    xyz = PLACEMENTS[cfg.obstacle_placement](scene, rng, start_ee, goal_xyz, theta0, theta_goal, n)
    xyz[:, 2] = np.maximum(xyz[:, 2], half[2])  # the box stands on (or floats above) the table
    yaw = rng.uniform(-np.pi, np.pi, size=n)
    goal_ok = scene._yaw_box_verdicts(theta_goal, xyz, yaw, cfg.clearance, PREFILTER_SLACK)
    start_ok = np.full(n, -1, dtype=np.int8)  # asked only for the draws the goal leaves in play
    live = np.flatnonzero(goal_ok >= 0)
    start_ok[live] = scene._yaw_box_verdicts(theta0, xyz[live], yaw[live], cfg.clearance, PREFILTER_SLACK)
    for k in np.flatnonzero(start_ok >= 0):
        quat = yaw_quat(yaw[k])
        scene._move_query_obstacle(xyz[k], quat)
        # Table and self contact of both configurations were checked without the box; only the box
        # is new. Most likely rejection first: the arm reaching down to the cube.
        if not (goal_ok[k] > 0 or scene.clear_of_obstacle(theta_goal)):
            continue
        if not (start_ok[k] > 0 or scene.clear_of_obstacle(theta0)):
            continue
        if scene._box_cube_distance(OBSTACLE_CUBE_MARGIN) >= OBSTACLE_CUBE_MARGIN:
            return xyz[k].copy(), quat
    return None


def _midpoint_centres(
    scene: Scene,
    rng: np.random.Generator,
    start_ee: np.ndarray,
    goal_xyz: np.ndarray,
    _theta0: np.ndarray,
    _theta_goal: np.ndarray,
    n: int,
) -> np.ndarray:
    """(n, 3) box centres: ``obstacle_drop`` below the start-EE/goal midpoint, +-``obstacle_jitter``
    per axis (the paper's rule)."""
    cfg = scene.cfg
    centre = (start_ee + goal_xyz) / 2.0 - np.array([0.0, 0.0, cfg.obstacle_drop])
    return centre + rng.uniform(-cfg.obstacle_jitter, cfg.obstacle_jitter, size=(n, 3))


def _anywhere_centres(
    scene: Scene,
    rng: np.random.Generator,
    start_ee: np.ndarray,
    goal_xyz: np.ndarray,
    theta0: np.ndarray,
    theta_goal: np.ndarray,
    n: int,
) -> np.ndarray:
    """(n, 3) box centres on and around the straight joint line's EE path (the ANYWHERE_* rule)."""
    t = rng.uniform(ANYWHERE_ALONG[0], ANYWHERE_ALONG[1], size=n)
    offset = rng.uniform(-1.0, 1.0, size=(n, 3))
    on_path = np.array([scene._ee_estimate(theta0 + f * (theta_goal - theta0))[:3, 3] for f in t])
    way = goal_xyz[:2] - start_ee[:2]
    along = way / max(float(np.linalg.norm(way)), 1e-9)  # horizontal unit vector, start -> goal
    across = np.array([-along[1], along[0]])
    lo, hi = ANYWHERE_VERTICAL
    centres = on_path.copy()
    centres[:, :2] += np.outer(offset[:, 0] * ANYWHERE_ALONG_JITTER, along)
    centres[:, :2] += np.outer(offset[:, 1] * ANYWHERE_ACROSS, across)
    centres[:, 2] += (lo + hi) / 2.0 + offset[:, 2] * (hi - lo) / 2.0
    return centres


# Obstacle placement rules by SceneConfig.obstacle_placement: (scene, rng, start EE (3,), goal (3,),
# theta0 (7,), theta_goal (7,), n) -> (n, 3) candidate box centres, drawn from rng in a fixed order.
PLACEMENTS = {"midpoint": _midpoint_centres, "anywhere": _anywhere_centres}


def sample_setup(scene: Scene, rng: np.random.Generator, with_obstacle: bool) -> Setup:
    """Draw a valid random setup; raises :class:`NeuroplanError` after bounded retries.

    The simulation client is not touched; the query copy is restored to the loaded setup on return.
    """
    try:
        for _ in range(SETUP_ATTEMPTS):
            goal = _sample_goal(scene, rng)  # kinematics only: whatever the query copy holds
            if goal is None:
                continue
            goal_xyz, goal_quat, theta_goal = goal
            scene._set_query_scene(goal_xyz, goal_quat, None, None)
            if not scene.collision_free(theta_goal):  # table or self contact; the box comes later
                continue
            start = _sample_start(scene, rng, theta_goal, goal_xyz)
            if start is None:
                continue
            theta0, start_ee = start
            obs_xyz = obs_quat = None
            if with_obstacle:
                obstacle = _sample_obstacle(scene, rng, start_ee, goal_xyz, theta0, theta_goal)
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
