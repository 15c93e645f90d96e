"""Simulator evaluation of a trained TM (SPEC §7.2-7.3), the classical baselines on the same
episodes (SPEC §7.4), and per-variant trajectory figures."""

from __future__ import annotations

import functools
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd

from neuroplan.artifacts import atomic_write, write_json, write_meta
from neuroplan.codec import OBSTACLE_SLICE, STATE
from neuroplan.config import EvalConfig, PlannerConfig, SceneConfig
from neuroplan.data.schema import read_theta_goal, read_trajectories
from neuroplan.data.tables import Trajectories
from neuroplan.evaluation.episodes import EpisodeJob, EpisodeSpec, simulate
from neuroplan.names import CHECKPOINT, MODES, SIM_METRIC_KEYS
from neuroplan.pipeline.context import StageContext
from neuroplan.seeding import seed_sequence
from neuroplan.tracking import HYBRID_PREFIX, table2_run_metrics

EVAL_SCHEMA = 1


def select_episodes(test: Trajectories, n: int, seed: int) -> dict[str, np.ndarray]:
    """The fixed episodes: ``n`` TM-test indices per setup kind, drawn with ``seed``."""
    rng = np.random.default_rng(seed_sequence(seed, "episodes"))
    obstacle = np.asarray(test.has_obstacle, bool)
    out = {}
    for name, mask in (("no_obstacle", ~obstacle), ("obstacle", obstacle)):
        idx = np.flatnonzero(mask)
        out[name] = np.sort(rng.permutation(idx)[:n])
    return out


def episode_specs(
    test: Trajectories,
    theta_goal: np.ndarray,
    chosen: dict[str, np.ndarray],
    theta: np.ndarray | None = None,
    xyz: np.ndarray | None = None,
) -> list[EpisodeSpec]:
    """The chosen episodes in order; ``theta`` (N, T, 7) / ``xyz`` (N, T, 3): per-row waypoints."""
    return [
        EpisodeSpec(
            int(i),
            setup_name,
            int(test.traj_id[i]),
            test.states[i][0],
            theta_goal[i],
            None if theta is None else theta[i],
            None if xyz is None else xyz[i],
        )
        for setup_name, idx in chosen.items()
        for i in idx
    ]


def tm_frames(
    name: str,
    pred: np.ndarray,
    specs_for: Callable[..., list[EpisodeSpec]],
    scene_cfg: SceneConfig,
    planner_cfg: PlannerConfig,
    eval_cfg: EvalConfig,
    ctx: StageContext,
    modes: tuple[str, ...] = MODES,
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Episodes of a TM's plans ``pred`` (N, T-1, 29) and of ``<name>+hybrid`` (the plans' θ as
    the verified hybrid planner's proposals); ``specs_for(theta=, xyz=)``: :func:`episode_specs`."""
    th, ef = STATE["theta"].slice, STATE["ef_xyz"].slice
    given = EpisodeJob(name, "given", scene_cfg, eval_cfg, modes=modes)
    hybrid = EpisodeJob(f"{name}+hybrid", "hybrid", scene_cfg, eval_cfg, planner_cfg, modes)
    run = ctx.pool, ctx.show_progress
    return (
        simulate(given, specs_for(theta=pred[..., th], xyz=pred[..., ef]), *run),
        simulate(hybrid, specs_for(theta=pred[..., th]), *run),
    )


def summarise_episodes(frame: pd.DataFrame) -> dict:
    """{mode: {setup: {metric: value}}} with the paper's short metric names."""
    from neuroplan.evaluation.sim_metrics import sim_metrics_table

    out: dict[str, dict] = {}
    for row in sim_metrics_table(frame, by=["mode", "setup"]).to_dict(orient="records"):
        out.setdefault(row["mode"], {})[row["setup"]] = {
            "episodes": int(row["episodes"]),
            **{short: float(row[key]) for key, short in SIM_METRIC_KEYS.items()},
        }
    return out


def flat_sim_metrics(sim: dict, prefix: str = "sim") -> dict[str, float]:
    """``{mode: {setup: {metric: v}}}`` -> ``{"<prefix>/<mode>/<setup>/<metric>": v}`` for MLflow."""
    return {
        f"{prefix}/{m}/{s}/{k}": v for m, d in sim.items() for s, vals in d.items() for k, v in vals.items()
    }


def _plot_plans(
    pred: np.ndarray,
    s0: np.ndarray,
    sT: np.ndarray,
    idx: np.ndarray,
    scene_cfg: SceneConfig,
    out: Path,
    title: str,
) -> Path:
    """3D figure of the planned EE paths ``pred[idx]`` (N, T-1, 29) with their queries."""
    from neuroplan.reporting.trajectory_figures import plot_trajectories

    ef = STATE["ef_xyz"].slice
    return plot_trajectories(
        pred[idx][..., ef],
        s0[idx, ef],
        sT[idx, ef],
        s0[idx, OBSTACLE_SLICE],
        scene_cfg.obstacle_size,
        out,
        title,
    )


def write_episodes(frame: pd.DataFrame, out_dir: Path) -> None:
    atomic_write(Path(out_dir) / "episodes.parquet", lambda tmp: frame.to_parquet(tmp, index=False))


def figure_for_model(model_path: Path, dataset: Path, scene_cfg: SceneConfig, out: Path, n: int) -> Path:
    """3D figure of a model's planned EE paths on ``n`` obstacle and ``n`` obstacle-free test setups."""
    from neuroplan.models.tm_inference import load_tm, plan

    test = read_trajectories(dataset)
    idx = np.concatenate(list(select_episodes(test, n, 0).values()))
    s0, sT = test.endpoints()
    pred = plan(load_tm(model_path), s0[idx], sT[idx])
    return _plot_plans(
        pred, s0[idx], sT[idx], np.arange(len(idx)), scene_cfg, out, Path(model_path).parent.parent.name
    )


def evaluate_tm_stage(
    name: str,
    model_dir: Path,
    tm_test_path: Path,
    scene_cfg: SceneConfig,
    planner_cfg: PlannerConfig,
    eval_cfg: EvalConfig,
    out_dir: Path,
    metrics_path: Path,
    figure_path: Path,
    ctx: StageContext,
) -> dict:
    """Geometric metrics on the whole TM test set, simulator metrics on the fixed episodes (the TM
    and ``<name>+hybrid``, the TM's θ waypoints through the verified hybrid planner), figure."""
    from neuroplan.evaluation.geometric import geometric_metrics
    from neuroplan.models.tm_inference import load_tm, plan

    test = read_trajectories(tm_test_path)
    theta_goal = read_theta_goal(tm_test_path)
    model = load_tm(Path(model_dir) / CHECKPOINT)
    s0, sT = test.endpoints()
    pred = plan(model, s0, sT)  # (N, T-1, 29)
    geometric = geometric_metrics(pred, s0, sT)
    chosen = select_episodes(test, eval_cfg.episodes, eval_cfg.seed)
    specs_for = functools.partial(episode_specs, test, theta_goal, chosen)
    frame, hybrid = tm_frames(name, pred, specs_for, scene_cfg, planner_cfg, eval_cfg, ctx)
    write_episodes(pd.concat([frame, hybrid], ignore_index=True), out_dir)
    sim = summarise_episodes(frame)
    metrics = {"geometric": geometric, "sim": sim, "hybrid": {"sim": summarise_episodes(hybrid)}}
    fig_idx = np.concatenate([v[:12] for v in select_episodes(test, 12, 0).values()])
    _plot_plans(pred, s0, sT, fig_idx, scene_cfg, figure_path, name)
    flat = {f"geo/{k}": v for k, v in geometric.items()} | flat_sim_metrics(sim)
    flat |= flat_sim_metrics(metrics["hybrid"]["sim"], prefix="hybrid")
    # Outputs first: a tracking failure must not cost the stage what it computed.
    write_meta(
        out_dir, EVAL_SCHEMA, ctx.params_hash, counts={"episodes": len(frame) + len(hybrid)}, variant=name
    )
    write_json(metrics_path, metrics)
    with ctx.model_run("evaluate_tm", name, Path(model_dir) / CHECKPOINT) as (variant_run, run):
        variant_run.log_metrics(
            table2_run_metrics(sim) | table2_run_metrics(metrics["hybrid"]["sim"], HYBRID_PREFIX)
        )
        run.log_metrics(flat)
        run.log_artifact(figure_path)
    return metrics


def baseline_frames(
    specs: list[EpisodeSpec],
    scene_cfg: SceneConfig,
    planner_cfg: PlannerConfig,
    eval_cfg: EvalConfig,
    ctx: StageContext,
    modes: tuple[str, ...] = MODES,
) -> dict[str, pd.DataFrame]:
    """Episodes of RRT-Connect (the expert planner, reused) and straight joint-line interpolation.

    A failed RRT-Connect plan is executed as "stay at the start" and marked unplanned (a failure).
    """
    jobs = (
        EpisodeJob("rrt_connect", "rrt", scene_cfg, eval_cfg, planner_cfg, modes),
        EpisodeJob("interpolation", "line", scene_cfg, eval_cfg, modes=modes),
    )
    return {job.name: simulate(job, specs, ctx.pool, ctx.show_progress) for job in jobs}


def evaluate_baselines_stage(
    tm_test_path: Path,
    scene_cfg: SceneConfig,
    planner_cfg: PlannerConfig,
    eval_cfg: EvalConfig,
    out_dir: Path,
    metrics_path: Path,
    ctx: StageContext,
) -> dict:
    """RRT-Connect and straight joint-line interpolation on the TM episodes (:func:`baseline_frames`)."""
    test = read_trajectories(tm_test_path)
    theta_goal = read_theta_goal(tm_test_path)
    chosen = select_episodes(test, eval_cfg.episodes, eval_cfg.seed)
    specs = episode_specs(test, theta_goal, chosen)
    frames = baseline_frames(specs, scene_cfg, planner_cfg, eval_cfg, ctx)
    metrics = {name: {"sim": summarise_episodes(frame)} for name, frame in frames.items()}
    write_episodes(pd.concat(frames.values(), ignore_index=True), out_dir)
    # Outputs first: a tracking failure must not cost the stage what it computed.
    n = int(sum(len(f) for f in frames.values()))
    write_meta(out_dir, EVAL_SCHEMA, ctx.params_hash, counts={"episodes": n})
    write_json(metrics_path, metrics)
    with ctx.run("evaluate_baselines") as run:
        for name, m in metrics.items():
            run.log_metrics(flat_sim_metrics(m["sim"], prefix=name))
    return metrics


__all__ = [
    "baseline_frames",
    "episode_specs",
    "evaluate_baselines_stage",
    "evaluate_tm_stage",
    "figure_for_model",
    "select_episodes",
    "summarise_episodes",
    "tm_frames",
    "write_episodes",
]
