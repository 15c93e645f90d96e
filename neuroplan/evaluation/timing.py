"""Planning time per query for every planner, measured in one process on one machine (SPEC §7.4)."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from pathlib import Path

import numpy as np
import pandas as pd

from neuroplan.errors import ArtifactError

COLUMNS = ("planner", "kind", "median_ms", "p95_ms", "max_ms", "n")


def row(planner: str, kind: str, seconds: list[float]) -> dict:
    ms = np.asarray(seconds) * 1e3
    return {"planner": planner, "kind": kind, "median_ms": float(np.median(ms)),
            "p95_ms": float(np.percentile(ms, 95)), "max_ms": float(ms.max()), "n": len(ms)}  # fmt: skip


def time_calls(fn: Callable[[int], object], n: int) -> list[float]:
    """Wall time (s) of ``fn(i)`` for i in range(n)."""
    out = []
    for i in range(n):
        t = time.perf_counter()
        fn(i)
        out.append(time.perf_counter() - t)
    return out


def time_tm(name: str, model, s0: np.ndarray, sT: np.ndarray, n: int, batch_size: int) -> list[dict]:
    """Single-query latency and per-query time within a batch of ``batch_size`` (B, 29) queries."""
    from neuroplan.models.tm_inference import plan

    plan(model, s0[:1], sT[:1])  # warm-up: first call allocates
    single = time_calls(
        lambda i: plan(model, s0[i % len(s0) : i % len(s0) + 1], sT[i % len(s0) : i % len(s0) + 1]), n
    )
    reps = max(3, min(n, 20))
    idx = np.arange(batch_size) % len(s0)
    batched = [t / batch_size for t in time_calls(lambda _: plan(model, s0[idx], sT[idx]), reps)]
    return [row(name, "single", single), row(name, f"batched/{batch_size}", batched)]


def timing_frame(rows: list[dict]) -> pd.DataFrame:
    return pd.DataFrame(rows, columns=list(COLUMNS))


def model_dirs(tm_root: Path, variants: Iterable[str]) -> dict[str, Path]:
    """Variant name -> final checkpoint ``<tm_root>/<variant>/final/model.pt``, for the variants in
    params, in their order (a folder left by a removed variant is not one of them)."""
    models = {v: Path(tm_root) / v / "final" / "model.pt" for v in variants}
    for path in models.values():
        if not path.is_file():
            raise ArtifactError(f"{path}: missing; train the trajectory models first (dvc repro)")
    return models
