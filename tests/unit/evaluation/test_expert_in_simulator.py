"""Expert D3 trajectories executed through the evaluation protocol (Cfg mode) succeed."""

from __future__ import annotations

import numpy as np
import pytest

from neuroplan.config import EvalConfig, PlannerConfig, SceneConfig
from neuroplan.data.schema import read_theta_goal, read_trajectories, write_part
from neuroplan.data.trajectories import TrajectoryJob, generate_trajectory_shard
from neuroplan.evaluation.execution import execute
from neuroplan.evaluation.sim_metrics import sim_metrics
from neuroplan.sim import Scene, Setup


@pytest.fixture(scope="module")
def expert_dir(tmp_path_factory: pytest.TempPathFactory):
    job = TrajectoryJob(SceneConfig(), PlannerConfig(), 6, 6, 0.5, 52)
    table, _ = generate_trajectory_shard(job, 0, np.random.SeedSequence(11))
    out = tmp_path_factory.mktemp("d3")
    write_part(out / "part-00000.parquet", table, {"job_hash": "test", "index": 0})
    (out / "meta.json").write_text("{}")
    return out


def test_expert_trajectories_execute_without_collision_and_attach(expert_dir) -> None:
    trajs = read_trajectories(expert_dir)
    theta_goal = read_theta_goal(expert_dir)
    assert trajs.has_obstacle.sum() == 3
    episodes = []
    with Scene(SceneConfig()) as scene:
        for states, goal in zip(trajs.states, theta_goal, strict=True):
            setup = Setup.from_state(states[0], goal)
            waypoints = states[1:, :7]  # the recorded joint configurations
            episodes.append(execute(scene, setup, waypoints, "cfg", EvalConfig()))
    m = sim_metrics(episodes)
    assert m["c%"] == 0.0
    assert m["m%"] == 100.0
    assert m["w%"] > 90.0
