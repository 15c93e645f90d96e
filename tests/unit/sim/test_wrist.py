"""Self contact proven from the balls and the wrist certificate (neuroplan.sim.wrist) is PyBullet's
answer: the simulator step and the static checks skip the query there and must not change a byte."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pybullet as pb
import pytest

from neuroplan.config import SceneConfig
from neuroplan.sim.queries import TOUCH_TOL, QueryWorld
from neuroplan.sim.world import ARM_JOINTS
from neuroplan.sim.wrist import CELLS_A, PAIR_A, PAIR_B, RANGE, wrist_certificate

CFG = SceneConfig()


@pytest.fixture(scope="module")
def world() -> Iterator[QueryWorld]:
    qw = QueryWorld(CFG)
    yield qw
    qw.close()


def _pybullet_self_contact(world: QueryWorld, theta: np.ndarray) -> bool:
    cid, robot = world._self_cid, world._self_robot
    pb.resetJointStatesMultiDof(robot, ARM_JOINTS, theta.reshape(-1, 1).tolist(), physicsClientId=cid)
    pb.performCollisionDetection(physicsClientId=cid)
    pts = pb.getContactPoints(bodyA=robot, bodyB=robot, physicsClientId=cid)
    return any(pt[8] <= TOUCH_TOL for pt in pts)


def test_self_contact_is_pybullets_answer(world: QueryWorld) -> None:
    rng = np.random.default_rng(0)
    thetas = rng.uniform(world.lower, world.upper, (1500, 7))
    thetas[:500, 5] = rng.choice([-1.0, 1.0], 500) * rng.uniform(1.6, 2.09, 500)  # wrist folded
    cert = wrist_certificate(CFG)
    proven = np.array([world.bounds.self_apart(t) and cert.clear(t) for t in thetas])
    answers = np.array([world.self_contact(t) for t in thetas])
    expected = np.array([_pybullet_self_contact(world, t) for t in thetas])
    assert np.array_equal(answers, expected)
    assert not expected[proven].any()
    assert expected.sum() >= 100 and proven.mean() > 0.7  # both kinds, and most decided


def test_a_clear_cell_holds_no_wrist_contact_anywhere(world: QueryWorld) -> None:
    """The travel bound, checked: random poses inside cells the certificate clears (the closest
    cells to contact first) have both wrist pairs apart in PyBullet."""
    cert = wrist_certificate(CFG)
    rng = np.random.default_rng(1)
    width = (cert.upper - cert.lower) / np.array(CELLS_A)
    thetas = rng.uniform(world.lower, world.upper, (3000, 7))
    thetas[:, 5] = rng.uniform(1.5, 2.09, 3000) * rng.choice([-1.0, 1.0], 3000)
    cleared = [t for t in thetas if cert.clear(t)]
    assert len(cleared) >= 500
    closest = RANGE
    for theta in cleared[:500]:
        cell = np.floor((theta[5:] - cert.lower) / width)
        q = cert.lower + (cell + rng.uniform(0, 1, 2)) * width  # anywhere in the cell
        for pair in (PAIR_A, PAIR_B):
            d = cert._distance(pair, float(q[0]), float(q[1]))
            closest = min(closest, d)
            assert d > 0.0, (pair, q)
    assert closest < 0.01  # cells next to contact were among those checked
