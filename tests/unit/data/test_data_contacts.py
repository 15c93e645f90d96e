"""Contact handling in data generation: the contact search behind colliding transitions, and the
expert's rejection of runs that push the cube."""

from __future__ import annotations

import numpy as np
import pytest

from neuroplan.config import SceneConfig
from neuroplan.data.trajectories import execute_expert
from neuroplan.data.transitions import _back_off, _contact_start
from neuroplan.planning import time_parameterise
from neuroplan.sim import Scene, sample_setup
from neuroplan.sim.sampling import reach_down_ik
from neuroplan.sim.world import tool_offset

CFG = SceneConfig()


def test_contact_start_is_clear_and_one_step_from_penetration(scene: Scene) -> None:
    rng = np.random.default_rng(0)
    found = 0
    for seed in range(12):
        setup = sample_setup(scene, np.random.default_rng(seed), with_obstacle=True)
        scene.load_setup(setup)
        start = _contact_start(scene, rng, setup, CFG.dq_max)
        if start is None:
            continue
        theta, direction = start
        found += 1
        assert not scene.penetrates(theta)
        assert np.abs(direction).max() == pytest.approx(1.0)
        # Somewhere within one full step back along the direction, the arm penetrates the box.
        ahead = [
            np.clip(theta + t * direction, scene.lower, scene.upper) for t in np.linspace(0, CFG.dq_max, 41)
        ]
        assert any(scene.penetrates(a) for a in ahead)
    assert found >= 8


def test_back_off_bisects_to_the_resolution() -> None:
    """Pure search logic on a toy half-space (t < 0.3 along the ray is "inside"): the answer lies in
    [0.3, 0.3 + resolution]; a ray that never clears gives None."""

    class Wall:
        lower, upper = -np.ones(7) * 10, np.ones(7) * 10

        @staticmethod
        def penetrates(theta: np.ndarray) -> bool:
            return -theta[0] < 0.3  # the ray is inside - t * e0 from 0: t < 0.3 is inside

    e0 = np.eye(7)[0]
    out = _back_off(Wall(), np.zeros(7), e0, 0.01)
    assert 0.3 <= -out[0] <= 0.31
    assert _back_off(Wall(), np.zeros(7), -e0, 0.01) is None  # moving away from the exit never clears


def test_expert_run_that_pushes_the_cube_is_rejected(scene: Scene) -> None:
    """Driving the magnet down beside the cube's centre, through its top face, moves the cube."""
    setup = sample_setup(scene, np.random.default_rng(3), with_obstacle=False)
    push = reach_down_ik(setup.goal_xyz + np.array([0.02, 0.0, 0.01]), tool_offset(CFG))
    assert push is not None
    above = reach_down_ik(setup.goal_xyz + np.array([0.02, 0.0, 0.12]), tool_offset(CFG))
    waypoints = time_parameterise(np.stack([setup.theta0, above, push]), CFG.dq_max)
    assert execute_expert(scene, setup, waypoints, max_states=200).reason == "cube_disturbed"
    # The same run ending above the cube leaves it alone, and is rejected only for not attaching.
    waypoints = time_parameterise(np.stack([setup.theta0, above]), CFG.dq_max)
    assert execute_expert(scene, setup, waypoints, max_states=200).reason == "not_attached"
