"""The simulated scene (SPEC §2): KUKA iiwa + magnet, goal cube, optional static box obstacle.

Each :class:`Scene` owns **two** PyBullet DIRECT clients:

* the *simulation* client, which is only ever advanced by :meth:`Scene.step` and reset by
  :meth:`Scene.load_setup` / :meth:`Scene.reset_robot`;
* a static *query* copy (same robot, plane, cube and obstacle pose; no dynamics) used by :meth:`fk`,
  :meth:`ik`, :meth:`collision_free` and :meth:`obstacle_distance`. These queries therefore leave the
  simulation exactly as it was -- not even its contact cache is touched -- which keeps rollouts
  bit-for-bit reproducible however many planning queries run in between.

Self-collision is *reported* (checked in the query copy after every substep) but not simulated:
the simulated arm has no self-collision pairs, whose persistent contact caches would otherwise
survive resets. Obstacle, table and cube contacts are fully physical.

The magnet acts at the **end** of an env step, on the EE point reached by that step: the action that
moves the arm onto ``theta_goal`` with ``dmgt = +1`` yields :meth:`goal_state`.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass

import numpy as np
import pybullet as pb

from neuroplan.codec import STATE, canonical_quat, encode_state, has_obstacle
from neuroplan.config import SceneConfig
from neuroplan.sim.geometry import clamp
from neuroplan.sim.queries import ID_QUAT, TOUCH_TOL, QueryWorld, place
from neuroplan.sim.render import render_rgb
from neuroplan.sim.world import (
    ARM_JOINTS,
    FLANGE_LINK,
    MAGNET_LINK,
    build_world,
    flush_contacts,
    rest_cube_xyz,
)


@dataclass(frozen=True, eq=False)
class Setup:
    """One scene: start, goal cube, obstacle (or none) and the goal configuration."""

    theta0: np.ndarray  # (7,) start configuration, collision-free
    goal_xyz: np.ndarray  # (3,) cube centre (z = cube_size / 2)
    goal_quat: np.ndarray  # (4,) xyzw, yaw only
    obstacle_xyz: np.ndarray | None  # (3,) box centre; None = no obstacle
    obstacle_quat: np.ndarray | None  # (4,) xyzw
    theta_goal: np.ndarray  # (7,) collision-free, EE point just above the cube's top face

    @property
    def has_obstacle(self) -> bool:
        return self.obstacle_xyz is not None

    @staticmethod
    def from_state(s0: np.ndarray, theta_goal: np.ndarray) -> Setup:
        """Rebuild a setup from a (29,) start state and the (7,) goal configuration."""
        s0 = np.asarray(s0, dtype=np.float64)
        obstacle = bool(has_obstacle(s0))
        return Setup(
            theta0=s0[STATE["theta"].slice].copy(),
            goal_xyz=s0[STATE["g_xyz"].slice].copy(),
            goal_quat=s0[STATE["g_R"].slice].copy(),
            obstacle_xyz=s0[STATE["o_xyz"].slice].copy() if obstacle else None,
            obstacle_quat=s0[STATE["o_R"].slice].copy() if obstacle else None,
            theta_goal=np.asarray(theta_goal, dtype=np.float64).copy(),
        )


@dataclass(frozen=True)
class StepResult:
    """Outcome of one env step (``action_repeat`` physics steps)."""

    state: np.ndarray  # (29,) state after the step
    collided: bool  # robot (any link, magnet included) touched the obstacle in any substep
    table_contact: bool  # a robot link other than the base touched the plane in any substep
    self_collision: bool  # two non-adjacent robot links touched in any substep
    realised_dtheta: np.ndarray  # (7,) theta_{t+1} - theta_t


class Scene:
    """One simulated scene in its own PyBullet DIRECT client (see module docstring)."""

    def __init__(self, cfg: SceneConfig, gui: bool = False) -> None:
        self.cfg = cfg
        self._sim = build_world(cfg, pb.GUI if gui else pb.DIRECT, dynamic=True)
        self._qry = QueryWorld(cfg)
        self.lower: np.ndarray = self._sim.lower.copy()  # (7,) joint limits (rad)
        self.upper: np.ndarray = self._sim.upper.copy()
        self._n = len(ARM_JOINTS)
        self._zeros = [0.0] * self._n
        self._forces = [cfg.motor_force] * self._n
        self._kp = [cfg.position_gain] * self._n
        self._kd = [cfg.velocity_gain] * self._n
        # maxVelocity is not an argument of setJointMotorControlArray, but it persists per motor once set.
        for j in ARM_JOINTS:
            pb.setJointMotorControl2(
                self._sim.robot,
                j,
                pb.POSITION_CONTROL,
                targetPosition=0.0,
                force=cfg.motor_force,
                maxVelocity=cfg.max_velocity,
                positionGain=cfg.position_gain,
                velocityGain=cfg.velocity_gain,
                physicsClientId=self._sim.cid,
            )
        # Register the tool-cube filter pairs now (enabled): _attach/_release toggle them, and a pair
        # that exists steps contacts differently from one never set, which broke bit-for-bit replay
        # of a used scene against a fresh one.
        for link in (FLANGE_LINK, MAGNET_LINK):
            pb.setCollisionFilterPair(
                self._sim.robot, self._sim.cube, link, -1, 1, physicsClientId=self._sim.cid
            )
        self._constraint: int | None = None
        self._magnet_on = False
        self._obs_xyz: np.ndarray | None = None
        self._obs_quat: np.ndarray | None = None
        self._goal_xyz = rest_cube_xyz(cfg)
        self._goal_quat = np.array(ID_QUAT)
        self._theta = np.zeros(self._n)
        self._closed = False

    # ------------------------------------------------------------------ lifecycle
    def close(self) -> None:
        """Disconnect both PyBullet clients (idempotent)."""
        if not self._closed:
            pb.disconnect(physicsClientId=self._sim.cid)
            self._qry.close()
            self._closed = True

    def __enter__(self) -> Scene:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:
        with contextlib.suppress(Exception):  # interpreter shutdown: pybullet may already be gone
            self.close()

    # ------------------------------------------------------------------ setup
    def load_setup(self, setup: Setup) -> np.ndarray:
        """Place cube and obstacle (or none), robot at ``theta0``, magnet off; return the (29,) state."""
        self.place_setup(setup)
        return self.state()

    def place_setup(self, setup: Setup) -> None:
        """:meth:`load_setup` without reading the state back, for a caller that moves the robot next
        (a D2 transition would read it and throw it away: ~14 us, 1.5 % of the transition)."""
        sim = self._sim
        self._release()
        self._magnet_on = False
        # No contact/warm-starting state survives: a rollout never depends on what ran before.
        flush_contacts(sim)
        self._goal_xyz = np.asarray(setup.goal_xyz, dtype=np.float64).copy()
        self._goal_quat = canonical_quat(setup.goal_quat)
        if setup.obstacle_xyz is None:
            self._obs_xyz, self._obs_quat = None, None
        else:
            self._obs_xyz = np.asarray(setup.obstacle_xyz, dtype=np.float64).copy()
            self._obs_quat = canonical_quat(setup.obstacle_quat)
        place(sim, self._goal_xyz, self._goal_quat, self._obs_xyz, self._obs_quat)
        self._restore_query_scene()
        # Always through theta0, even when the caller resets the robot again next: the simulation
        # keeps state across joint resets, and skipping this one moved a D2 cube by 1e-6 m (once
        # in 60,000 transitions).
        self.reset_robot(setup.theta0)

    def _set_query_scene(
        self,
        goal_xyz: np.ndarray,
        goal_quat: np.ndarray,
        obs_xyz: np.ndarray | None,
        obs_quat: np.ndarray | None,
    ) -> None:
        """Move the query copy only (used by sampling; :meth:`_restore_query_scene` undoes it)."""
        self._qry.place(goal_xyz, goal_quat, obs_xyz, obs_quat)

    def _restore_query_scene(self) -> None:
        self._set_query_scene(self._goal_xyz, self._goal_quat, self._obs_xyz, self._obs_quat)

    def reset_robot(self, theta: np.ndarray) -> None:
        """Joints to ``theta`` (7,) with zero velocity; motors hold ``theta``."""
        theta = np.asarray(theta, dtype=np.float64)
        sim = self._sim
        pb.resetJointStatesMultiDof(
            sim.robot, ARM_JOINTS, [[float(x)] for x in theta], [[0.0]] * self._n, physicsClientId=sim.cid
        )
        self._command(theta)
        self._theta = self._read_theta()

    def _command(self, target: np.ndarray) -> None:
        pb.setJointMotorControlArray(
            self._sim.robot,
            ARM_JOINTS,
            pb.POSITION_CONTROL,
            targetPositions=target.tolist(),
            targetVelocities=self._zeros,
            forces=self._forces,
            positionGains=self._kp,
            velocityGains=self._kd,
            physicsClientId=self._sim.cid,
        )

    def _read_theta(self) -> np.ndarray:
        states = pb.getJointStates(self._sim.robot, ARM_JOINTS, physicsClientId=self._sim.cid)
        return np.array([s[0] for s in states], dtype=np.float64)

    # ------------------------------------------------------------------ state and stepping
    @property
    def magnet_on(self) -> bool:
        return self._magnet_on

    @property
    def attached(self) -> bool:
        return self._constraint is not None

    @property
    def theta(self) -> np.ndarray:
        """(7,) current joint configuration of the simulation (a copy)."""
        return self._theta.copy()

    def state(self) -> np.ndarray:
        """(29,) state per :mod:`neuroplan.codec` (ef_R = flange orientation; cube pose; obstacle)."""
        sim = self._sim
        ls = pb.getLinkState(sim.robot, MAGNET_LINK, computeForwardKinematics=1, physicsClientId=sim.cid)
        ef_xyz, ef_q = ls[4], ls[5]  # magnet link frame = EE point, flange orientation
        g_xyz, g_q = pb.getBasePositionAndOrientation(sim.cube, physicsClientId=sim.cid)
        return encode_state(
            self._theta, float(self._magnet_on), ef_xyz, ef_q, g_xyz, g_q, self._obs_xyz, self._obs_quat
        )

    def step(self, dtheta: np.ndarray, dmgt: float = 0) -> StepResult:
        """Command ``theta + clip(dtheta, ±dq_max)`` (7,) for ``action_repeat`` substeps, then ``dmgt``.

        ``dmgt >= 0.5``: magnet on, attaching the cube iff the EE point (after the motion) is within
        ``magnet_radius`` of the cube centre (retried on every ``+1`` while nothing is attached);
        ``dmgt <= -0.5``: magnet off, cube released. Contacts are checked after every substep.
        """
        sim, cfg = self._sim, self.cfg
        cid, robot, obstacle, plane = sim.cid, sim.robot, sim.obstacle, sim.plane
        theta_before = self._theta
        d = clamp(np.asarray(dtheta, dtype=np.float64), -cfg.dq_max, cfg.dq_max)
        self._command(clamp(theta_before + d, self.lower, self.upper))
        collided = table = selfc = False
        for _ in range(cfg.action_repeat):
            pb.stepSimulation(physicsClientId=cid)
            # One call per substep; contacts are classified here rather than with one query per pair.
            for pt in pb.getContactPoints(bodyA=robot, physicsClientId=cid):
                if pt[8] > TOUCH_TOL:
                    continue
                other, link = (pt[2], pt[3]) if pt[1] == robot else (pt[1], pt[4])
                if other == obstacle:
                    collided = True
                elif other == plane and link != -1:
                    table = True
            self._theta = self._read_theta()
            selfc = selfc or self._qry.self_contact(self._theta)
        # Thresholds at +-0.5 so a continuous (predicted) dmgt rounds to the nearest command.
        if dmgt >= 0.5:
            self._switch_on()
        elif dmgt <= -0.5:
            self._magnet_on = False
            self._release()
        return StepResult(self.state(), collided, table, selfc, self._theta - theta_before)

    def step_toward(self, target_theta: np.ndarray, dmgt: float = 0) -> StepResult:
        """One env step toward ``target_theta`` (7,): ``dtheta = clip(target - theta, ±dq_max)``."""
        return self.step(np.asarray(target_theta, dtype=np.float64) - self._theta, dmgt)

    # ------------------------------------------------------------------ magnet
    def _switch_on(self) -> None:
        """Magnet on; attach the cube iff the EE point is within ``magnet_radius`` of its centre."""
        self._magnet_on = True
        if self._constraint is not None:
            return
        sim = self._sim
        ls = pb.getLinkState(sim.robot, MAGNET_LINK, computeForwardKinematics=1, physicsClientId=sim.cid)
        c_xyz, c_q = pb.getBasePositionAndOrientation(sim.cube, physicsClientId=sim.cid)
        if np.linalg.norm(np.subtract(ls[4], c_xyz)) > self.cfg.magnet_radius:
            return
        # Constraint frames are relative to the link's centre of mass (ls[0:2]); keep the current
        # relative pose so the cube does not jump.
        inv_p, inv_q = pb.invertTransform(ls[0], ls[1])
        rel_p, rel_q = pb.multiplyTransforms(inv_p, inv_q, c_xyz, c_q)
        self._constraint = pb.createConstraint(
            sim.robot,
            MAGNET_LINK,
            sim.cube,
            -1,
            pb.JOINT_FIXED,
            (0, 0, 0),
            rel_p,
            (0, 0, 0),
            parentFrameOrientation=rel_q,
            childFrameOrientation=ID_QUAT,
            physicsClientId=sim.cid,
        )
        # A held cube must not fight the tool it hangs from.
        for link in (FLANGE_LINK, MAGNET_LINK):
            pb.setCollisionFilterPair(sim.robot, sim.cube, link, -1, 0, physicsClientId=sim.cid)

    def _release(self) -> None:
        if self._constraint is None:
            return
        sim = self._sim
        pb.removeConstraint(self._constraint, physicsClientId=sim.cid)
        for link in (FLANGE_LINK, MAGNET_LINK):
            pb.setCollisionFilterPair(sim.robot, sim.cube, link, -1, 1, physicsClientId=sim.cid)
        self._constraint = None

    # ------------------------------------------------------------------ queries (static copy)
    def fk(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """EE point (3,) and EE/flange quaternion xyzw (4,, w >= 0) at ``theta`` (7,)."""
        return self._qry.fk(theta)

    def ik(
        self,
        xyz: np.ndarray,
        quat: np.ndarray | None = None,
        seed_theta: np.ndarray | None = None,
        tol: float = 0.01,
        *,
        rot_tol: float = np.inf,
    ) -> np.ndarray | None:
        """Joint configuration (7,) placing the EE point at ``xyz`` (3,) (and the flange at ``quat``).

        ``seed_theta`` (default: the current simulated configuration) is both the start and the
        null-space rest pose. Returns None unless FK of the result is within ``tol`` (m) and, when
        ``quat`` is given, within ``rot_tol`` (rad) of that orientation (default: not checked).
        """
        seed = self._theta.copy() if seed_theta is None else np.asarray(seed_theta, dtype=np.float64)
        return self._qry.ik(xyz, quat, seed, tol, rot_tol)

    def collision_free(self, theta: np.ndarray, clearance: float | None = None) -> bool:
        """Static check at ``theta`` (7,): obstacle distance > ``clearance`` (default
        ``cfg.clearance``), no table, no self contact."""
        return self._qry.collision_free(theta, clearance)

    def obstacle_distance(self, theta: np.ndarray) -> float:
        """Minimum robot-obstacle distance (m) at ``theta`` (7,); negative = penetration, inf = none."""
        return self._qry.obstacle_distance(theta)

    def clear_of_obstacle(self, theta: np.ndarray) -> bool:
        """Whether the robot at ``theta`` (7,) is farther than ``clearance`` from the box (static copy)."""
        return self._qry.clear_of_obstacle(theta)

    def axis_points(self, theta: np.ndarray) -> np.ndarray:
        """(M, 3) points inside the robot along its link-frame chain at ``theta`` (7,)."""
        return self._qry.axis_points(theta)

    def penetrates(self, theta: np.ndarray) -> bool:
        """Whether the robot at ``theta`` (7,) touches or penetrates the obstacle (static copy)."""
        return self._qry.penetrates(theta)

    def obstacle_verdicts(self, thetas: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """(N,) int8 for ``thetas`` (N, 7), from the collision spheres alone: +1 where the robot is
        surely farther than ``margin`` (m) from the obstacle (or there is none), -1 where it is surely
        within it (PyBullet agrees: :mod:`~neuroplan.sim.sphere_bounds`), 0 where only the exact query
        (:meth:`penetrates` for 0, :meth:`clear_of_obstacle` for the clearance) can tell."""
        return self._qry.obstacle_verdicts(thetas, margin)

    def _yaw_box_verdicts(
        self, theta: np.ndarray, box_xyz: np.ndarray, yaw: np.ndarray, margin: float, slack: float
    ) -> np.ndarray:
        """(B,) sphere verdicts of ``theta`` (7,) against candidate boxes (used by the sampler)."""
        return self._qry.bounds.yaw_box_verdicts(theta, box_xyz, yaw, margin, slack)

    def _ee_estimate(self, theta: np.ndarray) -> np.ndarray:
        """(4, 4) EE point and flange orientation at ``theta`` (7,) from the sphere model's FK:
        within ~2e-7 of :meth:`fk`."""
        return self._qry.bounds.ee_frame(theta)

    def _move_query_obstacle(self, obs_xyz: np.ndarray, obs_quat: np.ndarray) -> None:
        """Move the query copy's obstacle only (sampling; :meth:`_restore_query_scene` undoes it)."""
        self._qry.move_obstacle(obs_xyz, obs_quat)

    def _self_contact(self, theta: np.ndarray) -> bool:
        return self._qry.self_contact(theta)

    def _surely_clear_of_cube(self, theta: np.ndarray, margin: float) -> bool:
        """Whether the collision spheres put the robot at ``theta`` (7,) farther than ``margin`` (m)
        from the cube of the query copy (False: only :meth:`_cube_distance` can tell)."""
        return self._qry.cube_verdict(theta, margin) > 0

    def _cube_distance(self, theta: np.ndarray, limit: float) -> float:
        return self._qry.cube_distance(theta, limit)

    def _box_cube_distance(self, limit: float) -> float:
        return self._qry.box_cube_distance(limit)

    # ------------------------------------------------------------------ goal and rendering
    def goal_state(self, setup: Setup) -> np.ndarray:
        """(29,) state at ``theta_goal``, magnet on, cube attached (resting at its goal pose)."""
        ef_xyz, ef_q = self.fk(setup.theta_goal)
        return encode_state(
            setup.theta_goal,
            1.0,
            ef_xyz,
            ef_q,
            setup.goal_xyz,
            setup.goal_quat,
            setup.obstacle_xyz,
            setup.obstacle_quat,
        )

    def render(self, width: int, height: int) -> np.ndarray:
        """(H, W, 3) uint8 image of the simulation (TinyRenderer), robot, cube and box in view."""
        return render_rgb(self._sim.cid, width, height)
