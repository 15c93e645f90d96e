"""The fast geometric queries behind data generation agree with the exact (slow) ones."""

from __future__ import annotations

import numpy as np
import pybullet as pb
import pytest

import neuroplan.sim.sampling as sampling
from neuroplan.config import SceneConfig
from neuroplan.sim import Scene, sample_setup
from neuroplan.sim.queries import QueryWorld, yaw_box_distance
from neuroplan.sim.sampling import GOAL_HOVER, down_quat, goal_configuration, reach_down_ik
from neuroplan.sim.world import tool_offset

CFG = SceneConfig()


def _line_configs(scene: Scene, rng: np.random.Generator, n: int, seed: int) -> tuple[list, object]:
    setup = sample_setup(scene, np.random.default_rng(seed), with_obstacle=True)
    scene.load_setup(setup)
    thetas = []
    for _ in range(n):
        a = rng.uniform()
        theta = (1 - a) * setup.theta0 + a * setup.theta_goal + rng.normal(0, 0.15, 7)
        thetas.append(np.clip(theta, scene.lower, scene.upper))
    return thetas, setup


def test_penetrates_equals_signed_distance_test(scene: Scene) -> None:
    rng = np.random.default_rng(0)
    hits = 0
    for seed in range(10):
        thetas, _ = _line_configs(scene, rng, 40, seed)
        for theta in thetas:
            inside = scene.penetrates(theta)
            assert inside == (scene.obstacle_distance(theta) <= 0.0)
            hits += inside
    assert 0 < hits < 400  # both answers occur


def test_clear_of_obstacle_matches_distance_and_collision_free(scene: Scene) -> None:
    rng = np.random.default_rng(1)
    for seed in range(5):
        thetas, _ = _line_configs(scene, rng, 30, seed)
        for theta in thetas:
            clear = scene.clear_of_obstacle(theta)
            assert clear == (scene.obstacle_distance(theta) > CFG.clearance)
            if not clear:
                assert not scene.collision_free(theta)


def test_axis_points_lie_inside_the_robot(scene: Scene) -> None:
    """The premise of the obstacle prefilter: every axis point is inside the collision geometry."""
    qry = scene._qry
    cid = qry.world.cid
    probe = pb.createMultiBody(
        0, pb.createCollisionShape(pb.GEOM_SPHERE, radius=1e-3, physicsClientId=cid), physicsClientId=cid
    )
    rng = np.random.default_rng(2)
    try:
        for _ in range(25):
            theta = rng.uniform(scene.lower, scene.upper)
            for p in scene.axis_points(theta):
                pb.resetBasePositionAndOrientation(probe, p.tolist(), (0, 0, 0, 1), physicsClientId=cid)
                pts = pb.getClosestPoints(qry.world.robot, probe, 1.0, physicsClientId=cid)
                assert min(pt[8] for pt in pts) < 0.0, p  # the probe sphere overlaps the robot
    finally:
        pb.removeBody(probe, physicsClientId=cid)


def test_yaw_box_distance_is_point_to_box_distance() -> None:
    half = np.array([0.05, 0.15, 0.1])
    centre, yaw = np.array([0.5, 0.1, 0.2]), 0.7
    c, s = np.cos(yaw), np.sin(yaw)
    axes = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])  # box axes in world coordinates
    inside = centre + 0.9 * half @ axes
    face = centre + (half[0] + 0.03) * axes[0]  # 3 cm beyond the +x face
    corner = centre + (half + 0.01) @ axes  # 1 cm beyond a corner along each box axis

    def dist(points: np.ndarray) -> float:
        return float(yaw_box_distance(np.atleast_2d(points), centre[None], np.array([yaw]), half)[0])

    assert dist(inside) == 0.0
    assert dist(face) == pytest.approx(0.03)
    assert dist(corner) == pytest.approx(np.sqrt(3) * 0.01)
    assert dist(np.stack([face, corner])) == pytest.approx(np.sqrt(3) * 0.01)
    # B boxes at once: the same box shifted 1 m up is 1 m - 0.1 m above the face point's height.
    many = yaw_box_distance(
        face[None], np.stack([centre, centre + np.array([0, 0, 1.0])]), np.array([yaw, yaw]), half
    )
    assert many == pytest.approx([0.03, np.hypot(0.03, 0.9)])


def test_prefilter_changes_no_sampling_decision(scene: Scene, monkeypatch: pytest.MonkeyPatch) -> None:
    """With the prefilter disabled, the same seeds give bit-identical setups."""
    fast = [sample_setup(scene, np.random.default_rng(seed), with_obstacle=True) for seed in range(25)]
    monkeypatch.setattr(sampling, "PREFILTER_SLACK", np.inf)  # never rejects: every draw is queried
    slow = [sample_setup(scene, np.random.default_rng(seed), with_obstacle=True) for seed in range(25)]
    for a, b in zip(fast, slow, strict=True):
        for name in ("theta0", "goal_xyz", "goal_quat", "obstacle_xyz", "obstacle_quat", "theta_goal"):
            assert np.array_equal(getattr(a, name), getattr(b, name)), name


def test_reach_down_ik_is_exact_and_points_the_magnet_down(scene: Scene) -> None:
    rng = np.random.default_rng(3)
    for _ in range(50):
        radius, az = rng.uniform(*CFG.goal_radius), rng.uniform(-CFG.goal_azimuth, CFG.goal_azimuth)
        target = np.array([radius * np.cos(az), radius * np.sin(az), rng.uniform(0.04, 0.3)])
        theta = reach_down_ik(target, tool_offset(CFG))
        assert theta is not None
        ee, q = scene.fk(theta)
        assert np.linalg.norm(ee - target) < 1e-6
        assert abs(abs(float(np.dot(q, down_quat(az)))) - 1.0) < 1e-9
        assert theta[1] - theta[3] > 0  # elbow up: the forearm points further out than the upper arm


def test_reach_down_ik_refuses_unreachable_targets() -> None:
    assert reach_down_ik(np.array([2.0, 0.0, 0.1]), tool_offset(CFG)) is None  # beyond the arm's reach


def test_goal_configuration_hovers_above_the_cube(scene: Scene) -> None:
    goal = np.array([0.6, -0.2, CFG.cube_size / 2])
    theta = goal_configuration(scene, goal)
    ee, _ = scene.fk(theta)
    assert np.allclose(ee, goal + np.array([0.0, 0.0, CFG.cube_size / 2 + GOAL_HOVER]), atol=1e-6)


def test_placements_never_queried_leave_every_answer_as_one_placement_does() -> None:
    """QueryWorld.place is applied lazily: after several placements with no query between them, the
    answers (and the poses PyBullet holds) are those of a fresh copy placed once with the last."""
    rng = np.random.default_rng(4)
    with Scene(CFG) as sampler:
        setups = [sample_setup(sampler, rng, with_obstacle=True) for _ in range(4)]
    lazy, fresh = QueryWorld(CFG), QueryWorld(CFG)
    try:
        for s in setups[:-1]:
            lazy.place(s.goal_xyz, s.goal_quat, None, None)
            lazy.move_obstacle(s.obstacle_xyz, s.obstacle_quat)
        last = setups[-1]
        lazy.place(last.goal_xyz, last.goal_quat, last.obstacle_xyz, last.obstacle_quat)
        fresh.place(last.goal_xyz, last.goal_quat, last.obstacle_xyz, last.obstacle_quat)
        for body in ("cube", "obstacle"):
            held = [
                pb.getBasePositionAndOrientation(getattr(w.world, body), physicsClientId=w.world.cid)
                for w in (lazy, fresh)
            ]
            assert held[0] == held[1]
        thetas = [last.theta0, last.theta_goal, *(rng.uniform(lazy.lower, lazy.upper) for _ in range(30))]
        for theta in thetas:
            assert lazy.penetrates(theta) == fresh.penetrates(theta)
            assert lazy.obstacle_distance(theta) == fresh.obstacle_distance(theta)
            assert lazy.cube_distance(theta, 0.05) == fresh.cube_distance(theta, 0.05)
            assert lazy.collision_free(theta) == fresh.collision_free(theta)
        assert lazy.box_cube_distance(0.5) == fresh.box_cube_distance(0.5) < 0.5
    finally:
        lazy.close()
        fresh.close()
