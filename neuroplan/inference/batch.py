"""Batch planning with a trained trajectory model (SPEC §8): query Parquet in, plan Parquet out.

:func:`plan_queries` reads and validates a query file (:mod:`neuroplan.inference.queries`), plans
it with :class:`neuroplan.planner.Planner` (FK/IK of the queries, the TM in batches, with
``verify`` the hybrid planner) and writes one row per waypoint (:data:`PLAN_SCHEMA`, long format)
atomically. Formats and errors: ``docs/PLANNING.md``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from rich.progress import Progress

from neuroplan.artifacts import atomic_write
from neuroplan.config import PlannerConfig, SceneConfig, to_dict
from neuroplan.errors import ArtifactError, NeuroplanError
from neuroplan.inference.queries import read_queries
from neuroplan.planner import UNVERIFIED, Plan
from neuroplan.planner.checker import CHECKER_MODE, HYBRID_STATUSES, SOLVED_BY

PLAN_SCHEMA_VERSION = 2  # 2: status and solved_by columns (neuroplan plan --verify)
PLAN_KIND = "neuroplan-plans"
METADATA_KEY = b"neuroplan"
PLAN_SCHEMA = pa.schema(
    [
        pa.field("query_id", pa.int64(), nullable=False),
        pa.field("waypoint", pa.int32(), nullable=False),
        pa.field("theta", pa.list_(pa.float64(), 7), nullable=False),
        pa.field("ef_xyz", pa.list_(pa.float64(), 3), nullable=False),
        pa.field("mgt", pa.float64(), nullable=False),
        pa.field("status", pa.string(), nullable=False),
        pa.field("solved_by", pa.string(), nullable=True),
    ]
)


def rows_table(
    query_id: np.ndarray,
    waypoint: np.ndarray,
    theta: np.ndarray,
    ef_xyz: np.ndarray,
    mgt: np.ndarray,
    status: list[str],
    solved_by: list[str | None],
    metadata: dict,
) -> pa.Table:
    """PLAN_SCHEMA table from R rows: ids (R,), waypoint (R,), theta (R, 7), ef_xyz (R, 3), mgt (R,)."""

    def fixed(x: np.ndarray, width: int) -> pa.Array:
        vals = np.ascontiguousarray(x, dtype=np.float64).reshape(-1)
        return pa.FixedSizeListArray.from_arrays(pa.array(vals, pa.float64()), width)

    cols = [
        pa.array(np.asarray(query_id, np.int64), pa.int64()),
        pa.array(np.asarray(waypoint, np.int32), pa.int32()),
        fixed(theta, 7),
        fixed(ef_xyz, 3),
        pa.array(np.ascontiguousarray(mgt, dtype=np.float64), pa.float64()),
        pa.array(status, pa.string()),
        pa.array(solved_by, pa.string()),
    ]
    meta = {METADATA_KEY: json.dumps(metadata, sort_keys=True).encode()}
    return pa.Table.from_arrays(cols, schema=PLAN_SCHEMA.with_metadata(meta))


def plan_metadata(path: str | Path) -> dict:
    """The ``neuroplan`` metadata of a plan file (model, model_config, n_timesteps, ...)."""
    path = Path(path)
    try:
        raw = pq.read_schema(path).metadata or {}
        return json.loads(raw[METADATA_KEY])
    except Exception:
        raise ArtifactError(f"{path}: not a neuroplan plan file (no readable metadata)") from None


def _row_problem(status: str, by: str | None, theta: np.ndarray, allowed: tuple[str, ...]) -> str | None:
    """What is wrong with one plan row (``theta`` (7,)), or None."""
    if status not in allowed:
        return f"status {status!r} is not one of {', '.join(allowed)}"
    ok = status.startswith("ok")
    if (by in SOLVED_BY) != ok:
        return f"solved_by {by!r} does not fit status {status!r}"
    if ok and not np.all(np.isfinite(theta)):
        return "a solved query's row holds NaN/inf"
    if status in HYBRID_STATUSES and not ok and not np.all(np.isnan(theta)):
        return "a failed query's row holds a configuration; it must be NaN"
    return None


def read_plans(path: str | Path) -> pa.Table:
    """A plan file, validated: schema (:data:`PLAN_SCHEMA`), kind, schema version, and the
    ``status`` / ``solved_by`` columns (known values; a solved query has finite rows and its solving
    step, a failed one a single NaN row and no ``solved_by``). One-line :class:`ArtifactError`."""
    path = Path(path)
    meta = plan_metadata(path)
    if meta.get("kind") != PLAN_KIND or meta.get("schema_version") != PLAN_SCHEMA_VERSION:
        raise ArtifactError(
            f"{path}: plan file kind {meta.get('kind')!r} version {meta.get('schema_version')!r}; this code "
            f"reads {PLAN_KIND!r} version {PLAN_SCHEMA_VERSION}: plan the queries again"
        )
    table = pq.read_table(path)
    if table.schema.remove_metadata() != PLAN_SCHEMA:
        raise ArtifactError(f"{path}: columns do not match the plan schema (docs/PLANNING.md)")
    status = np.asarray(table["status"].to_pylist(), dtype=object)
    solved = np.asarray(table["solved_by"].to_pylist(), dtype=object)
    theta = np.asarray(table["theta"].to_pylist(), dtype=np.float64).reshape(-1, 7)
    allowed = HYBRID_STATUSES if meta.get("verified") else (UNVERIFIED,)
    for i in range(len(status)):
        problem = _row_problem(str(status[i]), solved[i], theta[i], allowed)
        if problem:
            raise ArtifactError(f"{path}: row {i} (query_id {table['query_id'][i].as_py()}): {problem}")
    return table


def _rows(query_id: np.ndarray, plans: list[Plan]) -> tuple:
    """:func:`rows_table`'s row arrays from one plan per query: a solved or unverified plan's rows,
    one NaN row for a failed one."""
    nan = (np.full((1, 7), np.nan), np.full((1, 3), np.nan), np.full(1, np.nan))
    parts = [(p.path, p.ef_xyz, p.mgt) if p.ok else nan for p in plans]
    k = [len(part[0]) for part in parts]
    return (
        np.repeat(np.asarray(query_id, np.int64), k),
        np.concatenate([np.arange(m, dtype=np.int32) for m in k]) if k else np.zeros(0, np.int32),
        np.concatenate([part[0] for part in parts]) if k else np.zeros((0, 7)),
        np.concatenate([part[1] for part in parts]) if k else np.zeros((0, 3)),
        np.concatenate([part[2] for part in parts]) if k else np.zeros(0),
        [p.status for p, m in zip(plans, k, strict=True) for _ in range(m)],
        [p.solved_by for p, m in zip(plans, k, strict=True) for _ in range(m)],
    )


def plan_queries(
    model_path: str | Path,
    queries_path: str | Path,
    out_path: str | Path,
    batch_size: int = 256,
    scene_cfg: SceneConfig | None = None,
    device: str | None = None,
    progress: bool = True,
    verify: PlannerConfig | None = None,
    budget: float = 1.0,
) -> int:
    """Plan every query of ``queries_path`` with the TM at ``model_path``; write ``out_path``.

    A file front end to :class:`neuroplan.planner.Planner` (which does the planning).
    ``scene_cfg``: must equal the scene the checkpoint records; needed for a checkpoint that records
    none. ``device``: torch device for the TM (default CPU). ``verify``: run each TM plan through
    the verified hybrid planner with this RRT-Connect config and ``budget`` s per query. Returns the
    number of queries planned. Every user error is a one-line :class:`NeuroplanError` /
    :class:`ArtifactError`; nothing is written unless all queries are valid.
    """
    from neuroplan.planner import Planner

    if isinstance(batch_size, bool) or not isinstance(batch_size, int) or batch_size < 1:
        raise NeuroplanError(f"batch size must be a positive integer, got {batch_size!r}")
    model_path, queries_path, out_path = Path(model_path), Path(queries_path), Path(out_path)
    with Planner.load(model_path, scene_cfg, verify, budget, device, batch_size, warm_up=False) as planner:
        batch = read_queries(queries_path, planner.scene.lower, planner.scene.upper)
        plans: list[Plan] = []
        with Progress(disable=not progress, transient=True) as bar:
            task = bar.add_task("planning" + (" and verifying" if verify else ""), total=len(batch))
            for k in range(0, len(batch), batch_size):
                chunk = slice(k, k + batch_size)
                plans += planner.plan(
                    batch.theta_start[chunk],
                    batch.goal_xyz[chunk],
                    batch.goal_quat[chunk],
                    (batch.obstacle_xyz[chunk], batch.obstacle_quat[chunk]),
                    theta_goal=batch.theta_goal[chunk],
                    verify=verify is not None,
                    seed=k,
                    where=lambda i, k=k: batch.where(k + i),
                )
                bar.advance(task, len(batch.query_id[chunk]))
        model_config, scene_dict = planner.model.config(), to_dict(planner.scene_cfg)
    metadata = {
        "schema_version": PLAN_SCHEMA_VERSION,
        "kind": PLAN_KIND,
        "model": str(model_path),
        "model_config": model_config,
        "n_timesteps": model_config["n_timesteps"],
        "n_queries": len(batch),
        "queries": str(queries_path),
        "scene_config": scene_dict,
        "verified": verify is not None,
    }
    if verify is not None:
        metadata |= {"planner_config": to_dict(verify), "budget_s": budget, "checker": CHECKER_MODE}
    table = rows_table(*_rows(batch.query_id, plans), metadata)
    atomic_write(
        out_path,
        lambda tmp: pq.write_table(
            table, tmp, compression="zstd", use_dictionary=False, write_statistics=False
        ),
    )
    return len(batch)


__all__ = [
    "PLAN_SCHEMA",
    "plan_metadata",
    "plan_queries",
    "read_plans",
    "rows_table",
]
