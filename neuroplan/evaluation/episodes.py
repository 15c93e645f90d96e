"""Simulator episodes as independent batches that any executor can run (:mod:`neuroplan.executor`).

An episode is one setup (its start state and goal configuration), the planner that makes its
waypoints, and one execution per mode. A batch opens its own :class:`~neuroplan.sim.Scene`;
``load_setup`` clears every contact and warm-starting state, so an episode's result does not depend
on what the scene ran before, and batching or the executor changes nothing in the episodes frame
(tests compare it). The wall-clock columns (``hybrid_time_s``) are the exception by nature.

Planners (:data:`PLANNERS`):
- ``given``: the waypoints are in the episode (a TM's θ and EE points, computed in one batch before);
- ``rrt``: the RRT-Connect expert (:func:`neuroplan.data.trajectories.expert_waypoints`), seed
  ``eval.seed + index``; a failed plan holds the start and is marked ``planned`` False;
- ``line``: straight joint-line interpolation to ``dq_max`` steps;
- ``hybrid``: the episode's θ proposal through the verified hybrid planner, seed ``eval.seed +
  index``; a failure status holds the start (``planned`` False).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import pandas as pd

from neuroplan.config import EvalConfig, PlannerConfig, SceneConfig
from neuroplan.executor import Executor, LocalExecutor
from neuroplan.names import MODES

PLANNERS = ("given", "rrt", "line", "hybrid")
Planner = Literal["given", "rrt", "line", "hybrid"]
BATCH_EPISODES = 25  # episodes per task: a Scene costs ~0.1 s to build, an episode ~0.1-1 s


@dataclass(frozen=True)
class EpisodeJob:
    """What every batch of one planner's episodes shares (picklable)."""

    name: str  # the planner row's name ("TM1", "TM1+hybrid", "rrt_connect", ...)
    planner: Planner
    scene: SceneConfig
    eval: EvalConfig
    planner_cfg: PlannerConfig | None = None  # rrt and hybrid
    modes: tuple[str, ...] = MODES


@dataclass(frozen=True)
class EpisodeSpec:
    """One episode's setup and inputs."""

    index: int  # row in the test set (seeds derive from it)
    setup_name: str  # "no_obstacle" | "obstacle"
    traj_id: int
    s0: np.ndarray  # (29,) start state
    theta_goal: np.ndarray  # (7,)
    theta: np.ndarray | None = None  # (T, 7) waypoints (given) or proposal (hybrid)
    xyz: np.ndarray | None = None  # (T, 3) EE waypoints (given)


def _waypoints(
    job: EpisodeJob, spec: EpisodeSpec, scene, setup, hybrid
) -> tuple[np.ndarray, np.ndarray, dict]:
    """(theta (T, 7), ef_xyz (T, 3), extra per-episode columns) of one episode."""
    from neuroplan.data.trajectories import expert_waypoints
    from neuroplan.planning import interpolate

    if job.planner == "given":
        return spec.theta, spec.xyz, {}
    scene.load_setup(setup)
    extra: dict[str, Any] = {}
    if job.planner == "line":
        theta = interpolate(setup.theta0, setup.theta_goal, dq_max=job.scene.dq_max)
    elif job.planner == "rrt":
        theta, _, _ = expert_waypoints(scene, setup, job.planner_cfg, job.eval.seed + spec.index)
        extra["planned"] = theta is not None
    else:
        plan = hybrid.plan(scene, setup, spec.theta, job.eval.seed + spec.index)
        theta = plan.waypoints
        extra = {**plan.record(), "planned": theta is not None}
    if theta is None:
        theta = setup.theta0[None]
    return theta, np.array([scene.fk(q)[0] for q in theta]), extra


def run_batch(item: tuple[EpisodeJob, list[EpisodeSpec]]) -> list[Any]:
    """Executor task: every episode of the batch in every mode, in order; (len * modes) Episodes."""
    from neuroplan.evaluation.execution import execute
    from neuroplan.planner.checker import HybridPlanner
    from neuroplan.sim import Scene, Setup

    job, specs = item
    hybrid = None
    if job.planner == "hybrid":
        hybrid = HybridPlanner(job.scene, job.planner_cfg, job.eval.hybrid_budget)
    out = []
    try:
        with Scene(job.scene) as scene:
            for spec in specs:
                setup = Setup.from_state(spec.s0, spec.theta_goal)
                theta, xyz, extra = _waypoints(job, spec, scene, setup, hybrid)
                meta = {"model": job.name, "setup": spec.setup_name, "traj_id": spec.traj_id, **extra}
                for mode in job.modes:
                    w = theta if mode == "cfg" else xyz
                    out.append(execute(scene, setup, w, mode, job.eval, predicted_xyz=xyz, meta=meta))
    finally:
        if hybrid is not None:
            hybrid.close()
    return out


def simulate(
    job: EpisodeJob,
    specs: list[EpisodeSpec],
    executor: Executor | None = None,
    show_progress: bool = True,
    batch: int = BATCH_EPISODES,
) -> pd.DataFrame:
    """The episodes frame of ``specs`` (in their order, each in ``job.modes``), batches of ``batch``
    episodes on ``executor`` (default: this process)."""
    from rich.progress import Progress

    from neuroplan.evaluation.sim_metrics import episodes_frame

    batches = [specs[k : k + batch] for k in range(0, len(specs), batch)]
    results: list[list[Any]] = [[] for _ in batches]
    with Progress(disable=not show_progress) as bar:
        task = bar.add_task(f"simulate {job.name}", total=len(specs) * len(job.modes))

        def done(k: int, episodes: list[Any]) -> None:
            results[k] = episodes
            bar.advance(task, len(episodes))

        (executor or LocalExecutor(1)).map(run_batch, [(job, b) for b in batches], done)
    return episodes_frame([e for r in results for e in r])
