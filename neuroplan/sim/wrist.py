"""Where the iiwa's wrist pairs surely do not touch: PyBullet distances on a joint grid.

Self contact is asked after every simulator substep and by every static check, ~20 us a time. The
collision spheres settle almost every non-adjacent link pair, but not the two pairs across the
short wrist link, whose balls always overlap although their hulls touch in only ~8 % of poses:

- pair A, links 4 and 6 (``lbr_iiwa_link_5`` / ``_7``): their relative pose depends on joints 5
  and 6 alone;
- pair B, link 5 and the magnet: on joint 6 alone.

So their distance is a function on a small joint grid. For a cell of half-widths ``h``, every
point of the moving link travels at most ``sum_j rho_j h_j`` (``rho_j``: the link's reach from
joint j's axis, bounded by its collision balls), and so does the distance. A cell whose centre
distance exceeds that travel by ``SLACK`` holds no contact anywhere: PyBullet's answer there is
known. A cell is measured (one PyBullet query) the first time a configuration falls in it; all of
them would take ~0.5 s.
"""

from __future__ import annotations

import functools

import numpy as np
import pybullet as pb

from neuroplan.config import SceneConfig
from neuroplan.sim.collision_check import TOOL_SPHERES, robot_spheres
from neuroplan.sim.iiwa_geometry import JOINTS
from neuroplan.sim.sphere_bounds import WRIST_PAIRS
from neuroplan.sim.world import ARM_JOINTS, FLANGE_LINK, build_robot_only

PAIR_A, PAIR_B = WRIST_PAIRS  # PyBullet link indices; relative poses from joints 5 and 6, from joint 6
CELLS_A = (128, 128)  # joint 5 x joint 6
CELLS_B = 512  # joint 6
SLACK = 5e-4  # m: beyond Bullet's GJK tolerance and its contact breaking threshold
RANGE = 0.03  # m: closest-point query range; farther reads as RANGE (a lower bound)
UNMEASURED = -1


def _reach(cfg: SceneConfig) -> tuple[float, float, float]:
    """(rho_5, rho_6 of link 6; rho_6 of the magnet) in m, from the collision balls (which hold
    the hulls): the farthest any of the link's points lies from the joint's axis."""
    sph = robot_spheres(cfg)
    link6 = np.flatnonzero(sph.link == FLANGE_LINK + 1)
    arm, tool = link6[:-TOOL_SPHERES], link6[-TOOL_SPHERES:]
    c, r = sph.centre, sph.radius
    # Joint 6's axis is link 6's z axis through its origin; joint 5's axis passes through link 5's
    # origin, |joint 6 offset| from link 6's.
    rho6 = float(np.max(np.hypot(c[arm, 0], c[arm, 1]) + r[arm]))
    rho5 = float(np.max(np.linalg.norm(c[arm], axis=1) + r[arm]) + np.linalg.norm(JOINTS[6][0]))
    rho_b = float(np.max(np.hypot(c[tool, 0], c[tool, 1]) + r[tool]))
    return rho5, rho6, rho_b


class WristCertificate:
    """Cells of the wrist joints' grid where both wrist pairs are surely apart, each measured the
    first time a configuration falls in it, in a robot-only client of its own."""

    def __init__(self, cfg: SceneConfig) -> None:
        self._cid, self._robot = build_robot_only(cfg)
        info = [pb.getJointInfo(self._robot, j, physicsClientId=self._cid) for j in (5, 6)]
        self.lower = np.array([i[8] for i in info])  # (2,) joints 5, 6 (rad)
        self.upper = np.array([i[9] for i in info])
        self._width = (self.upper - self.lower) / np.array([CELLS_A[0], CELLS_A[1]])  # (2,) rad
        self._width_b = float(self.upper[1] - self.lower[1]) / CELLS_B
        self._grid = (self.lower.tolist(), self.upper.tolist(), self._width.tolist())  # plain floats
        rho5, rho6, rho_b = _reach(cfg)
        # The farthest any point of the moving link travels within a cell, from its centre.
        self._travel_a = (rho5 * self._width[0] + rho6 * self._width[1]) / 2.0
        self._travel_b = rho_b * self._width_b / 2.0
        self._a = np.full(CELLS_A, UNMEASURED, dtype=np.int8)  # 1 clear, 0 not, -1 unmeasured
        self._b = np.full(CELLS_B, UNMEASURED, dtype=np.int8)

    def clear(self, theta: np.ndarray) -> bool:
        """Whether neither wrist pair can touch at ``theta`` (7,); False outside the joint limits."""
        q5, q6 = theta[5:].tolist()
        (lo5, lo6), (hi5, hi6), (w5, w6) = self._grid
        if not (lo5 <= q5 <= hi5 and lo6 <= q6 <= hi6):
            return False
        i = min(int((q5 - lo5) / w5), CELLS_A[0] - 1)
        j = min(int((q6 - lo6) / w6), CELLS_A[1] - 1)
        k = min(int((q6 - lo6) / self._width_b), CELLS_B - 1)
        if self._b[k] == UNMEASURED:
            self._b[k] = self._distance(PAIR_B, 0.0, lo6 + (k + 0.5) * self._width_b) > self._travel_b + SLACK
        if not self._b[k]:
            return False
        if self._a[i, j] == UNMEASURED:
            centre = self.lower + (np.array([i, j]) + 0.5) * self._width
            self._a[i, j] = self._distance(PAIR_A, *centre.tolist()) > self._travel_a + SLACK
        return bool(self._a[i, j])

    def _distance(self, pair: tuple[int, int], q5: float, q6: float) -> float:
        """PyBullet's distance (m, capped at RANGE) of ``pair`` with joints 5, 6 at ``q5``, ``q6``."""
        theta = [[0.0]] * 5 + [[q5], [q6]]
        pb.resetJointStatesMultiDof(self._robot, ARM_JOINTS, theta, physicsClientId=self._cid)
        pts = pb.getClosestPoints(
            self._robot, self._robot, RANGE, linkIndexA=pair[0], linkIndexB=pair[1], physicsClientId=self._cid
        )
        return min((pt[8] for pt in pts), default=RANGE)


@functools.cache
def _cached(tool_length: float, tool_radius: float) -> WristCertificate:
    return WristCertificate(SceneConfig(tool_length=tool_length, tool_radius=tool_radius))


def wrist_certificate(cfg: SceneConfig) -> WristCertificate:
    """The certificate of ``cfg``'s robot, one per process (the arm's links are fixed; only the
    magnet's size enters), so its measured cells outlive every scene."""
    return _cached(cfg.tool_length, cfg.tool_radius)
