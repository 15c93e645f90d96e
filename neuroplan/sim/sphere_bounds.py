"""Robot-box distance verdicts and self-contact bounds from the conservative collision spheres.

PyBullet answers one configuration per call (~20-30 us near the box, much of it per-call overhead).
The spheres of :func:`~neuroplan.sim.collision_check.robot_spheres` bound the robot-box distance from
both sides: the outer balls hold PyBullet's collision shape (hull + its 1 mm margin, plus
``COVER_SAFETY``), and the inner balls lie inside the hull itself. Wherever the bounds are on one
side of a threshold, PyBullet's answer is known without asking it: the buffers (0.5 mm outside;
inside, the hull margin less the box's own rounded corners, ~0.3 mm) dwarf the float64 FK and GJK
rounding. Only the rest (~1 in 5 configurations near the box) needs the exact query, so a caller
that asks PyBullet about those alone makes the same decisions, and the same data, with fewer calls.

A verdict is +1 (surely farther than ``margin``: PyBullet finds no point within it), -1 (surely
within ``margin``: PyBullet reports a point at distance <= ``margin``) or 0 (ask PyBullet).
The loops are compiled (:mod:`~neuroplan.sim.sphere_kernels`): a call costs about a microsecond,
so callers can ask the spheres before every exact query. ``tests/unit/sim/test_sphere_bounds.py``
checks the FK and the verdicts against PyBullet.
"""

from __future__ import annotations

import numpy as np

from neuroplan.config import SceneConfig
from neuroplan.sim import sphere_kernels
from neuroplan.sim.collision_check import N_FRAMES, TOOL_SPHERES, quat_rows, robot_spheres
from neuroplan.sim.geometry import FLANGE_LINK, MAGNET_LINK, rpy_matrix, tool_offset
from neuroplan.sim.iiwa_geometry import JOINTS

# PyBullet link pairs across the short wrist link: their balls always overlap, so neuroplan.sim.wrist
# decides them. Relative poses from joints 5 and 6 (links 4, 6), from joint 6 (link 5, the magnet).
WRIST_PAIRS = ((4, FLANGE_LINK), (5, MAGNET_LINK))
WRIST_BODIES = {(a + 1, b + 1) for a, b in WRIST_PAIRS}  # ball bodies: link index + 1 (0: the base)
SELF_SLACK = 5e-4  # m between outer balls: beyond Bullet's GJK tolerance and breaking threshold


class SphereBounds:
    """Forward kinematics of the iiwa's sphere centres and their distances to the box."""

    def __init__(self, cfg: SceneConfig) -> None:
        sph = robot_spheres(cfg)
        self.half = np.asarray(cfg.obstacle_size, dtype=np.float64) / 2.0  # (3,)
        self.tool = tool_offset(cfg)
        origins = np.zeros((len(JOINTS), 4, 4))
        for i, (xyz, rpy, axis) in enumerate(JOINTS):
            if tuple(axis) != (0.0, 0.0, 1.0):
                raise ValueError("SphereBounds: every URDF joint axis must be z")
            origins[i, :3, :3] = rpy_matrix(rpy)
            origins[i, :3, 3] = xyz
            origins[i, 3, 3] = 1.0
        # origin @ Rz(theta) = fixed + cos(theta) * cos_part + sin(theta) * sin_part: (7, 3, 16).
        rz_cos, rz_sin = np.diag([1.0, 1.0, 0.0, 0.0]), np.zeros((4, 4))
        rz_sin[0, 1], rz_sin[1, 0] = -1.0, 1.0
        terms = [origins @ np.diag([0.0, 0.0, 1.0, 1.0]), origins @ rz_cos, origins @ rz_sin]
        self._terms = np.ascontiguousarray(np.stack(terms, axis=1).reshape(len(JOINTS), 3, 16))
        # Spheres padded to the same count W per link (repeating one: the verdicts are unchanged).
        per_link = [np.flatnonzero(sph.link == link) for link in range(N_FRAMES)]
        width = max(len(rows) for rows in per_link)
        rows = np.stack([np.resize(r, width) for r in per_link])  # (8, W) sphere indices
        self._centres = np.ascontiguousarray(sph.centre[rows], dtype=np.float64)  # (8, W, 3)
        self._outer = np.ascontiguousarray(sph.radius[rows])  # (8, W)
        self._inner = sph.inner[rows]
        self._hubs = _hubs(self._centres, self._outer)  # (8, 4)
        self._balls: dict[tuple[float, float, bytes], tuple] = {}  # kernel arguments per margin
        self._self_balls = _self_balls(sph, self._terms)

    def _box_balls(self, margin: float, slack: float, half: np.ndarray) -> tuple:
        """The box kernels' ``balls`` for ``margin`` and ``slack`` (m): squared centre-box distances
        beyond which every outer ball is farther than ``margin + slack``, and within which an inner
        ball is within ``margin - slack`` (-1: never); made once per margin."""
        key = (margin, slack, half.tobytes())
        if key not in self._balls:
            far = self._outer + (margin + slack)
            near = self._inner + (margin - slack)
            near2 = np.where(near >= 0.0, near * near, -1.0)
            balls = (self._terms, self._centres, far * far, near2, half, self._hubs, margin + slack)
            self._balls[key] = balls
        return self._balls[key]

    def frames(self, thetas: np.ndarray, base: np.ndarray) -> np.ndarray:
        """(8, N, 4, 4) frames of links 0..7 at ``thetas`` (N, 7); ``base`` (4, 4): the robot base."""
        th = np.ascontiguousarray(thetas, dtype=np.float64).reshape(-1, len(JOINTS))
        return sphere_kernels.frames(th, np.asarray(base, dtype=np.float64), self._terms, N_FRAMES)

    def ee_frame(self, theta: np.ndarray) -> np.ndarray:
        """(4, 4) EE point (translation) and flange orientation at ``theta`` (7,) in the robot base
        frame: PyBullet's FK within ~2e-7 m."""
        return sphere_kernels.tool_frame(
            np.asarray(theta, dtype=np.float64), self._terms, N_FRAMES, self.tool
        )

    def self_apart(self, theta: np.ndarray) -> bool:
        """Whether every non-adjacent link pair but the two wrist pairs is surely apart (no self
        contact) at ``theta`` (7,), by the outer balls."""
        return sphere_kernels.balls_apart(np.asarray(theta, dtype=np.float64), self._self_balls, SELF_SLACK)

    def lowest_ball(self, theta: np.ndarray) -> float:
        """Lowest z (m) of the outer balls of every link but the base at ``theta`` (7,): above 0 the
        robot surely does not touch the table (the plane's box has its top face at z = 0)."""
        return sphere_kernels.lowest_ball(
            np.asarray(theta, dtype=np.float64), self._terms, self._centres, self._outer
        )

    @staticmethod
    def box_frame(box_xyz: np.ndarray, box_quat: np.ndarray) -> np.ndarray:
        """(4, 4) world-to-box transform of a box at ``box_xyz`` (3,) with orientation xyzw (4,)."""
        rot = quat_rows(*np.asarray(box_quat, dtype=np.float64).tolist())
        x, y, z = np.asarray(box_xyz, dtype=np.float64).tolist()
        # Row j of R^T is column j of R; the translation is -R^T xyz. Plain floats: ~2 us a frame.
        rows = [[rot[0][j], rot[1][j], rot[2][j]] for j in range(3)]
        out = [[*r, -(r[0] * x + r[1] * y + r[2] * z)] for r in rows]
        return np.array([*out, [0.0, 0.0, 0.0, 1.0]])

    def box_verdicts(
        self,
        thetas: np.ndarray,
        frame: np.ndarray,
        margin: float,
        slack: float = 0.0,
        half: np.ndarray | None = None,
    ) -> np.ndarray:
        """(N,) verdicts of ``thetas`` (N, 7) against the box of :meth:`box_frame` ``frame``, of half
        extents ``half`` (3,) (default: the obstacle's)."""
        th = np.ascontiguousarray(thetas, dtype=np.float64).reshape(-1, len(JOINTS))
        balls = self._box_balls(margin, slack, self.half if half is None else half)
        return sphere_kernels.box_verdicts(th, frame, balls)

    def yaw_box_verdicts(
        self, theta: np.ndarray, box_xyz: np.ndarray, yaw: np.ndarray, margin: float, slack: float = 0.0
    ) -> np.ndarray:
        """(B,) verdicts of one configuration ``theta`` (7,) against B boxes at ``box_xyz`` (B, 3),
        each rotated by ``yaw`` (B,) rad about world z."""
        theta, box_xyz = np.asarray(theta, dtype=np.float64), np.ascontiguousarray(box_xyz, dtype=np.float64)
        balls = self._box_balls(margin, slack, self.half)
        return sphere_kernels.yaw_box_verdicts(theta, box_xyz, np.asarray(yaw, dtype=np.float64), balls)


def _hubs(centres: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """(G, 4) per group of balls ``centres`` (G, W, 3), ``radius`` (G, W): a centre (the mean) and
    a radius holding every ball, plus ``HUB_SAFETY`` for the float error of the kernels' tests."""
    mid = centres.mean(axis=1)  # (G, 3)
    reach = np.linalg.norm(centres - mid[:, None], axis=-1) + radius
    return np.column_stack([mid, reach.max(axis=1) + sphere_kernels.HUB_SAFETY])


def _self_balls(sph, terms: np.ndarray) -> tuple:
    """The ``balls`` of :func:`~neuroplan.sim.sphere_kernels.balls_apart` for ``sph``
    (:class:`~neuroplan.sim.collision_check.RobotSpheres`): every ball pair PyBullet would check
    but those across the wrist, grouped by body pair, with a hub per body."""
    # The magnet's balls form their own body (child of the flange); PyBullet skips parent-child
    # pairs, and the two pairs across the wrist are left to neuroplan.sim.wrist.
    body = sph.link.copy()
    body[-TOOL_SPHERES:] = N_FRAMES
    i, j = np.triu_indices(len(body), k=1)  # body[i] <= body[j]: balls are listed link by link
    keep = [b - a >= 2 and (a, b) not in WRIST_BODIES for a, b in zip(body[i], body[j], strict=True)]
    pairs = np.column_stack([i, j])[keep]
    pairs = pairs[np.lexsort((body[pairs[:, 1]], body[pairs[:, 0]]))]  # grouped by body pair, stably
    key = body[pairs[:, 0]] * (N_FRAMES + 1) + body[pairs[:, 1]]
    starts = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
    ends = np.r_[starts[1:], len(pairs)]
    groups = np.column_stack([starts, ends, body[pairs[starts, 0]], body[pairs[starts, 1]]])
    n_bodies = N_FRAMES + 1
    hubs = np.empty((n_bodies, 4))
    for b in range(n_bodies):
        rows = np.flatnonzero(body == b)
        hubs[b] = _hubs(sph.centre[rows][None], sph.radius[rows][None])[0]
    hub_link = np.minimum(np.arange(n_bodies), N_FRAMES - 1)  # the magnet's balls sit in the flange frame
    return (
        terms,
        sph.link.astype(np.int64),
        np.ascontiguousarray(sph.centre),
        sph.radius.copy(),
        np.ascontiguousarray(pairs, dtype=np.int64),
        np.ascontiguousarray(groups, dtype=np.int64),
        hub_link.astype(np.int64),
        np.ascontiguousarray(hubs),
    )
