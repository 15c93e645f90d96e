"""TM throughput benchmark: rectification-phase training speed and planning latency (CPU by default).

For each TM size -- small 1x64, large 2x256 (default profile) and paper 2x768 -- it times

- one rectification-phase training epoch on a synthetic D3 (fresh FM/IM of the default config sizes,
  untrained: only the arithmetic matters) -> trajectories/s;
- planning latency for 1 query and for a batch of ``--batch`` queries (median / p95 over repeats).

Usage: ``.venv/bin/python benchmarks/tm_throughput.py [--trajectories 256] [--repeats 30] [--device cpu]
[--quick]``
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from dataclasses import replace

import numpy as np
import torch

from neuroplan.codec import encode_state
from neuroplan.config import FMConfig, IMConfig, TMConfig, VariantConfig
from neuroplan.data.tables import Trajectories
from neuroplan.models.fm import ForwardModel
from neuroplan.models.im import InverseModel
from neuroplan.models.tm_inference import plan
from neuroplan.training.tm import fit_tm_phase, new_tm

SIZES = {"small 1x64": (1, 64), "large 2x256": (2, 256), "paper 2x768": (2, 768)}
# --quick (`make bench`): every step runs, in seconds; the numbers mean little
QUICK = {"trajectories": 4, "repeats": 2, "batch": 4, "sizes": "small 1x64"}


def synthetic_d3(n: int, length: int, seed: int = 0) -> Trajectories:
    """``n`` straight joint-space trajectories of ``length`` states (half with an obstacle)."""
    rng = np.random.default_rng(np.random.SeedSequence(seed))
    states = []
    for i in range(n):
        th0, thT = rng.uniform(-1, 1, 7), rng.uniform(-1, 1, 7)
        obs = (rng.uniform(0.3, 0.6, 3), np.array([0, 0, 0, 1.0])) if i % 2 else (None, None)
        rows = []
        for j, u in enumerate(np.linspace(0, 1, length)):
            th = (1 - u) * th0 + u * thT
            ef = np.array([0.5, 0.0, 0.4]) + 0.1 * th[:3]
            rows.append(
                encode_state(
                    th, float(j == length - 1), ef, [0, 1, 0, 0], [0.6, 0, 0.025], [0, 0, 0, 1], *obs
                )
            )
        states.append(np.stack(rows))
    return Trajectories(np.arange(n), np.arange(n) % 2 == 1, states, [np.zeros((length - 1, 8))] * n)


def _time(fn: Callable[[], object], repeats: int) -> tuple[float, float]:
    """Median and p95 wall time (ms) of ``fn()`` after one warm-up call."""
    fn()
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        ts.append((time.perf_counter() - t0) * 1e3)
    return float(np.median(ts)), float(np.percentile(ts, 95))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trajectories", type=int, default=256, help="synthetic D3 size for the training epoch")
    ap.add_argument("--repeats", type=int, default=30, help="timed planning calls per setting")
    ap.add_argument("--batch", type=int, default=200, help="batched planning size")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--sizes", default=",".join(SIZES), help="comma-separated subset of: " + ", ".join(SIZES))
    ap.add_argument("--quick", action="store_true", help=f"tiny sizes: {QUICK}")
    args = ap.parse_args()
    if args.quick:  # flags given explicitly still win
        ap.set_defaults(**QUICK)
        args = ap.parse_args()
    torch.manual_seed(0)
    tm_cfg = TMConfig()
    fm = ForwardModel(FMConfig()).to(args.device)
    im = InverseModel(IMConfig()).to(args.device)
    d3 = synthetic_d3(args.trajectories, length=tm_cfg.n_timesteps + 2)
    s0, sT = d3.endpoints()
    reps = int(np.ceil(args.batch / len(s0)))
    s0b, sTb = np.tile(s0, (reps, 1))[: args.batch], np.tile(sT, (reps, 1))[: args.batch]
    print(
        f"device={args.device} torch={torch.__version__} threads={torch.get_num_threads()} "
        f"T-1={tm_cfg.n_timesteps} batch={tm_cfg.batch_size} FM trunk={list(FMConfig().trunk)} "
        f"IM hidden={list(IMConfig().hidden)} trajectories={len(d3)}"
    )
    batch_col = f"plan {args.batch} ms (p95)"
    header = f"{'TM':<14}{'params':>10}{'rectify traj/s':>16}{'plan 1 ms (p95)':>18}{batch_col:>20}"
    print(header)
    print("-" * len(header))
    for name in args.sizes.split(","):
        n_gru, d_gru = SIZES[name.strip()]
        variant = VariantConfig(n_gru=n_gru, d_gru=d_gru)
        model = new_tm(tm_cfg, variant, d3).to(args.device)
        n_params = sum(p.numel() for p in model.parameters())
        cfg = replace(tm_cfg, eval_every=10**6)
        summary = fit_tm_phase("rectify", model, d3, fm, im, cfg, variant, epochs=1, progress=False)
        one = _time(lambda m=model: plan(m, s0[:1], sT[:1]), args.repeats)
        many = _time(lambda m=model: plan(m, s0b, sTb), max(3, args.repeats // 5))
        print(
            f"{name:<14}{n_params:>10,}{summary['trajectories_per_s']:>16.1f}"
            f"{one[0]:>10.2f} ({one[1]:.2f}){many[0]:>12.1f} ({many[1]:.1f})"
        )


if __name__ == "__main__":
    main()
