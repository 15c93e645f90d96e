"""The expert keeps its margin from the box away from the endpoints (funnel near them)."""

from __future__ import annotations

import numpy as np
import pytest

from neuroplan.config import PlannerConfig
from neuroplan.data.trajectories import MARGIN_SLOPE, expert_clearance, expert_waypoints
from neuroplan.sim import sample_setup


@pytest.mark.parametrize("checker", ["pybullet", "spheres"])
def test_expert_paths_keep_the_funnel_clearance(scene, checker: str) -> None:
    rng = np.random.default_rng(11)
    cfg = PlannerConfig(margin=0.10, checker=checker)
    checked = 0
    for k in range(6):
        setup = sample_setup(scene, rng, with_obstacle=True)
        path, _, _ = expert_waypoints(scene, setup, cfg, seed=k)
        if path is None:
            continue
        scene.load_setup(setup)
        clearance = expert_clearance(scene, setup, cfg.margin)
        assert clearance(setup.theta0) < scene.obstacle_distance(setup.theta0)  # the start stays valid
        dist = np.array([scene.obstacle_distance(th) for th in path])
        need = np.array([clearance(th) for th in path])
        # Waypoints are the densified path: each lies on a checked edge, so it keeps the clearance
        # up to the 0.01 rad edge resolution (a few mm at most). The spheres' funnel starts from
        # their own (smaller) end distances, so only the margin away from the ends applies to it.
        if checker == "pybullet":
            assert np.all(dist > need - 0.005), float((dist - need).min())
        far = np.array(
            [min(np.abs(th - setup.theta0).max(), np.abs(th - setup.theta_goal).max()) for th in path]
        )
        assert np.all(dist[far * MARGIN_SLOPE > cfg.margin] > cfg.margin - 0.005)
        checked += 1
    assert checked >= 3


def test_margin_at_the_planning_clearance_is_the_old_expert(scene) -> None:
    setup = sample_setup(scene, np.random.default_rng(3), with_obstacle=True)
    scene.load_setup(setup)
    clearance = expert_clearance(scene, setup, scene.cfg.clearance)
    assert clearance(setup.theta0) == clearance(setup.theta_goal) == scene.cfg.clearance


def test_best_of_k_candidates_is_the_shortest_and_k1_is_the_plain_expert(scene) -> None:
    from neuroplan.data.trajectories import candidate_seed
    from neuroplan.planning.smoothing import path_length

    rng = np.random.default_rng(5)
    one, four = PlannerConfig(), PlannerConfig(candidates=4)
    compared = 0
    for k in range(4):
        setup = sample_setup(scene, rng, with_obstacle=True)
        plain, status, _ = expert_waypoints(scene, setup, one, seed=k)
        again, _, _ = expert_waypoints(scene, setup, one, seed=candidate_seed(k, 0))
        if plain is None:
            assert again is None and status == "exhausted"
            continue
        np.testing.assert_array_equal(plain, again)
        best, status, _ = expert_waypoints(scene, setup, four, seed=k)
        assert status == "ok"
        # Candidate 0 is the plain expert's plan, so the kept one is never longer.
        assert path_length(best) <= path_length(plain) + 1e-12
        np.testing.assert_array_equal(best[[0, -1]], plain[[0, -1]])
        compared += 1
    assert compared >= 2
    assert len({candidate_seed(7, k) for k in range(8)}) == 8


def test_the_expert_ignores_the_wall_clock_and_errs_on_a_runaway(scene, monkeypatch) -> None:
    """planner.timeout caps only the baseline: the expert's plan is the same under a 1 µs cap, so
    a loaded machine cannot change D3; its own runaway guard stops with an error, not a rejection."""
    import neuroplan.data.trajectories as trajectories
    from neuroplan.errors import NeuroplanError

    setup = sample_setup(scene, np.random.default_rng(5), with_obstacle=True)
    plain, status, _ = expert_waypoints(scene, setup, PlannerConfig(), seed=1)
    rushed, rushed_status, _ = expert_waypoints(scene, setup, PlannerConfig(timeout=1e-6), seed=1)
    assert status == rushed_status == "ok"
    np.testing.assert_array_equal(plain, rushed)
    monkeypatch.setattr(trajectories, "EXPERT_CLOCK_S", 1e-6)
    with pytest.raises(NeuroplanError, match="without spending its 3000 iterations"):
        expert_waypoints(scene, setup, PlannerConfig(), seed=1)
