"""Obstacle-input stage: a TM's obstacle episodes of every scene family planned with the true, another
episode's and no box (:mod:`neuroplan.evaluation.obstacle_input`), each executed in Cfg mode against
the true box."""

from __future__ import annotations

import functools
from pathlib import Path

from neuroplan.artifacts import write_json
from neuroplan.codec import STATE
from neuroplan.config import EvalConfig, SceneConfig
from neuroplan.data.schema import read_theta_goal, read_trajectories
from neuroplan.evaluation.episodes import EpisodeJob, simulate
from neuroplan.evaluation.obstacle_input import CONDITIONS, counterfactual_queries
from neuroplan.names import CHECKPOINT
from neuroplan.pipeline.context import StageContext
from neuroplan.pipeline.eval_stages import episode_specs, select_episodes, summarise_episodes

SETUP = "obstacle"
MODE = "cfg"


def obstacle_input_stage(
    name: str,
    model_dir: Path,
    tm_test_root: Path,
    families: tuple[str, ...],
    scene_cfg: SceneConfig,
    eval_cfg: EvalConfig,
    metrics_path: Path,
    ctx: StageContext,
) -> dict:
    """``{family: {condition: {metric: value}}}``: the fixed obstacle episodes (Table 2's) of every
    family's TM test set (``tm_test_root/<family>``) in Cfg mode, planned with each condition's box.

    The ``true`` rows across families are the train-family x test-family matrix; the conditions
    within a family show whether the plan follows the box.
    """
    from neuroplan.models.tm_inference import load_tm

    model = load_tm(Path(model_dir) / CHECKPOINT)
    metrics = {
        f: _family_metrics(name, model, Path(tm_test_root) / f, scene_cfg, eval_cfg, ctx) for f in families
    }
    write_json(metrics_path, metrics)
    with ctx.model_run("obstacle_input", name, Path(model_dir) / CHECKPOINT) as (_, run):
        run.log_metrics(
            {
                f"{f}/{c}/{k}": v
                for f, conds in metrics.items()
                for c, vals in conds.items()
                for k, v in vals.items()
            }
        )
    return metrics


def _family_metrics(
    name: str, model, tm_test_path: Path, scene_cfg: SceneConfig, eval_cfg: EvalConfig, ctx: StageContext
) -> dict:
    """``{condition: {metric: value}}`` of one TM test set."""
    from neuroplan.models.tm_inference import plan

    test = read_trajectories(tm_test_path)
    chosen = {SETUP: select_episodes(test, eval_cfg.episodes, eval_cfg.seed)[SETUP]}
    specs_for = functools.partial(episode_specs, test, read_theta_goal(tm_test_path), chosen)
    s0, sT = test.endpoints()
    th, ef = STATE["theta"].slice, STATE["ef_xyz"].slice
    metrics = {}
    for condition in CONDITIONS:
        pred = plan(model, *counterfactual_queries(s0, sT, chosen[SETUP], condition))  # (N, T-1, 29)
        # The episode specs keep the true start state: the simulator holds the true box.
        job = EpisodeJob(
            f"{name}/{tm_test_path.name}/{condition}", "given", scene_cfg, eval_cfg, modes=(MODE,)
        )
        frame = simulate(job, specs_for(theta=pred[..., th], xyz=pred[..., ef]), ctx.pool, ctx.show_progress)
        metrics[condition] = summarise_episodes(frame)[MODE][SETUP]
    return metrics
