"""Single-core throughput of the simulation scene: env steps/s, static collision checks/s, FK/s, IK/s.

Run: ``.venv/bin/python benchmarks/sim_throughput.py [--seconds 2]``. Prints a table.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import numpy as np

from neuroplan.config import SceneConfig
from neuroplan.sim import Scene, sample_setup


def _rate(fn: Callable[[int], object], seconds: float) -> tuple[float, int]:
    """Calls of ``fn(i)`` per second over about ``seconds`` of wall time."""
    n, t0 = 0, time.perf_counter()
    while (elapsed := time.perf_counter() - t0) < seconds:
        for _ in range(50):
            fn(n)
            n += 1
    return n / elapsed, n


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seconds", type=float, default=2.0, help="wall time per measurement")
    args = parser.parse_args()
    cfg = SceneConfig()
    rng = np.random.default_rng(0)
    rows: list[tuple[str, float, int]] = []
    with Scene(cfg) as scene:
        setup = sample_setup(scene, rng, with_obstacle=True)
        scene.load_setup(setup)
        actions = rng.uniform(-cfg.dq_max, cfg.dq_max, size=(4096, 7))  # (4096, 7)

        def env_step(i: int) -> None:
            if i % 50 == 0:  # keep the arm in a sensible region: restart the episode now and then
                scene.load_setup(setup)
            scene.step(actions[i % len(actions)])

        configs = rng.uniform(scene.lower, scene.upper, size=(4096, 7))  # (4096, 7)
        rows.append(
            (f"env step (action_repeat={cfg.action_repeat}, obstacle)", *_rate(env_step, args.seconds))
        )
        rows.append(
            (
                "collision_free (static check)",
                *_rate(lambda i: scene.collision_free(configs[i % 4096]), args.seconds),
            )
        )
        rows.append(
            ("obstacle_distance", *_rate(lambda i: scene.obstacle_distance(configs[i % 4096]), args.seconds))
        )
        rows.append(("fk", *_rate(lambda i: scene.fk(configs[i % 4096]), args.seconds)))
        targets = np.array([scene.fk(q)[0] for q in configs[:256]])  # (256, 3) reachable points
        rows.append(
            (
                "ik (position only)",
                *_rate(lambda i: scene.ik(targets[i % 256], seed_theta=configs[(i + 1) % 256]), args.seconds),
            )
        )
        rows.append(("load_setup", *_rate(lambda _i: scene.load_setup(setup), args.seconds)))
        rows.append(
            ("sample_setup (obstacle)", *_rate(lambda _i: sample_setup(scene, rng, True), args.seconds))
        )
    width = max(len(r[0]) for r in rows)
    print(f"{'operation':<{width}}  {'per second':>12}  {'us each':>10}  {'calls':>8}")
    for name, rate, n in rows:
        print(f"{name:<{width}}  {rate:>12.0f}  {1e6 / rate:>10.1f}  {n:>8}")


if __name__ == "__main__":
    main()
