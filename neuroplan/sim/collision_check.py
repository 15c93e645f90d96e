"""Fast, batched, conservative robot-box collision checks without pybullet (numpy only).

The iiwa and its magnet are a set of spheres (:mod:`neuroplan.sim.iiwa_geometry`, fitted to the
URDF collision hulls so that they hold every point PyBullet collides with; the magnet cylinder is
covered analytically here). Forward kinematics of many configurations at once uses the URDF joint
origins; the spheres' distances to the one oriented box are analytic. The spheres' distance is a
lower bound on the robot's, so :meth:`SphereChecker.collides` never misses a PyBullet contact
(``benchmarks/collision_check.py`` measures it, with the false-positive rate).

The box is the obstacle of :class:`~neuroplan.config.SceneConfig` (``obstacle_size`` full extents)
at a given pose. Table contact and self-collision are not modelled here (``Scene.collision_free``
still checks them).
"""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
from threadpoolctl import ThreadpoolController

from neuroplan.codec import THETA_LOWER, THETA_UPPER, rotation_rows
from neuroplan.config import SceneConfig
from neuroplan.sim.geometry import BULLET_MESH_MARGIN, COVER_SAFETY, FLANGE_FACE_Z, rpy_matrix
from neuroplan.sim.iiwa_geometry import JOINTS, SPHERES

N_JOINTS = 7
N_FRAMES = N_JOINTS + 1  # link 0 (base) .. link 7 (flange, which carries the magnet)
TOOL_SPHERES = 3  # spheres along the magnet cylinder
# PyBullet turns the magnet cylinder into a prism inscribed in it (32 sides: getMeshData gives 64
# vertices); with >= 16 sides its inner radius is at least this fraction of the cylinder's.
TOOL_PRISM_COS = float(np.cos(np.pi / 16))
# Grows every radius: covers float32 rounding of the FK (~1e-6 m over the chain).
FLOAT_SAFETY = 1e-5  # m
CHUNK = 4096  # configurations per block: the block's temporaries stay in cache
# m: the ends stay strictly valid under funnel_validity's margin (float32 distances are ~1e-6 off).
FUNNEL_SLACK = 1e-4
FIRST_MOVING_LINK = 3  # links 0-2 stay on the base, which stands on the table
TABLE_MARGIN = 0.0  # m above the table plane that every moving sphere keeps
SMALL_BATCH = 512  # up to this many configurations a call skips the BLAS thread limit (costs ~7 us)
_BLAS = ThreadpoolController()
ValidityBatch = Callable[[np.ndarray], np.ndarray]  # (N, 7) -> (N,) bool


@dataclass(frozen=True)
class RobotSpheres:
    """S collision spheres, each fixed in one link frame."""

    link: np.ndarray  # (S,) int, 0..7
    centre: np.ndarray  # (S, 3) m, in the URDF frame of its link
    radius: np.ndarray  # (S,) m: together the balls hold the robot's collision shape
    inner: np.ndarray  # (S,) m: each concentric ball of this radius lies inside the robot


def tool_spheres(cfg: SceneConfig) -> np.ndarray:
    """(TOOL_SPHERES, 5) spheres (x, y, z, r, r_in) in the link-7 frame for the magnet cylinder.

    The cylinder (``tool_radius`` x ``tool_length``) runs along link 7's z axis from the flange face.
    Each sphere sits on the axis at the middle of an equal slab; its radius reaches the slab's rim,
    plus PyBullet's collision margin around the cylinder and ``COVER_SAFETY``. ``r_in``: the largest
    concentric ball inside the cylinder (PyBullet's prism is inscribed in it: a cos(pi/n) factor
    for n sides is left to the ``COVER_SAFETY`` taken off).
    """
    h = cfg.tool_length / TOOL_SPHERES
    z = FLANGE_FACE_Z + h * (np.arange(TOOL_SPHERES) + 0.5)
    r = np.hypot(cfg.tool_radius, h / 2.0) + BULLET_MESH_MARGIN + COVER_SAFETY
    ends = np.minimum(z - FLANGE_FACE_Z, FLANGE_FACE_Z + cfg.tool_length - z)
    inner = np.maximum(np.minimum(cfg.tool_radius * TOOL_PRISM_COS, ends), 0.0)
    return np.column_stack([np.zeros((TOOL_SPHERES, 2)), z, np.full(TOOL_SPHERES, r), inner])


def robot_spheres(cfg: SceneConfig) -> RobotSpheres:
    """The fitted link spheres plus the magnet's, radii grown by ``FLOAT_SAFETY``."""
    arm = np.array(SPHERES, dtype=np.float64)  # (S_arm, 6)
    tool = tool_spheres(cfg)
    link = np.concatenate([arm[:, 0].astype(int), np.full(len(tool), N_FRAMES - 1)])
    centre = np.vstack([arm[:, 1:4], tool[:, :3]])
    radius = np.concatenate([arm[:, 4], tool[:, 3]]) + FLOAT_SAFETY
    inner = np.maximum(np.concatenate([arm[:, 5], tool[:, 4]]) - FLOAT_SAFETY, 0.0)
    if np.any(np.diff(link) < 0):
        raise ValueError("robot_spheres: spheres must be listed link by link")  # SphereChecker.centres
    return RobotSpheres(link, centre, radius, inner)


def quat_matrix(q: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation matrices of unit quaternions ``q`` (..., 4) xyzw."""
    q = np.asarray(q, dtype=np.float64)
    if q.ndim == 1:
        return np.array(quat_rows(*q.tolist()))
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    rows = rotation_rows(*np.moveaxis(q, -1, 0))
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


def quat_rows(x: float, y: float, z: float, w: float) -> tuple[tuple[float, ...], ...]:
    """The 3 rows of the rotation matrix of one quaternion xyzw (normalised here) as plain floats:
    one box pose per placement costs ~10x less than the array path."""
    n = (x * x + y * y + z * z + w * w) ** 0.5
    return rotation_rows(x / n, y / n, z / n, w / n)


JointPlan = tuple[list[tuple[int, np.float32]], tuple[int, float], tuple[int, float], tuple[int, float]]


def _joint_plan(xyz: tuple[float, float, float], rot: np.ndarray) -> JointPlan:
    """FK recipe of one joint: the non-zero origin offsets (parent axis, metres), then per column k
    of the origin rotation ``rot`` (3, 3) the (parent axis j, sign) with ``rot[:, k] = sign * e_j``.

    Every iiwa URDF joint origin rotation is a multiple of pi/2 (to the ~1e-12 of its digits).
    """
    cols = []
    for k in range(3):
        j = int(np.abs(rot[:, k]).argmax())
        if abs(abs(rot[j, k]) - 1.0) > 1e-9:
            raise ValueError("SphereChecker: URDF joint origins must be multiples of pi/2")
        cols.append((j, float(np.sign(rot[j, k]))))
    offsets = [(axis, np.float32(v)) for axis, v in enumerate(xyz) if v != 0.0]
    return offsets, cols[0], cols[1], cols[2]


class SphereChecker:
    """Batched sphere-model distances of the iiwa + magnet to the scene's oriented box.

    ``margin`` (m): a configuration collides when the spheres come within ``margin`` of the box
    (0: contact; the spheres themselves keep ~1-2 cm of real clearance, so ``cfg.clearance`` on top
    rejects ~1 in 5 sampled goal configurations that PyBullet finds clear). ``threads`` > 1 splits
    large batches over a thread pool (numpy releases the GIL); on 2 busy cores 1 was faster.
    """

    def __init__(self, cfg: SceneConfig, margin: float, threads: int = 1) -> None:
        if margin < 0:
            raise ValueError("SphereChecker: margin must be >= 0")
        self.margin = float(margin)
        self.spheres = robot_spheres(cfg)
        self.half = np.asarray(cfg.obstacle_size, dtype=np.float64) / 2.0  # (3,)
        self.threads = threads
        if any(tuple(j[2]) != (0.0, 0.0, 1.0) for j in JOINTS):
            raise ValueError("SphereChecker: every URDF joint axis must be z")
        self._plans = [_joint_plan(j[0], rpy_matrix(j[1])) for j in JOINTS]
        # Per link: its spheres' homogeneous centres (S_l, 4) and their rows in the (S, ...) output,
        # so that one small matrix product maps N link frames to all the link's sphere centres.
        sph = self.spheres
        self._link_w = []
        for link in range(N_FRAMES):
            rows = np.flatnonzero(sph.link == link)
            if len(rows):
                w = np.column_stack([sph.centre[rows], np.ones(len(rows))]).astype(np.float32)
                self._link_w.append((link, slice(rows[0], rows[-1] + 1), w))
        self._radius = sph.radius.astype(np.float32)
        self._inner = sph.inner.astype(np.float32)
        self._limit2 = ((self._radius + self.margin) ** 2)[:, None]  # (S, 1)
        self._half32 = self.half.astype(np.float32)[None, :, None]  # (1, 3, 1)
        self._pool = ThreadPoolExecutor(threads) if threads > 1 else None

    # ----------------------------------------------------------------- kinematics
    def frames(self, thetas: np.ndarray, base: np.ndarray) -> np.ndarray:
        """(8, 4, 3, N) float32 frames of links 0..7 at ``thetas`` (N, 7): ``[l, k]`` is link l's
        axis x, y, z (k = 0, 1, 2) or origin (k = 3) as 3 coordinate rows of N.

        ``base`` (B, 3, 4), B in (1, N): the robot base frame [R | p] in the output frame. The
        coordinate-major layout keeps every update a contiguous vector operation.
        """
        n = len(thetas)
        out = np.empty((N_FRAMES, 4, 3, n), dtype=np.float32)
        out[0] = np.moveaxis(base, 0, -1).transpose(1, 0, 2)  # (4, 3, B) broadcast over N
        th = thetas.T.astype(np.float32)
        cos, sin = np.cos(th), np.sin(th)  # (7, N) each
        # Rows by sign, so that a signed axis needs no extra multiplication.
        trig = {1.0: (list(cos), list(sin)), -1.0: (list(-cos), list(-sin))}
        tmp = np.empty((3, n), dtype=np.float32)
        mul = np.multiply
        for i, (offsets, (a, sa), (b, sb), (c, sc)) in enumerate(self._plans):
            f, g = out[i], out[i + 1]
            fa, fb = f[a], f[b]
            # Origin: parent origin + the joint offset along the parent axes.
            if offsets:
                for k, (axis, v) in enumerate(offsets):
                    mul(f[axis], v, out=tmp)
                    np.add(f[3] if k == 0 else g[3], tmp, out=g[3])
            else:
                np.copyto(g[3], f[3])
            # Axes: the origin rotation picks +-parent axes a, b, c; then the rotation about z.
            g0, g1 = g[0], g[1]
            mul(fa, trig[sa][0][i], out=g0)  # x' = cos * a + sin * b
            mul(fb, trig[sb][1][i], out=tmp)
            g0 += tmp
            mul(fb, trig[sb][0][i], out=g1)  # y' = cos * b - sin * a
            mul(fa, trig[sa][1][i], out=tmp)
            g1 -= tmp
            mul(f[c], sc, out=g[2])
        return out

    def centres(self, thetas: np.ndarray, base: np.ndarray) -> np.ndarray:
        """(S, 3, N) float32 sphere centres at ``thetas`` (N, 7), in the frame where the base is
        ``base`` (B, 3, 4); rows in the order of ``self.spheres``."""
        f = self.frames(thetas, base)
        n = len(thetas)
        out = np.empty((len(self._radius), 3, n), dtype=np.float32)
        for link, rows, w in self._link_w:
            np.matmul(w, f[link].reshape(4, 3 * n), out=out[rows].reshape(-1, 3 * n))
        return out

    # ----------------------------------------------------------------- box queries
    def _box_base(self, box_xyz: np.ndarray, box_quat: np.ndarray) -> np.ndarray:
        """(B, 3, 4) robot base frame seen from the box frame(s): [R_b^T | -R_b^T p_b]."""
        rt = np.swapaxes(quat_matrix(np.atleast_2d(box_quat)), -1, -2)  # (B, 3, 3)
        p = -np.einsum("bij,bj->bi", rt, np.atleast_2d(np.asarray(box_xyz, dtype=np.float64)))
        return np.concatenate([rt, p[:, :, None]], axis=2)

    def _excess2(self, thetas: np.ndarray, base: np.ndarray) -> np.ndarray:
        """(S, N) squared distances of the sphere centres to the box (0 inside), float32."""
        q = self.centres(thetas, base)  # (S, 3, N) in the box frame
        np.abs(q, out=q)
        q -= self._half32
        np.maximum(q, 0.0, out=q)
        q *= q
        return q[:, 0] + q[:, 1] + q[:, 2]

    def _blocks(self, fn: Callable[[slice], np.ndarray], n: int) -> np.ndarray:
        """``fn`` over CHUNK-sized slices of range(n), on the thread pool; results concatenated."""
        parts = [slice(i, min(i + CHUNK, n)) for i in range(0, n, CHUNK)]
        if not parts:
            return np.empty(0)
        if len(parts) == 1 and n <= SMALL_BATCH:
            return fn(parts[0])  # below OpenBLAS's threading threshold: no limit to set
        # The tiny matrix products are fastest single-threaded; BLAS threads on top of ours would
        # oversubscribe the cores (measured 16x slower on 2 busy cores).
        with _BLAS.limit(limits=1, user_api="blas"):
            if self._pool is None or len(parts) == 1:
                return np.concatenate([fn(p) for p in parts])
            return np.concatenate(list(self._pool.map(fn, parts)))

    def _prepare(
        self, thetas: np.ndarray, box_xyz: np.ndarray, box_quat: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        thetas = np.asarray(thetas, dtype=np.float64)
        if thetas.ndim != 2 or thetas.shape[1] != N_JOINTS:
            raise ValueError(f"SphereChecker: thetas must be (N, {N_JOINTS}), got {thetas.shape}")
        base = self._box_base(box_xyz, box_quat)
        if len(base) not in (1, len(thetas)):
            raise ValueError("SphereChecker: give one box pose or one per configuration")
        return thetas, base

    def collides(self, thetas: np.ndarray, box_xyz: np.ndarray, box_quat: np.ndarray) -> np.ndarray:
        """(N,) True where a sphere comes within ``margin`` of the box.

        ``thetas`` (N, 7); box pose ``box_xyz`` (3,) or (N, 3), ``box_quat`` xyzw (4,) or (N, 4).
        """
        return self._collides(*self._prepare(thetas, box_xyz, box_quat))

    def _collides(
        self, thetas: np.ndarray, base: np.ndarray, margins: np.ndarray | None = None
    ) -> np.ndarray:
        """(N,) collision flags; ``margins`` (N,) m per configuration replaces ``self.margin``."""

        def block(s: slice) -> np.ndarray:
            b = base if len(base) == 1 else base[s]
            limit2 = self._limit2 if margins is None else (self._radius[:, None] + margins[None, s]) ** 2
            return (self._excess2(thetas[s], b) <= limit2).any(axis=0)

        return self._blocks(block, len(thetas)).astype(bool)

    def distance(self, thetas: np.ndarray, box_xyz: np.ndarray, box_quat: np.ndarray) -> np.ndarray:
        """(N,) lower bound (m) on the robot-box distance; <= 0 where a sphere touches the box.

        Same arguments as :meth:`collides`; a sphere whose centre is inside the box gives -radius.
        """
        return self._distance(*self._prepare(thetas, box_xyz, box_quat))

    def bounds(
        self, thetas: np.ndarray, box_xyz: np.ndarray, box_quat: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """(N,) lower and (N,) upper bound (m) on the robot-box distance (arguments of :meth:`collides`).

        The upper bound comes from the balls inside the robot; it is 0 where one touches the box.
        """
        thetas, base = self._prepare(thetas, box_xyz, box_quat)

        def block(s: slice) -> np.ndarray:
            b = base if len(base) == 1 else base[s]
            d = np.sqrt(self._excess2(thetas[s], b))  # (S, n) centre-box distances
            lower = (d - self._radius[:, None]).min(axis=0)
            upper = np.maximum(d - self._inner[:, None], 0.0).min(axis=0)
            return np.stack([lower, upper], axis=1)

        out = self._blocks(block, len(thetas)).astype(np.float64)
        return out[:, 0], out[:, 1]

    def _distance(self, thetas: np.ndarray, base: np.ndarray) -> np.ndarray:
        def block(s: slice) -> np.ndarray:
            b = base if len(base) == 1 else base[s]
            return (np.sqrt(self._excess2(thetas[s], b)) - self._radius[:, None]).min(axis=0)

        return self._blocks(block, len(thetas)).astype(np.float64)

    def validity(self, box_xyz: np.ndarray | None, box_quat: np.ndarray | None) -> ValidityBatch:
        """``is_valid_batch(thetas (N, 7)) -> (N,) bool`` for one box pose (None: no obstacle).

        Valid = inside the URDF joint limits and farther than ``margin`` from the box.
        """

        base = None if box_xyz is None else self._box_base(box_xyz, box_quat)  # once per box

        def is_valid_batch(thetas: np.ndarray) -> np.ndarray:
            thetas = np.atleast_2d(np.asarray(thetas, dtype=np.float64))
            ok = np.all((thetas >= THETA_LOWER) & (thetas <= THETA_UPPER), axis=1)
            if base is None or not ok.any():
                return ok
            return ok & ~self._collides(thetas, base)

        return is_valid_batch

    def tiered_validity(
        self, box_xyz: np.ndarray, box_quat: np.ndarray, exact: Callable[[np.ndarray], bool]
    ) -> ValidityBatch:
        """Exactly ``exact``'s verdicts, asking it only where the spheres cannot tell.

        Valid where the outer balls keep ``margin`` from the box, invalid where an inner ball comes
        within ``margin`` of it (or beyond the joint limits); ``exact(theta (7,)) -> bool`` decides
        the rest. ``exact`` must mean "robot-box distance > margin", e.g. ``Scene.clear_of_obstacle``
        for ``margin = cfg.clearance``.
        """
        base = self._box_base(box_xyz, box_quat)
        margin = np.float32(self.margin)

        def block(s: slice, thetas: np.ndarray) -> np.ndarray:
            d = np.sqrt(self._excess2(thetas[s], base))  # (S, n)
            sure_ok = ((d - self._radius[:, None]).min(axis=0) > margin).astype(np.int8)
            sure_bad = (np.maximum(d - self._inner[:, None], 0.0).min(axis=0) <= margin).astype(np.int8)
            return sure_ok - sure_bad  # 1 valid, -1 invalid, 0 undecided

        def is_valid_batch(thetas: np.ndarray) -> np.ndarray:
            thetas = np.atleast_2d(np.asarray(thetas, dtype=np.float64))
            inside = np.all((thetas >= THETA_LOWER) & (thetas <= THETA_UPPER), axis=1)
            verdict = self._blocks(lambda s: block(s, thetas), len(thetas))
            ok = inside & (verdict > 0)
            for i in np.flatnonzero(inside & (verdict == 0)):
                ok[i] = bool(exact(thetas[i]))
            return ok

        return is_valid_batch

    def funnel_validity(
        self,
        box_xyz: np.ndarray,
        box_quat: np.ndarray,
        start: np.ndarray,
        goal: np.ndarray,
        clearance: float,
        slope: float,
    ) -> ValidityBatch:
        """Like :meth:`validity` with a margin that depends on the configuration theta (7,):

        ``clip(min(d_s + slope |theta - start|_inf, d_g + slope |theta - goal|_inf), margin, clearance)``
        with ``d_s``, ``d_g`` the spheres' distances at ``start`` and ``goal`` (7,) less
        ``FUNNEL_SLACK``. So a plan keeps ``clearance`` (m) except near an end that lies closer to the
        box, where the margin narrows (``slope`` m per rad) to what that end has -- as the expert's
        clearance funnel does with PyBullet's distances. An end within ``margin`` stays invalid.
        """
        base = self._box_base(box_xyz, box_quat)
        ends = np.stack([start, goal]).astype(np.float64)  # (2, 7)
        d_end = self._distance(ends, base) - FUNNEL_SLACK  # (2,)

        def is_valid_batch(thetas: np.ndarray) -> np.ndarray:
            thetas = np.atleast_2d(np.asarray(thetas, dtype=np.float64))
            ok = np.all((thetas >= THETA_LOWER) & (thetas <= THETA_UPPER), axis=1)
            if not ok.any():
                return ok
            far = np.abs(thetas[None] - ends[:, None]).max(axis=2)  # (2, N) rad
            margins = np.clip((d_end[:, None] + slope * far).min(axis=0), self.margin, clearance)
            return ok & ~self._collides(thetas, base, margins.astype(np.float32))

        return is_valid_batch

    def table_validity(self) -> ValidityBatch:
        """``(N, 7) -> (N,) bool``: every sphere of links 3..7 (the magnet's included) lies above
        the table plane z = 0 (+ ``TABLE_MARGIN``). The spheres hold the robot, so this rules out
        table contact; links 0-2 sit on the base, which stands on the table. Sampled start and goal
        configurations keep >= 3.7 cm (goals) and >= 17 cm (starts) on the default profile."""
        moving = self.spheres.link >= FIRST_MOVING_LINK
        radius = self.spheres.radius[moving, None].astype(np.float32)  # (S', 1)
        world = np.concatenate([np.eye(3), np.zeros((3, 1))], axis=1)[None]  # robot base at the origin

        def is_valid_batch(thetas: np.ndarray) -> np.ndarray:
            thetas = np.atleast_2d(np.asarray(thetas, dtype=np.float64))
            bottom = self.centres(thetas, world)[moving, 2, :] - radius  # (S', N)
            return bottom.min(axis=0) > TABLE_MARGIN

        return is_valid_batch

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None
