"""Sphere checker vs PyBullet: batched checks/s, false negatives and false positives near the box.

Run: ``.venv/bin/python benchmarks/collision_check.py [--n 100000] [--throughput-n 1000000] [--quick]``.
Prints two tables. The accuracy draw puts a box right at a random point of a random configuration
(``neuroplan.sim.checker_validation.sample_near_box``), so about half of the cases touch it: a hard
set on which a missed contact would show. Truth is PyBullet's robot-box closest points.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import numpy as np

from neuroplan.codec import THETA_LOWER, THETA_UPPER
from neuroplan.config import SceneConfig
from neuroplan.sim.checker_validation import pybullet_distances, sample_near_box
from neuroplan.sim.collision_check import SphereChecker
from neuroplan.sim.queries import QueryWorld

EDGE_STATES = 50  # states of one RRT edge of 0.5 rad checked at 0.01 rad: one batched call
PYBULLET_SAMPLES = 5000
# --quick (`make bench`): every step runs, in seconds; the numbers mean little
QUICK = {"n": 200, "throughput_n": 500, "repeats": 1, "calls": 100}


def _best_rate(fn: Callable[[], object], n: int, repeats: int) -> float:
    """Configurations per second of ``fn`` (which checks ``n``), best of ``repeats``."""
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return n / best


def throughput(
    cfg: SceneConfig, n: int, rng: np.random.Generator, calls: int, repeats: int
) -> list[tuple[str, float]]:
    """(row, configurations/s) of the sphere checker on a batch of ``n`` and on ``calls`` small
    calls, and of PyBullet's per-configuration queries, best of ``repeats``."""
    thetas = rng.uniform(THETA_LOWER, THETA_UPPER, size=(n, 7))
    box_xyz, box_quat = np.array([0.5, 0.1, 0.2]), np.array([0.0, 0.0, 0.38, 0.925])
    per_xyz = box_xyz + rng.uniform(-0.1, 0.1, size=(n, 3))
    per_quat = np.tile(box_quat, (n, 1))
    rows = []
    for threads in (1, 2):
        c = SphereChecker(cfg, cfg.clearance, threads=threads)
        rows.append(
            (
                f"sphere checker, batch {n:,}, one box, {threads} thread(s)",
                _best_rate(lambda c=c: c.collides(thetas, box_xyz, box_quat), n, repeats),
            )
        )
        rows.append(
            (
                f"sphere checker, batch {n:,}, a box per configuration, {threads} thread(s)",
                _best_rate(lambda c=c: c.collides(thetas, per_xyz, per_quat), n, repeats),
            )
        )
        c.close()
    c = SphereChecker(cfg, cfg.clearance, threads=1)
    valid = c.validity(box_xyz, box_quat)
    edge = thetas[:EDGE_STATES]
    rows.append(
        (
            f"sphere checker, {calls} calls of {EDGE_STATES} (one RRT edge each)",
            _best_rate(lambda: [valid(edge) for _ in range(calls)], calls * EDGE_STATES, repeats),
        )
    )
    rows.append(
        (
            f"sphere checker, {calls} calls of 1",
            _best_rate(lambda: [valid(edge[:1]) for _ in range(calls)], calls, repeats),
        )
    )
    qw = QueryWorld(cfg)
    qw.place(np.array([0.6, 0.0, cfg.cube_size / 2]), np.array([0.0, 0.0, 0.0, 1.0]), box_xyz, box_quat)
    few = thetas[:PYBULLET_SAMPLES]
    for name, fn in (
        ("PyBullet clear_of_obstacle (clearance query), 1 per call", qw.clear_of_obstacle),
        ("PyBullet penetrates (zero-range query), 1 per call", qw.penetrates),
        ("PyBullet collision_free (box + table + self), 1 per call", qw.collision_free),
    ):
        rows.append((name, _best_rate(lambda fn=fn: [fn(t) for t in few], len(few), repeats=1)))
    qw.close()
    return rows


def accuracy(cfg: SceneConfig, n: int, rng: np.random.Generator) -> list[tuple[str, ...]]:
    """Per margin: PyBullet positives, false negatives, false-positive rate, tightest bound slack."""
    qw = QueryWorld(cfg)
    probe = SphereChecker(cfg, 0.0)
    cases = sample_near_box(probe, rng, n)
    t0 = time.perf_counter()
    truth = pybullet_distances(qw, cases)  # (N,)
    print(f"PyBullet truth for {n:,} cases: {time.perf_counter() - t0:.1f} s")
    lower = probe.distance(cases.thetas, cases.box_xyz, cases.box_quat)
    known = np.isfinite(truth)
    slack = float(np.min(np.maximum(truth[known], 0.0) - lower[known]))
    rows = []
    for margin in (0.0, cfg.clearance):
        c = SphereChecker(cfg, margin)
        hit = c.collides(cases.thetas, cases.box_xyz, cases.box_quat)
        near = truth <= margin
        fn = int(np.sum(near & ~hit))
        fp = float(np.sum(hit & ~near) / max(1, np.sum(~near)))
        rows.append(
            (f"{margin:.3f}", f"{int(near.sum()):,} / {n:,}", f"{fn}", f"{fp:.1%}", f"{int(hit.sum()):,}")
        )
        c.close()
    probe.close()
    qw.close()
    print(
        f"tightest bound: min over cases of max(PyBullet distance, 0) - sphere distance = "
        f"{slack * 1e3:.3f} mm"
    )
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--n", type=int, default=100_000, help="accuracy cases checked by PyBullet")
    parser.add_argument("--throughput-n", type=int, default=1_000_000, help="batch size for checks/s")
    parser.add_argument("--calls", type=int, default=2000, help="small checker calls timed")
    parser.add_argument("--repeats", type=int, default=3, help="timings per checker row (best kept)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--quick", action="store_true", help=f"tiny sizes: {QUICK}")
    args = parser.parse_args()
    if args.quick:  # flags given explicitly still win
        parser.set_defaults(**QUICK)
        args = parser.parse_args()
    cfg = SceneConfig()
    rng = np.random.default_rng(np.random.SeedSequence(args.seed))
    print("| checker | configurations/s |\n|---|---:|")
    for name, rate in throughput(cfg, args.throughput_n, rng, args.calls, args.repeats):
        print(f"| {name} | {rate:,.0f} |")
    print()
    rows = accuracy(cfg, args.n, rng)
    print(
        "| margin (m) | PyBullet distance <= margin | false negatives | false-positive rate "
        "(of PyBullet-clear) | checker hits |\n|---:|---:|---:|---:|---:|"
    )
    for row in rows:
        print("| " + " | ".join(row) + " |")


if __name__ == "__main__":
    main()
