"""Single-core dataset-generation throughput and paper-scale wall-time extrapolation (SPEC §4).

Generates D1-style (``--steps-per-setup`` consecutive transitions per setup), D2-style (one per
setup) and FM/IM-test-style (even categories) transitions, plus D3-style (9:1 obstacle) and
TM-test-style (1:1) expert trajectories, with the default SceneConfig / PlannerConfig, into a temp
dir (the real shard functions and worker pool, written as Parquet), and extrapolates the wall time
of the paper-scale datasets on ``--workers`` cores.

``--processes P [P ...]`` runs P shards (each ``--transitions`` / ``--trajectories`` long) at once
on P workers, so the per-core rate includes the slowdown of sharing the machine; P = 1 measures
one worker alone (the extrapolation then assumes linear scaling). "per worker" is a worker's steady
rate: each worker runs a small warm-up shard before its timed shard, so the rate leaves out the
start-up that a stage pays once -- the executor's (a local Ray instance) and the workers' (spawn,
imports, the compiled kernels' first loads; with the last shard's write, the run's wall time beyond
its slowest shard): seconds, shown apart. P = 1 on the local executor runs in this process, warm
after its first run. "incl. start-up" is the
wall-clock rate of the whole run (rows / (wall seconds x P)), what a run of this size sees.
``--repeat N`` runs each measurement N times and shows the median (and the range): this
machine's speed drifts by several per cent within minutes. ``--executor local ray`` measures each
executor (:mod:`neuroplan.executor`; Ray: a local instance of P CPUs, or ``RAY_ADDRESS``'s cluster)
on the same shards, one row each.

Run: ``.venv/bin/python benchmarks/datagen.py [--transitions 2000] [--trajectories 40]
[--workers 2] [--processes 1 2] [--executor local ray] [--only d1 d2] [--repeat 5] [--checker spheres]
[--candidates 4]``; the last two set the expert's ``planner.checker`` / ``planner.candidates``.
``--quick``: tiny sizes, one run of each dataset.
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import os
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from rich.console import Console
from rich.table import Table

from neuroplan.config import DataConfig, PlannerConfig, SceneConfig
from neuroplan.data.shards import ShardPlan, run_shards
from neuroplan.data.trajectories import TrajectoryJob, generate_trajectory_shard
from neuroplan.data.transitions import TransitionJob, category_fractions, generate_transition_shard
from neuroplan.executor import EXECUTORS, make_executor

PAPER = {"d1": 500_000, "d2": 500_000, "test": 30_000, "d3": 12_000, "tm_test": 4_000}
# The targets: D1+D2 (1M transitions) in 15 min, D3 + TM test set in 30 min.
GROUPS = {"transitions": ("d1", "d2"), "trajectories": ("d3", "tm_test")}
TARGET_S = {"transitions": 15 * 60, "trajectories": 30 * 60}
# --quick (`make bench`): every step runs, in seconds; the numbers mean little
QUICK = {"transitions": 50, "trajectories": 1}


WORKER_SECONDS = "bench_worker_seconds"  # the stats key of a shard's own seconds (this benchmark's)
WARM_UP_ROWS = {"transitions": 50, "trajectories": 2}  # rows of a warm-up shard
# Shard function name -> the process that warmed it up. A spawned worker starts with none; a Ray
# task gets the driver's copy (its function travels by value), hence the pid.
_warmed: dict[str, int] = {}


@dataclasses.dataclass(frozen=True)
class Steady:
    """Shard function ``fn`` run in a warm process; the stats get the seconds of the shard alone.

    Before a process's first shard of ``fn`` it makes a small one of the same job (the compiled
    sphere kernels, the first wrist cells, pyarrow's pandas import, OMPL), off the clock, as every
    pipeline worker pays that once per stage.
    """

    fn: Callable[..., tuple[Any, dict]]
    warm_up_rows: int

    def __call__(self, job: Any, index: int, seed: np.random.SeedSequence) -> tuple[Any, dict]:
        if _warmed.get(self.fn.__name__) != os.getpid():
            small = dataclasses.replace(job, n_total=self.warm_up_rows, shard_size=self.warm_up_rows)
            self.fn(small, 0, np.random.SeedSequence(0))
            _warmed[self.fn.__name__] = os.getpid()
        start = time.perf_counter()
        table, stats = self.fn(job, index, seed)
        return table, {**stats, WORKER_SECONDS: time.perf_counter() - start}


class Run(NamedTuple):
    """One run of a measurement: rates per worker (rows/s) and start-up seconds."""

    steady: float  # rows / seconds, summed over the workers' timed shards
    walled: float  # rows / (wall seconds x workers): start-ups included
    executor_start: float  # starting the executor (a local Ray instance)
    worker_start: float  # wall seconds beyond the slowest shard: spawn, imports, warm-up, last write


def _timed(plan: ShardPlan, out: Path, processes: int, executor: str) -> Run:
    """Start ``executor`` with ``processes`` workers, then make every shard of ``plan`` (a
    :class:`Steady` function) into ``out``."""
    from neuroplan.data.schema import part_metadata

    if executor == "ray":
        import ray

        ray.shutdown()  # a fresh local instance of exactly `processes` CPUs (RAY_ADDRESS: the cluster)
    start = time.perf_counter()
    pool = make_executor(executor, processes, os.environ.get("RAY_ADDRESS"))
    started = time.perf_counter()
    run_shards(plan, out, show_progress=False, executor=pool)
    wall = time.perf_counter() - started
    parts = sorted(out.glob("part-*.parquet"))
    seconds = [part_metadata(part)["stats"][WORKER_SECONDS] for part in parts]
    rows = plan.job.n_total
    return Run(rows / sum(seconds), rows / (wall * processes), started - start, wall - max(seconds))


def _rejections(out: Path) -> str:
    """The expert's rejections by reason, summed over the shards in ``out``."""
    from neuroplan.data.schema import part_metadata

    total: dict[str, int] = {}
    for part in sorted(out.glob("part-*.parquet")):
        for why, k in part_metadata(part)["stats"]["rejected"].items():
            total[why] = total.get(why, 0) + k
    return ", ".join(f"{k} {why}" for why, k in total.items() if k) or "none"


def _jobs(args: argparse.Namespace, procs: int) -> dict[str, TransitionJob | TrajectoryJob]:
    """The measured datasets: ``procs`` shards each, the default configs."""
    scene, data = SceneConfig(), DataConfig()
    planner = PlannerConfig(checker=args.checker, candidates=args.candidates)
    mixed = category_fractions(data.obstacle_fraction, data.colliding_fraction)
    even = (1 / 3, 1 / 3, 1 / 3)
    nt, nj = args.transitions, args.trajectories
    jobs = {
        "d1": TransitionJob(scene, nt * procs, nt, args.steps_per_setup, mixed, data.magnet_fraction),
        "d2": TransitionJob(scene, nt * procs, nt, 1, mixed, data.magnet_fraction),
        "test": TransitionJob(scene, nt * procs, nt, 1, even, data.magnet_fraction),
        "d3": TrajectoryJob(scene, planner, nj * procs, nj, data.obstacle_fraction, data.max_states),
        "tm_test": TrajectoryJob(scene, planner, nj * procs, nj, 0.5, data.max_states),
    }
    return {name: job for name, job in jobs.items() if name in args.only}


Key = tuple[str, str, int]  # (dataset, executor, workers)


def _measure(args: argparse.Namespace) -> tuple[dict[Key, list[Run]], dict[Key, str]]:
    """Every run of every measurement and, for trajectory sets, the expert's rejections. The
    ``--repeat`` runs of a measurement follow each other, each into a fresh folder (the same shards)."""
    runs: dict[Key, list[Run]] = {}
    rejected: dict[Key, str] = {}
    with tempfile.TemporaryDirectory(prefix="neuroplan_datagen_") as tmp:
        for procs in args.processes:
            for name, job in _jobs(args, procs).items():
                kind = "trajectories" if isinstance(job, TrajectoryJob) else "transitions"
                fn = generate_trajectory_shard if kind == "trajectories" else generate_transition_shard
                steady = Steady(fn, WARM_UP_ROWS[kind])
                plan = ShardPlan(name, steady, job, job.n_shards, f"bench-{name}", args.seed)
                for executor, k in itertools.product(args.executor, range(args.repeat)):
                    key = (name, executor, procs)
                    out = Path(tmp) / f"{name}-{executor}-{procs}-{k}"
                    runs.setdefault(key, []).append(_timed(plan, out, procs, executor))
                    if kind == "trajectories":
                        rejected[key] = _rejections(out)
    return runs, rejected


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--transitions", type=int, default=2000, help="transitions per transition dataset")
    parser.add_argument("--trajectories", type=int, default=40, help="trajectories per trajectory dataset")
    parser.add_argument("--workers", type=int, default=2, help="cores assumed for the extrapolation")
    parser.add_argument(
        "--steps-per-setup", type=int, default=10, help="D1 consecutive transitions per setup"
    )
    parser.add_argument("--processes", type=int, nargs="+", default=[1], help="workers running at once")
    parser.add_argument("--executor", nargs="+", choices=EXECUTORS, default=["local"], help="executors")
    parser.add_argument("--seed", type=int, default=DataConfig().seed)
    parser.add_argument(
        "--checker", choices=("pybullet", "spheres"), default="pybullet", help="expert checker"
    )
    parser.add_argument("--candidates", type=int, default=1, help="expert plans per query (best kept)")
    parser.add_argument(
        "--only", nargs="+", choices=sorted(PAPER), default=sorted(PAPER), help="datasets to measure"
    )
    parser.add_argument(
        "--repeat", type=int, default=1, help="runs of each measurement; the table shows their median"
    )
    parser.add_argument("--quick", action="store_true", help=f"tiny sizes: {QUICK}")
    args = parser.parse_args()
    if args.quick:  # flags given explicitly still win
        parser.set_defaults(**QUICK)
        args = parser.parse_args()
    if args.repeat < 1:
        parser.error("--repeat must be at least 1")
    runs, rejected = _measure(args)
    median = {key: Run(*map(statistics.median, zip(*r, strict=True))) for key, r in runs.items()}
    console = Console(width=190)
    table = Table(title=f"dataset generation (os.cpu_count()={os.cpu_count()})")
    spread = ("per-worker range",) if args.repeat > 1 else ()
    for col in (
        "dataset",
        "style",
        "executor",
        "workers",
        "start: executor + workers",
        "per worker",
        *spread,
        "incl. start-up",
        "all workers",
        "paper size",
    ):
        table.add_column(col, justify="left" if col in ("style", "executor") else "right")
    table.add_column(f"wall on {args.workers} cores", justify="right")
    styles = {
        "d1": f"{args.steps_per_setup} per setup",
        "d2": "1 per setup",
        "test": "1 per setup, even",
        "d3": "expert, 9:1",
        "tm_test": "expert, 1:1",
    }
    # Paper scale: the steady rate on every core, plus the start-ups, paid once per stage.
    wall = {
        key: PAPER[key[0]] / (m.steady * args.workers) + m.executor_start + m.worker_start
        for key, m in median.items()
    }
    for (name, executor, procs), m in median.items():
        unit = "traj/s" if name in ("d3", "tm_test") else "trans/s"
        r = [run.steady for run in runs[(name, executor, procs)]]
        ranged = (f"{min(r):.1f}-{max(r):.1f} ({len(r)} runs)",) if spread else ()
        table.add_row(
            name, styles[name], executor, str(procs), f"{m.executor_start:.1f} + {m.worker_start:.1f} s",
            f"{m.steady:.1f} {unit}", *ranged, f"{m.walled:.1f} {unit}", f"{m.steady * procs:.1f} {unit}",
            f"{PAPER[name]:,}", f"{wall[(name, executor, procs)] / 60:.1f} min",
        )  # fmt: skip
    console.print(table)
    for (name, executor, procs), why in rejected.items():
        console.print(f"{name} ({executor}, {procs}): expert attempts rejected: {why}")
    for (executor, procs), group, names in (
        ((e, p), g, n) for e in args.executor for p in args.processes for g, n in GROUPS.items()
    ):
        if not all((n, executor, procs) in wall for n in names):
            continue
        total = sum(wall[(n, executor, procs)] for n in names)
        verdict = "within" if total <= TARGET_S[group] else "OVER"
        console.print(
            f"{executor}, {procs} worker(s): {' + '.join(names)}: {total / 60:.1f} min on {args.workers} "
            f"cores -> {verdict} the {TARGET_S[group] / 60:.0f} min target"
        )


if __name__ == "__main__":
    main()
