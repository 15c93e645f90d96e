"""How far apart one setup's expert paths are between seeds (expert consistency, docs/DECISIONS.md).

For ``--setups`` default obstacle setups (``sample_setup``, seed 1) the expert
(:func:`neuroplan.data.trajectories.expert_waypoints`) plans three times with different seeds; each
path's EE points are resampled to 40 points by arc length, and the setup's spread is the largest
EE distance between two of its paths at the same arc-length fraction. Prints the median and mean
spread and the share of setups above 10 and 20 cm, for each ``--candidates`` x ``--shortcuts``.

Run: ``.venv/bin/python benchmarks/expert_spread.py [--setups 20] [--candidates 1 4] [--shortcuts 60 200]``
or ``--quick``.
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import time

import numpy as np

from neuroplan.config import PlannerConfig, SceneConfig
from neuroplan.data.trajectories import expert_waypoints
from neuroplan.sim import Scene, sample_setup

SEEDS = (0, 500, 700)  # per setup k: expert seeds 1000 k + these
POINTS = 40
# --quick (`make bench`): every step runs, in seconds; the numbers mean little
QUICK = {"setups": 1, "candidates": [1], "shortcuts": [60]}


def _resample(path: np.ndarray) -> np.ndarray:
    """(POINTS, 3) points of the (K, 3) polyline ``path`` at even arc-length fractions."""
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    u = np.linspace(0.0, 1.0, POINTS) * s[-1]
    return np.stack([np.interp(u, s, path[:, j]) for j in range(path.shape[1])], axis=1)


def spreads(scene: Scene, cfg: PlannerConfig, n: int) -> np.ndarray:
    """(M,) spread (m) of each setup with at least two solved expert plans."""
    rng = np.random.default_rng(1)
    out = []
    for k in range(n):
        setup = sample_setup(scene, rng, with_obstacle=True)
        ee = []
        for seed in SEEDS:
            w, _, _ = expert_waypoints(scene, setup, cfg, 1000 * k + seed)
            if w is not None:
                ee.append(_resample(np.array([scene.fk(q)[0] for q in w])))
        if len(ee) >= 2:
            out.append(max(np.linalg.norm(a - b, axis=1).max() for a, b in itertools.combinations(ee, 2)))
    return np.array(out)


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--setups", type=int, default=20)
    parser.add_argument("--candidates", type=int, nargs="+", default=[1, 4])
    parser.add_argument("--shortcuts", type=int, nargs="+", default=[60, 200])
    parser.add_argument("--quick", action="store_true", help=f"tiny sizes: {QUICK}")
    args = parser.parse_args()
    if args.quick:  # flags given explicitly still win
        parser.set_defaults(**QUICK)
        args = parser.parse_args()
    print("| candidates | shortcuts | setups | median cm | mean cm | > 10 cm | > 20 cm | seconds |")
    print("|---:|---:|---:|---:|---:|---:|---:|---:|")
    with Scene(SceneConfig()) as scene:
        for cand, sc in itertools.product(args.candidates, args.shortcuts):
            cfg = dataclasses.replace(PlannerConfig(), candidates=cand, shortcut_iterations=sc)
            t = time.perf_counter()
            d = spreads(scene, cfg, args.setups)
            print(
                f"| {cand} | {sc} | {len(d)} | {100 * np.median(d):.1f} | {100 * d.mean():.1f} | "
                f"{np.mean(d > 0.1):.2f} | {np.mean(d > 0.2):.2f} | {time.perf_counter() - t:.0f} |"
            )


if __name__ == "__main__":
    main()
