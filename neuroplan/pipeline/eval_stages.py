"""Simulator evaluation of a trained TM (SPEC §7.2-7.3), the classical baselines on the same
episodes (SPEC §7.4), and per-variant trajectory figures."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd

from neuroplan.artifacts import atomic_write, write_json, write_meta
from neuroplan.codec import OBSTACLE_SLICE, STATE
from neuroplan.config import EvalConfig, PlannerConfig, SceneConfig
from neuroplan.data.schema import read_theta_goal, read_trajectories
from neuroplan.data.tables import Trajectories
from neuroplan.names import CHECKPOINT, MODES, SIM_METRIC_KEYS
from neuroplan.pipeline.context import StageContext
from neuroplan.seeding import seed_sequence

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


def run_episodes(
    name: str,
    waypoints_for: Callable[[int], tuple[np.ndarray, np.ndarray]],
    test: Trajectories,
    theta_goal: np.ndarray,
    chosen: dict[str, np.ndarray],
    scene_cfg: SceneConfig,
    eval_cfg: EvalConfig,
    show_progress: bool = True,
    meta_for: Callable[[int], dict] | None = None,
    modes: tuple[str, ...] = MODES,
) -> pd.DataFrame:
    """Execute ``waypoints_for(i) -> (theta (T,7), ef_xyz (T,3))`` of every chosen episode in both
    modes; ``meta_for(i)`` (called after ``waypoints_for(i)``) adds per-episode columns."""
    from rich.progress import Progress

    from neuroplan.evaluation.execution import execute
    from neuroplan.evaluation.sim_metrics import episodes_frame
    from neuroplan.sim import Scene, Setup

    episodes = []
    total = sum(len(v) for v in chosen.values()) * len(modes)
    with Scene(scene_cfg) as scene, Progress(disable=not show_progress) as bar:
        task = bar.add_task(f"simulate {name}", total=total)
        for setup_name, idx in chosen.items():
            for i in idx:
                setup = Setup.from_state(test.states[i][0], theta_goal[i])
                theta, xyz = waypoints_for(int(i))
                extra = meta_for(int(i)) if meta_for is not None else {}
                for mode in modes:
                    w = theta if mode == "cfg" else xyz
                    meta = {"model": name, "setup": setup_name, "traj_id": int(test.traj_id[i]), **extra}
                    episodes.append(execute(scene, setup, w, mode, eval_cfg, predicted_xyz=xyz, meta=meta))
                    bar.advance(task)
    return episodes_frame(episodes)


def hybrid_episodes(
    name: str,
    proposals: np.ndarray,
    test: Trajectories,
    theta_goal: np.ndarray,
    chosen: dict[str, np.ndarray],
    scene_cfg: SceneConfig,
    planner_cfg: PlannerConfig,
    eval_cfg: EvalConfig,
    show_progress: bool = True,
    modes: tuple[str, ...] = MODES,
) -> pd.DataFrame:
    """``<name>+hybrid`` episodes: ``proposals[i]`` (T-1, 7) through the verified hybrid planner
    (:mod:`neuroplan.evaluation.hybrid`), the plan time-parameterised and executed like the TM's.

    A query with a failure status is not executed (``planned`` False: the robot holds its start)
    and counts as a failure; its columns ``hybrid_status`` / ``hybrid_solved_by`` / ``hybrid_time_s``
    say why.
    """
    from neuroplan.evaluation.hybrid import HybridPlanner
    from neuroplan.sim import Scene, Setup

    planner = HybridPlanner(scene_cfg, planner_cfg, eval_cfg.hybrid_budget)
    records: dict[int, dict] = {}
    with Scene(scene_cfg) as scene:

        def waypoints(i: int) -> tuple[np.ndarray, np.ndarray]:
            setup = Setup.from_state(test.states[i][0], theta_goal[i])
            hp = planner.plan(scene, setup, proposals[i], eval_cfg.seed + i)
            records[i] = {**hp.record(), "planned": hp.waypoints is not None}
            theta = hp.waypoints if hp.waypoints is not None else setup.theta0[None]
            return theta, np.array([scene.fk(q)[0] for q in theta])

        frame = run_episodes(
            f"{name}+hybrid", waypoints, test, theta_goal, chosen, scene_cfg, eval_cfg, show_progress,
            records.__getitem__, modes,
        )  # fmt: skip
    planner.close()
    return frame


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
    th, ef = STATE["theta"].slice, STATE["ef_xyz"].slice
    chosen = select_episodes(test, eval_cfg.episodes, eval_cfg.seed)
    frame = run_episodes(
        name,
        lambda i: (pred[i][:, th], pred[i][:, ef]),
        test,
        theta_goal,
        chosen,
        scene_cfg,
        eval_cfg,
        ctx.show_progress,
    )
    hybrid = hybrid_episodes(
        name, pred[..., th], test, theta_goal, chosen, scene_cfg, planner_cfg, eval_cfg, ctx.show_progress
    )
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
    with ctx.variant_run("evaluate_tm", name) as run:
        run.log_metrics(flat)
        run.log_artifact(figure_path)
    return metrics


def baseline_frames(
    test: Trajectories,
    theta_goal: np.ndarray,
    chosen: dict[str, np.ndarray],
    scene_cfg: SceneConfig,
    planner_cfg: PlannerConfig,
    eval_cfg: EvalConfig,
    show_progress: bool = True,
    modes: tuple[str, ...] = MODES,
) -> dict[str, pd.DataFrame]:
    """Episodes of RRT-Connect (the expert planner, reused) and straight joint-line interpolation.

    A failed RRT-Connect plan is executed as "stay at the start" and marked unplanned (a failure).
    """
    from neuroplan.data.trajectories import expert_waypoints
    from neuroplan.planning import interpolate
    from neuroplan.sim import Scene, Setup

    frames, rrt_planned = {}, {}
    with Scene(scene_cfg) as planning_scene:

        def with_fk(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            return theta, np.array([planning_scene.fk(q)[0] for q in theta])

        def rrt(i: int) -> tuple[np.ndarray, np.ndarray]:
            setup = Setup.from_state(test.states[i][0], theta_goal[i])
            planning_scene.load_setup(setup)
            path, _, _ = expert_waypoints(planning_scene, setup, planner_cfg, eval_cfg.seed + i)
            rrt_planned[i] = {"planned": path is not None}
            return with_fk(path if path is not None else setup.theta0[None])

        def line(i: int) -> tuple[np.ndarray, np.ndarray]:
            setup = Setup.from_state(test.states[i][0], theta_goal[i])
            planning_scene.load_setup(setup)
            return with_fk(interpolate(setup.theta0, setup.theta_goal, dq_max=scene_cfg.dq_max))

        for name, fn, meta in (("rrt_connect", rrt, rrt_planned.__getitem__), ("interpolation", line, None)):
            frames[name] = run_episodes(
                name, fn, test, theta_goal, chosen, scene_cfg, eval_cfg, show_progress, meta, modes
            )
    return frames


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
    frames = baseline_frames(test, theta_goal, chosen, scene_cfg, planner_cfg, eval_cfg, ctx.show_progress)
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
    "evaluate_baselines_stage",
    "evaluate_tm_stage",
    "figure_for_model",
    "hybrid_episodes",
    "run_episodes",
    "select_episodes",
    "summarise_episodes",
    "write_episodes",
]
