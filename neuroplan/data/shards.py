"""Parallel, deterministic, resumable generation of a dataset as independent shards.

A shard is a pure function of (job, shard index): its seed derives from the job's base seed with
``numpy.random.SeedSequence``, so any executor (:mod:`neuroplan.executor`: local processes or Ray)
can compute it; the driver writes each shard it receives atomically as ``part-NNNNN.parquet``,
carrying its own metadata (job hash, index, stats); a rerun skips shards whose file is complete
and matches the job, so an interrupted run resumes without redoing finished work. ``meta.json``
is written only after every shard exists; it records each shard's SHA-256 and row count
(:func:`shard_records`), and a rerun regenerates a shard whose bytes no longer match that record
(damage inside the file that the footer cannot show).
"""

from __future__ import annotations

import json
import logging
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

from neuroplan.artifacts import META_NAME, file_sha256
from neuroplan.data.schema import part_metadata, write_part
from neuroplan.executor import Executor, LocalExecutor

log = logging.getLogger(__name__)

ShardFn = Callable[[Any, int, np.random.SeedSequence], tuple[Any, dict]]


@dataclass(frozen=True)
class ShardPlan:
    """What to generate: ``n_shards`` shards of ``fn(job, index, seed_seq)``."""

    name: str  # dataset name, part of the seed derivation
    fn: ShardFn  # module-level function (picklable) returning (pyarrow.Table, stats dict)
    job: Any  # picklable description (frozen configs, counts)
    n_shards: int
    job_hash: str  # changes whenever the job's params change (the total size excepted)
    base_seed: int
    shard_rows: Callable[[int], int] | None = None  # expected rows of shard i (checked on reuse)


def shard_seed(base_seed: int, name: str, index: int) -> np.random.SeedSequence:
    """Seed of shard ``index`` of dataset ``name``: independent of every other shard."""
    return np.random.SeedSequence(
        [base_seed, int.from_bytes(name.encode()[:8].ljust(8, b"\0"), "little"), index]
    )


def part_path(out_dir: Path, index: int) -> Path:
    return Path(out_dir) / f"part-{index:05d}.parquet"


@dataclass(frozen=True)
class ShardReport:
    """What :func:`generate_shards` did: per-shard stats, which shards it (re)made, and the records."""

    stats: list[dict]  # per shard, index order
    generated: list[int]  # indices made in this call (the rest were reused)
    records: dict[str, dict]  # file name -> {"sha256", "rows"}, for meta.json
    seconds: float  # wall clock of this call (run-time figure: MLflow / runtime file only)


def shard_records(out_dir: Path, n_shards: int) -> dict[str, dict]:
    """``{"part-00000.parquet": {"sha256": ..., "rows": ...}, ...}`` of the finished shards."""
    import pyarrow.parquet as pq

    records = {}
    for i in range(n_shards):
        path = part_path(out_dir, i)
        records[path.name] = {"sha256": file_sha256(path), "rows": pq.read_metadata(path).num_rows}
    return records


def _recorded(out_dir: Path) -> dict[str, dict]:
    """The shard records of a previous complete run's meta.json ({} when there is none)."""
    try:
        meta = json.loads((out_dir / META_NAME).read_text())
    except (OSError, ValueError):
        return {}
    records = meta.get("checksums") if isinstance(meta, dict) else None
    return records if isinstance(records, dict) else {}


def _finished(plan: ShardPlan, out_dir: Path, index: int, recorded: dict[str, dict]) -> dict | None:
    path = part_path(out_dir, index)
    if not path.is_file():
        return None
    want = (recorded.get(path.name) or {}).get("sha256")
    if want is not None and file_sha256(path) != want:
        # The footer reads fine but the bytes are not the ones meta.json recorded: damaged inside.
        log.warning("%s: checksum differs from meta.json; regenerating this shard", path)
        return None
    meta = part_metadata(path)
    if meta is None or meta.get("job_hash") != plan.job_hash or meta.get("index") != index:
        return None
    # The job hash leaves out the dataset's total size (so growing a dataset reuses its shards);
    # a shard's own row count, which the total fixes for the last shard, is checked here instead.
    if plan.shard_rows is not None and meta.get("rows") != plan.shard_rows(index):
        return None
    return meta["stats"]


def _clean(plan: ShardPlan, out_dir: Path) -> None:
    (out_dir / "meta.json").unlink(missing_ok=True)
    for f in out_dir.glob("part-*.parquet"):
        idx = int(f.stem.split("-")[1])
        if idx >= plan.n_shards:
            f.unlink()
    for f in out_dir.glob(".*.tmp"):
        f.unlink()


def compute_shard(item: tuple[ShardPlan, int]) -> tuple[Any, dict]:
    """Executor task: shard ``index`` of ``plan`` as (pyarrow.Table, stats); writes nothing."""
    plan, index = item
    return plan.fn(plan.job, index, shard_seed(plan.base_seed, plan.name, index))


def run_shards(
    plan: ShardPlan,
    out_dir: Path,
    workers: int = 0,
    show_progress: bool = True,
    executor: Executor | None = None,
) -> list[dict]:
    """Generate every missing shard (on ``executor``, default ``workers`` local processes);
    returns per-shard stats in index order."""
    return generate_shards(plan, out_dir, executor or LocalExecutor(workers), show_progress).stats


def generate_shards(
    plan: ShardPlan, out_dir: Path, executor: Executor | None = None, show_progress: bool = True
) -> ShardReport:
    """Generate every missing or damaged shard on ``executor`` (default: local processes, all
    cores); report what was made and the records."""
    start = time.perf_counter()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    recorded = _recorded(out_dir)  # read before _clean removes meta.json
    _clean(plan, out_dir)
    stats: dict[int, dict] = {}
    todo = []
    for i in range(plan.n_shards):
        done = _finished(plan, out_dir, i, recorded)
        if done is None:
            todo.append(i)
        else:
            stats[i] = done
    _run_todo(plan, out_dir, todo, stats, executor or LocalExecutor(), show_progress)
    return ShardReport(
        [stats[i] for i in range(plan.n_shards)],
        todo,
        shard_records(out_dir, plan.n_shards),
        time.perf_counter() - start,
    )


def _run_todo(
    plan: ShardPlan,
    out_dir: Path,
    todo: list[int],
    stats: dict[int, dict],
    executor: Executor,
    show_progress: bool,
) -> None:
    """Compute the shards ``todo`` on ``executor``; write each here, atomically, as it arrives."""
    columns = (
        TextColumn(f"[bold]{plan.name}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
    )
    with Progress(*columns, disable=not show_progress) as progress:
        task = progress.add_task(plan.name, total=plan.n_shards, completed=len(stats))

        def write(k: int, result: tuple[Any, dict]) -> None:
            table, shard_stats = result
            index = todo[k]
            meta = {"job_hash": plan.job_hash, "index": index, "rows": table.num_rows, "stats": shard_stats}
            write_part(part_path(out_dir, index), table, meta)
            stats[index] = shard_stats
            progress.advance(task)

        executor.map(compute_shard, [(plan, i) for i in todo], write)
