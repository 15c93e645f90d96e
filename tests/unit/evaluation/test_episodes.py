"""Simulator episodes in batches: the frame does not depend on the batch size (no scene history)
or on the executor (this process, two local workers, a real Ray instance)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from neuroplan.config import EvalConfig, PlannerConfig, SceneConfig, TrackingConfig
from neuroplan.data.schema import read_theta_goal, read_trajectories
from neuroplan.evaluation.episodes import EpisodeJob, EpisodeSpec, simulate
from neuroplan.executor import LocalExecutor, RayExecutor
from neuroplan.names import UNSCREENED
from neuroplan.pipeline.context import StageContext
from neuroplan.pipeline.unscreened_data import unscreened_stage
from neuroplan.planning import interpolate

CFG = SceneConfig()
EVAL = EvalConfig(hybrid_budget=5.0)  # generous: no hybrid outcome may hinge on the clock
# Every RRT-Connect row must be planned, so that the frames compare plans. At the default margin
# (0.14 m) setup 2 of these five exhausts its iterations (deterministically, in < 1 s); at 0.10 all plan.
PLANNER = PlannerConfig(margin=0.10)
WALL_CLOCK = ["hybrid_time_s"]


@pytest.fixture(scope="module")
def specs(tmp_path_factory: pytest.TempPathFactory) -> list[EpisodeSpec]:
    """Five unscreened obstacle setups, each with a coarse straight-line θ proposal."""
    root = tmp_path_factory.mktemp("episodes")
    ctx = StageContext(TrackingConfig(enabled=False), None, root, "test", workers=1, show_progress=False)
    unscreened_stage(CFG, 5, 11, root / "set", ctx)
    test, theta_goal = read_trajectories(root / "set"), read_theta_goal(root / "set")
    out = []
    for i in range(len(test)):
        s0 = test.states[i][0]
        line = interpolate(s0[:7], theta_goal[i], n=10)  # (10, 7)
        out.append(EpisodeSpec(i, UNSCREENED, int(test.traj_id[i]), s0, theta_goal[i], line, None))
    return out


def _jobs() -> list[EpisodeJob]:
    return [
        EpisodeJob("interpolation", "line", CFG, EVAL),
        EpisodeJob("rrt_connect", "rrt", CFG, EVAL, PLANNER, ("cfg",)),
        EpisodeJob("line+hybrid", "hybrid", CFG, EVAL, PLANNER, ("cfg",)),
    ]


def _frames(specs: list[EpisodeSpec], executor, batch: int) -> pd.DataFrame:
    frames = [simulate(job, specs, executor, show_progress=False, batch=batch) for job in _jobs()]
    return pd.concat(frames, ignore_index=True).drop(columns=WALL_CLOCK)


@pytest.mark.usefixtures("ray_instance")
def test_episode_frame_is_independent_of_batching_and_executor(specs) -> None:
    specs = specs[:3]  # three setups split into batches of 1 and 2 show it; each run spawns workers
    reference = _frames(specs, LocalExecutor(1), batch=len(specs))
    assert len(reference) == len(specs) * (2 + 1 + 1)
    assert list(reference["model"].unique()) == ["interpolation", "rrt_connect", "line+hybrid"]
    assert reference.loc[reference["model"] == "rrt_connect", "planned"].all()
    for executor, batch in ((LocalExecutor(1), 1), (LocalExecutor(2), 2), (RayExecutor(), 2)):
        pd.testing.assert_frame_equal(_frames(specs, executor, batch), reference, check_exact=True)


def test_given_waypoints_execute_like_the_planner_that_made_them(specs, scene) -> None:
    # The interpolation planner's own waypoints, handed over as "given": the same episodes.
    given = []
    for s in specs:
        theta = interpolate(s.s0[:7], s.theta_goal, dq_max=CFG.dq_max)  # (T, 7)
        xyz = np.array([scene.fk(q)[0] for q in theta])  # (T, 3)
        given.append(EpisodeSpec(s.index, s.setup_name, s.traj_id, s.s0, s.theta_goal, theta, xyz))
    planned = simulate(EpisodeJob("interpolation", "line", CFG, EVAL), specs, show_progress=False)
    handed = simulate(EpisodeJob("interpolation", "given", CFG, EVAL), given, show_progress=False)
    pd.testing.assert_frame_equal(handed, planned, check_exact=True)
