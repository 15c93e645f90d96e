"""FM / IM training throughput (samples/s) and projected paper-scale training time.

Times the same step the trainer runs (row gather, forward, loss, backward, grad-norm clip, AdamW)
on synthetic data, for the default FMConfig / IMConfig sizes and the paper's reference sizes, on CPU
and (when available) CUDA::

    .venv/bin/python benchmarks/train_throughput.py [--epochs 100] [--samples 500000] [--seconds 3] [--quick]
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from collections.abc import Callable

import numpy as np
import torch
from torch import Tensor, nn

from neuroplan.codec import ACTION_DIM, STATE_DIM, STATE_HEADS, reduce_state
from neuroplan.config import FMConfig, IMConfig
from neuroplan.models import ForwardModel, InverseModel, action_loss, state_loss

POOL = 65536  # synthetic rows the batches are gathered from
# --quick (`make bench`): every step runs, in seconds; the numbers mean little
QUICK = {"seconds": 0.1, "batch_size": 16}


def _synthetic(seed: int) -> tuple[Tensor, Tensor, Tensor]:
    """(POOL, 29) s, (POOL, 8) a, (POOL, 29) s_next with unit quaternions."""
    rng = np.random.default_rng(np.random.SeedSequence(seed))
    s = rng.normal(size=(POOL, STATE_DIM))
    for h in STATE_HEADS:
        if h.is_quaternion:
            s[:, h.slice] /= np.linalg.norm(s[:, h.slice], axis=1, keepdims=True)
    s[:, 7] = rng.integers(0, 2, POOL)
    a = rng.uniform(-0.06, 0.06, size=(POOL, ACTION_DIM))
    s_next = s.copy()
    s_next[:, :7] += a[:, :7]
    return tuple(torch.as_tensor(x, dtype=torch.float32) for x in (s, a, s_next))


def _case(kind: str, cfg: FMConfig | IMConfig, data: tuple[Tensor, ...]) -> tuple[nn.Module, Callable, tuple]:
    s, a, s_next = data
    torch.manual_seed(0)
    if kind == "fm":
        model = ForwardModel(cfg).fit_normalization(s.numpy(), a.numpy(), s_next.numpy())
        return model, lambda m, b: state_loss(m(b[0], b[1]), b[2])[0], (s, a, s_next)
    red = torch.as_tensor(reduce_state(s_next.numpy()))  # (POOL, 21)
    model = InverseModel(cfg).fit_normalization(s.numpy(), red.numpy(), a.numpy())
    return model, lambda m, b: action_loss(m(b[0], b[1]), b[2])[0], (s, red, a)


def measure(kind: str, cfg: FMConfig | IMConfig, device: torch.device, batch: int, seconds: float) -> float:
    """Training samples per second of one model on ``device``."""
    model, loss_fn, arrays = _case(kind, cfg, _synthetic(0))
    model.to(device)
    arrays = tuple(t.to(device) for t in arrays)
    opt = torch.optim.AdamW(model.parameters(), lr=1e-3)
    gen = torch.Generator().manual_seed(0)

    def step() -> None:
        idx = torch.randint(0, POOL, (batch,), generator=gen).to(device)
        loss = loss_fn(model, tuple(t.index_select(0, idx) for t in arrays))
        opt.zero_grad(set_to_none=True)
        loss.backward()
        gnorm = torch.nn.utils.clip_grad_norm_(model.parameters(), 2.0)
        bool(torch.isfinite(loss) & torch.isfinite(gnorm))  # the trainer's per-batch sync
        opt.step()

    for _ in range(10):  # warm-up: allocator, kernels, AdamW state
        step()
    if device.type == "cuda":
        torch.cuda.synchronize()
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        for _ in range(10):
            step()
        n += 10
    if device.type == "cuda":
        torch.cuda.synchronize()
    return n * batch / (time.perf_counter() - t0)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--epochs", type=int, default=100, help="epochs of the projected paper-scale run")
    p.add_argument("--samples", type=int, default=500_000, help="training samples per epoch (D1/D2 size)")
    p.add_argument("--batch-size", type=int, default=None, help="default: the configs' train.batch_size")
    p.add_argument("--seconds", type=float, default=3.0, help="timed seconds per measurement")
    p.add_argument("--threads", type=int, default=None, help="torch CPU threads (default: torch's)")
    p.add_argument("--quick", action="store_true", help=f"tiny sizes: {QUICK}")
    args = p.parse_args()
    if args.quick:  # flags given explicitly still win
        p.set_defaults(**QUICK)
        args = p.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    fm_def, im_def = FMConfig(), IMConfig()
    cases = [
        ("fm", f"FM default trunk {list(fm_def.trunk)} heads {fm_def.head_hidden}", fm_def),
        ("fm", "FM paper trunk [512] heads 128", dataclasses.replace(fm_def, trunk=[512], head_hidden=128)),
        ("im", f"IM default hidden {list(im_def.hidden)}", im_def),
        ("im", "IM paper hidden [1024]*4", dataclasses.replace(im_def, hidden=[1024] * 4)),
    ]
    devices = [torch.device("cpu")] + ([torch.device("cuda")] if torch.cuda.is_available() else [])
    total = args.samples * args.epochs
    print(
        f"torch {torch.__version__}, CPU threads {torch.get_num_threads()}"
        + (f", CUDA {torch.cuda.get_device_name(0)}" if torch.cuda.is_available() else "")
    )
    print(f"projection: {args.samples} samples x {args.epochs} epochs = {total:.3g} samples")
    print(f"{'model':<42} {'device':<6} {'batch':>6} {'samples/s':>12} {'projected':>11}")
    for kind, label, cfg in cases:
        bs = args.batch_size or cfg.train.batch_size
        for dev in devices:
            rate = measure(kind, cfg, dev, bs, args.seconds)
            hours = total / rate / 3600
            print(f"{label:<42} {dev.type:<6} {bs:>6} {rate:>12,.0f} {hours:>9.2f} h", flush=True)


if __name__ == "__main__":
    main()
