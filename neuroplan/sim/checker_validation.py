"""Ground truth for the sphere checker: PyBullet robot-box distances on configurations near the box.

Used by ``benchmarks/collision_check.py`` and ``tests/unit/sim/test_collision_check.py``: both draw
hard cases (the box placed right at a random point of the arm, so distances cluster around 0) and
compare :class:`~neuroplan.sim.collision_check.SphereChecker` with PyBullet's closest points.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pybullet as pb

from neuroplan.codec import THETA_LOWER, THETA_UPPER
from neuroplan.sim.collision_check import SphereChecker
from neuroplan.sim.queries import QueryWorld

# The box centre lands within its half extent plus this (m) of a random sphere centre of the arm.
NEAR_BOX_SPREAD = 0.2
# PyBullet reports distances up to this range (m); farther reads as inf.
TRUTH_RANGE = 0.1
IDENTITY_BASE = np.concatenate([np.eye(3), np.zeros((3, 1))], axis=1)[None]  # (1, 3, 4)


@dataclass(frozen=True)
class NearBoxCases:
    """N configurations, each with its own box pose."""

    thetas: np.ndarray  # (N, 7) rad, inside the URDF joint limits
    box_xyz: np.ndarray  # (N, 3) m
    box_quat: np.ndarray  # (N, 4) xyzw: yaw-only for the first half (as in setups), any for the rest


def random_quats(rng: np.random.Generator, n: int) -> np.ndarray:
    """(n, 4) xyzw rotations uniform on SO(3) (normalised Gaussian quaternions)."""
    q = rng.standard_normal((n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def sample_near_box(checker: SphereChecker, rng: np.random.Generator, n: int) -> NearBoxCases:
    """``n`` random configurations, each with a box placed close to a random sphere of the arm."""
    thetas = rng.uniform(THETA_LOWER, THETA_UPPER, size=(n, 7))
    centres = checker.centres(thetas, IDENTITY_BASE)  # (S, 3, N) world frame
    pick = rng.integers(len(centres), size=n)
    anchor = centres[pick, :, np.arange(n)].astype(np.float64)  # (N, 3)
    spread = checker.half + NEAR_BOX_SPREAD
    box_xyz = anchor + rng.uniform(-spread, spread, size=(n, 3))
    yaw = rng.uniform(-np.pi, np.pi, size=n)
    quat = random_quats(rng, n)
    half = n // 2
    quat[:half] = np.column_stack([np.zeros((half, 2)), np.sin(yaw[:half] / 2), np.cos(yaw[:half] / 2)])
    return NearBoxCases(thetas, box_xyz, quat)


def pybullet_distances(world: QueryWorld, cases: NearBoxCases) -> np.ndarray:
    """(N,) PyBullet robot-box distance (m) of each case (negative = penetration, inf beyond range)."""
    out = np.full(len(cases.thetas), np.inf)
    far = np.array([100.0, 100.0, 0.0])  # the cube is out of the way; only the box matters
    for i, (theta, xyz, quat) in enumerate(zip(cases.thetas, cases.box_xyz, cases.box_quat, strict=True)):
        world.place(far, np.array([0.0, 0.0, 0.0, 1.0]), xyz, quat)
        w = world.world  # after the placement: PyBullet gets placed poses when the world is read
        world.set_theta(theta)
        pts = pb.getClosestPoints(w.robot, w.obstacle, TRUTH_RANGE, physicsClientId=w.cid)
        out[i] = min((pt[8] for pt in pts), default=np.inf)
    return out
