"""Sphere verdicts (neuroplan.sim.sphere_bounds) against PyBullet: the FK, and that a decided verdict
is always PyBullet's answer (the data generators skip those queries and must not change a byte)."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pybullet as pb
import pytest

from neuroplan.config import SceneConfig
from neuroplan.sim.collision_check import quat_matrix
from neuroplan.sim.geometry import tool_offset
from neuroplan.sim.queries import TABLE_SLACK, TOUCH_TOL, QueryWorld
from neuroplan.sim.sampling import (
    FK_PREFILTER_SLACK,
    GOAL_HOVER,
    START_CUBE_CLEARANCE,
    reach_down_ik,
    yaw_quat,
)
from neuroplan.sim.sphere_bounds import SELF_SLACK, SphereBounds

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


def test_ee_frame_is_pybullets_fk(world: QueryWorld) -> None:
    """The start and goal samplers decide clear-cut checks on this FK alone (FK_PREFILTER_SLACK)."""
    bounds = SphereBounds(CFG)
    thetas = np.random.default_rng(4).uniform(world.lower, world.upper, (300, 7))
    err = max(float(np.abs(bounds.ee_frame(t)[:3, 3] - world.fk(t)[0]).max()) for t in thetas)
    rot = max(float(np.abs(bounds.ee_frame(t)[:3, :3] - quat_matrix(world.fk(t)[1])).max()) for t in thetas)
    assert err < FK_PREFILTER_SLACK / 10 and rot < FK_PREFILTER_SLACK / 10


def _table_contact(world: QueryWorld, theta: np.ndarray) -> bool:
    """PyBullet's own answer: a robot link other than the base touches the plane."""
    w = world.world
    world.set_theta(theta)
    pb.performCollisionDetection(physicsClientId=w.cid)
    pts = pb.getContactPoints(bodyA=w.robot, bodyB=w.plane, physicsClientId=w.cid)
    return any(pt[8] <= TOUCH_TOL and pt[3] != -1 for pt in pts)


def test_balls_above_the_table_mean_no_table_contact(world: QueryWorld) -> None:
    bounds = SphereBounds(CFG)
    world.place(np.array([0.6, 0.0, CFG.cube_size / 2]), ROOM, None, None)
    rng = np.random.default_rng(5)
    thetas = rng.uniform(world.lower, world.upper, (600, 7))
    thetas[:300, 1] = rng.uniform(1.2, world.upper[1], 300)  # leaning far forward: often on the table
    lowest = np.array([bounds.lowest_ball(t) for t in thetas])
    touching = np.array([_table_contact(world, t) for t in thetas])
    assert not touching[lowest > TABLE_SLACK].any()
    assert touching.sum() >= 20 and (lowest > TABLE_SLACK).mean() > 0.5  # both sides were exercised


def test_collision_free_equals_the_full_contact_query(world: QueryWorld) -> None:
    """Off the table, collision_free asks the robot-only client about self contact: the same answer
    as the query copy's own contacts (self or table), at configurations of every kind."""
    world.place(np.array([0.6, 0.0, CFG.cube_size / 2]), ROOM, None, None)
    w = world.world
    rng = np.random.default_rng(6)
    thetas = rng.uniform(world.lower, world.upper, (400, 7))
    free = 0
    for theta in thetas:
        world.set_theta(theta)
        pb.performCollisionDetection(physicsClientId=w.cid)
        pts = pb.getContactPoints(bodyA=w.robot, physicsClientId=w.cid)
        self_pts = any(pt[8] <= TOUCH_TOL and pt[2] == w.robot for pt in pts)
        expected = not (self_pts or _table_contact(world, theta))
        assert world.collision_free(theta) == expected
        free += expected
    assert 50 <= free <= 350


def test_a_far_cube_verdict_is_pybullets_answer(world: QueryWorld) -> None:
    cube_xyz = np.array([0.55, 0.1, CFG.cube_size / 2])
    world.place(cube_xyz, yaw_quat(0.7), None, None)
    above = reach_down_ik(cube_xyz + np.array([0.0, 0.0, CFG.cube_size / 2 + GOAL_HOVER]), tool_offset(CFG))
    thetas = np.clip(above + np.random.default_rng(7).normal(0, 0.15, (400, 7)), world.lower, world.upper)
    far = np.array([world.cube_verdict(t, START_CUBE_CLEARANCE) > 0 for t in thetas])
    dist = np.array([world.cube_distance(t, START_CUBE_CLEARANCE) for t in thetas])
    assert (dist[far] >= START_CUBE_CLEARANCE).all()
    assert far.sum() >= 50 and (dist < START_CUBE_CLEARANCE).sum() >= 50  # both sides exercised


def _without_hubs(balls: tuple, radius_at: int) -> tuple:
    """``balls`` with every hub radius infinite: no link (or body pair) is ever skipped."""
    hubs = balls[radius_at].copy()
    hubs[:, 3] = np.inf
    return (*balls[:radius_at], hubs, *balls[radius_at + 1 :])


def test_hub_skips_give_the_ball_by_ball_verdicts() -> None:
    """A link (or body pair) is skipped only when its hub proves every ball of it beyond the
    threshold: with and without the skips every verdict is the same, near the box and far."""
    from neuroplan.sim import sphere_kernels as k

    bounds = SphereBounds(CFG)
    rng = np.random.default_rng(5)
    thetas = rng.uniform(-2.0, 2.0, (400, 7))
    xyz = np.column_stack(
        [rng.uniform(0.2, 0.7, 400), rng.uniform(-0.4, 0.4, 400), rng.uniform(0.05, 0.5, 400)]
    )
    yaw = rng.uniform(-np.pi, np.pi, 400)
    for margin, slack in ((0.0, 0.0), (CFG.clearance, 1e-4)):
        balls = bounds._box_balls(margin, slack, bounds.half)
        plain = _without_hubs(balls, 5)
        frame = bounds.box_frame(xyz[0], yaw_quat(yaw[0]))
        fast = k.box_verdicts(thetas, frame, balls)
        assert (fast == k.box_verdicts(thetas, frame, plain)).all()
        assert len(set(fast.tolist())) == 3  # all three verdicts occur
        for theta in thetas[:40]:
            assert (
                k.yaw_box_verdicts(theta, xyz, yaw, balls) == k.yaw_box_verdicts(theta, xyz, yaw, plain)
            ).all()
    folded = rng.uniform(-2.9, 2.9, (4000, 7))  # ~1 in 80 has two balls of a pair overlapping
    apart = [bounds.self_apart(t) for t in folded]
    plain = _without_hubs(bounds._self_balls, 7)
    assert apart == [k.balls_apart(t, plain, SELF_SLACK) for t in folded]
    assert 0 < sum(apart) < len(apart)
