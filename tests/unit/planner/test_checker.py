"""The verified planner's checker: joint limits, box (at the clearance, PyBullet's verdicts), table and
self contact each reject what they should; the batched self-contact certificate gives the scene's
own verdicts."""

from __future__ import annotations

import numpy as np

from neuroplan.codec import THETA_LOWER, THETA_UPPER
from neuroplan.config import SceneConfig
from neuroplan.planner.checker import HybridPlanner
from neuroplan.planner.self_check import BALL_BLOCK
from neuroplan.planning import interpolate
from neuroplan.sim import Scene, Setup, sample_setup

CFG = SceneConfig()


def test_batched_self_contact_is_the_scenes_verdict(hybrid: HybridPlanner, scene: Scene) -> None:
    thetas = np.random.default_rng(7).uniform(THETA_LOWER, THETA_UPPER, (600, 7))
    expected = np.array([scene._self_contact(q) for q in thetas])
    assert 0 < expected.sum() < len(thetas)  # both kinds present
    np.testing.assert_array_equal(hybrid.self_contact.contact(scene, thetas), expected)


def test_ball_certificate_is_every_ball_pair_apart(hybrid: HybridPlanner) -> None:
    """The vectorised, blocked ball test says exactly "every ball pair of every checked body pair is
    farther than its reach", computed here pair by pair and row by row (more rows than a block)."""
    sc = hybrid.self_contact
    thetas = np.random.default_rng(8).uniform(THETA_LOWER, THETA_UPPER, (BALL_BLOCK + 37, 7))
    c = sc.checker.centres(thetas, np.concatenate([np.eye(3), np.zeros((3, 1))], axis=1)[None])
    c = c.astype(np.float64)  # (S, 3, N)
    expected = [
        all(
            (((c[sc.members[a]][:, None, :, n] - c[sc.members[b]][None, :, :, n]) ** 2).sum(-1) > r2).all()
            for a, b, r2 in sc.pairs
        )
        for n in range(len(thetas))
    ]
    got = sc.balls_apart(thetas)
    assert 0 < got.sum() < len(thetas)
    np.testing.assert_array_equal(got, expected)


def _first(thetas: np.ndarray, test) -> np.ndarray:
    return next(q for q in thetas if test(q))


def _blocked(scene: Scene, rng: np.random.Generator) -> Setup:
    """An obstacle setup whose straight start-goal line enters the box (left loaded in ``scene``)."""
    for _ in range(200):
        s = sample_setup(scene, rng, with_obstacle=True)
        scene.load_setup(s)
        if any(scene.penetrates(q) for q in interpolate(s.theta0, s.theta_goal, dq_max=0.02)):
            return s
    raise AssertionError("no sampled line enters the box")


def test_each_check_rejects_its_contact(hybrid: HybridPlanner, scene: Scene) -> None:
    rng = np.random.default_rng(11)
    s = _blocked(scene, rng)
    valid = hybrid.validity(scene, s)
    line = interpolate(s.theta0, s.theta_goal, dq_max=0.005)
    box = _first(line, scene.penetrates)
    near = _first(line, lambda q: 0 < scene.obstacle_distance(q) <= CFG.clearance)
    random = np.random.default_rng(3).uniform(THETA_LOWER, THETA_UPPER, (2000, 7))
    self_hit = _first(random, lambda q: scene._self_contact(q) and scene.obstacle_distance(q) > 0.1)
    table = np.array([0.0, 2.0, 0.0, 0.0, 0.0, 0.0, 0.0])  # shoulder bent 115 deg: the arm in the table
    outside = s.theta0.copy()
    outside[0] = THETA_UPPER[0] + 0.01
    verdicts = valid(np.stack([s.theta0, s.theta_goal, box, near, self_hit, table, outside]))
    assert verdicts.tolist() == [True, True, False, False, False, False, False]


def test_ends_inside_the_clearance_get_a_funnel(hybrid: HybridPlanner, scene: Scene) -> None:
    s = _blocked(scene, np.random.default_rng(12))
    line = interpolate(s.theta0, s.theta_goal, dq_max=0.005)
    start = _first(line, lambda q: 0.005 < scene.obstacle_distance(q) < CFG.clearance)
    moved = Setup(start, s.goal_xyz, s.goal_quat, s.obstacle_xyz, s.obstacle_quat, s.theta_goal)
    assert not hybrid.validity(scene, s)(start[None])[0]  # elsewhere on a path it is too close
    valid = hybrid.validity(scene, moved)
    assert valid(start[None])[0]  # as an end it is valid: collision-free, inside the clearance
    res = hybrid.solve(scene, moved, np.zeros((0, 7)), seed=0)
    assert res.ok, res.status


def _touches(scene: Scene, thetas: np.ndarray) -> bool:
    return any(scene._self_contact(q) for q in thetas)


def _leave_contact(scene: Scene, c: np.ndarray, d: np.ndarray) -> np.ndarray | None:
    """The first pose free of self contact on the ray ``c + s d`` (s up to 2 rad), inside the limits."""
    for s in np.arange(0.05, 2.0, 0.05):
        q = c + s * d
        if np.any(q < THETA_LOWER) or np.any(q > THETA_UPPER):
            return None
        if not scene._self_contact(q):
            return q
    return None


def test_a_path_that_touches_itself_is_planned_again(hybrid: HybridPlanner, scene: Scene) -> None:
    """Self contact is checked lazily (after the search): a straight line through a self-contact
    pose, which the box and table checks pass, must not come back."""
    rng = np.random.default_rng(21)
    table = hybrid.checker.table_validity()
    for _ in range(3000):
        c = rng.uniform(THETA_LOWER, THETA_UPPER)
        if not scene._self_contact(c):
            continue
        exits = [_leave_contact(scene, c, d / np.abs(d).max()) for d in rng.normal(size=(8, 7))]
        exits = [e for e in exits if e is not None and table(e[None])[0]]
        crosses = [(x, y) for x in exits for y in exits if _touches(scene, interpolate(x, y, dq_max=0.02))]
        ends = crosses[0] if crosses else None
        if ends is not None:
            break
    else:
        raise AssertionError("no sampled line crosses a self-contact pose")
    a, b = ends
    line = interpolate(a, b, dq_max=0.02)
    setup = Setup(a, np.array([0.6, 0.0, 0.025]), np.array([0.0, 0.0, 0.0, 1.0]), None, None, b)
    res = hybrid.solve(scene, setup, line[1:-1], seed=0)
    assert res.ok, res.status
    assert not any(scene._self_contact(q) for q in res.dense)
