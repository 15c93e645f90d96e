"""Single-core dataset-generation throughput and paper-scale wall-time extrapolation (SPEC §4).

Generates D1-style (``--steps-per-setup`` consecutive transitions per setup), D2-style (one per
setup) and FM/IM-test-style (even categories) transitions, plus D3-style (9:1 obstacle) and
TM-test-style (1:1) expert trajectories, with the default SceneConfig / PlannerConfig, into a temp
dir (the real shard functions and worker pool, written as Parquet), and extrapolates the wall time
of the paper-scale datasets on ``--workers`` cores.

``--processes P`` runs P shards (each ``--transitions`` / ``--trajectories`` long) at once on P
worker processes, so the per-core rate includes the slowdown of sharing the machine; P = 1 measures
one process alone (the extrapolation then assumes linear scaling).

Run: ``.venv/bin/python benchmarks/datagen.py [--transitions 2000] [--trajectories 40]
[--workers 2] [--processes 2] [--only d1 d2]``.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from rich.console import Console
from rich.table import Table

from neuroplan.config import DataConfig, PlannerConfig, SceneConfig
from neuroplan.data.shards import ShardPlan, run_shards
from neuroplan.data.trajectories import TrajectoryJob, generate_trajectory_shard
from neuroplan.data.transitions import TransitionJob, category_fractions, generate_transition_shard

PAPER = {"d1": 500_000, "d2": 500_000, "test": 30_000, "d3": 12_000, "tm_test": 4_000}
# The targets: D1+D2 (1M transitions) in 15 min, D3 + TM test set in 30 min.
GROUPS = {"transitions": ("d1", "d2"), "trajectories": ("d3", "tm_test")}
TARGET_S = {"transitions": 15 * 60, "trajectories": 30 * 60}


def _timed(plan: ShardPlan, out: Path, processes: int) -> float:
    start = time.perf_counter()
    run_shards(plan, out, workers=processes, show_progress=False)
    return time.perf_counter() - start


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
    parser.add_argument("--processes", type=int, default=1, help="worker processes running at once")
    parser.add_argument("--seed", type=int, default=DataConfig().seed)
    parser.add_argument(
        "--only", nargs="+", choices=sorted(PAPER), default=sorted(PAPER), help="datasets to measure"
    )
    args = parser.parse_args()
    scene, planner, data = SceneConfig(), PlannerConfig(), DataConfig()
    mixed = category_fractions(data.obstacle_fraction, data.colliding_fraction)
    even = (1 / 3, 1 / 3, 1 / 3)
    nt, nj, procs = args.transitions, args.trajectories, args.processes
    jobs = {
        "d1": TransitionJob(scene, nt * procs, nt, args.steps_per_setup, mixed, data.magnet_fraction),
        "d2": TransitionJob(scene, nt * procs, nt, 1, mixed, data.magnet_fraction),
        "test": TransitionJob(scene, nt * procs, nt, 1, even, data.magnet_fraction),
        "d3": TrajectoryJob(scene, planner, nj * procs, nj, data.obstacle_fraction, data.max_states),
        "tm_test": TrajectoryJob(scene, planner, nj * procs, nj, 0.5, data.max_states),
    }
    rates: dict[str, float] = {}
    with tempfile.TemporaryDirectory(prefix="neuroplan_datagen_") as tmp:
        for name, job in jobs.items():
            if name not in args.only:
                continue
            fn = generate_trajectory_shard if isinstance(job, TrajectoryJob) else generate_transition_shard
            plan = ShardPlan(name, fn, job, job.n_shards, f"bench-{name}", args.seed)
            seconds = _timed(plan, Path(tmp) / name, procs)
            rates[name] = job.n_total / (seconds * procs)
    console = Console()
    table = Table(title=f"dataset generation, {procs} process(es) at once (os.cpu_count()={os.cpu_count()})")
    for col in ("dataset", "style", "per core", "paper size", f"wall on {args.workers} cores"):
        table.add_column(col, justify="right" if col != "style" else "left")
    styles = {
        "d1": f"{args.steps_per_setup} per setup",
        "d2": "1 per setup",
        "test": "1 per setup, even",
        "d3": "expert, 9:1",
        "tm_test": "expert, 1:1",
    }
    wall = {name: PAPER[name] / (rates[name] * args.workers) for name in rates}
    for name in rates:
        unit = "traj/s" if name in ("d3", "tm_test") else "trans/s"
        table.add_row(
            name, styles[name], f"{rates[name]:.1f} {unit}", f"{PAPER[name]:,}", f"{wall[name] / 60:.1f} min"
        )
    console.print(table)
    for group, names in GROUPS.items():
        if not set(names) <= set(rates):
            continue
        total = sum(wall[n] for n in names)
        verdict = "within" if total <= TARGET_S[group] else "OVER"
        console.print(
            f"{' + '.join(names)}: {total / 60:.1f} min on {args.workers} cores "
            f"-> {verdict} the {TARGET_S[group] / 60:.0f} min target"
        )


if __name__ == "__main__":
    main()
