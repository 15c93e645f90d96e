"""Planning-time stage, one run: every TM (single and batched), every TM + the verified hybrid planner,
RRT-Connect with PyBullet's checker (the expert, today's baseline) and with the tiered sphere checker
("rrt_connect (spheres)"), and interpolation."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from neuroplan.artifacts import atomic_write
from neuroplan.codec import STATE
from neuroplan.config import EvalConfig, PlannerConfig, SceneConfig
from neuroplan.data.schema import read_theta_goal, read_trajectories
from neuroplan.errors import ArtifactError
from neuroplan.evaluation.timing import model_dirs, row, time_calls, time_tm, timing_frame
from neuroplan.pipeline.context import StageContext
from neuroplan.planner.checker import HybridPlanner, sphere_rrt_waypoints
from neuroplan.tracking import timing_run_metrics


def _hybrid_rows(
    models: dict,
    scene,
    setups: list,
    s0: np.ndarray,
    sT: np.ndarray,
    scene_cfg: SceneConfig,
    planner_cfg: PlannerConfig,
    eval_cfg: EvalConfig,
) -> list[dict]:
    """``<TM>+hybrid`` rows: single-query TM inference on (1, 29) + the verified hybrid planner."""
    from neuroplan.models.tm_inference import plan

    hybrid = HybridPlanner(scene_cfg, planner_cfg, eval_cfg.hybrid_budget)
    th = STATE["theta"].slice
    rows = []
    for name, model in models.items():

        def query(i: int, model=model) -> None:
            proposal = plan(model, s0[i : i + 1], sT[i : i + 1])[0, :, th]  # (T-1, 7)
            hybrid.plan(scene, setups[i], proposal, eval_cfg.seed + i)

        rows.append(row(f"{name}+hybrid", "single", time_calls(query, len(setups))))
    hybrid.close()
    return rows


def timing_stage(
    tm_root: Path,
    tm_test_path: Path,
    scene_cfg: SceneConfig,
    planner_cfg: PlannerConfig,
    eval_cfg: EvalConfig,
    out_csv: Path,
    ctx: StageContext,
):
    """Write the timing table (CSV columns planner, kind, median_ms, p95_ms, max_ms, n); each
    variant's median times also go to its MLflow run (the run that produced the timed checkpoint)."""
    from neuroplan.data.trajectories import expert_waypoints
    from neuroplan.models.tm_inference import load_tm
    from neuroplan.planning import interpolate
    from neuroplan.sim import Scene, Setup

    test = read_trajectories(tm_test_path)
    theta_goal = read_theta_goal(tm_test_path)
    s0, sT = test.endpoints()
    n = min(eval_cfg.timing_queries, len(test))
    models = model_dirs(tm_root)
    if not models:
        raise ArtifactError(f"{tm_root}: no */final/model.pt checkpoints; train the trajectory models first")
    loaded = {name: load_tm(path) for name, path in models.items()}
    rows = []
    for name, model in loaded.items():
        rows += time_tm(name, model, s0, sT, n, eval_cfg.batch_size)
    setups = [Setup.from_state(test.states[i][0], theta_goal[i]) for i in range(n)]
    with Scene(scene_cfg) as scene:
        rows += _hybrid_rows(loaded, scene, setups, s0, sT, scene_cfg, planner_cfg, eval_cfg)

        def rrt(i: int) -> None:
            scene.load_setup(setups[i])
            expert_waypoints(scene, setups[i], planner_cfg, eval_cfg.seed + i)

        rows.append(row("rrt_connect", "single", time_calls(rrt, n)))
        checker = HybridPlanner(scene_cfg, planner_cfg, eval_cfg.hybrid_budget)
        spheres = time_calls(
            lambda i: sphere_rrt_waypoints(checker, scene, setups[i], planner_cfg, eval_cfg.seed + i), n
        )
        rows.append(row("rrt_connect (spheres)", "single", spheres))
        checker.close()
    rows.append(
        row(
            "interpolation",
            "single",
            time_calls(
                lambda i: interpolate(setups[i].theta0, setups[i].theta_goal, dq_max=scene_cfg.dq_max), n
            ),
        )
    )
    frame = timing_frame(rows)
    atomic_write(Path(out_csv), lambda tmp: frame.to_csv(tmp, index=False, float_format="%.4g"))
    for name, path in models.items():
        with ctx.model_run("timing", name, path, detail=False) as (run, _):
            run.log_metrics(timing_run_metrics(frame, name))
    return frame
