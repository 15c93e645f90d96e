"""Where a D2 transition's time goes: one D2-style shard (one transition per setup) under cProfile.

Prints the cumulative time of the generator's parts (setup sampling, the episode start with its
contact search and back-off, the simulator step, ...) as seconds and as a share of the shard, the
calls and own (C) time of each PyBullet function per transition, and the rate with and without the
profiler. cProfile adds overhead to every Python call, so its shares are a guide; the timers
table (each part wrapped in a clock, ~0.3 us per call, one more unprofiled run) gives the parts'
microseconds per transition, and the unprofiled rate is the figure to compare with
``benchmarks/datagen.py``.

Run: ``.venv/bin/python benchmarks/datagen_profile.py [--transitions 3000] [--steps-per-setup 1] [--quick]``
"""

from __future__ import annotations

import argparse
import cProfile
import functools
import importlib
import pstats
import time
from collections import Counter

import numpy as np
from rich.console import Console
from rich.table import Table

from neuroplan.config import DataConfig, SceneConfig
from neuroplan.data.transitions import TransitionJob, category_fractions, generate_transition_shard

# (label, function name as cProfile reports it) in the order of one episode.
PARTS = (
    ("sample a setup", "sample_setup"),
    ("  goal and its IK", "_sample_goal"),
    ("  start configuration", "_sample_start"),
    ("  obstacle pose", "_sample_obstacle"),
    ("place the setup", "place_setup"),
    ("episode start", "_episode_start"),
    ("  contact search", "_contact_start"),
    ("    back-off to contact", "_back_off"),
    ("simulator step", "step"),
    ("state read-out", "state"),
    ("Parquet table", "transitions_table"),
)
# --quick (`make bench`): every step runs, in seconds; the numbers mean little
QUICK = {"transitions": 40}


def _job(n: int, steps: int) -> TransitionJob:
    data = DataConfig()
    mixed = category_fractions(data.obstacle_fraction, data.colliding_fraction)
    return TransitionJob(SceneConfig(), n, n, steps, mixed, data.magnet_fraction)


# Where the timers find each part of PARTS: a module (functions looked up at call time) or a class.
PART_OWNERS = {
    "sample_setup": "neuroplan.sim",
    "_sample_goal": "neuroplan.sim.sampling",
    "_sample_start": "neuroplan.sim.sampling",
    "_sample_obstacle": "neuroplan.sim.sampling",
    "place_setup": "neuroplan.sim.scene:Scene",
    "_episode_start": "neuroplan.data.transitions",
    "_contact_start": "neuroplan.data.transitions",
    "_back_off": "neuroplan.data.transitions",
    "step": "neuroplan.sim.scene:Scene",
    "state": "neuroplan.sim.scene:Scene",
    "transitions_table": "neuroplan.data.schema",
}


def _timed_parts(job: TransitionJob) -> tuple[Counter, Counter, float]:
    """(seconds, calls) per part name and the total seconds of one run with every part of PARTS
    wrapped in a perf_counter timer; the originals are put back afterwards."""
    seconds, calls = Counter(), Counter()
    saved = []
    for name, where in PART_OWNERS.items():
        module, _, cls = where.partition(":")
        owner = getattr(importlib.import_module(module), cls) if cls else importlib.import_module(module)
        original = getattr(owner, name)

        def timed(*a, _f=original, _name=name, **k):
            t = time.perf_counter()
            try:
                return _f(*a, **k)
            finally:
                seconds[_name] += time.perf_counter() - t
                calls[_name] += 1

        saved.append((owner, name, original))
        setattr(owner, name, functools.wraps(original)(timed))
    try:
        start = time.perf_counter()
        generate_transition_shard(job, 0, np.random.SeedSequence(1))
        return seconds, calls, time.perf_counter() - start
    finally:
        for owner, name, original in saved:
            setattr(owner, name, original)


def _cumulative(stats: pstats.Stats) -> dict[str, float]:
    """Cumulative seconds per function name, summed over files (names here are unique enough)."""
    out: dict[str, float] = {}
    for (path, _, name), (_, _, _, cum, _) in stats.stats.items():  # type: ignore[attr-defined]
        if "neuroplan" in path:
            out[name] = out.get(name, 0.0) + cum
    return out


def _pybullet_calls(stats: pstats.Stats) -> list[tuple[str, int, float]]:
    """(PyBullet function, calls, own seconds) of every PyBullet call, most time first: the C time
    that no Python-side change removes, only fewer calls."""
    rows = [
        (name.split("pybullet.")[1].rstrip(">"), calls, own)
        for (_, _, name), (_, calls, own, _, _) in stats.stats.items()  # type: ignore[attr-defined]
        if "pybullet." in name
    ]
    return sorted(rows, key=lambda r: -r[2])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--transitions", type=int, default=3000)
    ap.add_argument("--steps-per-setup", type=int, default=1, help="1 = D2; D1 uses several")
    ap.add_argument("--quick", action="store_true", help=f"tiny sizes: {QUICK}")
    args = ap.parse_args()
    if args.quick:  # flags given explicitly still win
        ap.set_defaults(**QUICK)
        args = ap.parse_args()
    job = _job(args.transitions, args.steps_per_setup)
    generate_transition_shard(_job(50, args.steps_per_setup), 0, np.random.SeedSequence(0))  # warm-up
    start = time.perf_counter()
    generate_transition_shard(job, 0, np.random.SeedSequence(1))
    plain = time.perf_counter() - start
    profiler = cProfile.Profile()
    start = time.perf_counter()
    profiler.runcall(generate_transition_shard, job, 0, np.random.SeedSequence(1))
    profiled = time.perf_counter() - start
    cum = _cumulative(pstats.Stats(profiler))
    table = Table(title=f"{args.transitions} transitions, {args.steps_per_setup} per setup, one core")
    for col in ("part", "seconds (profiled)", "share"):
        table.add_column(col, justify="left" if col == "part" else "right")
    for label, name in PARTS:
        sec = cum.get(name, 0.0)
        table.add_row(label, f"{sec:.2f}", f"{sec / profiled:.0%}")
    console = Console()
    console.print(table)
    n = args.transitions
    calls = Table(title="PyBullet's own time (C, under cProfile), per transition")
    for col in ("function", "calls", "us"):
        calls.add_column(col, justify="left" if col == "function" else "right")
    rows = _pybullet_calls(pstats.Stats(profiler))
    for name, k, own in rows:
        if own / n >= 1e-6:  # scene building and the like round to nothing over a shard
            calls.add_row(name, f"{k / n:.1f}", f"{own / n * 1e6:.0f}")
    total = sum(own for *_, own in rows)
    calls.add_row("all PyBullet calls", f"{sum(k for _, k, _ in rows) / n:.1f}", f"{total / n * 1e6:.0f}")
    console.print(calls)
    seconds, counts, total_s = _timed_parts(job)
    timers = Table(title=f"timers, per transition ({n / total_s:,.0f} transitions/s with the timers)")
    for col in ("part", "us", "calls", "share"):
        timers.add_column(col, justify="left" if col == "part" else "right")
    for label, name in PARTS:
        sec = seconds[name]
        timers.add_row(label, f"{sec / n * 1e6:.0f}", f"{counts[name] / n:.2f}", f"{sec / total_s:.0%}")
    console.print(timers)
    console.print(
        f"rate: {args.transitions / plain:,.0f} transitions/s unprofiled, "
        f"{args.transitions / profiled:,.0f} under cProfile"
    )


if __name__ == "__main__":
    main()
