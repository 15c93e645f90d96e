"""Robot-box distance verdicts from the conservative collision spheres (numpy only, float64).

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
``tests/unit/sim/test_sphere_bounds.py`` checks the FK and the verdicts against PyBullet.
"""

from __future__ import annotations

import numpy as np

from neuroplan.config import SceneConfig
from neuroplan.sim.collision_check import N_FRAMES, quat_matrix, robot_spheres
from neuroplan.sim.geometry import rpy_matrix
from neuroplan.sim.iiwa_geometry import JOINTS


class SphereBounds:
    """Batched forward kinematics of the iiwa's sphere centres and their distances to the box."""

    def __init__(self, cfg: SceneConfig) -> None:
        sph = robot_spheres(cfg)
        self.half = np.asarray(cfg.obstacle_size, dtype=np.float64) / 2.0  # (3,)
        origins = np.zeros((len(JOINTS), 4, 4))
        for i, (xyz, rpy, axis) in enumerate(JOINTS):
            if tuple(axis) != (0.0, 0.0, 1.0):
                raise ValueError("SphereBounds: every URDF joint axis must be z")
            origins[i, :3, :3] = rpy_matrix(rpy)
            origins[i, :3, 3] = xyz
            origins[i, 3, 3] = 1.0
        # origin @ Rz(theta) = fixed + cos(theta) * cos_part + sin(theta) * sin_part: the (7, 3, 16)
        # constant terms turn all joint transforms of a batch into one matrix product.
        rz_cos, rz_sin = np.diag([1.0, 1.0, 0.0, 0.0]), np.zeros((4, 4))
        rz_sin[0, 1], rz_sin[1, 0] = -1.0, 1.0
        terms = [origins @ np.diag([0.0, 0.0, 1.0, 1.0]), origins @ rz_cos, origins @ rz_sin]
        self._terms = np.stack(terms, axis=1).reshape(len(JOINTS), 3, 16)
        # Spheres padded to the same count W per link (repeating one: the verdicts are unchanged),
        # so that one broadcast product maps every link frame to its spheres. Batches run along the
        # last axis throughout: numpy's inner loops then run over the whole batch.
        per_link = [np.flatnonzero(sph.link == link) for link in range(N_FRAMES)]
        self._width = max(len(rows) for rows in per_link)
        rows = np.stack([np.resize(r, self._width) for r in per_link])  # (8, W) sphere indices
        homogeneous = np.concatenate([sph.centre[rows], np.ones((N_FRAMES, self._width, 1))], axis=2)
        self._centres = homogeneous[:, None]  # (8, 1, W, 4) in the link frames
        self._outer, self._inner = sph.radius[rows].ravel(), sph.inner[rows].ravel()  # (8 W,)
        self._limits: dict[tuple[float, float], tuple[np.ndarray, np.ndarray]] = {}

    def _squared_limits(self, margin: float, slack: float) -> tuple[np.ndarray, np.ndarray]:
        """(8 W,) squared centre-box distances beyond which every outer ball is farther than
        ``margin + slack``, and within which an inner ball is within ``margin - slack`` (-1: never)."""
        key = (margin, slack)
        if key not in self._limits:
            far = self._outer + (margin + slack)
            near = self._inner + (margin - slack)
            self._limits[key] = (far * far, np.where(near >= 0.0, near * near, -1.0))
        return self._limits[key]

    def _verdicts(self, d2: np.ndarray, margin: float, slack: float) -> np.ndarray:
        """Verdicts from squared centre-box distances ``d2`` (..., 8 W, M) along M."""
        far, near = self._squared_limits(margin, slack)
        surely_far = (d2 > far[:, None]).all(axis=-2)
        surely_near = (d2 <= near[:, None]).any(axis=-2)
        return surely_far.astype(np.int8) - surely_near.astype(np.int8)

    def frames(self, thetas: np.ndarray, base: np.ndarray) -> np.ndarray:
        """(8, N, 4, 4) frames of links 0..7 at ``thetas`` (N, 7); ``base`` (4, 4): the robot base."""
        th = np.asarray(thetas, dtype=np.float64).T  # (7, N)
        n = th.shape[1]
        coeff = np.empty((3, len(JOINTS), n))
        coeff[0] = 1.0
        np.cos(th, out=coeff[1])
        np.sin(th, out=coeff[2])
        joint = (coeff.transpose(1, 2, 0) @ self._terms).reshape(len(JOINTS), n, 4, 4)
        out = np.empty((N_FRAMES, n, 4, 4))
        out[0] = base
        for i in range(len(JOINTS)):
            np.matmul(out[i], joint[i], out=out[i + 1])
        return out

    def centres(self, thetas: np.ndarray, base: np.ndarray) -> np.ndarray:
        """(8 W, 3, N) sphere centres (W per link, padded) at ``thetas`` (N, 7) in ``base``'s frame."""
        frames = self.frames(thetas, base)[:, :, :3].transpose(0, 2, 3, 1)  # (8, 3, 4, N)
        q = self._centres @ frames  # (8, 3, W, N)
        return q.transpose(0, 2, 1, 3).reshape(N_FRAMES * self._width, 3, len(thetas))

    @staticmethod
    def box_frame(box_xyz: np.ndarray, box_quat: np.ndarray) -> np.ndarray:
        """(4, 4) world-to-box transform of a box at ``box_xyz`` (3,) with orientation xyzw (4,)."""
        rot_t = quat_matrix(box_quat).T
        out = np.eye(4)
        out[:3, :3] = rot_t
        out[:3, 3] = -rot_t @ np.asarray(box_xyz, dtype=np.float64)
        return out

    def _squared_excess(self, local: np.ndarray) -> np.ndarray:
        """(..., M) squared distances to the box of points ``local`` (..., 3, M) in its frame."""
        e = np.abs(local)
        e -= self.half[:, None]
        np.maximum(e, 0.0, out=e)
        e *= e
        return e[..., 0, :] + e[..., 1, :] + e[..., 2, :]

    def box_verdicts(
        self, thetas: np.ndarray, frame: np.ndarray, margin: float, slack: float = 0.0
    ) -> np.ndarray:
        """(N,) verdicts of ``thetas`` (N, 7) against the box of :meth:`box_frame` ``frame``."""
        return self._verdicts(self._squared_excess(self.centres(thetas, frame)), margin, slack)

    def yaw_box_verdicts(
        self, theta: np.ndarray, box_xyz: np.ndarray, yaw: np.ndarray, margin: float, slack: float = 0.0
    ) -> np.ndarray:
        """(B,) verdicts of one configuration ``theta`` (7,) against B boxes at ``box_xyz`` (B, 3),
        each rotated by ``yaw`` (B,) rad about world z."""
        px, py, pz = self.centres(np.asarray(theta, dtype=np.float64)[None], np.eye(4))[:, :, 0].T  # (8 W,)
        c, s = np.cos(yaw)[:, None], np.sin(yaw)[:, None]  # (B, 1)
        dx, dy = px - box_xyz[:, 0, None], py - box_xyz[:, 1, None]  # (B, 8 W) in world axes
        # Box-frame coordinates R^T (p - xyz) of the yaw rotations, folded into the excess directly.
        ex = np.maximum(np.abs(c * dx + s * dy) - self.half[0], 0.0)
        ey = np.maximum(np.abs(c * dy - s * dx) - self.half[1], 0.0)
        ez = np.maximum(np.abs(pz - box_xyz[:, 2, None]) - self.half[2], 0.0)
        d2 = ex * ex + ey * ey + ez * ez  # (B, 8 W)
        return self._verdicts(d2.T, margin, slack)
