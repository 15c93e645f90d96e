"""Collision reporting: obstacle penetration vs clear, table contact and self-collision kept apart."""

from __future__ import annotations

import numpy as np
import pybullet as pb

from neuroplan.config import SceneConfig
from neuroplan.sim import Scene, Setup, sample_setup
from neuroplan.sim.queries import TOUCH_TOL

CFG = SceneConfig()
ID_QUAT = np.array([0.0, 0.0, 0.0, 1.0])
GOAL = np.array([0.6, -0.4, CFG.cube_size / 2])
# Forward reach, EE at about (0.62, 0, 0.29); rotating joint 1 sweeps the EE sideways.
THETA_REACH = np.array([0.0, 0.7, 0.0, -1.4, 0.0, 1.0, 0.0])


def _box_at(scene: Scene, theta: np.ndarray) -> Setup:
    """A setup whose box is centred on the EE point at ``theta`` (so ``theta`` penetrates it)."""
    ee, _ = scene.fk(theta)
    start = THETA_REACH.copy()
    start[0] = -0.6
    return Setup(start, GOAL, ID_QUAT, ee, ID_QUAT, THETA_REACH)


def test_penetrating_configuration_collides_and_clear_one_does_not(scene: Scene) -> None:
    setup = _box_at(scene, THETA_REACH)
    scene.load_setup(setup)
    assert not scene.collision_free(THETA_REACH)
    assert scene.obstacle_distance(THETA_REACH) < 0.0
    assert scene.collision_free(setup.theta0)
    assert scene.obstacle_distance(setup.theta0) > CFG.clearance
    # Stepping from the clear start into the box reports the collision...
    hits = [scene.step_toward(THETA_REACH).collided for _ in range(15)]
    assert any(hits)
    assert not hits[0]
    # ...and the box holds the arm back: realised motion falls short of the command.
    assert abs(scene.theta[0] - THETA_REACH[0]) > 0.05
    # Moving away from the box (joint 1 further negative) never touches it.
    scene.load_setup(setup)
    away = setup.theta0.copy()
    away[0] -= 0.5
    # (The heavy arm overshoots under the force limit, so give it time to settle.)
    results = [scene.step_toward(away) for _ in range(40)]
    assert not any(r.collided or r.table_contact or r.self_collision for r in results)
    np.testing.assert_allclose(results[-1].state[:7], away, atol=0.03)


def test_no_obstacle_never_collides(scene: Scene) -> None:
    scene.load_setup(Setup(THETA_REACH, GOAL, ID_QUAT, None, None, THETA_REACH))
    assert scene.obstacle_distance(THETA_REACH) == float("inf")
    rng = np.random.default_rng(0)
    assert not any(scene.step(rng.uniform(-0.06, 0.06, 7)).collided for _ in range(10))


def test_table_contact_is_separate_from_obstacle_collision(scene: Scene) -> None:
    low = np.array([0.0, 1.2, 0.0, -0.8, 0.0, 0.0, 0.0])  # EE at about (0.92, 0, 0.27)
    into_table = np.array([0.0, 1.8, 0.0, -0.8, 0.0, 0.0, 0.0])  # EE 0.24 m below the table
    assert scene.collision_free(low) and not scene.collision_free(into_table)
    # Obstacle far behind the robot: only the table is in the way.
    scene.load_setup(Setup(low, GOAL, ID_QUAT, np.array([-0.8, 0.0, 0.1]), ID_QUAT, low))
    results = [scene.step_toward(into_table) for _ in range(16)]
    assert any(r.table_contact for r in results)
    assert not any(r.collided or r.self_collision for r in results)
    assert scene.theta[1] < into_table[1] - 0.05  # the table stops the arm


def _self_colliding(scene: Scene) -> tuple[np.ndarray, np.ndarray]:
    """A (clear, self-colliding) pair of nearby configurations found by a seeded search."""
    rng = np.random.default_rng(7)
    for _ in range(2000):
        bad = rng.uniform(scene.lower, scene.upper)
        if not scene._self_contact(bad):
            continue
        for k in range(1, 12):  # back off on joint 6 (bends link 7 toward link 5) until free
            ok = bad.copy()
            ok[5] -= np.sign(bad[5]) * 0.06 * k
            if scene.collision_free(ok):
                if scene._self_contact(bad) and not scene._self_contact(ok):
                    return ok, bad
                break
    raise AssertionError("no self-colliding configuration found")


def test_self_collision_is_separate_from_obstacle_and_table(scene: Scene) -> None:
    ok, bad = _self_colliding(scene)
    scene.load_setup(Setup(ok, GOAL, ID_QUAT, None, None, ok))
    assert not scene.collision_free(bad)
    results = [scene.step_toward(bad) for _ in range(14)]
    assert any(r.self_collision for r in results)
    assert not any(r.collided for r in results)
    assert scene.collision_free(ok)  # the clear start really is clear


def test_self_contact_client_agrees_with_the_query_copy_next_to_the_box(scene: Scene) -> None:
    """``self_contact`` runs in a robot-only client; the query copy, with table, cube and box placed,
    finds the very same self pairs (here at configurations touching the box, and self-colliding ones)."""
    rng = np.random.default_rng(11)
    setup = sample_setup(scene, np.random.default_rng(2), with_obstacle=True)
    scene.load_setup(setup)
    qry = scene._qry
    thetas = [(setup.theta0 + setup.theta_goal) / 2 + rng.normal(0, 0.4, 7) for _ in range(150)]
    thetas += [rng.uniform(scene.lower, scene.upper) for _ in range(150)]
    near_box = seen = 0
    for theta in np.clip(thetas, scene.lower, scene.upper):
        qry.set_theta(theta)
        pb.performCollisionDetection(physicsClientId=qry.world.cid)
        pts = pb.getContactPoints(bodyA=qry.world.robot, bodyB=qry.world.robot, physicsClientId=qry.world.cid)
        expected = any(pt[8] <= TOUCH_TOL for pt in pts)
        assert scene._self_contact(theta) == expected
        near_box += scene.penetrates(theta)
        seen += expected
    assert near_box >= 10 and seen >= 10  # both kinds of configuration were exercised
