"""Every planner on the unscreened evaluation set (SPEC §11; :mod:`neuroplan.pipeline.unscreened_data`
writes it), Cfg mode.

``evaluate_unscreened``: every TM (``<tm_root>/<V>/final/model.pt``), every ``<V>+hybrid``,
RRT-Connect and interpolation on all of its setups, executed in Cfg mode; metrics as
``{planner: {"sim": {"cfg": {"obstacle_unscreened": {...}}}}}`` (the report's Table 2 block
"Obstacle (unscreened)").
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from neuroplan.artifacts import write_json, write_meta
from neuroplan.config import EvalConfig, PlannerConfig, SceneConfig
from neuroplan.data.schema import read_theta_goal, read_trajectories
from neuroplan.names import UNSCREENED
from neuroplan.pipeline.context import StageContext
from neuroplan.pipeline.eval_stages import (
    EVAL_SCHEMA,
    baseline_frames,
    episode_specs,
    flat_sim_metrics,
    summarise_episodes,
    tm_frames,
    write_episodes,
)

CFG_ONLY = ("cfg",)


def _tm_frames(
    models: dict[str, Path],
    specs_for: Callable[..., list],
    scene_cfg: SceneConfig,
    planner_cfg: PlannerConfig,
    eval_cfg: EvalConfig,
    ctx: StageContext,
    s0: np.ndarray,
    sT: np.ndarray,
) -> dict[str, pd.DataFrame]:
    """Cfg episodes of every TM in ``models`` (variant -> checkpoint) and of its ``+hybrid`` planner."""
    from neuroplan.models.tm_inference import load_tm, plan

    frames = {}
    for name, path in models.items():
        pred = plan(load_tm(path), s0, sT)  # (N, T-1, 29)
        frame, hybrid = tm_frames(name, pred, specs_for, scene_cfg, planner_cfg, eval_cfg, ctx, CFG_ONLY)
        frames[name], frames[f"{name}+hybrid"] = frame, hybrid
    return frames


def evaluate_unscreened_stage(
    tm_root: Path,
    data_path: Path,
    scene_cfg: SceneConfig,
    planner_cfg: PlannerConfig,
    eval_cfg: EvalConfig,
    out_dir: Path,
    metrics_path: Path,
    ctx: StageContext,
    variants: Sequence[str],
) -> dict:
    """Every planner (each of ``variants``, params' names, alone and +hybrid, and the baselines) on
    every unscreened setup, Cfg mode; episodes Parquet and metrics JSON."""
    from neuroplan.evaluation.timing import model_dirs

    test = read_trajectories(data_path)
    theta_goal = read_theta_goal(data_path)
    chosen = {UNSCREENED: np.arange(len(test))}
    specs_for = functools.partial(episode_specs, test, theta_goal, chosen)
    models = model_dirs(tm_root, variants)
    frames = _tm_frames(models, specs_for, scene_cfg, planner_cfg, eval_cfg, ctx, *test.endpoints())
    frames |= baseline_frames(specs_for(), scene_cfg, planner_cfg, eval_cfg, ctx, CFG_ONLY)
    metrics = {name: {"sim": summarise_episodes(frame)} for name, frame in frames.items()}
    write_episodes(pd.concat(frames.values(), ignore_index=True), out_dir)
    # Outputs first: a tracking failure must not cost the stage what it computed.
    n = int(sum(len(f) for f in frames.values()))
    write_meta(out_dir, EVAL_SCHEMA, ctx.params_hash, counts={"episodes": n})
    write_json(metrics_path, metrics)
    with ctx.run("evaluate_unscreened") as run:
        for name, m in metrics.items():
            run.log_metrics(flat_sim_metrics(m["sim"], prefix=f"unscreened/{name}"))
    return metrics


__all__ = ["evaluate_unscreened_stage"]
