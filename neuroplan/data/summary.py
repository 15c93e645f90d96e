"""Terminal summary of a dataset folder (``neuroplan inspect``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

from neuroplan.artifacts import read_meta
from neuroplan.data.schema import TRAJECTORY_SCHEMA, read_trajectories, read_transitions
from neuroplan.data.tables import CATEGORY_NAMES
from neuroplan.errors import ArtifactError


def _histogram(values: np.ndarray, bins: int = 10, width: int = 40) -> list[str]:
    counts, edges = np.histogram(values, bins=bins)
    top = max(counts.max(), 1)
    return [
        f"  {edges[i]:6.1f}-{edges[i + 1]:6.1f} | {'#' * int(width * c / top):<{width}} {c}"
        for i, c in enumerate(counts)
    ]


def summarise(path: Path) -> str:
    """Counts per category, ratios and (for trajectories) a length histogram, as text."""
    path = Path(path)
    files = sorted(path.glob("part-*.parquet")) if path.is_dir() else [path]
    if not files or not files[0].exists():
        raise ArtifactError(f"{path}: no dataset here (expected a folder of part-*.parquet)")
    try:
        names = pq.read_schema(files[0]).names
    except Exception:
        raise ArtifactError(f"{files[0]}: not a readable Parquet file") from None
    lines = [f"dataset {path}"]
    if names == TRAJECTORY_SCHEMA.names:
        t = read_trajectories(path)
        lengths = np.array([len(s) for s in t.states])
        obs = int(t.has_obstacle.sum())
        lines += [
            f"  trajectories     {len(t)}",
            f"  with obstacle    {obs}  without {len(t) - obs}  (ratio {obs / max(len(t) - obs, 1):.2f}:1)",
            f"  states per traj  mean {lengths.mean():.1f}  min {lengths.min()}  max {lengths.max()}",
            "  length histogram:",
            *_histogram(lengths),
        ]
    else:
        t = read_transitions(path)
        counts = np.bincount(t.category, minlength=3)
        obstacle = counts[1] + counts[2]
        lines += [f"  transitions      {len(t)}  setups {len(np.unique(t.setup_id))}"]
        lines += [f"  {CATEGORY_NAMES[c]:16s} {counts[c]}  ({counts[c] / len(t):.1%})" for c in range(3)]
        lines += [
            f"  obstacle : free            {obstacle / max(counts[0], 1):.2f} : 1",
            f"  colliding : non-colliding  {counts[2] / max(counts[1], 1):.2f} : 1",
            f"  magnet switching           {int(np.sum(t.a[:, 7] != 0))} transitions",
            f"  attached after step        {int(np.sum(t.s_next[:, 7] > 0.5))} transitions",
        ]
    if path.is_dir():
        try:
            meta = read_meta(path)
            lines.append(
                f"  meta: schema v{meta['schema_version']}, params {meta['params_hash']}, "
                f"seed {meta.get('seed')}"
            )
        except ArtifactError as exc:
            lines.append(f"  meta: {exc}")
    return "\n".join(lines)
