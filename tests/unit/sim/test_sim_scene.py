"""Scene: determinism, kinematics (EE point, FK, IK), control clipping, magnet, state layout."""

from __future__ import annotations

import numpy as np
import pybullet as pb
import pytest

from neuroplan.codec import NO_OBSTACLE_VALUE, OBSTACLE_SLICE, STATE, STATE_DIM
from neuroplan.config import SceneConfig
from neuroplan.sim import Scene, Setup, sample_setup
from neuroplan.sim.world import FLANGE_FACE_Z, FLANGE_LINK

CFG = SceneConfig()


@pytest.fixture(scope="module")
def free_setup(scene: Scene) -> Setup:
    return sample_setup(scene, np.random.default_rng(11), with_obstacle=False)


@pytest.fixture(scope="module")
def box_setup(scene: Scene) -> Setup:
    return sample_setup(scene, np.random.default_rng(12), with_obstacle=True)


def _rollout(scene: Scene, setup: Setup, seed: int, n: int = 25) -> np.ndarray:
    """(n + 1, 29) states of a random rollout drifting toward the goal, magnet toggling."""
    rng = np.random.default_rng(seed)
    states = [scene.load_setup(setup)]
    for _ in range(n):
        dtheta = rng.uniform(-0.08, 0.08, 7) + 0.1 * (setup.theta_goal - scene.theta)
        states.append(scene.step(dtheta, int(rng.integers(-1, 2))).state)
    return np.array(states)


def _same_quat(q1: np.ndarray, q2: np.ndarray, atol: float) -> bool:
    return abs(abs(float(np.dot(q1, q2))) - 1.0) < atol


def test_same_seed_same_setup_and_rollout_bit_for_bit(scene: Scene, box_setup: Setup) -> None:
    with Scene(CFG) as fresh:
        again = sample_setup(fresh, np.random.default_rng(12), with_obstacle=True)
        for name in ("theta0", "goal_xyz", "goal_quat", "obstacle_xyz", "obstacle_quat", "theta_goal"):
            assert np.array_equal(getattr(again, name), getattr(box_setup, name)), name
        reference = _rollout(fresh, box_setup, seed=3)
    # The shared scene has a long history (other setups, queries, attachments): no influence.
    _rollout(scene, sample_setup(scene, np.random.default_rng(99), True), seed=4)
    scene.ik(np.array([0.5, 0.1, 0.3]))
    assert np.array_equal(_rollout(scene, box_setup, seed=3), reference)
    assert np.array_equal(_rollout(scene, box_setup, seed=3), reference)


def test_place_setup_leaves_the_scene_as_load_setup_does(scene: Scene, box_setup: Setup) -> None:
    reference = _rollout(scene, box_setup, seed=6)
    scene.step(np.full(7, 0.05), 1)  # some history: the magnet on, the robot moved
    scene.place_setup(box_setup)
    assert np.array_equal(scene.state(), reference[0])
    rng = np.random.default_rng(6)
    for k in range(1, len(reference)):
        dtheta = rng.uniform(-0.08, 0.08, 7) + 0.1 * (box_setup.theta_goal - scene.theta)
        assert np.array_equal(scene.step(dtheta, int(rng.integers(-1, 2))).state, reference[k]), k


def test_queries_leave_the_simulation_untouched(scene: Scene, box_setup: Setup) -> None:
    rng = np.random.default_rng(5)
    actions = [(rng.uniform(-0.06, 0.06, 7), int(rng.integers(-1, 2))) for _ in range(10)]
    scene.load_setup(box_setup)
    reference = np.array([scene.step(d, m).state for d, m in actions])
    scene.load_setup(box_setup)
    states = []
    for d, m in actions:
        before = scene.state()
        for q in rng.uniform(scene.lower, scene.upper, size=(5, 7)):
            scene.fk(q)
            scene.collision_free(q)
            scene.obstacle_distance(q)
        scene.ik(np.array([0.5, 0.0, 0.4]), seed_theta=box_setup.theta_goal)
        scene.goal_state(box_setup)
        assert np.array_equal(scene.state(), before)
        states.append(scene.step(d, m).state)
    assert np.array_equal(np.array(states), reference)


def test_state_layout_and_obstacle_sentinel(scene: Scene, free_setup: Setup, box_setup: Setup) -> None:
    s = scene.load_setup(free_setup)
    assert s.shape == (STATE_DIM,) and s.dtype == np.float64
    assert np.all(s[OBSTACLE_SLICE] == NO_OBSTACLE_VALUE)
    assert np.array_equal(s[STATE["theta"].slice], free_setup.theta0)
    assert s[STATE["mgt"].slice][0] == 0.0
    np.testing.assert_allclose(s[STATE["g_xyz"].slice], free_setup.goal_xyz, atol=1e-9)
    s = scene.load_setup(box_setup)
    np.testing.assert_allclose(s[STATE["o_xyz"].slice], box_setup.obstacle_xyz)
    for head in ("ef_R", "g_R", "o_R"):
        q = s[STATE[head].slice]
        assert abs(np.linalg.norm(q) - 1.0) < 1e-9 and q[3] >= 0.0
    rebuilt = Setup.from_state(s, box_setup.theta_goal)
    assert np.array_equal(rebuilt.theta0, box_setup.theta0)
    np.testing.assert_allclose(rebuilt.obstacle_xyz, box_setup.obstacle_xyz)
    assert Setup.from_state(scene.load_setup(free_setup), free_setup.theta_goal).obstacle_xyz is None


def test_ee_point_is_flange_link_frame_plus_tool_offset(scene: Scene, box_setup: Setup) -> None:
    sim = scene._sim
    rng = np.random.default_rng(1)
    scene.load_setup(box_setup)
    for _ in range(5):
        state = scene.step(rng.uniform(-0.06, 0.06, 7)).state
        ls = pb.getLinkState(sim.robot, FLANGE_LINK, computeForwardKinematics=1, physicsClientId=sim.cid)
        pos, quat = np.array(ls[4]), np.array(ls[5])  # URDF link frame, not the COM frame ls[0:2]
        z_axis = np.array(pb.getMatrixFromQuaternion(quat)).reshape(3, 3)[:, 2]
        expected = pos + (FLANGE_FACE_Z + CFG.tool_length) * z_axis
        np.testing.assert_allclose(state[STATE["ef_xyz"].slice], expected, atol=1e-6)
        assert _same_quat(state[STATE["ef_R"].slice], quat, 1e-6)
        fk_xyz, fk_q = scene.fk(state[STATE["theta"].slice])
        np.testing.assert_allclose(fk_xyz, expected, atol=1e-6)
        assert _same_quat(fk_q, quat, 1e-6)


def test_ik_round_trip(scene: Scene) -> None:
    rng = np.random.default_rng(2)
    solved = 0
    for _ in range(12):
        q_true = rng.uniform(0.6 * scene.lower, 0.6 * scene.upper)
        xyz, quat = scene.fk(q_true)
        seed = np.clip(q_true + rng.uniform(-0.3, 0.3, 7), scene.lower, scene.upper)
        q = scene.ik(xyz, seed_theta=seed)
        if q is not None:
            solved += 1
            assert np.linalg.norm(scene.fk(q)[0] - xyz) <= 0.01
            assert np.all(q >= scene.lower) and np.all(q <= scene.upper)
        q = scene.ik(xyz, quat, seed_theta=seed, tol=0.005, rot_tol=0.05)
        if q is not None:
            p, r = scene.fk(q)
            assert np.linalg.norm(p - xyz) <= 0.005 and _same_quat(r, quat, 1e-3)
    assert solved >= 10
    assert scene.ik(np.array([3.0, 0.0, 0.5])) is None  # out of reach


def test_dtheta_is_clipped_to_dq_max(scene: Scene, free_setup: Setup) -> None:
    big = np.array([1.0, -1.0, 0.5, -0.2, 2.0, -3.0, 0.07])
    scene.load_setup(free_setup)
    a = scene.step(big)
    scene.load_setup(free_setup)
    b = scene.step(np.clip(big, -CFG.dq_max, CFG.dq_max))
    assert np.array_equal(a.state, b.state)
    assert np.all(np.abs(a.realised_dtheta) <= CFG.dq_max * 1.5)
    # step_toward commands the clipped difference too.
    scene.load_setup(free_setup)
    c = scene.step_toward(free_setup.theta0 + big)
    assert np.array_equal(c.state, a.state)


def test_magnet_attaches_inside_radius_only_and_cube_follows(scene: Scene, free_setup: Setup) -> None:
    far = scene.load_setup(free_setup)  # start EE is >= 0.2 m from the cube
    assert np.linalg.norm(far[STATE["ef_xyz"].slice] - far[STATE["g_xyz"].slice]) > CFG.magnet_radius
    res = scene.step(np.zeros(7), dmgt=1)
    assert scene.magnet_on and not scene.attached and res.state[STATE["mgt"].slice][0] == 1.0
    scene.step(np.zeros(7), dmgt=-1)
    assert not scene.magnet_on

    scene.reset_robot(free_setup.theta_goal)
    res = scene.step(np.zeros(7), dmgt=1)
    assert scene.attached
    goal = scene.goal_state(free_setup)
    np.testing.assert_allclose(res.state[:11], goal[:11], atol=2e-3)
    np.testing.assert_allclose(res.state[15:], goal[15:], atol=2e-3)
    assert _same_quat(res.state[STATE["ef_R"].slice], goal[STATE["ef_R"].slice], 1e-4)
    start_cube = res.state[STATE["g_xyz"].slice].copy()
    lift = np.zeros(7)
    lift[1] = -CFG.dq_max  # shoulder back: the tool rises
    offsets = []
    for _ in range(8):
        s = scene.step(lift).state
        offsets.append(np.linalg.norm(s[STATE["ef_xyz"].slice] - s[STATE["g_xyz"].slice]))
    assert np.linalg.norm(s[STATE["g_xyz"].slice] - start_cube) > 0.05
    assert max(offsets) - min(offsets) < 0.005
    scene.step(np.zeros(7), dmgt=-1)
    assert not scene.attached
    for _ in range(40):
        s = scene.step(np.zeros(7)).state
    assert s[STATE["g_xyz"].slice][2] < CFG.cube_size  # released: it fell back onto the table


def test_magnet_does_not_attach_just_outside_radius(scene: Scene, free_setup: Setup) -> None:
    goal_ee, quat = scene.fk(free_setup.theta_goal)
    up = goal_ee + np.array([0.0, 0.0, CFG.magnet_radius + 0.02 - (goal_ee[2] - free_setup.goal_xyz[2])])
    theta = scene.ik(up, quat, seed_theta=free_setup.theta_goal, tol=0.002)
    assert theta is not None
    scene.load_setup(free_setup)
    scene.reset_robot(theta)
    scene.step(np.zeros(7), dmgt=1)
    assert scene.magnet_on and not scene.attached
