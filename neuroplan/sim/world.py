"""Build one PyBullet world (plane, KUKA iiwa with magnet tool, goal cube, obstacle box) in a client.

Geometry conventions (all metres, world z up, table surface = plane at z = 0):

* The robot is ``kuka_iiwa/model.urdf`` with its base fixed at the origin, facing +x.
* The magnet is a cylinder (``tool_radius`` x ``tool_length``) added to the URDF as a *fixed* child
  link of ``lbr_iiwa_link_7``. It starts on the flange face, ``FLANGE_FACE_Z`` above the link-7 frame
  along its z axis, so it collides and moves exactly with link 7 (no constraint lag).
* The magnet link's frame is placed at the **end-effector point** (centre of the magnet's far face),
  i.e. ``link-7 frame + (FLANGE_FACE_Z + tool_length) * z_link7``, with the link-7 orientation.
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pybullet as pb
import pybullet_data

from neuroplan.config import SceneConfig
from neuroplan.sim.geometry import FLANGE_FACE_Z as FLANGE_FACE_Z  # re-exported
from neuroplan.sim.geometry import FLANGE_LINK as FLANGE_LINK
from neuroplan.sim.geometry import MAGNET_LINK as MAGNET_LINK
from neuroplan.sim.geometry import tool_offset

ARM_JOINTS = (0, 1, 2, 3, 4, 5, 6)
REST_CUBE_XY = (0.6, 0.0)  # m: where the cube rests before a setup places it (in reach, facing +x)
CUBE_MASS = 0.1  # kg; light enough that the constraint holds it without sagging
MAGNET_MASS = 0.1

COLOUR_CUBE = (0.85, 0.1, 0.1, 1.0)
COLOUR_OBSTACLE = (0.35, 0.45, 0.75, 1.0)
COLOUR_MAGNET = (0.08, 0.08, 0.08, 1.0)
COLOUR_ROBOT = (0.92, 0.55, 0.15, 1.0)
COLOUR_TABLE = (0.85, 0.85, 0.82, 1.0)


def rest_cube_xyz(cfg: SceneConfig) -> np.ndarray:
    """(3,) the resting cube's centre: on the table at :data:`REST_CUBE_XY`."""
    return np.array([*REST_CUBE_XY, cfg.cube_size / 2.0])


def _robot_urdf(cfg: SceneConfig) -> str:
    """URDF text of the iiwa with absolute mesh paths and the magnet link appended."""
    kuka_dir = Path(pybullet_data.getDataPath()) / "kuka_iiwa"
    text = (kuka_dir / "model.urdf").read_text()
    text = text.replace('filename="meshes/', f'filename="{kuka_dir / "meshes"}/')
    L, R = cfg.tool_length, cfg.tool_radius
    # Inertia of a solid cylinder about its centre (axis z).
    ixx = MAGNET_MASS * (3 * R**2 + L**2) / 12.0
    izz = MAGNET_MASS * R**2 / 2.0
    shape = (
        f'<origin rpy="0 0 0" xyz="0 0 {-L / 2:.6f}"/>'
        f'<geometry><cylinder radius="{R}" length="{L}"/></geometry>'
    )
    rgba = " ".join(map(str, COLOUR_MAGNET))
    magnet = f"""
  <joint name="magnet_joint" type="fixed">
    <parent link="lbr_iiwa_link_7"/>
    <child link="magnet"/>
    <origin rpy="0 0 0" xyz="0 0 {tool_offset(cfg):.6f}"/>
  </joint>
  <link name="magnet">
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 {-L / 2:.6f}"/>
      <mass value="{MAGNET_MASS}"/>
      <inertia ixx="{ixx:.3e}" ixy="0" ixz="0" iyy="{ixx:.3e}" iyz="0" izz="{izz:.3e}"/>
    </inertial>
    <visual>{shape}<material name="Magnet"><color rgba="{rgba}"/></material></visual>
    <collision>{shape}</collision>
  </link>
</robot>"""
    return text.replace("</robot>", magnet)


@dataclass(frozen=True)
class World:
    """Body ids of one built world inside PyBullet client ``cid``."""

    cid: int
    plane: int
    robot: int
    cube: int
    obstacle: int
    lower: np.ndarray  # (7,) joint lower limits (rad)
    upper: np.ndarray  # (7,) joint upper limits (rad)


# Where the obstacle is parked when a setup has none: far away, so no query ever sees it.
PARKED_XYZ = (0.0, 1000.0, 0.0)
QUERY_BREAKING_THRESHOLD = 1e-4  # m


def build_world(cfg: SceneConfig, mode: int = pb.DIRECT, dynamic: bool = True) -> World:
    """Connect a new client and build the scene; ``dynamic=False`` makes a static query-only copy.

    The query copy has a mass-0 cube and no gravity: it is only used for FK, IK and distance queries.
    Only the query copy generates robot self-contacts: in the simulation a self-pair's persistent
    contact manifold would survive every reset and make rollouts depend on history (the scene checks
    self-collision of the simulated configuration in the query copy instead).
    """
    cid = pb.connect(mode)
    if cid < 0:
        raise RuntimeError("could not start a PyBullet client")
    pb.resetSimulation(physicsClientId=cid)
    # Sorting overlapping pairs makes contact order (and thus the solver) independent of history.
    pb.setPhysicsEngineParameter(
        fixedTimeStep=cfg.time_step, deterministicOverlappingPairs=1, physicsClientId=cid
    )
    if not dynamic:
        # Queries jump between configurations; a tiny breaking threshold drops every cached contact
        # point that does not still hold, so each query's contacts are computed afresh.
        pb.setPhysicsEngineParameter(contactBreakingThreshold=QUERY_BREAKING_THRESHOLD, physicsClientId=cid)
    pb.setGravity(0.0, 0.0, cfg.gravity if dynamic else 0.0, physicsClientId=cid)
    plane = pb.loadURDF(str(Path(pybullet_data.getDataPath()) / "plane.urdf"), physicsClientId=cid)
    # Plain light table instead of the blue checker texture, so the blue box stands out in renders.
    pb.changeVisualShape(plane, -1, textureUniqueId=-1, rgbaColor=COLOUR_TABLE, physicsClientId=cid)
    robot = _load_robot(cid, cfg, self_collision=not dynamic)  # query copy only, see above
    for link in range(-1, FLANGE_LINK + 1):
        pb.changeVisualShape(robot, link, rgbaColor=COLOUR_ROBOT, physicsClientId=cid)
    infos = [pb.getJointInfo(robot, j, physicsClientId=cid) for j in ARM_JOINTS]
    lower = np.array([i[8] for i in infos], dtype=np.float64)
    upper = np.array([i[9] for i in infos], dtype=np.float64)

    h = cfg.cube_size / 2.0
    cube_col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=(h, h, h), physicsClientId=cid)
    cube_vis = pb.createVisualShape(
        pb.GEOM_BOX, halfExtents=(h, h, h), rgbaColor=COLOUR_CUBE, physicsClientId=cid
    )
    cube = pb.createMultiBody(
        baseMass=CUBE_MASS if dynamic else 0.0,
        baseCollisionShapeIndex=cube_col,
        baseVisualShapeIndex=cube_vis,
        basePosition=(*REST_CUBE_XY, h),
        physicsClientId=cid,
    )
    half = [s / 2.0 for s in cfg.obstacle_size]
    box_col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half, physicsClientId=cid)
    box_vis = pb.createVisualShape(
        pb.GEOM_BOX, halfExtents=half, rgbaColor=COLOUR_OBSTACLE, physicsClientId=cid
    )
    obstacle = pb.createMultiBody(
        baseMass=0.0,
        baseCollisionShapeIndex=box_col,
        baseVisualShapeIndex=box_vis,
        basePosition=PARKED_XYZ,
        physicsClientId=cid,
    )
    if dynamic:
        # A sleeping body stops being simulated after a quiet spell: a history-dependent timer.
        for body in (robot, cube):
            pb.changeDynamics(
                body, -1, activationState=pb.ACTIVATION_STATE_DISABLE_SLEEPING, physicsClientId=cid
            )
    return World(cid, plane, robot, cube, obstacle, lower, upper)


def build_robot_only(cfg: SceneConfig) -> tuple[int, int]:
    """(client id, robot id) of a new DIRECT client holding only the robot, with self-collision.

    Self-contact queries run here rather than in the query copy: its collision detection would also
    compute every robot-box, robot-table and robot-cube manifold, which near the box triples the
    cost; the self pairs, and so the answer, are the same.
    """
    cid = pb.connect(pb.DIRECT)
    if cid < 0:
        raise RuntimeError("could not start a PyBullet client")
    pb.setPhysicsEngineParameter(
        contactBreakingThreshold=QUERY_BREAKING_THRESHOLD,
        deterministicOverlappingPairs=1,
        physicsClientId=cid,
    )
    return cid, _load_robot(cid, cfg, self_collision=True)


def _load_robot(cid: int, cfg: SceneConfig, self_collision: bool) -> int:
    """Body id of the iiwa + magnet, base fixed at the origin, in client ``cid``; ``self_collision``:
    non-adjacent links collide with each other."""
    with tempfile.TemporaryDirectory(prefix="neuroplan_urdf_") as tmp:
        path = Path(tmp) / "iiwa_magnet.urdf"
        path.write_text(_robot_urdf(cfg))
        return pb.loadURDF(
            str(path),
            basePosition=(0.0, 0.0, 0.0),
            useFixedBase=True,
            flags=pb.URDF_USE_SELF_COLLISION if self_collision else 0,
            physicsClientId=cid,
        )


def flush_contacts(world: World) -> None:
    """Drop every broadphase pair and contact manifold of ``world`` (all warm-starting state).

    Plane, cube and obstacle are moved far apart from each other and from the robot (which has no
    self-collision pairs in the simulation) and collision detection runs once; the caller then puts
    them back. The contact solver then starts as in a freshly built world, whatever ran before.
    """
    cid = world.cid
    for body, xyz in ((world.plane, (0.0, 0.0, -1000.0)), (world.cube, (1000.0, 0.0, 0.0))):
        pb.resetBasePositionAndOrientation(body, xyz, (0, 0, 0, 1), physicsClientId=cid)
    pb.resetBasePositionAndOrientation(world.obstacle, PARKED_XYZ, (0, 0, 0, 1), physicsClientId=cid)
    pb.performCollisionDetection(physicsClientId=cid)
    pb.resetBasePositionAndOrientation(world.plane, (0.0, 0.0, 0.0), (0, 0, 0, 1), physicsClientId=cid)
