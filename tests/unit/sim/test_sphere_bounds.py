"""Sphere verdicts (neuroplan.sim.sphere_bounds) against PyBullet: the FK, and that a decided verdict
is always PyBullet's answer (the data generators skip those queries and must not change a byte)."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pybullet as pb
import pytest

from neuroplan.config import SceneConfig
from neuroplan.sim.collision_check import quat_matrix
from neuroplan.sim.queries import QueryWorld
from neuroplan.sim.sampling import yaw_quat
from neuroplan.sim.sphere_bounds import SphereBounds

CFG = SceneConfig()
ROOM = np.array([0.0, 0.0, 0.0, 1.0])


@pytest.fixture(scope="module")
def world() -> Iterator[QueryWorld]:
    qw = QueryWorld(CFG)
    yield qw
    qw.close()


def test_frames_match_pybullet_link_frames(world: QueryWorld) -> None:
    bounds = SphereBounds(CFG)
    thetas = np.random.default_rng(0).uniform(world.lower, world.upper, (50, 7))
    frames = bounds.frames(thetas, np.eye(4))  # (8, N, 4, 4)
    w = world.world
    for n, theta in enumerate(thetas):
        world.set_theta(theta)
        states = pb.getLinkStates(w.robot, range(7), computeForwardKinematics=1, physicsClientId=w.cid)
        for link, st in enumerate(states, start=1):
            assert np.allclose(frames[link, n, :3, 3], st[4], atol=1e-6)
            assert np.allclose(frames[link, n, :3, :3], quat_matrix(np.array(st[5])), atol=1e-6)


@pytest.mark.parametrize("margin", [0.0, CFG.clearance])
def test_decided_verdicts_are_pybullets_answers(world: QueryWorld, margin: float) -> None:
    """Near a box, most configurations are decided, and every decided one as PyBullet decides it."""
    rng = np.random.default_rng(1)
    box_xyz, box_quat = np.array([0.45, 0.1, 0.25]), yaw_quat(0.4)
    world.place(np.array([0.6, 0.0, CFG.cube_size / 2]), ROOM, box_xyz, box_quat)
    thetas = rng.uniform(world.lower, world.upper, (600, 7))
    verdicts = world.obstacle_verdicts(thetas, margin)
    clear = np.array(
        [not world.penetrates(t) if margin == 0.0 else world.clear_of_obstacle(t) for t in thetas]
    )
    assert np.all(clear[verdicts > 0]) and not np.any(clear[verdicts < 0])
    assert np.mean(verdicts != 0) > 0.9
    assert (verdicts < 0).any() and (verdicts > 0).any()


def test_yaw_boxes_agree_with_one_box_at_a_time() -> None:
    bounds = SphereBounds(CFG)
    rng = np.random.default_rng(2)
    theta = rng.uniform(-0.3, 0.3, 7)  # the arm about upright: boxes around it, some touching
    xyz = rng.uniform([-0.4, -0.4, 0.2], [0.4, 0.4, 1.2], (40, 3))
    yaw = rng.uniform(-np.pi, np.pi, 40)
    many = bounds.yaw_box_verdicts(theta, xyz, yaw, CFG.clearance)
    one = [
        bounds.box_verdicts(theta[None], bounds.box_frame(x, yaw_quat(a)), CFG.clearance)[0]
        for x, a in zip(xyz, yaw, strict=True)
    ]
    assert many.tolist() == one
    assert set(many.tolist()) >= {-1, 1}


def test_infinite_slack_decides_nothing_and_no_obstacle_is_far(world: QueryWorld) -> None:
    bounds = SphereBounds(CFG)
    thetas = np.random.default_rng(3).uniform(world.lower, world.upper, (20, 7))
    frame = bounds.box_frame(np.array([0.45, 0.0, 0.3]), ROOM)
    assert not bounds.box_verdicts(thetas, frame, 0.0, slack=np.inf).any()
    world.place(np.array([0.6, 0.0, CFG.cube_size / 2]), ROOM, None, None)
    assert (world.obstacle_verdicts(thetas, CFG.clearance) == 1).all()
