"""Data-generation stages: transitions (D1, D2, FM/IM test) and trajectories (D3, TM test)."""

from __future__ import annotations

import inspect
from pathlib import Path

import numpy as np

from neuroplan.artifacts import write_json, write_meta, write_runtime
from neuroplan.config import DataConfig, PlannerConfig, SceneConfig, params_hash
from neuroplan.data.schema import SCHEMA_VERSION
from neuroplan.data.shards import ShardFn, ShardPlan, ShardReport, generate_shards
from neuroplan.data.trajectories import REJECT_REASONS, TrajectoryJob, generate_trajectory_shard
from neuroplan.data.transitions import TransitionJob, category_fractions, generate_transition_shard
from neuroplan.pipeline.code_deps import closure_hash
from neuroplan.pipeline.context import StageContext

_ROOT = Path(__file__).resolve().parents[2]  # the folder holding the neuroplan package
# The shard driver: seeds and file layout, whatever the generator.
_SHARD_DRIVER = Path("neuroplan/data/shards.py")


def shard_sources(fn: ShardFn, root: Path = _ROOT) -> tuple[Path, Path]:
    """The modules whose import closure a shard's bytes depend on: ``fn``'s own module and the
    shard driver, under ``root`` (another copy of the package in tests)."""
    module = Path(inspect.getsourcefile(fn)).resolve().relative_to(_ROOT)
    return root / module, root / _SHARD_DRIVER


def shard_code_hash(fn: ShardFn) -> str:
    """Code hash of the shards ``fn`` makes (in each shard's job hash and meta.json): a shard is
    reused unless a module its generator imports changed (:func:`closure_hash`)."""
    return closure_hash(_ROOT, *shard_sources(fn))


def _transition_jobs(scene: SceneConfig, data: DataConfig) -> dict[str, TransitionJob]:
    mixed = category_fractions(data.obstacle_fraction, data.colliding_fraction)
    size = data.shard_transitions
    return {
        "d1": TransitionJob(
            scene, data.d1_transitions, size, data.d1_steps_per_setup, mixed, data.magnet_fraction
        ),
        "d2": TransitionJob(scene, data.d2_transitions, size, 1, mixed, data.magnet_fraction),
        "test": TransitionJob(
            scene, data.test_transitions, size, 1, (1 / 3, 1 / 3, 1 / 3), data.magnet_fraction
        ),
    }


def _runtime(report: ShardReport, rows: int, unit: str) -> dict[str, float]:
    """Run-time figures of one dataset; the rate counts only the rows made in this run (a resumed
    run that reused most shards would otherwise report an absurd rate)."""
    return {
        "seconds": report.seconds,
        f"{unit}_per_s": rows / report.seconds if rows and report.seconds > 0 else 0.0,
        "generated_shards": len(report.generated),
        "reused_shards": len(report.stats) - len(report.generated),
    }


def generate_transitions(
    scene: SceneConfig,
    data: DataConfig,
    outs: dict[str, Path],
    metrics_path: Path,
    ctx: StageContext,
    runtime_path: Path | None = None,
) -> dict:
    """Generate D1, D2 and the FM/IM test set into ``outs[name]`` folders; returns the metrics.

    ``metrics_path`` and each meta.json get only what the same params reproduce exactly; the
    run-time figures go to MLflow and ``runtime_path``.
    """
    metrics: dict[str, dict] = {}
    runtime: dict[str, dict] = {}
    with ctx.run("transitions") as run:
        run.log_params({"scene": scene, "data": data})
        for name, job in _transition_jobs(scene, data).items():
            # No total count in the hash: a larger dataset reuses the shards it shares with a smaller one.
            job_hash = params_hash(
                scene, job.shard_size, job.steps_per_setup, job.fractions, job.magnet_fraction
            )
            code = shard_code_hash(generate_transition_shard)
            plan = ShardPlan(
                name, generate_transition_shard, job, job.n_shards, f"{job_hash}-{code}", data.seed,
                shard_rows=job.shard_rows,
            )  # fmt: skip
            report = generate_shards(plan, outs[name], ctx.pool, ctx.show_progress)
            stats = report.stats
            counts = {c: sum(s["counts"][c] for s in stats) for c in ("0", "1", "2")}
            n = sum(counts.values())
            obstacle = counts["1"] + counts["2"]
            m = {
                "transitions": n,
                "no_obstacle": counts["0"],
                "non_colliding": counts["1"],
                "colliding": counts["2"],
                "obstacle_to_free": obstacle / max(counts["0"], 1),
                "colliding_to_non_colliding": counts["2"] / max(counts["1"], 1),
                "attached_fraction": sum(s["attached_transitions"] for s in stats) / max(n, 1),
                "setups": sum(s["episodes"] for s in stats),
            }
            write_meta(
                outs[name],
                SCHEMA_VERSION,
                job_hash,
                counts=m,
                seed=data.seed,
                shards=job.n_shards,
                code_hash=code,
                checksums=report.records,
            )
            made = sum(sum(stats[i]["counts"].values()) for i in report.generated)
            metrics[name], runtime[name] = m, _runtime(report, made, "transitions")
            run.log_metrics({f"{name}/{k}": v for k, v in {**m, **runtime[name]}.items()})
    write_json(metrics_path, metrics)
    write_runtime(runtime_path, runtime, ctx.project_dir)
    return metrics


def _trajectory_counts(stats: list[dict]) -> tuple[dict, np.ndarray]:
    """The dataset's metrics (counts, acceptance, rejections, lengths) and its lengths (N,)."""
    lengths = np.concatenate([s["lengths"] for s in stats])
    kept = int(sum(s["kept"] for s in stats))
    with_obs = int(sum(s["with_obstacle"] for s in stats))
    attempts = int(sum(s["attempts"] for s in stats))
    m = {
        "trajectories": kept,
        "with_obstacle": with_obs,
        "without_obstacle": kept - with_obs,
        "obstacle_to_free": with_obs / max(kept - with_obs, 1),
        "attempts": attempts,
        "acceptance": kept / max(attempts, 1),
        **{f"rejected_{r}": int(sum(s["rejected"][r] for s in stats)) for r in REJECT_REASONS},
        "length_mean": float(lengths.mean()),
        "length_max": int(lengths.max()),
    }
    return m, lengths


def generate_trajectories(
    scene: SceneConfig,
    data: DataConfig,
    planner: PlannerConfig,
    outs: dict[str, Path],
    metrics_path: Path,
    ctx: StageContext,
    runtime_path: Path | None = None,
) -> dict:
    """Generate D3 and the TM test set (half without obstacle) with the RRT-Connect expert.

    Run-time figures go to MLflow and ``runtime_path`` only, as in :func:`generate_transitions`.
    """
    size = data.shard_trajectories
    jobs = {
        "d3": TrajectoryJob(
            scene, planner, data.d3_trajectories, size, data.obstacle_fraction, data.max_states
        ),
        "tm_test": TrajectoryJob(scene, planner, data.tm_test_trajectories, size, 0.5, data.max_states),
    }
    metrics: dict[str, dict] = {}
    runtime: dict[str, dict] = {}
    with ctx.run("trajectories") as run:
        run.log_params({"scene": scene, "data": data, "planner": planner})
        for name, job in jobs.items():
            job_hash = params_hash(scene, planner, job.shard_size, job.obstacle_fraction, job.max_states)
            code = shard_code_hash(generate_trajectory_shard)
            plan = ShardPlan(
                name, generate_trajectory_shard, job, job.n_shards, f"{job_hash}-{code}", data.seed,
                shard_rows=job.shard_rows,
            )  # fmt: skip
            report = generate_shards(plan, outs[name], ctx.pool, ctx.show_progress)
            stats = report.stats
            m, lengths = _trajectory_counts(stats)
            hist = np.bincount(lengths, minlength=data.max_states + 1).tolist()
            write_meta(
                outs[name],
                SCHEMA_VERSION,
                job_hash,
                counts=m,
                seed=data.seed,
                shards=job.n_shards,
                code_hash=code,
                length_histogram=hist,
                checksums=report.records,
            )
            made = int(sum(stats[i]["kept"] for i in report.generated))
            metrics[name], runtime[name] = m, _runtime(report, made, "trajectories")
            run.log_metrics({f"{name}/{k}": v for k, v in {**m, **runtime[name]}.items()})
    write_json(metrics_path, metrics)
    write_runtime(runtime_path, runtime, ctx.project_dir)
    return metrics
