"""The sphere checker against PyBullet: FK, coverage of the meshes, zero missed contacts, exact distances."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Iterator

import numpy as np
import pybullet as pb
import pytest
from scipy.spatial import ConvexHull

from neuroplan.codec import THETA_LOWER, THETA_UPPER
from neuroplan.config import SceneConfig
from neuroplan.sim.checker_validation import (
    IDENTITY_BASE,
    pybullet_distances,
    random_quats,
    sample_near_box,
)
from neuroplan.sim.collision_check import (
    CHUNK,
    TOOL_SPHERES,
    SphereChecker,
    quat_matrix,
    robot_spheres,
)
from neuroplan.sim.geometry import BULLET_MESH_MARGIN, FLANGE_FACE_Z
from neuroplan.sim.queries import QueryWorld
from neuroplan.sim.sphere_fit import kuka_dir, read_stl
from neuroplan.sim.world import ARM_JOINTS

CFG = SceneConfig()
N_CASES = 20000


@pytest.fixture(scope="module")
def query_world() -> Iterator[QueryWorld]:
    qw = QueryWorld(CFG)
    yield qw
    qw.close()


@pytest.fixture(scope="module")
def checker() -> Iterator[SphereChecker]:
    c = SphereChecker(CFG, margin=0.0)
    yield c
    c.close()


def test_limits_and_fk_match_pybullet(query_world: QueryWorld, checker: SphereChecker) -> None:
    np.testing.assert_array_equal(query_world.lower, THETA_LOWER)
    np.testing.assert_array_equal(query_world.upper, THETA_UPPER)
    w = query_world.world
    thetas = np.random.default_rng(0).uniform(THETA_LOWER, THETA_UPPER, size=(25, 7))
    frames = checker.frames(thetas, IDENTITY_BASE)  # (8, 4, 3, N)
    for n, theta in enumerate(thetas):
        query_world.set_theta(theta)
        for j in ARM_JOINTS:  # pybullet link j = URDF link j + 1
            st = pb.getLinkState(w.robot, j, computeForwardKinematics=1, physicsClientId=w.cid)
            rot = np.array(pb.getMatrixFromQuaternion(st[5])).reshape(3, 3)
            np.testing.assert_allclose(frames[j + 1, 3, :, n], st[4], atol=2e-6)
            np.testing.assert_allclose(frames[j + 1, :3, :, n].T, rot, atol=2e-6)


def test_spheres_hold_every_mesh_vertex_with_bullet_margin() -> None:
    s = robot_spheres(CFG)
    for link in range(8):
        v = read_stl(kuka_dir() / "meshes" / f"link_{link}.stl")  # (V, 3) link frame
        mine = (s.link == link) & (
            np.arange(len(s.link)) < len(s.link) - TOOL_SPHERES
        )  # the arm, not the magnet
        slack = s.radius[mine][None] - np.linalg.norm(v[:, None] - s.centre[mine][None], axis=2)
        assert slack.max(axis=1).min() >= BULLET_MESH_MARGIN, f"link {link}"
        eq = ConvexHull(v).equations  # (F, 4), n . x + d <= 0 inside
        reach = eq[:, :3] @ s.centre[mine].T + eq[:, 3:4] + s.inner[mine][None]  # (F, S_l)
        assert reach.max() <= 0.0, f"link {link}: an inner ball leaves the hull"
    # The magnet cylinder's rims (flange face and far face) lie inside the tool spheres too.
    phi = np.linspace(0.0, 2 * np.pi, 64)
    rim = np.column_stack([CFG.tool_radius * np.cos(phi), CFG.tool_radius * np.sin(phi), np.zeros(64)])
    pts = np.vstack([rim, rim])
    pts[:64, 2], pts[64:, 2] = FLANGE_FACE_Z, FLANGE_FACE_Z + CFG.tool_length
    tool = s.link == 7
    slack = s.radius[tool][None] - np.linalg.norm(pts[:, None] - s.centre[tool][None], axis=2)
    assert slack.max(axis=1).min() >= BULLET_MESH_MARGIN
    tool_inner = s.inner[-TOOL_SPHERES:]  # inside the cylinder: off its side and its two faces
    assert np.all(tool_inner <= CFG.tool_radius) and np.all(tool_inner > 0)


def test_never_misses_a_pybullet_contact(query_world: QueryWorld, checker: SphereChecker) -> None:
    cases = sample_near_box(checker, np.random.default_rng(7), N_CASES)
    truth = pybullet_distances(query_world, cases)  # (N,)
    assert 0.2 < (truth <= 0).mean() < 0.8  # the draw is hard: many contacts and many near misses
    for margin in (0.0, CFG.clearance):
        c = SphereChecker(CFG, margin=margin)
        hit = c.collides(cases.thetas, cases.box_xyz, cases.box_quat)
        assert not np.any((truth <= margin) & ~hit), f"missed a contact at margin {margin}"
        assert (hit & (truth > margin)).mean() < 0.3  # conservative, not vacuous
        c.close()
    lower, upper = checker.bounds(cases.thetas, cases.box_xyz, cases.box_quat)
    np.testing.assert_array_equal(lower, checker.distance(cases.thetas, cases.box_xyz, cases.box_quat))
    free = np.isfinite(truth) & (truth > 0)
    assert np.all(lower[free] <= truth[free])  # a lower bound on PyBullet's distance
    known = np.isfinite(truth)  # inf: beyond the query range
    assert np.all(np.maximum(truth[known], 0.0) <= upper[known])  # and an upper bound
    assert np.any(upper[known] > 0)


def test_distance_is_exact_to_a_wide_face() -> None:
    """A box wider than the robot: every sphere's nearest box point is on one face."""
    cfg = SceneConfig(obstacle_size=[0.1, 6.0, 6.0])
    c = SphereChecker(cfg, margin=0.0, threads=1)
    thetas = np.random.default_rng(1).uniform(THETA_LOWER, THETA_UPPER, size=(50, 7))
    world = c.centres(thetas, IDENTITY_BASE)  # (S, 3, N)
    radius = c.spheres.radius
    face_x = 1.5
    expected = (face_x - world[:, 0, :] - radius[:, None]).min(axis=0)  # (N,)
    got = c.distance(thetas, np.array([face_x + 0.05, 0.0, 0.0]), np.array([0.0, 0.0, 0.0, 1.0]))
    np.testing.assert_allclose(got, expected, atol=1e-5)
    # The same face after a quarter turn about z of a box with x and y extents swapped.
    c2 = SphereChecker(SceneConfig(obstacle_size=[6.0, 0.1, 6.0]), margin=0.0, threads=1)
    quarter = np.array([0.0, 0.0, np.sin(np.pi / 4), np.cos(np.pi / 4)])
    got2 = c2.distance(thetas, np.array([face_x + 0.05, 0.0, 0.0]), quarter)
    np.testing.assert_allclose(got2, expected, atol=1e-5)


def test_distance_matches_brute_force_for_oriented_boxes(checker: SphereChecker) -> None:
    rng = np.random.default_rng(2)
    n = 200
    thetas = rng.uniform(THETA_LOWER, THETA_UPPER, size=(n, 7))
    xyz, quat = rng.uniform(-0.8, 0.8, size=(n, 3)), random_quats(rng, n)
    world = checker.centres(thetas, IDENTITY_BASE).astype(np.float64)  # (S, 3, N)
    radius = checker.spheres.radius
    diff = (world - xyz.T[None]).transpose(0, 2, 1)  # (S, N, 3) world offsets from the box centre
    local = np.einsum("nji,snj->sni", quat_matrix(quat), diff)  # R^T diff: box frame
    outside = np.maximum(np.abs(local) - checker.half, 0.0)
    expected = (np.linalg.norm(outside, axis=2) - radius[:, None]).min(axis=0)
    np.testing.assert_allclose(checker.distance(thetas, xyz, quat), expected, atol=1e-5)


def test_batched_equals_single_and_threads_agree() -> None:
    rng = np.random.default_rng(3)
    n = CHUNK + 123  # crosses a block boundary
    thetas = rng.uniform(THETA_LOWER, THETA_UPPER, size=(n, 7))
    box_xyz, box_quat = np.array([0.45, 0.1, 0.3]), random_quats(rng, 1)[0]
    one, two = SphereChecker(CFG, 0.02, threads=1), SphereChecker(CFG, 0.02, threads=2)
    batched = two.distance(thetas, box_xyz, box_quat)
    np.testing.assert_array_equal(batched, one.distance(thetas, box_xyz, box_quat))
    singles = np.array([one.distance(t[None], box_xyz, box_quat)[0] for t in thetas[:300]])
    np.testing.assert_allclose(batched[:300], singles, atol=1e-6)
    hit = two.collides(thetas, box_xyz, box_quat)
    np.testing.assert_array_equal(hit, batched <= 0.02)
    assert 0 < hit.sum() < n
    one.close()
    two.close()


def test_validity_checks_limits_and_box() -> None:
    c = SphereChecker(CFG, CFG.clearance, threads=1)
    thetas = np.zeros((3, 7))
    thetas[1, 0] = THETA_UPPER[0] + 1e-6  # beyond a limit
    box_xyz, box_quat = np.array([0.0, 0.0, 1.2]), np.array([0.0, 0.0, 0.0, 1.0])  # touches the raised arm
    assert c.validity(None, None)(thetas).tolist() == [True, False, True]
    assert c.validity(box_xyz, box_quat)(thetas).tolist() == [False, False, False]
    far = c.validity(np.array([3.0, 0.0, 0.0]), box_quat)
    assert far(thetas).tolist() == [True, False, True]
    c.close()


def test_imports_without_pybullet() -> None:
    code = (
        "import sys; sys.modules['pybullet'] = None; sys.modules['pybullet_data'] = None\n"
        "from neuroplan.sim.collision_check import SphereChecker\n"
        "from neuroplan.planning.hybrid import plan_hybrid\n"
        "assert 'pybullet' not in [m for m, v in sys.modules.items() if v is not None]\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_tiered_validity_is_exactly_pybullet_and_asks_it_rarely(query_world: QueryWorld) -> None:
    box_xyz, box_quat = np.array([0.45, 0.1, 0.35]), np.array([0.0, 0.0, 0.38, 0.925])
    query_world.place(np.array([100.0, 100.0, 0.0]), np.array([0.0, 0.0, 0.0, 1.0]), box_xyz, box_quat)
    thetas = np.random.default_rng(9).uniform(THETA_LOWER, THETA_UPPER, size=(1500, 7))
    exact = np.array([query_world.clear_of_obstacle(t) for t in thetas])  # PyBullet, distance > clearance
    asked = []

    def ask(theta: np.ndarray) -> bool:
        asked.append(theta)
        return query_world.clear_of_obstacle(theta)

    c = SphereChecker(CFG, CFG.clearance)
    got = c.tiered_validity(box_xyz, box_quat, ask)(thetas)
    np.testing.assert_array_equal(got, exact)
    assert 0.05 < (~exact).mean() < 0.95  # the box is in the way of many configurations
    rejected = int((~c.validity(box_xyz, box_quat)(thetas)).sum())
    assert 0 < len(asked) < rejected / 2  # the inner balls settle most of the spheres' rejections


def test_funnel_keeps_clearance_away_from_ends_and_narrows_at_them() -> None:
    c = SphereChecker(CFG, 0.0)
    rng = np.random.default_rng(12)
    box_xyz, box_quat = np.array([0.45, 0.1, 0.35]), np.array([0.0, 0.0, 0.38, 0.925])
    thetas = rng.uniform(THETA_LOWER, THETA_UPPER, size=(4000, 7))
    d = c.distance(thetas, box_xyz, box_quat)
    close = np.flatnonzero((d > 0.002) & (d < CFG.clearance / 2))  # clear, but within the clearance
    start, goal = thetas[close[0]], thetas[close[1]]
    slope = 0.15
    funnel = c.funnel_validity(box_xyz, box_quat, start, goal, CFG.clearance, slope)
    assert funnel(np.stack([start, goal])).all()  # the ends pass although they are that close
    far = np.abs(thetas[:, None] - np.stack([start, goal])[None]).max(axis=2)  # (N, 2) rad
    margin = np.clip((d[close[:2]][None] - 1e-4 + slope * far).min(axis=1), 0.0, CFG.clearance)
    got = funnel(thetas)
    decided = np.abs(d - margin) > 1e-5  # float32 ties aside
    np.testing.assert_array_equal(got[decided], (d > margin)[decided])
    away = (far.min(axis=1) > 0.2) & (d > 0) & (d < CFG.clearance)
    assert away.any() and not got[away].any()  # full clearance away from the ends
