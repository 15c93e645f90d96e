"""Kinematic and geometric queries on a static copy of the scene (FK, IK, collision, distances).

The copy lives in its own PyBullet client, so the queries can never disturb the simulation. Each
query sets all 7 joints first, so its answer depends only on its arguments and the placed poses.
"""

from __future__ import annotations

import numpy as np
import pybullet as pb

from neuroplan.codec import canonical_quat
from neuroplan.config import SceneConfig
from neuroplan.sim.sphere_bounds import SphereBounds
from neuroplan.sim.world import ARM_JOINTS, MAGNET_LINK, PARKED_XYZ, World, build_robot_only, build_world
from neuroplan.sim.wrist import wrist_certificate

# Contact points within this signed distance (m) count as touching; the manifold also keeps
# not-yet-touching points (distance > 0), which must not count.
TOUCH_TOL = 0.0
# m: the collision balls prove the robot off the table only this far above it (GJK's tolerance).
TABLE_SLACK = 1e-4
# Range (m) of the obstacle-distance query; farther than this reads as ``inf``.
DISTANCE_RANGE = 5.0
# Points per link on the chain of link frames (base top, joint origins, EE point): every one lies
# inside the robot's collision geometry (tests/unit/sim/test_sim_queries.py checks it), so a box within
# ``clearance`` of one of them is certainly within ``clearance`` of the robot.
AXIS_POINTS_PER_LINK = 5
BASE_TOP = (0.0, 0.0, 0.1575)  # joint-1 origin in the base frame (kuka_iiwa/model.urdf)
IK_ROUNDS = 4  # pybullet IK restarts from its own result; a few rounds remove its residual
IK_ITERATIONS = 200
ID_QUAT = (0.0, 0.0, 0.0, 1.0)


def place(
    world: World,
    goal_xyz: np.ndarray,
    goal_quat: np.ndarray,
    obs_xyz: np.ndarray | None,
    obs_quat: np.ndarray | None,
) -> None:
    """Move the cube and the obstacle of ``world``; a missing obstacle (None) is parked far away."""
    cid = world.cid
    pb.resetBasePositionAndOrientation(world.cube, goal_xyz, goal_quat, physicsClientId=cid)
    pb.resetBaseVelocity(world.cube, (0, 0, 0), (0, 0, 0), physicsClientId=cid)
    if obs_xyz is None:
        pb.resetBasePositionAndOrientation(world.obstacle, PARKED_XYZ, ID_QUAT, physicsClientId=cid)
    else:
        pb.resetBasePositionAndOrientation(world.obstacle, obs_xyz, obs_quat, physicsClientId=cid)


def quat_angle(q1: np.ndarray, q2: np.ndarray) -> float:
    """Geodesic angle (rad) between two unit quaternions (4,)."""
    return float(2.0 * np.arccos(np.clip(abs(float(np.dot(q1, q2))), 0.0, 1.0)))


def yaw_box_distance(
    points: np.ndarray, box_xyz: np.ndarray, yaw: np.ndarray, half_extents: np.ndarray
) -> np.ndarray:
    """(B,) smallest Euclidean distance (m) of ``points`` (N, 3) to each of B solid boxes (0 inside).

    Box b is centred at ``box_xyz[b]`` (B, 3), rotated by ``yaw[b]`` (B,) rad about world z, with
    ``half_extents`` (3,) along its own axes.
    """
    pts = np.asarray(points, dtype=np.float64)
    c, s = np.cos(yaw)[:, None], np.sin(yaw)[:, None]  # (B, 1)
    dx = pts[None, :, 0] - box_xyz[:, 0, None]  # (B, N)
    dy = pts[None, :, 1] - box_xyz[:, 1, None]
    ex = np.maximum(np.abs(c * dx + s * dy) - half_extents[0], 0.0)
    ey = np.maximum(np.abs(c * dy - s * dx) - half_extents[1], 0.0)
    ez = np.maximum(np.abs(pts[None, :, 2] - box_xyz[:, 2, None]) - half_extents[2], 0.0)
    return np.sqrt((ex * ex + ey * ey + ez * ez).min(axis=1))


class QueryWorld:
    """Static (no gravity, mass-0 cube) copy of the scene used only for queries."""

    def __init__(self, cfg: SceneConfig) -> None:
        self.cfg = cfg
        self._world = build_world(cfg, pb.DIRECT, dynamic=False)
        self.lower, self.upper = self._world.lower, self._world.upper
        self.has_obstacle = False
        self.bounds = SphereBounds(cfg)
        self._box: tuple[np.ndarray, np.ndarray] | None = None  # placed obstacle pose
        self._box_frame: np.ndarray | None = None  # its (4, 4) inverse, made on first use
        self._theta_key: bytes | None = None  # the joints last set (bytes of the float64 array)
        self._cube_half = np.full(3, cfg.cube_size / 2.0)
        xyz, quat = pb.getBasePositionAndOrientation(self._world.cube, physicsClientId=self._world.cid)
        self._cube = (np.array(xyz), np.array(quat))  # its placed pose
        self._cube_frame: np.ndarray | None = None
        self._stale = False  # placed poses (self._cube, self._box) not yet given to PyBullet
        self._self_cid, self._self_robot = build_robot_only(cfg)  # for self_contact alone
        self._wrist = wrist_certificate(cfg)

    def close(self) -> None:
        pb.disconnect(physicsClientId=self._world.cid)
        pb.disconnect(physicsClientId=self._self_cid)

    def place(
        self,
        goal_xyz: np.ndarray,
        goal_quat: np.ndarray,
        obs_xyz: np.ndarray | None,
        obs_quat: np.ndarray | None,
    ) -> None:
        """Cube pose (3,)+(4,) and obstacle pose (or None) of the query copy.

        PyBullet gets them from the next query that reads poses (:attr:`world`): sampling places a
        cube for every goal draw and restores the loaded setup just before the next one is loaded,
        and most of those placements are never asked about. A query's answer depends only on the
        poses at query time, so the answers are the same as with every placement made at once.
        Code that calls PyBullet itself reads :attr:`world` after placing, not before.
        """
        self._note_obstacle(obs_xyz, obs_quat)
        self._cube = (np.array(goal_xyz, dtype=np.float64), np.array(goal_quat, dtype=np.float64))
        self._cube_frame = None
        self._stale = True

    def move_obstacle(self, obs_xyz: np.ndarray, obs_quat: np.ndarray) -> None:
        """Obstacle pose (3,)+(4,) of the query copy; the cube stays where it is (lazily, as ``place``)."""
        self._note_obstacle(obs_xyz, obs_quat)
        self._stale = True

    @property
    def world(self) -> World:
        """The query copy's PyBullet bodies, with the placed poses applied."""
        if self._stale:
            box = (None, None) if self._box is None else self._box
            place(self._world, *self._cube, *box)
            self._stale = False
        return self._world

    def _note_obstacle(self, obs_xyz: np.ndarray | None, obs_quat: np.ndarray | None) -> None:
        self.has_obstacle = obs_xyz is not None
        # Most placements are never asked for verdicts: the box frame is made on first use only.
        self._box = None if obs_xyz is None else (np.array(obs_xyz), np.array(obs_quat))
        self._box_frame = None

    def obstacle_verdicts(self, thetas: np.ndarray, margin: float) -> np.ndarray:
        """(N,) sphere verdicts (:mod:`~neuroplan.sim.sphere_bounds`) of ``thetas`` (N, 7) against the
        placed obstacle: +1 farther than ``margin`` (m), -1 within it, 0 unknown; all +1 without one."""
        if self._box is None:
            return np.ones(len(thetas), dtype=np.int8)
        if self._box_frame is None:
            self._box_frame = self.bounds.box_frame(*self._box)
        return self.bounds.box_verdicts(thetas, self._box_frame, margin)

    def cube_verdict(self, theta: np.ndarray, margin: float) -> int:
        """Sphere verdict of ``theta`` (7,) against the placed cube: +1 farther than ``margin`` (m)
        for sure. -1 is not trusted for the cube: a 5 cm box's rounded corners (Bullet's margin is a
        tenth of its half size) can exceed the inner buffer; the far side needs no buffer."""
        if self._cube_frame is None:
            self._cube_frame = self.bounds.box_frame(*self._cube)
        return int(self.bounds.box_verdicts(theta[None], self._cube_frame, margin, half=self._cube_half)[0])

    def set_theta(self, theta: np.ndarray) -> None:
        """Joints of the query copy to ``theta`` (7,)."""
        theta = np.asarray(theta, dtype=np.float64)
        key = theta.tobytes()
        # Queries often follow each other at one configuration (FK, then collision, then cube
        # distance); resetting to the very same joints would change nothing, and costs ~10 us.
        if key == self._theta_key:
            return
        w = self._world
        pb.resetJointStatesMultiDof(w.robot, ARM_JOINTS, theta.reshape(-1, 1).tolist(), physicsClientId=w.cid)
        self._theta_key = key

    def axis_points(self, theta: np.ndarray) -> np.ndarray:
        """(M, 3) points along the robot's link-frame chain at ``theta`` (7,), all inside the robot."""
        w = self._world
        self.set_theta(theta)
        states = pb.getLinkStates(
            w.robot, range(MAGNET_LINK + 1), computeForwardKinematics=1, physicsClientId=w.cid
        )
        chain = np.array([BASE_TOP] + [st[4] for st in states], dtype=np.float64)  # (9, 3)
        t = np.linspace(0.0, 1.0, AXIS_POINTS_PER_LINK, endpoint=False)[None, :, None]
        inner = chain[:-1, None, :] + t * (chain[1:] - chain[:-1])[:, None, :]
        return np.concatenate([inner.reshape(-1, 3), chain[-1:]])

    def fk(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """EE point (3,) and flange quaternion xyzw (4,, w >= 0) at ``theta`` (7,)."""
        self.set_theta(theta)
        w = self._world
        ls = pb.getLinkState(w.robot, MAGNET_LINK, computeForwardKinematics=1, physicsClientId=w.cid)
        return np.array(ls[4], dtype=np.float64), canonical_quat(ls[5])

    def ik(
        self, xyz: np.ndarray, quat: np.ndarray | None, seed: np.ndarray, tol: float, rot_tol: float
    ) -> np.ndarray | None:
        """IK of the magnet link frame (= EE point) from ``seed`` (7,), verified by FK; None if off."""
        w = self._world
        kwargs = {
            "lowerLimits": self.lower.tolist(),
            "upperLimits": self.upper.tolist(),
            "jointRanges": (self.upper - self.lower).tolist(),
            "restPoses": seed.tolist(),
            "maxNumIterations": IK_ITERATIONS,
            "residualThreshold": 1e-6,
            "physicsClientId": w.cid,
        }
        target_q = None if quat is None else canonical_quat(quat)
        if target_q is not None:
            kwargs["targetOrientation"] = target_q.tolist()
        target = np.asarray(xyz, dtype=np.float64)
        theta, best, best_err = seed, None, np.inf
        for _ in range(IK_ROUNDS):
            self.set_theta(theta)  # pybullet IK starts from the body's current joints
            sol = pb.calculateInverseKinematics(w.robot, MAGNET_LINK, target.tolist(), **kwargs)
            self._theta_key = None  # whatever the solver left in the joints, the next set resets them
            theta = np.clip(np.asarray(sol[: len(ARM_JOINTS)], dtype=np.float64), self.lower, self.upper)
            pos, q = self.fk(theta)
            err = float(np.linalg.norm(pos - target))
            rot = 0.0 if target_q is None else quat_angle(q, target_q)
            if rot <= rot_tol and err < best_err:
                best, best_err = theta, err
            if best_err < 1e-4:
                break
        return best if best is not None and best_err <= tol else None

    def self_contact(self, theta: np.ndarray) -> bool:
        """Whether two non-adjacent robot links touch at ``theta`` (7,)."""
        cid, robot = self._self_cid, self._self_robot
        theta = np.asarray(theta, dtype=np.float64)
        if self.bounds.self_apart(theta) and self._wrist.clear(theta):
            return False  # every pair PyBullet checks is proven apart (~9 in 10 configurations)
        pb.resetJointStatesMultiDof(robot, ARM_JOINTS, theta.reshape(-1, 1).tolist(), physicsClientId=cid)
        pb.performCollisionDetection(physicsClientId=cid)
        pts = pb.getContactPoints(bodyA=robot, bodyB=robot, physicsClientId=cid)
        return any(pt[8] <= TOUCH_TOL for pt in pts)

    def _near_box(self, clearance: float | None = None) -> bool:
        """Whether the robot, as currently set, is within ``clearance`` (default: the scene's) of the
        obstacle (False if none)."""
        w = self.world
        dist = self.cfg.clearance if clearance is None else clearance
        return self.has_obstacle and bool(
            pb.getClosestPoints(w.robot, w.obstacle, dist, physicsClientId=w.cid)
        )

    def clear_of_obstacle(self, theta: np.ndarray, clearance: float | None = None) -> bool:
        """Whether the robot at ``theta`` (7,) is farther than ``clearance`` (default: the scene's)
        from the obstacle (or there is none)."""
        if not self.has_obstacle:
            return True
        self.set_theta(theta)
        return not self._near_box(clearance)

    def collision_free(self, theta: np.ndarray, clearance: float | None = None) -> bool:
        """Obstacle distance > ``clearance`` (default: the scene's), no robot link (base excepted) on
        the table, no self contact."""
        theta = np.asarray(theta, dtype=np.float64)
        if self.has_obstacle:  # the box first: the likeliest rejection; the balls settle most
            margin = self.cfg.clearance if clearance is None else clearance
            verdict = self.obstacle_verdicts(theta[None], margin)[0]
            if verdict < 0 or (verdict == 0 and not self.clear_of_obstacle(theta, margin)):
                return False
        if self.bounds.lowest_ball(theta) > TABLE_SLACK:
            # Surely off the table: only self contact is left, and the robot-only client answers it
            # without the cube's and the table's manifolds.
            return not self.self_contact(theta)
        w = self.world  # with the placed poses: the contact search sees the cube and the box too
        cid, robot = w.cid, w.robot
        self.set_theta(theta)
        pb.performCollisionDetection(physicsClientId=cid)
        for pt in pb.getContactPoints(bodyA=robot, physicsClientId=cid):
            if pt[8] > TOUCH_TOL:
                continue
            a, b = pt[1], pt[2]
            if a == b:
                return False
            other, link = (b, pt[3]) if a == robot else (a, pt[4])
            if other == w.plane and link != -1:
                return False
        return True

    def obstacle_distance(self, theta: np.ndarray) -> float:
        """Minimum robot-obstacle signed distance (m); negative = penetration, inf = no obstacle."""
        if not self.has_obstacle:
            return float("inf")
        w = self.world
        self.set_theta(theta)
        pts = pb.getClosestPoints(w.robot, w.obstacle, DISTANCE_RANGE, physicsClientId=w.cid)
        return min((pt[8] for pt in pts), default=float("inf"))

    def penetrates(self, theta: np.ndarray) -> bool:
        """Whether the robot at ``theta`` (7,) touches or penetrates the obstacle (distance <= 0).

        Same answer as ``obstacle_distance(theta) <= 0`` at a fraction of the cost: a zero query
        range lets the broadphase drop every link pair that is apart.
        """
        if not self.has_obstacle:
            return False
        w = self.world
        self.set_theta(theta)
        pts = pb.getClosestPoints(w.robot, w.obstacle, 0.0, physicsClientId=w.cid)
        return any(pt[8] <= 0.0 for pt in pts)

    def cube_distance(self, theta: np.ndarray, limit: float) -> float:
        """Robot-cube distance (m) at ``theta``, capped at ``limit``."""
        w = self.world
        self.set_theta(theta)
        pts = pb.getClosestPoints(w.robot, w.cube, limit, physicsClientId=w.cid)
        return min((pt[8] for pt in pts), default=limit)

    def box_cube_distance(self, limit: float) -> float:
        """Obstacle-cube distance (m), capped at ``limit``."""
        w = self.world
        pts = pb.getClosestPoints(w.obstacle, w.cube, limit, physicsClientId=w.cid)
        return min((pt[8] for pt in pts), default=limit)
